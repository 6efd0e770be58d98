#include "kincal/mount_model.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "dh_step.hpp"
#include "sincos.hpp"

namespace kincal {

namespace {

void checkMounts(const Chain& chain, const std::vector<GyroMount>& mounts, const std::string& where) {
  for (std::size_t g = 0; g < mounts.size(); ++g) {
    const GyroMount& m = mounts[g];
    if (m.link < 1 || m.link > chain.dof()) {
      throw InputError(format("%s: gyro %zu (\"%s\"): link out of range; expected 1..%d, got %d", where.c_str(), g + 1,
                              m.name.c_str(), chain.dof(), m.link));
    }
    const double n = m.axis.norm();
    if (!(std::abs(n - 1.0) < 1e-9)) {
      throw InputError(format("%s: gyro %zu (\"%s\"): axis is not a unit vector; expected norm 1, got %.17g",
                              where.c_str(), g + 1, m.name.c_str(), n));
    }
  }
}

void fillMatrix(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                Eigen::Ref<Eigen::MatrixXd> M) {
  M.setZero();
  for (std::size_t g = 0; g < mounts.size(); ++g) {
    const GyroMount& m = mounts[g];
    // The gyro axis in the base frame: R_L · u. Row = (R_L u) · z_{j-1} for j ≤ L.
    const Eigen::Vector3d axis_base = data.base_T[static_cast<std::size_t>(m.link)].leftCols<3>() * m.axis;
    for (int j = 1; j <= m.link; ++j) {
      if (chain.isFrozen(j - 1)) continue;
      const Eigen::Vector3d z = data.base_T[static_cast<std::size_t>(j - 1)].col(2);
      M(static_cast<Eigen::Index>(g), j - 1) = axis_base.dot(z) * chain.jointScales()[j - 1];
    }
  }
}

int freeJoints(const Chain& chain) {
  int n = 0;
  for (int k = 0; k < chain.dof(); ++k) n += chain.isFrozen(k) ? 0 : 1;
  return n;
}

[[noreturn]] void throwRankDeficient(const std::string& where, int need, int rank, const double* q, int dof) {
  std::string posture;
  if (q) {
    for (int k = 0; k < dof; ++k) posture += format("%s%.6g", k ? ", " : "", q[k]);
  }
  throw InputError(format("%s: the gyros do not determine the joint rates; expected rank %d, got %d%s%s%s "
                          "(hint: every free joint needs a gyro on or beyond its link with an axis not "
                          "perpendicular to it)",
                          where.c_str(), need, rank, q ? " at q = [" : "", posture.c_str(), q ? "]" : ""));
}

constexpr double kRankThreshold = 1e-10;  // relative to the largest pivot, as Eigen's setThreshold

/// Factorises `M` (rows × dof, column-major) by Eigen's column-pivoted Householder QR, throws when
/// it does not determine the free joints' rates, solves (least squares through the nonzero pivots);
/// frozen joints get 0. `rcond` (optional) gets min |R_kk| / max |R_kk| over the first `need`
/// pivots. `qr` keeps its storage between calls (sized for rows × dof once).
void solveMatrix(Eigen::ColPivHouseholderQR<Eigen::MatrixXd>& qr, const Chain& chain, int need, const double* M,
                 int rows, const double* omega, double* dq, const std::string& where, const double* q, double* rcond) {
  const int dof = chain.dof();
  qr.compute(Eigen::Map<const Eigen::MatrixXd>(M, rows, dof));
  if (rcond) {
    const Eigen::Index k = std::min<Eigen::Index>(need, std::min(rows, dof));
    const Eigen::VectorXd diag = qr.matrixQR().diagonal().head(k).cwiseAbs();
    *rcond = k > 0 && diag.maxCoeff() > 0 ? diag.minCoeff() / diag.maxCoeff() : 0.0;
  }
  qr.setThreshold(kRankThreshold);
  const auto rank = static_cast<int>(qr.rank());
  if (rank < need) throwRankDeficient(where, need, rank, q, dof);
  Eigen::Map<Eigen::VectorXd>(dq, dof) = qr.solve(Eigen::Map<const Eigen::VectorXd>(omega, rows));
  for (int k = 0; k < dof; ++k) {
    if (chain.isFrozen(k)) dq[k] = 0.0;
  }
}

// forwardKinematics' own sine and cosine (core/src/sincos.hpp): the rotations below have the same
// bits as its frames.
using detail::sinCosReduced;
using detail::kSinCosLimit;

/// cond₂ bound below which the block-triangular shortcut is taken: the QR would find full rank
/// (its threshold is 1e-10 relative), and the two solves agree to ~1e4 ulp at worst.
constexpr double kShortcutMaxCondition = 1e4;

}  // namespace

void mountMatrix(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                 Eigen::Ref<Eigen::MatrixXd> M) {
  checkMounts(chain, mounts, "mount model");
  if (M.rows() != static_cast<Eigen::Index>(mounts.size()) || M.cols() != chain.dof()) {
    throw InputError(format("mount model: matrix size; expected %zu x %d, got %ld x %ld", mounts.size(), chain.dof(),
                            static_cast<long>(M.rows()), static_cast<long>(M.cols())));
  }
  fillMatrix(chain, data, mounts, M);
}

Eigen::VectorXd gyroRates(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                          const Eigen::Ref<const Eigen::VectorXd>& dq) {
  Eigen::MatrixXd M(static_cast<Eigen::Index>(mounts.size()), chain.dof());
  mountMatrix(chain, data, mounts, M);
  return M * dq;
}

Eigen::VectorXd jointRatesFromGyros(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                                    const Eigen::Ref<const Eigen::VectorXd>& omega, const std::string& where) {
  checkMounts(chain, mounts, where);
  if (omega.size() != static_cast<Eigen::Index>(mounts.size())) {
    throw InputError(format("%s: gyro rates; expected %zu values, got %ld", where.c_str(), mounts.size(),
                            static_cast<long>(omega.size())));
  }
  Eigen::MatrixXd M(static_cast<Eigen::Index>(mounts.size()), chain.dof());
  fillMatrix(chain, data, mounts, M);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(M.rows(), M.cols());
  const Eigen::VectorXd w = omega;
  Eigen::VectorXd dq(chain.dof());
  solveMatrix(qr, chain, freeJoints(chain), M.data(), static_cast<int>(M.rows()), w.data(), dq.data(), where,
              data.q.data(), nullptr);
  return dq;
}

// ---- MountSolver ---------------------------------------------------------------------------------

struct MountSolver::Workspace {
  int dof = 0, rows = 0;  // joints, gyros
  int max_link = 0;       // frames 0..max_link are needed
  // Per joint, from the model (immutable): the DH twist's and the home angle's sine and cosine,
  // with the exact zeros of Chain's constructor.
  std::vector<double> home, cos_home, sin_home, cos_alpha, sin_alpha;
  // Per joint, from the chain at the start of each integrate or solve (it may change in between).
  std::vector<double> offset, scale, frozen_q;
  std::vector<char> frozen;
  std::vector<int> frozen_joints;
  Eigen::VectorXd zero_posture;  // for reading the frozen values
  int need = 0;  // free joints
  // Kinematics: per joint the angle, its sine and cosine; the rotations of frames 0..max_link
  // (column-major 3×3 each); the posture used (frozen joints applied).
  std::vector<double> delta, theta, sn, cs, rot, q_used;
  // The mount matrix as the QR takes it: rows × dof, column-major, the mounts' order.
  std::vector<double> M;
  std::vector<double> omega, qi, rate_prev, pred, rate_pred;
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr;
  // The block-triangular shortcut (when `shortcut`): M with its rows in link order and only its
  // free columns, T (n × n, row-major, n = rows = need). Row r is gyro order[r] (on link
  // row_link[r], axis row_axis[3r..3r+3)), column c joint cols[c]. Groups of rows (the gyros on
  // one link) and of columns (the free joints that link adds) start at group_begin[b], the same
  // index for both: the diagonal blocks are square. Row r is nonzero in columns [0, row_end[r]),
  // column c in rows [col_start[c], n); scale_mask (n × n) is scale_j there and 0 elsewhere.
  bool shortcut = false;
  int n = 0;
  std::vector<int> order, cols, group_begin, row_end, col_start, row_link;
  std::vector<double> row_axis, scale_mask;
  double frob_bound = 0.0;  // ‖T‖_F² ≤ this at every posture: |T_rc| ≤ |scale_c| (unit axes)
  // Heap buffers of the kernel for sizes it has no fixed-size instance for.
  std::vector<double> T, S, x, v, reach, zx, zy, zz, inverse;
  bool (*kernel)(Workspace&, const double*, const double*, double*, double*) = nullptr;
};

MountSolver::MountSolver(const Chain& chain, std::vector<GyroMount> mounts, std::string where)
    : chain_(chain), data_(chain), mounts_(std::move(mounts)), where_(std::move(where)), ws_(std::make_unique<Workspace>()) {
  checkMounts(chain_, mounts_, where_);
  M_.resize(static_cast<Eigen::Index>(mounts_.size()), chain_.dof());
  dq_.setZero(chain_.dof());
  omega_.setZero(static_cast<Eigen::Index>(mounts_.size()));
  Workspace& w = *ws_;
  w.dof = chain_.dof();
  w.rows = static_cast<int>(mounts_.size());
  const auto dof = static_cast<std::size_t>(w.dof);
  const auto rows = static_cast<std::size_t>(w.rows);
  for (const auto& m : mounts_) w.max_link = std::max(w.max_link, m.link);
  w.home.resize(dof), w.cos_home.resize(dof), w.sin_home.resize(dof), w.cos_alpha.resize(dof), w.sin_alpha.resize(dof);
  for (int k = 0; k < w.dof; ++k) {
    const DhJoint& joint = chain_.row(k);
    const auto kk = static_cast<std::size_t>(k);
    w.sin_alpha[kk] = std::sin(joint.alpha);
    w.cos_alpha[kk] = std::cos(joint.alpha);
    if (std::abs(w.sin_alpha[kk]) < 1e-15) w.sin_alpha[kk] = 0.0;
    if (std::abs(w.cos_alpha[kk]) < 1e-15) w.cos_alpha[kk] = 0.0;
    w.home[kk] = joint.home;
    w.cos_home[kk] = std::cos(joint.home);
    w.sin_home[kk] = std::sin(joint.home);
    if (std::abs(w.cos_home[kk]) < 1e-15) w.cos_home[kk] = 0.0;
    if (std::abs(w.sin_home[kk]) < 1e-15) w.sin_home[kk] = 0.0;
  }
  w.offset.resize(dof), w.scale.resize(dof), w.frozen_q.resize(dof), w.frozen.resize(dof);
  w.frozen_joints.reserve(dof);
  w.zero_posture.setZero(w.dof);
  w.delta.resize(dof), w.theta.resize(dof), w.sn.resize(dof), w.cs.resize(dof), w.q_used.resize(dof);
  w.rot.assign(9 * (static_cast<std::size_t>(w.max_link) + 1), 0.0);
  w.rot[0] = w.rot[4] = w.rot[8] = 1.0;
  w.M.assign(rows * dof, 0.0);
  w.omega.resize(rows);
  w.qi.resize(dof), w.rate_prev.resize(dof), w.pred.resize(dof), w.rate_pred.resize(dof);
  w.qr = Eigen::ColPivHouseholderQR<Eigen::MatrixXd>(w.rows, w.dof);
  w.order.resize(rows);
}

MountSolver::~MountSolver() = default;
MountSolver::MountSolver(MountSolver&&) noexcept = default;

namespace {

/// The rotations of frames 0..max_link at posture q: forwardKinematics' operations without the
/// frame origins, so the same bits. K > 0: max_link = K and no frozen joint (loops of fixed length).
template <int K, class W>
void rotations(const double* q, W& w) {
  const int links = K > 0 ? K : w.max_link;
  // Per joint: the angle's change from home, the angle, its sine and cosine (on the stack for a
  // fixed K, so nothing aliases and the loops unroll).
  constexpr int kLocal = K > 0 ? K : 1;
  double delta_local[kLocal], theta_local[kLocal], sn_local[kLocal], cs_local[kLocal];
  double* const delta = K > 0 ? delta_local : w.delta.data();
  double* const theta = K > 0 ? theta_local : w.theta.data();
  double* const sn = K > 0 ? sn_local : w.sn.data();
  double* const cs = K > 0 ? cs_local : w.cs.data();
  const double* offset = w.offset.data();
  const double* scale = w.scale.data();
  const double* home = w.home.data();
  if (K > 0 || w.frozen_joints.empty()) {
    for (int k = 0; k < links; ++k) {
      delta[k] = offset[k] + scale[k] * q[k];
      theta[k] = home[k] + delta[k];
    }
  } else {
    for (int k = 0; k < links; ++k) {
      const double qk = w.frozen[static_cast<std::size_t>(k)] ? w.frozen_q[static_cast<std::size_t>(k)] : q[k];
      delta[k] = offset[k] + scale[k] * qk;
      theta[k] = home[k] + delta[k];
    }
  }
  // Every joint's sine and cosine at once (independent: they vectorise and overlap), then the
  // home angle's exact values where the joint is at home, glibc for huge or non-finite angles.
  for (int k = 0; k < links; ++k) sinCosReduced(theta[k], sn[k], cs[k]);
  for (int k = 0; k < links; ++k) {
    if (delta[k] == 0.0) {
      sn[k] = w.sin_home[static_cast<std::size_t>(k)], cs[k] = w.cos_home[static_cast<std::size_t>(k)];
    } else if (!(std::abs(theta[k]) < kSinCosLimit)) [[unlikely]] {
      ::sincos(theta[k], &sn[k], &cs[k]);
    }
  }
  detail::Axes f;
  double* rot = w.rot.data();
  const double* cos_alpha = w.cos_alpha.data();
  const double* sin_alpha = w.sin_alpha.data();
  auto step = [&](int k) {
    detail::rotateStep(cs[k], sn[k], cos_alpha[k], sin_alpha[k], f);  // forwardKinematics' step
    double* R = rot + 9 * (k + 1);
    R[0] = f.x0, R[1] = f.x1, R[2] = f.x2, R[3] = f.y0, R[4] = f.y1, R[5] = f.y2;
    R[6] = f.z0, R[7] = f.z1, R[8] = f.z2;
  };
  if constexpr (K > 0) {
#pragma GCC unroll 16
    for (int k = 0; k < K; ++k) step(k);
  } else {
    for (int k = 0; k < links; ++k) step(k);
  }
}

/// The posture forward kinematics would use (frozen joints at their values), for messages.
template <class W>
const double* usedPosture(const double* q, W& w) {
  for (int k = 0; k < w.dof; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    w.q_used[kk] = w.frozen[kk] ? w.frozen_q[kk] : q[k];
  }
  return w.q_used.data();
}

/// The mount matrix M (the mounts' order, for the QR) from the rotations, as fillMatrix: row g =
/// (R_L u) · z_j · scale_j for the free joints j below the gyro's link L.
template <class W>
void fillQrMatrix(const std::vector<GyroMount>& mounts, W& w) {
  const double* rot = w.rot.data();
  const int rows = w.rows;
  for (int g = 0; g < rows; ++g) {
    const GyroMount& m = mounts[static_cast<std::size_t>(g)];
    const double* R = rot + 9 * m.link;
    const double u0 = m.axis[0], u1 = m.axis[1], u2 = m.axis[2];
    const double a0 = R[0] * u0 + R[3] * u1 + R[6] * u2;
    const double a1 = R[1] * u0 + R[4] * u1 + R[7] * u2;
    const double a2 = R[2] * u0 + R[5] * u1 + R[8] * u2;
    double* out = w.M.data() + g;
    for (int j = 0; j < m.link; ++j) {
      if (w.frozen[static_cast<std::size_t>(j)]) continue;
      const double* Z = rot + 9 * j + 6;
      out[static_cast<std::ptrdiff_t>(j) * rows] = (a0 * Z[0] + a1 * Z[1] + a2 * Z[2]) * w.scale[static_cast<std::size_t>(j)];
    }
  }
}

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
  double* const T = buffers.T;
  double* const S = buffers.S;
  double* const x = buffers.x;
  double* const inverse = buffers.inverse;
  const double* rot = w.rot.data();
  const int* cols = w.cols.data();
  const int* order = w.order.data();
  const int groups = B::groups(w);

  // T (row-major): row r = (R_L u) · z_c · scale_c over its nonzero columns, exact zeros elsewhere.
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
  auto at = [&](int r, int c) -> double { return T[r * n + c]; };

  // The diagonal blocks' reciprocals first: independent of each other and of the substitution,
  // so the divisions overlap instead of lying on its critical path.
#pragma GCC unroll 16
  for (int b = 0; b < groups; ++b) {
    const int r0 = B::begin(w, b);
    inverse[b] = 1.0 / (B::begin(w, b + 1) - r0 == 1 ? at(r0, r0) : at(r0, r0) * at(r0 + 1, r0 + 1) - at(r0, r0 + 1) * at(r0 + 1, r0));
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
      const double a = at(r0, r0), bb = at(r0, r0 + 1), c = at(r0 + 1, r0), d = at(r0 + 1, r0 + 1);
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
  // cond₂² ≤ n · ‖T‖_F² · ‖T⁻¹‖∞²; NaN and inf fail.
  if (!(static_cast<double>(n) * w.frob_bound * inv_norm * inv_norm <= kShortcutMaxCondition * kShortcutMaxCondition)) {
    for (int r = 0; r < n; ++r) {  // M for the QR
      const auto g = static_cast<std::size_t>(order[r]);
      for (int c = 0; c < B::rowEnd(w, r); ++c) {
        w.M[static_cast<std::size_t>(cols[c]) * static_cast<std::size_t>(w.rows) + g] = at(r, c);
      }
    }
    return false;
  }
  if constexpr (!B::kFixed) {
    for (const int k : w.frozen_joints) dq[k] = 0.0;
  }
#pragma GCC unroll 16
  for (int c = 0; c < n; ++c) dq[B::kFixed ? c : cols[c]] = x[c];
  if (!rcond) return true;

  // S = TᵀT (lower triangle from the rows where both columns are nonzero, then mirrored), then
  // the pivoted LDLᵀ with the pivot's row and column swapped into place, as the QR swaps columns.
#pragma GCC unroll 16
  for (int c1 = 0; c1 < n; ++c1) {
    double* out = S + static_cast<std::ptrdiff_t>(c1) * n;
#pragma GCC unroll 16
    for (int c2 = 0; c2 <= c1; ++c2) {
      double sum = 0.0;
#pragma GCC unroll 16
      for (int r = B::colStart(w, c1); r < n; ++r) sum += at(r, c1) * at(r, c2);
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
  *rcond = lo > 0.0 && hi > 0.0 ? std::sqrt(lo / hi) : 0.0;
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

/// The chain's current joint constants and the shortcut's structure (cheap; once per call of
/// integrate or solve, since the chain may change between them).
template <class W>
void prepare(const Chain& chain, ChainData& data, const std::vector<GyroMount>& mounts, W& w) {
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
  // The QR's matrix: zero except where a gyro sees a free joint (filled per posture).
  std::fill(w.M.begin(), w.M.end(), 0.0);
  // Gyros by link, a group per link; each group must add as many free joints as it has gyros,
  // one or two (1×1 or 2×2 diagonal blocks).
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
  if (!w.shortcut) return;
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

}  // namespace

const Eigen::VectorXd& MountSolver::solve(const Eigen::Ref<const Eigen::VectorXd>& q,
                                          const Eigen::Ref<const Eigen::VectorXd>& omega) {
  Workspace& w = *ws_;
  prepare(chain_, data_, mounts_, w);
  for (int k = 0; k < w.dof; ++k) w.qi[static_cast<std::size_t>(k)] = q[k];
  for (int g = 0; g < w.rows; ++g) w.omega[static_cast<std::size_t>(g)] = omega[g];
  rotations<0>(w.qi.data(), w);
  fillQrMatrix(mounts_, w);
  solveMatrix(w.qr, chain_, w.need, w.M.data(), w.rows, w.omega.data(), dq_.data(), where_, usedPosture(w.qi.data(), w), &rcond_);
  return dq_;
}

const Eigen::VectorXd& MountSolver::forward(const Eigen::Ref<const Eigen::VectorXd>& q,
                                            const Eigen::Ref<const Eigen::VectorXd>& dq) {
  forwardKinematics(chain_, data_, q);
  fillMatrix(chain_, data_, mounts_, M_);
  omega_ = M_ * dq;
  return omega_;
}

Eigen::MatrixXd MountSolver::integrate(const Eigen::Ref<const Eigen::VectorXd>& t_s,
                                       const Eigen::Ref<const Eigen::MatrixXd>& omega,
                                       const Eigen::Ref<const Eigen::VectorXd>& q0, Eigen::VectorXd* rcond) {
  const Eigen::Index n = t_s.size();
  const int dof = chain_.dof();
  if (omega.rows() != n || omega.cols() != static_cast<Eigen::Index>(mounts_.size()) || q0.size() != dof) {
    throw InputError(format("%s: integrate: sizes; expected omega %ld x %zu and q0 %d, got %ld x %ld and %ld",
                            where_.c_str(), static_cast<long>(n), mounts_.size(), dof, static_cast<long>(omega.rows()),
                            static_cast<long>(omega.cols()), static_cast<long>(q0.size())));
  }
  Eigen::MatrixXd q(n, dof);
  shortcut_solves_ = qr_solves_ = 0;
  if (n == 0) return q;
  Workspace& w = *ws_;
  prepare(chain_, data_, mounts_, w);
  if (rcond) rcond->resize(n);
  double* qi = w.qi.data();
  double* rate_prev = w.rate_prev.data();
  double* pred = w.pred.data();
  double* rate_pred = w.rate_pred.data();
  double* om = w.omega.data();
  const int rows = w.rows;
  // One solve at `posture`: the shortcut when it applies, else the QR with its rank check. At the
  // sample's own posture (`own`) also the condition estimate.
  auto solveAt = [&](const double* posture, double* rate, bool own) {
    if (w.shortcut && w.kernel(w, posture, om, rate, own ? &rcond_ : nullptr)) {
      ++shortcut_solves_;
      return;
    }
    ++qr_solves_;
    if (!w.shortcut) {  // else the kernel has computed the rotations and filled M
      rotations<0>(posture, w);
      fillQrMatrix(mounts_, w);
    }
    solveMatrix(w.qr, chain_, w.need, w.M.data(), rows, om, rate, where_, usedPosture(posture, w), own ? &rcond_ : nullptr);
  };
  for (int k = 0; k < dof; ++k) qi[k] = q0[k];
  q.row(0) = q0.transpose();
  for (int g = 0; g < rows; ++g) om[g] = omega(0, g);
  solveAt(qi, rate_prev, true);
  if (rcond) (*rcond)[0] = rcond_;
  for (Eigen::Index i = 1; i < n; ++i) {
    const double dt = t_s[i] - t_s[i - 1];
    const double h = 0.5 * dt;
    for (int g = 0; g < rows; ++g) om[g] = omega(i, g);
    for (int k = 0; k < dof; ++k) pred[k] = qi[k] + dt * rate_prev[k];
    solveAt(pred, rate_pred, false);
    for (int k = 0; k < dof; ++k) pred[k] = qi[k] + h * (rate_prev[k] + rate_pred[k]);  // first trapezoid
    solveAt(pred, rate_pred, false);  // corrector: rates at that posture
    for (int k = 0; k < dof; ++k) qi[k] += h * (rate_prev[k] + rate_pred[k]);
    solveAt(qi, rate_prev, true);
    if (rcond) (*rcond)[i] = rcond_;
    for (int k = 0; k < dof; ++k) q(i, k) = qi[k];
  }
  return q;
}

}  // namespace kincal
