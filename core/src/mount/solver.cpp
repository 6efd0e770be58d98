// MountSolver: the per-sample solve of the mount model on a workspace (block-triangular shortcut,
// else the QR), the forward model, and the trapezoidal integration of gyro rates into angles.
#include <algorithm>
#include <cmath>
#include <utility>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/mount_model.hpp"
#include "mount/matrix.hpp"
#include "mount/structure.hpp"

namespace kincal {

using mount::fillMatrix;
using mount::fillQrMatrix;
using mount::prepare;
using mount::rotations;
using mount::solveMatrix;
using mount::usedPosture;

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
  mount::checkMounts(chain_, mounts_, where_);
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

std::vector<unsigned char> quietSteps(const Eigen::Ref<const Eigen::VectorXd>& t_s,
                                      const Eigen::Ref<const Eigen::MatrixXd>& omega, double angle_rad) {
  const Eigen::Index n = t_s.size();
  std::vector<unsigned char> quiet(static_cast<std::size_t>(n), 0);
  if (omega.rows() != n) {
    throw InputError(format("quietSteps: sizes; expected omega with %ld rows, got %ld", static_cast<long>(n),
                            static_cast<long>(omega.rows())));
  }
  double previous = n > 0 ? omega.row(0).cwiseAbs().maxCoeff() : 0.0;
  for (Eigen::Index i = 1; i < n; ++i) {
    const double largest = omega.row(i).cwiseAbs().maxCoeff();
    quiet[static_cast<std::size_t>(i)] = std::abs(t_s[i] - t_s[i - 1]) * std::max(previous, largest) <= angle_rad;
    previous = largest;
  }
  return quiet;
}

Eigen::MatrixXd MountSolver::integrate(const Eigen::Ref<const Eigen::VectorXd>& t_s,
                                       const Eigen::Ref<const Eigen::MatrixXd>& omega,
                                       const Eigen::Ref<const Eigen::VectorXd>& q0, Eigen::VectorXd* rcond) {
  return integrate(t_s, omega, q0, rcond, std::vector<unsigned char>());
}

Eigen::MatrixXd MountSolver::integrate(const Eigen::Ref<const Eigen::VectorXd>& t_s,
                                       const Eigen::Ref<const Eigen::MatrixXd>& omega,
                                       const Eigen::Ref<const Eigen::VectorXd>& q0, Eigen::VectorXd* rcond,
                                       const std::vector<unsigned char>& quiet) {
  const Eigen::Index n = t_s.size();
  const int dof = chain_.dof();
  if (omega.rows() != n || omega.cols() != static_cast<Eigen::Index>(mounts_.size()) || q0.size() != dof) {
    throw InputError(format("%s: integrate: sizes; expected omega %ld x %zu and q0 %d, got %ld x %ld and %ld",
                            where_.c_str(), static_cast<long>(n), mounts_.size(), dof, static_cast<long>(omega.rows()),
                            static_cast<long>(omega.cols()), static_cast<long>(q0.size())));
  }
  if (!quiet.empty() && static_cast<Eigen::Index>(quiet.size()) != n) {
    throw InputError(format("%s: integrate: %zu quiet-step flags for %ld samples; expected one per sample",
                            where_.c_str(), quiet.size(), static_cast<long>(n)));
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
  // sample's own posture (`own`) also the condition estimate, when the caller asked for them.
  auto solveAt = [&](const double* posture, double* rate, bool own) {
    own = own && rcond != nullptr;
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
    if (!quiet.empty() && quiet[static_cast<std::size_t>(i)]) {
      // A quiet step: one solve, at the predicted posture, whose rates (and condition estimate)
      // also start the next step.
      solveAt(pred, rate_pred, true);
      for (int k = 0; k < dof; ++k) qi[k] += h * (rate_prev[k] + rate_pred[k]);
      std::swap(rate_prev, rate_pred);
    } else {
      solveAt(pred, rate_pred, false);
      for (int k = 0; k < dof; ++k) pred[k] = qi[k] + h * (rate_prev[k] + rate_pred[k]);  // first trapezoid
      solveAt(pred, rate_pred, false);  // second correction: rates at that posture
      for (int k = 0; k < dof; ++k) qi[k] += h * (rate_prev[k] + rate_pred[k]);
      solveAt(qi, rate_prev, true);
    }
    if (rcond) (*rcond)[i] = rcond_;
    for (int k = 0; k < dof; ++k) q(i, k) = qi[k];
  }
  return q;
}

}  // namespace kincal
