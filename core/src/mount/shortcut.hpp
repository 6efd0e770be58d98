// The block-triangular shortcut of the mount-model solve: T (M with its rows in link order and
// its free columns), block forward substitution with a bound on ‖T⁻¹‖∞, and the QR's condition
// estimate from the pivoted LDLᵀ of TᵀT. Internal header of core/src/mount/solver.cpp.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <utility>

#include "mount/blocks.hpp"
#include "mount/rotations.hpp"

namespace kincal::mount {

/// cond₂ bound below which the block-triangular shortcut is taken: the QR would find full rank
/// (its threshold is 1e-10 relative), and the two solves agree to ~1e4 ulp at worst.
constexpr double kShortcutMaxCondition = 1e4;

/// T (row-major, n × n) from the rotations: row r = (R_L u) · z_c · scale_c over its nonzero
/// columns, exact zeros elsewhere.
template <int N, class B, class W>
[[gnu::always_inline]] inline void fillTriangular(const W& w, KernelBuffers<N>& buffers, int n) {
  double* const T = buffers.T;
  const double* rot = w.rot.data();
  const int* cols = w.cols.data();
  double* const zx = buffers.zx;
  double* const zy = buffers.zy;
  double* const zz = buffers.zz;
#pragma GCC unroll 16
  for (int c = 0; c < n; ++c) {
    const double* Z = rot + 9 * (B::kFixed ? c : cols[c]) + 6;
    zx[c] = Z[0], zy[c] = Z[1], zz[c] = Z[2];
  }
#pragma GCC unroll 16
  for (int r = 0; r < n; ++r) {
    const double* R = rot + 9 * w.row_link[static_cast<std::size_t>(r)];
    const double* u = w.row_axis.data() + 3 * r;
    const double a0 = R[0] * u[0] + R[3] * u[1] + R[6] * u[2];
    const double a1 = R[1] * u[0] + R[4] * u[1] + R[7] * u[2];
    const double a2 = R[2] * u[0] + R[5] * u[1] + R[8] * u[2];
    const double* mask = w.scale_mask.data() + static_cast<std::ptrdiff_t>(r) * n;
    double* out = T + static_cast<std::ptrdiff_t>(r) * n;
    const int end = B::rowEnd(w, r);
#pragma GCC unroll 16
    for (int c = 0; c < end; ++c) out[c] = (a0 * zx[c] + a1 * zy[c] + a2 * zz[c]) * mask[c];
#pragma GCC unroll 16
    for (int c = end; c < n; ++c) out[c] = 0.0;
  }
}

inline double at(const double* T, int n, int r, int c) { return T[r * n + c]; }

/// Block forward substitution T·x = omega (in the rows' order) into buffers.x; returns the bound
/// on ‖T⁻¹‖∞: for ‖v‖∞ ≤ 1 and x = T⁻¹v, group by group ‖x_b‖∞ ≤ ‖D_b⁻¹‖∞ · max over its rows
/// of (1 + Σ_c |T_rc| · bound_c).
template <int N, class B, class W>
[[gnu::always_inline]] inline double substitute(const W& w, KernelBuffers<N>& buffers, int n, const double* omega) {
  const double* const T = buffers.T;
  double* const x = buffers.x;
  double* const inverse = buffers.inverse;
  const int* order = w.order.data();
  const int groups = B::groups(w);
  // The diagonal blocks' reciprocals first: independent of each other and of the substitution,
  // so the divisions overlap instead of lying on its critical path.
#pragma GCC unroll 16
  for (int b = 0; b < groups; ++b) {
    const int r0 = B::begin(w, b);
    inverse[b] = 1.0 / (B::begin(w, b + 1) - r0 == 1 ? at(T, n, r0, r0)
                                                      : at(T, n, r0, r0) * at(T, n, r0 + 1, r0 + 1) -
                                                            at(T, n, r0, r0 + 1) * at(T, n, r0 + 1, r0));
  }
  // Column by column: once a group's x is known it is taken out of every later row, so the next
  // group waits only on its own rows' last updates (a short critical path), and every row still
  // subtracts its terms in column order.
  double* const v = buffers.v;
  double* const reach = buffers.reach;
#pragma GCC unroll 16
  for (int r = 0; r < n; ++r) v[r] = omega[order[r]], reach[r] = 1.0;
  double inv_norm = 0.0;
#pragma GCC unroll 16
  for (int b = 0; b < groups; ++b) {
    const int r0 = B::begin(w, b), r1 = B::begin(w, b + 1);
    double block_bound;
    if (r1 - r0 == 1) {
      x[r0] = v[r0] * inverse[b];
      block_bound = reach[r0] * std::abs(inverse[b]);
    } else {
      const double a = at(T, n, r0, r0), bb = at(T, n, r0, r0 + 1), c = at(T, n, r0 + 1, r0), d = at(T, n, r0 + 1, r0 + 1);
      x[r0] = (d * v[r0] - bb * v[r0 + 1]) * inverse[b];
      x[r0 + 1] = (a * v[r0 + 1] - c * v[r0]) * inverse[b];
      block_bound = std::max(std::abs(d) + std::abs(bb), std::abs(c) + std::abs(a)) * std::max(reach[r0], reach[r0 + 1]) *
                    std::abs(inverse[b]);
    }
    inv_norm = std::max(inv_norm, block_bound);
#pragma GCC unroll 16
    for (int r = r1; r < n; ++r) {
      const double* later = T + static_cast<std::ptrdiff_t>(r) * n;
#pragma GCC unroll 16
      for (int c = r0; c < r1; ++c) {
        v[r] -= later[c] * x[c];
        reach[r] += std::abs(later[c]) * block_bound;
      }
    }
  }
  return inv_norm;
}

/// M for the QR (the mounts' order, all joints' columns) from T, when the shortcut declines.
template <class B, class W>
void matrixForQr(W& w, const double* T, int n) {
  const int* cols = w.cols.data();
  const int* order = w.order.data();
  for (int r = 0; r < n; ++r) {
    const auto g = static_cast<std::size_t>(order[r]);
    for (int c = 0; c < B::rowEnd(w, r); ++c) {
      w.M[static_cast<std::size_t>(cols[c]) * static_cast<std::size_t>(w.rows) + g] = at(T, n, r, c);
    }
  }
}

/// The QR's reciprocal condition estimate min |R_kk| / max |R_kk| from T without the QR:
/// S = TᵀT (lower triangle from the rows where both columns are nonzero, then mirrored), then the
/// pivoted LDLᵀ with the pivot's row and column swapped into place, as the QR swaps columns.
template <int N, class B, class W>
[[gnu::always_inline]] inline double conditionEstimate(const W& w, KernelBuffers<N>& buffers, int n) {
  const double* const T = buffers.T;
  double* const S = buffers.S;
#pragma GCC unroll 16
  for (int c1 = 0; c1 < n; ++c1) {
    double* out = S + static_cast<std::ptrdiff_t>(c1) * n;
#pragma GCC unroll 16
    for (int c2 = 0; c2 <= c1; ++c2) {
      double sum = 0.0;
#pragma GCC unroll 16
      for (int r = B::colStart(w, c1); r < n; ++r) sum += at(T, n, r, c1) * at(T, n, r, c2);
      out[c2] = sum;
      S[c2 * n + c1] = sum;
    }
  }
  double lo = 0.0, hi = 0.0;
#pragma GCC unroll 16
  for (int k = 0; k < n; ++k) {
    int best = k;
#pragma GCC unroll 16
    for (int p = k + 1; p < n; ++p) {
      if (S[p * n + p] > S[best * n + best]) best = p;
    }
    if (best != k) {
      for (int j = 0; j < n; ++j) std::swap(S[k * n + j], S[best * n + j]);
      for (int i = 0; i < n; ++i) std::swap(S[i * n + k], S[i * n + best]);
    }
    const double d = S[k * n + k];
    if (k == 0) lo = hi = d;
    lo = std::min(lo, d);
    hi = std::max(hi, d);
    const double* sk = S + static_cast<std::ptrdiff_t>(k) * n;
#pragma GCC unroll 16
    for (int i = k + 1; i < n; ++i) {
      double* si = S + static_cast<std::ptrdiff_t>(i) * n;
      const double li = si[k] / d;
#pragma GCC unroll 16
      for (int j = k + 1; j < n; ++j) si[j] -= li * sk[j];
    }
  }
  return lo > 0.0 && hi > 0.0 ? std::sqrt(lo / hi) : 0.0;
}

/// The shortcut's solve at `posture`, for n = N (N = 0: any n, heap buffers) and the block
/// structure B (fixed or the workspace's):
///  - the rotations; T from them as fillMatrix computes M (the same bits, rows and columns
///    permuted);
///  - block forward substitution T·x = omega, dq = x on the free joints and 0 on the frozen ones;
///  - a bound: for ‖v‖∞ ≤ 1 and x = T⁻¹v, group by group ‖x_b‖∞ ≤ ‖D_b⁻¹‖∞ · max over its rows
///    of (1 + Σ_c |T_rc| · bound_c), so ‖T⁻¹‖∞ ≤ max bound, and cond₂(M) ≤ √n · ‖T‖_F · ‖T⁻¹‖∞
///    with ‖T‖_F² ≤ frob_bound. Above kShortcutMaxCondition it returns false, with M filled for
///    the QR;
///  - when `rcond` is given, the QR's reciprocal condition estimate min |R_kk| / max |R_kk|
///    without the QR: the |R_kk|² of a column-pivoted QR are the pivots of the pivoted Cholesky
///    (here LDLᵀ) factorisation of MᵀM under the same pivot rule (the largest remaining residual
///    column norm; of equals the first, with the pivot swapped into place as the QR swaps columns
///    — the QR's order exactly when no joint is frozen), identical in exact arithmetic; with
///    cond₂ ≤ 1e4 squaring the condition costs at most ~1e-8 relative in the estimate (measured:
///    ~1e-15 on the shipped models' motions).
template <int N, class B, class W>
bool shortcutSolve(W& w, const double* posture, const double* omega, double* dq, double* rcond) {
  rotations<B::kFixed ? N : 0>(posture, w);
  const int n = N > 0 ? N : w.n;
  KernelBuffers<N> buffers(w);
  fillTriangular<N, B>(w, buffers, n);
  const double inv_norm = substitute<N, B>(w, buffers, n, omega);
  // cond₂² ≤ n · ‖T‖_F² · ‖T⁻¹‖∞²; NaN and inf fail.
  if (!(static_cast<double>(n) * w.frob_bound * inv_norm * inv_norm <= kShortcutMaxCondition * kShortcutMaxCondition)) {
    matrixForQr<B>(w, buffers.T, n);
    return false;
  }
  if constexpr (!B::kFixed) {
    for (const int k : w.frozen_joints) dq[k] = 0.0;
  }
  const int* cols = w.cols.data();
#pragma GCC unroll 16
  for (int c = 0; c < n; ++c) dq[B::kFixed ? c : cols[c]] = buffers.x[c];
  if (rcond) *rcond = conditionEstimate<N, B>(w, buffers, n);
  return true;
}

template <class W>
using ShortcutKernel = bool (*)(W&, const double*, const double*, double*, double*);

/// The kernel for the workspace's structure: an unrolled one for the shipped models' gyro sets,
/// else the general one.
template <class W>
ShortcutKernel<W> pickKernel(const W& w) {
  if (FixedBlocks<1, 2, 1, 2>::matches(w)) return &shortcutSolve<6, FixedBlocks<1, 2, 1, 2>, W>;
  if (FixedBlocks<1, 2, 1>::matches(w)) return &shortcutSolve<4, FixedBlocks<1, 2, 1>, W>;
  return &shortcutSolve<0, RuntimeBlocks, W>;
}


}  // namespace kincal::mount
