#include "kincal/mount_model.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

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

Eigen::VectorXd solveMatrix(const Chain& chain, const Eigen::MatrixXd& M, const Eigen::Ref<const Eigen::VectorXd>& omega,
                            const std::string& where, const Eigen::VectorXd* q, double* rcond = nullptr) {
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(M);
  qr.setThreshold(1e-10);
  const int need = freeJoints(chain);
  if (rcond) {
    const Eigen::Index k = std::min<Eigen::Index>(need, std::min(M.rows(), M.cols()));
    const auto diag = qr.matrixQR().diagonal().head(k).cwiseAbs();
    *rcond = k > 0 && diag.maxCoeff() > 0 ? diag.minCoeff() / diag.maxCoeff() : 0.0;
  }
  if (qr.rank() < need) {
    std::string posture;
    if (q) {
      for (Eigen::Index k = 0; k < q->size(); ++k) posture += format("%s%.6g", k ? ", " : "", (*q)[k]);
    }
    throw InputError(format("%s: the gyros do not determine the joint rates; expected rank %d, got %d%s%s%s "
                            "(hint: every free joint needs a gyro on or beyond its link with an axis not "
                            "perpendicular to it)",
                            where.c_str(), need, static_cast<int>(qr.rank()), q ? " at q = [" : "", posture.c_str(),
                            q ? "]" : ""));
  }
  Eigen::VectorXd dq = qr.solve(omega);
  for (int k = 0; k < chain.dof(); ++k) {
    if (chain.isFrozen(k)) dq[k] = 0.0;
  }
  return dq;
}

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
  return solveMatrix(chain, M, omega, where, &data.q);
}

MountSolver::MountSolver(const Chain& chain, std::vector<GyroMount> mounts, std::string where)
    : chain_(chain), data_(chain), mounts_(std::move(mounts)), where_(std::move(where)) {
  checkMounts(chain_, mounts_, where_);
  M_.resize(static_cast<Eigen::Index>(mounts_.size()), chain_.dof());
  dq_.setZero(chain_.dof());
  omega_.setZero(static_cast<Eigen::Index>(mounts_.size()));
}

const Eigen::VectorXd& MountSolver::solve(const Eigen::Ref<const Eigen::VectorXd>& q,
                                          const Eigen::Ref<const Eigen::VectorXd>& omega) {
  forwardKinematics(chain_, data_, q);
  fillMatrix(chain_, data_, mounts_, M_);
  dq_ = solveMatrix(chain_, M_, omega, where_, &data_.q, &rcond_);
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
  if (n == 0) return q;
  q.row(0) = q0.transpose();
  if (rcond) rcond->resize(n);
  Eigen::VectorXd qi = q0, rate_prev = solve(qi, omega.row(0).transpose()), pred(dof), rate_pred(dof);
  if (rcond) (*rcond)[0] = rcond_;
  for (Eigen::Index i = 1; i < n; ++i) {
    const double dt = t_s[i] - t_s[i - 1];
    pred = qi + dt * rate_prev;
    rate_pred = solve(pred, omega.row(i).transpose());
    pred = qi + 0.5 * dt * (rate_prev + rate_pred);       // first trapezoid
    rate_pred = solve(pred, omega.row(i).transpose());    // corrector: rates at that posture
    qi += 0.5 * dt * (rate_prev + rate_pred);
    rate_prev = solve(qi, omega.row(i).transpose());
    if (rcond) (*rcond)[i] = rcond_;
    q.row(i) = qi.transpose();
  }
  return q;
}

}  // namespace kincal
