// The block structure of the mount-model shortcut (at run time or fixed at compile time) and the
// kernel's buffers. Internal header of core/src/mount/solver.cpp.
#pragma once

#include <cstddef>

namespace kincal::mount {

/// The shortcut's block structure as the workspace holds it (any structure).
struct RuntimeBlocks {
  static constexpr bool kFixed = false;
  template <class W>
  static int groups(const W& w) { return static_cast<int>(w.group_begin.size()) - 1; }
  template <class W>
  static int begin(const W& w, int b) { return w.group_begin[static_cast<std::size_t>(b)]; }
  template <class W>
  static int rowEnd(const W& w, int r) { return w.row_end[static_cast<std::size_t>(r)]; }
  template <class W>
  static int colStart(const W& w, int c) { return w.col_start[static_cast<std::size_t>(c)]; }
};

/// A block structure fixed at compile time: diagonal blocks of these sizes, no frozen joint (so
/// every loop has a fixed length and unrolls): dh6's gyro set is 1, 2, 1, 2, dh4's 1, 2, 1.
template <int... Sizes>
struct FixedBlocks {
  static constexpr bool kFixed = true;
  static constexpr int kGroups = sizeof...(Sizes);
  static constexpr int kSizes[kGroups] = {Sizes...};
  static constexpr int kBegin(int b) {
    int r = 0;
    for (int g = 0; g < b; ++g) r += kSizes[g];
    return r;
  }
  static constexpr int kGroupOf(int r) {
    int g = 0;
    while (kBegin(g + 1) <= r) ++g;
    return g;
  }
  template <class W>
  static constexpr int groups(const W&) { return kGroups; }
  template <class W>
  static constexpr int begin(const W&, int b) { return kBegin(b); }
  template <class W>
  static constexpr int rowEnd(const W&, int r) { return kBegin(kGroupOf(r) + 1); }
  template <class W>
  static constexpr int colStart(const W&, int c) { return kBegin(kGroupOf(c)); }
  /// True when the workspace's structure is this one.
  template <class W>
  static bool matches(const W& w) {
    if (!w.frozen_joints.empty() || static_cast<int>(w.group_begin.size()) != kGroups + 1) return false;
    for (int b = 0; b <= kGroups; ++b) {
      if (w.group_begin[static_cast<std::size_t>(b)] != kBegin(b)) return false;
    }
    return true;
  }
};

/// The kernel's buffers: on the stack for a fixed size N, the workspace's for N = 0.
template <int N>
struct KernelBuffers {
  template <class W>
  explicit KernelBuffers(W&) {}
  double T[N * N], S[N * N], x[N], v[N], reach[N], zx[N], zy[N], zz[N], inverse[N];
};
template <>
struct KernelBuffers<0> {
  template <class W>
  explicit KernelBuffers(W& w)
      : T(w.T.data()), S(w.S.data()), x(w.x.data()), v(w.v.data()), reach(w.reach.data()), zx(w.zx.data()), zy(w.zy.data()),
        zz(w.zz.data()), inverse(w.inverse.data()) {}
  double *T, *S, *x, *v, *reach, *zx, *zy, *zz, *inverse;
};

}  // namespace kincal::mount
