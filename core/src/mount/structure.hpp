// The mount-model solver's per-call preparation: the chain's current joint constants, the gyros
// grouped by link, and whether (and with which kernel) the block-triangular shortcut applies.
// Internal header of core/src/mount/solver.cpp.
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/model.hpp"
#include "mount/shortcut.hpp"

namespace kincal::mount {

/// The chain's current offsets, scales and frozen joints (with their values) into the workspace.
template <class W>
void prepareJoints(const Chain& chain, ChainData& data, W& w) {
  bool any_frozen = false;
  w.need = 0;
  w.frozen_joints.clear();
  for (int k = 0; k < w.dof; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    w.offset[kk] = chain.jointOffsets()[k];
    w.scale[kk] = chain.jointScales()[k];
    w.frozen[kk] = chain.isFrozen(k) ? 1 : 0;
    if (w.frozen[kk]) w.frozen_joints.push_back(k);
    any_frozen = any_frozen || w.frozen[kk];
    w.need += w.frozen[kk] ? 0 : 1;
  }
  if (any_frozen) {  // the frozen values are private to the chain; forward kinematics applies them
    forwardKinematics(chain, data, w.zero_posture);
    for (int k = 0; k < w.dof; ++k) w.frozen_q[static_cast<std::size_t>(k)] = data.q[k];
  }
}

/// The gyros in link order, a group per link; the shortcut applies when each group adds as many
/// free joints as it has gyros, one or two (1×1 or 2×2 diagonal blocks).
template <class W>
void prepareGroups(const std::vector<GyroMount>& mounts, W& w) {
  auto link = [&](int r) { return mounts[static_cast<std::size_t>(w.order[static_cast<std::size_t>(r)])].link; };
  for (int g = 0; g < w.rows; ++g) {  // a stable insertion sort (no buffer: no allocation)
    int r = g;
    for (; r > 0 && mounts[static_cast<std::size_t>(w.order[static_cast<std::size_t>(r - 1)])].link > mounts[static_cast<std::size_t>(g)].link; --r) {
      w.order[static_cast<std::size_t>(r)] = w.order[static_cast<std::size_t>(r - 1)];
    }
    w.order[static_cast<std::size_t>(r)] = g;
  }
  w.cols.clear();
  w.group_begin.assign(1, 0);
  w.row_end.assign(static_cast<std::size_t>(w.rows), 0);
  w.shortcut = w.rows == w.need && w.rows > 0;
  int previous_link = 0;
  for (int r = 0; r < w.rows && w.shortcut;) {
    int r1 = r;
    while (r1 < w.rows && link(r1) == link(r)) ++r1;
    int added = 0;
    for (int j = previous_link; j < link(r); ++j) {
      if (w.frozen[static_cast<std::size_t>(j)]) continue;
      w.cols.push_back(j);
      ++added;
    }
    if (added != r1 - r || added > 2) w.shortcut = false;
    for (int i = r; i < r1; ++i) w.row_end[static_cast<std::size_t>(i)] = r1;
    w.group_begin.push_back(r1);
    previous_link = link(r);
    r = r1;
  }
}

/// The shortcut's per-row and per-column constants (axes, scales, the ‖T‖_F bound), its buffers
/// and its kernel.
template <class W>
void prepareShortcut(const std::vector<GyroMount>& mounts, W& w) {
  w.n = w.rows;
  const auto n = static_cast<std::size_t>(w.n);
  w.col_start.resize(n);
  for (std::size_t b = 0; b + 1 < w.group_begin.size(); ++b) {
    for (int c = w.group_begin[b]; c < w.group_begin[b + 1]; ++c) w.col_start[static_cast<std::size_t>(c)] = w.group_begin[b];
  }
  w.row_link.resize(n), w.row_axis.resize(3 * n);
  for (std::size_t r = 0; r < n; ++r) {
    const GyroMount& m = mounts[static_cast<std::size_t>(w.order[r])];
    w.row_link[r] = m.link;
    for (int i = 0; i < 3; ++i) w.row_axis[3 * r + static_cast<std::size_t>(i)] = m.axis[i];
  }
  w.scale_mask.assign(n * n, 0.0);
  w.frob_bound = 0.0;
  for (std::size_t r = 0; r < n; ++r) {
    for (int c = 0; c < w.row_end[r]; ++c) {
      const double s = w.scale[static_cast<std::size_t>(w.cols[static_cast<std::size_t>(c)])];
      w.scale_mask[r * n + static_cast<std::size_t>(c)] = s;
      w.frob_bound += s * s;
    }
  }
  // |u| = 1 to 1e-9 (checkMounts), R and z orthonormal to rounding: a relative margin covers both.
  w.frob_bound *= 1.0 + 1e-6;
  w.T.resize(n * n), w.S.resize(n * n), w.x.resize(n), w.v.resize(n), w.reach.resize(n), w.zx.resize(n), w.zy.resize(n), w.zz.resize(n);
  w.inverse.resize(n);
  w.kernel = pickKernel(w);
}

/// The chain's current joint constants and the shortcut's structure (cheap; once per call of
/// integrate or solve, since the chain may change between them).
template <class W>
void prepare(const Chain& chain, ChainData& data, const std::vector<GyroMount>& mounts, W& w) {
  prepareJoints(chain, data, w);
  // The QR's matrix: zero except where a gyro sees a free joint (filled per posture).
  std::fill(w.M.begin(), w.M.end(), 0.0);
  prepareGroups(mounts, w);
  if (w.shortcut) prepareShortcut(mounts, w);
}

}  // namespace kincal::mount
