#include "kincal/chain.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <random>
#include <sstream>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

Chain::Chain(ModelDescription model) : model_(std::move(model)) {
  model_.validate("model \"" + model_.name + "\"");
  dof_ = model_.dof();
  rows_ = dof_ + (model_.tool ? 1 : 0);
  const auto n = static_cast<Eigen::Index>(rows_);
  parameters_ = model_.defaults();
  d_.setZero(n);
  a_.setZero(n);
  sin_alpha_.resize(n);
  cos_alpha_.resize(n);
  home_.resize(n);
  cos_home_.resize(n);
  sin_home_.resize(n);
  q_min_.resize(dof_);
  q_max_.resize(dof_);
  offset_.setZero(dof_);
  scale_.setOnes(dof_);
  frozen_q_.setZero(dof_);
  frozen_.assign(static_cast<std::size_t>(dof_), 0);
  for (int k = 0; k < rows_; ++k) {
    const DhJoint& joint = row(k);
    sin_alpha_[k] = std::sin(joint.alpha);
    cos_alpha_[k] = std::cos(joint.alpha);
    // Exact zeros for the common right angles, so that e.g. cos(pi/2) is 0 and not 6e-17.
    if (std::abs(sin_alpha_[k]) < 1e-15) sin_alpha_[k] = 0.0;
    if (std::abs(cos_alpha_[k]) < 1e-15) cos_alpha_[k] = 0.0;
    home_[k] = joint.home;
    cos_home_[k] = std::cos(joint.home);
    sin_home_[k] = std::sin(joint.home);
    // Exact values at the quarter turns the DH tables use, so the home posture is exact.
    if (std::abs(cos_home_[k]) < 1e-15) cos_home_[k] = 0.0;
    if (std::abs(sin_home_[k]) < 1e-15) sin_home_[k] = 0.0;
    if (k < dof_) {
      q_min_[k] = joint.q_min;
      q_max_[k] = joint.q_max;
    }
  }
  updateLengths();
}

const DhJoint& Chain::row(int k) const {
  return k < dof_ ? model_.joints[static_cast<std::size_t>(k)] : *model_.tool;
}

void Chain::updateLengths() {
  for (int k = 0; k < rows_; ++k) {
    const DhJoint& joint = row(k);
    d_[k] = joint.d.evaluate(parameters_.data());
    a_[k] = joint.a.evaluate(parameters_.data());
  }
}

void Chain::setParameters(const Eigen::Ref<const Eigen::VectorXd>& values_mm) {
  if (values_mm.size() != parameters_.size()) {
    throw InputError(format("%s: setParameters: wrong number of body parameters; expected %d (%s), got %d",
                            model_.name.c_str(), parameterCount(), model_.parameterList().c_str(),
                            static_cast<int>(values_mm.size())));
  }
  parameters_ = values_mm;
  updateLengths();
}

void Chain::setParameter(const std::string& name_or_alias, double value_mm) {
  const int index = model_.parameterIndex(name_or_alias);
  if (index < 0) {
    throw InputError(format("%s: unknown parameter \"%s\"; known: %s", model_.name.c_str(),
                            name_or_alias.c_str(), model_.parameterList().c_str()));
  }
  parameters_[index] = value_mm;
  updateLengths();
}

void Chain::setJointOffsets(const Eigen::Ref<const Eigen::VectorXd>& offsets_rad) {
  if (offsets_rad.size() != dof_) {
    throw InputError(format("%s: joint offsets: expected %d values, got %d", model_.name.c_str(), dof_,
                            static_cast<int>(offsets_rad.size())));
  }
  offset_ = offsets_rad;
}

void Chain::setJointScales(const Eigen::Ref<const Eigen::VectorXd>& scales) {
  if (scales.size() != dof_) {
    throw InputError(format("%s: joint scales: expected %d values, got %d", model_.name.c_str(), dof_,
                            static_cast<int>(scales.size())));
  }
  scale_ = scales;
}

void Chain::freezeJoint(int joint, double q_rad) {
  if (joint < 0 || joint >= dof_) {
    throw InputError(format("%s: freezeJoint: joint %d does not exist; expected 1..%d", model_.name.c_str(),
                            joint + 1, dof_));
  }
  frozen_[static_cast<std::size_t>(joint)] = 1;
  frozen_q_[joint] = q_rad;
}

void Chain::releaseJoint(int joint) {
  if (joint < 0 || joint >= dof_) {
    throw InputError(format("%s: releaseJoint: joint %d does not exist; expected 1..%d", model_.name.c_str(),
                            joint + 1, dof_));
  }
  frozen_[static_cast<std::size_t>(joint)] = 0;
}

void Chain::checkPosture(const Eigen::Ref<const Eigen::VectorXd>& q, const std::string& where) const {
  if (q.size() != dof_) {
    throw InputError(format("%s: wrong number of joint values for %s; expected %d, got %d", where.c_str(),
                            model_.name.c_str(), dof_, static_cast<int>(q.size())));
  }
  for (Eigen::Index k = 0; k < q.size(); ++k) {
    if (!std::isfinite(q[k])) {
      throw InputError(format("%s: joint %d is not a finite number", where.c_str(), static_cast<int>(k) + 1));
    }
  }
}

ChainData::ChainData(const Chain& chain)
    : base_T(static_cast<std::size_t>(chain.rowCount() + 1), Affine34::Zero()),
      theta(Eigen::VectorXd::Zero(chain.dof())),
      q(Eigen::VectorXd::Zero(chain.dof())) {
  base_T[0].leftCols<3>().setIdentity();
}

void forwardKinematics(const Chain& chain, ChainData& data, const Eigen::Ref<const Eigen::VectorXd>& q) {
  assert(q.size() == chain.dof_);
  assert(static_cast<int>(data.base_T.size()) == chain.rows_ + 1);
  // The previous frame lives in registers: columns x = (x0, x1, x2), y, z and the origin p.
  // base_T_k = base_T_{k-1}·A_k with x_k = c·x + s·y, u = c·y − s·x, y_k = ca·u + sa·z,
  // z_k = ca·z − sa·u, p_k = p + d·z + a·x_k: 3×4 affine, no 4×4 product, no allocation.
  double x0 = 1, x1 = 0, x2 = 0, y0 = 0, y1 = 1, y2 = 0, z0 = 0, z1 = 0, z2 = 1, p0 = 0, p1 = 0, p2 = 0;
  const double* home = chain.home_.data();
  const double* cos_home = chain.cos_home_.data();
  const double* sin_home = chain.sin_home_.data();
  const double* cos_alpha = chain.cos_alpha_.data();
  const double* sin_alpha = chain.sin_alpha_.data();
  const double* d = chain.d_.data();
  const double* a = chain.a_.data();
  const int dof = chain.dof_;
  for (int k = 0; k < chain.rows_; ++k) {
    // theta = home + delta; at delta = 0 the home's exact cos and sin, so that q = 0 gives the
    // DH table's exact right angles.
    double c = cos_home[k];
    double s = sin_home[k];
    if (k < dof) {
      const double qk = chain.frozen_[static_cast<std::size_t>(k)] ? chain.frozen_q_[k] : q[k];
      data.q[k] = qk;
      const double delta = chain.offset_[k] + chain.scale_[k] * qk;
      data.theta[k] = home[k] + delta;
      if (delta != 0.0) ::sincos(home[k] + delta, &s, &c);  // one call for both (glibc)
    }
    const double ca = cos_alpha[k];
    const double sa = sin_alpha[k];
    const double nx0 = c * x0 + s * y0, nx1 = c * x1 + s * y1, nx2 = c * x2 + s * y2;
    const double u0 = c * y0 - s * x0, u1 = c * y1 - s * x1, u2 = c * y2 - s * x2;
    const double ny0 = ca * u0 + sa * z0, ny1 = ca * u1 + sa * z1, ny2 = ca * u2 + sa * z2;
    const double nz0 = ca * z0 - sa * u0, nz1 = ca * z1 - sa * u1, nz2 = ca * z2 - sa * u2;
    p0 += d[k] * z0 + a[k] * nx0;
    p1 += d[k] * z1 + a[k] * nx1;
    p2 += d[k] * z2 + a[k] * nx2;
    x0 = nx0, x1 = nx1, x2 = nx2, y0 = ny0, y1 = ny1, y2 = ny2, z0 = nz0, z1 = nz1, z2 = nz2;
    double* T = data.base_T[static_cast<std::size_t>(k) + 1].data();  // column-major 3×4
    T[0] = x0, T[1] = x1, T[2] = x2, T[3] = y0, T[4] = y1, T[5] = y2;
    T[6] = z0, T[7] = z1, T[8] = z2, T[9] = p0, T[10] = p1, T[11] = p2;
  }
}

void thetaJacobian(const Chain& chain, const ChainData& data, Eigen::Ref<Eigen::Matrix3Xd> J) {
  assert(J.cols() == chain.dof_);
  const Eigen::Vector3d p = data.base_T.back().col(3);
  for (int k = 0; k < chain.dof_; ++k) {
    const Affine34& T = data.base_T[static_cast<std::size_t>(k)];
    J.col(k) = T.col(2).cross(p - T.col(3));
  }
}

void jointJacobian(const Chain& chain, const ChainData& data, Eigen::Ref<Eigen::Matrix3Xd> J) {
  thetaJacobian(chain, data, J);
  for (int k = 0; k < chain.dof_; ++k) {
    if (chain.frozen_[static_cast<std::size_t>(k)]) {
      J.col(k).setZero();
    } else {
      J.col(k) *= chain.scale_[k];
    }
  }
}

void parameterJacobian(const Chain& chain, const ChainData& data, Eigen::Ref<Eigen::Matrix3Xd> J) {
  assert(J.cols() == chain.parameterCount());
  J.setZero();
  for (int k = 0; k < chain.rows_; ++k) {
    const DhJoint& joint = chain.row(k);
    const auto z_prev = data.base_T[static_cast<std::size_t>(k)].col(2);
    const auto x_k = data.base_T[static_cast<std::size_t>(k) + 1].col(0);
    for (const auto& [index, coefficient] : joint.d.terms) J.col(index) += coefficient * z_prev;
    for (const auto& [index, coefficient] : joint.a.terms) J.col(index) += coefficient * x_k;
  }
}

Eigen::Matrix4d toMatrix4(const Affine34& T) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topRows<3>() = T;
  return M;
}

namespace {

/// One projected Levenberg–Marquardt run from q (in/out). Returns the final residual (mm).
double ikRun(const Chain& chain, ChainData& data, const Eigen::Vector3d& target, Eigen::VectorXd& q,
             const IkOptions& options, int& iterations) {
  const int n = chain.dof();
  const Eigen::VectorXd& lo = chain.lowerLimits();
  const Eigen::VectorXd& hi = chain.upperLimits();
  Eigen::Matrix3Xd J(3, n);
  Eigen::Matrix3Xd Ja(3, n);
  Eigen::VectorXd q_trial(n);
  auto clamp = [&](Eigen::VectorXd& v) {
    if (!options.respect_limits) return;
    for (int k = 0; k < n; ++k) v[k] = std::clamp(v[k], lo[k], hi[k]);
  };
  clamp(q);
  forwardKinematics(chain, data, q);
  Eigen::Vector3d e = target - data.endPosition();
  double err = e.norm();
  double lambda = 1e-2 * 1000.0;  // damping in mm: starts trust-region-like, shrinks on success
  for (int it = 0; it < options.max_iterations && err > options.tolerance_mm; ++it) {
    ++iterations;
    jointJacobian(chain, data, J);
    // Active set: a joint at a limit whose gradient pushes it further out does not move.
    Ja = J;
    if (options.respect_limits) {
      const Eigen::VectorXd g = J.transpose() * e;  // descent direction of ½|e|²
      for (int k = 0; k < n; ++k) {
        const double margin = 1e-12;
        if ((q[k] <= lo[k] + margin && g[k] < 0) || (q[k] >= hi[k] - margin && g[k] > 0)) Ja.col(k).setZero();
      }
    }
    bool improved = false;
    for (int tries = 0; tries < 30; ++tries) {
      const Eigen::Matrix3d A = Ja * Ja.transpose() + lambda * lambda * Eigen::Matrix3d::Identity();
      const Eigen::VectorXd dq = Ja.transpose() * A.ldlt().solve(e);
      q_trial = q + dq;
      clamp(q_trial);
      forwardKinematics(chain, data, q_trial);
      const Eigen::Vector3d e_trial = target - data.endPosition();
      const double err_trial = e_trial.norm();
      if (err_trial < err) {
        q = q_trial;
        e = e_trial;
        err = err_trial;
        lambda = std::max(lambda * 0.3, 1e-12);
        improved = true;
        break;
      }
      lambda = lambda * 4.0 + 1e-6;
    }
    if (!improved) {
      forwardKinematics(chain, data, q);
      break;
    }
  }
  forwardKinematics(chain, data, q);
  return err;
}

IkResult ikSearch(const Chain& chain, ChainData& data, const Eigen::Vector3d& target,
                  const Eigen::Ref<const Eigen::VectorXd>& q_start, const IkOptions& options) {
  const int n = chain.dof();
  IkResult best;
  best.iterations = 0;
  best.starts = 0;
  best.residual_mm = std::numeric_limits<double>::infinity();
  std::mt19937_64 rng(options.seed);
  Eigen::VectorXd q = q_start;
  for (int start = 0; start <= options.restarts; ++start) {
    if (start > 0) {
      // Deterministic restarts: uniform postures inside the ranges of motion (or ±pi without limits).
      for (int k = 0; k < n; ++k) {
        const double lo = options.respect_limits ? chain.lowerLimits()[k] : -3.141592653589793;
        const double hi = options.respect_limits ? chain.upperLimits()[k] : 3.141592653589793;
        q[k] = chain.isFrozen(k) ? q_start[k] : std::uniform_real_distribution<double>(lo, hi)(rng);
      }
    }
    ++best.starts;
    const double err = ikRun(chain, data, target, q, options, best.iterations);
    if (err < best.residual_mm) {
      best.residual_mm = err;
      best.q = q;
    }
    if (best.residual_mm <= options.tolerance_mm) break;
  }
  best.converged = best.residual_mm <= options.tolerance_mm;
  forwardKinematics(chain, data, best.q);
  return best;
}

}  // namespace

IkResult solveInverseKinematics(const Chain& chain, ChainData& data, const Eigen::Vector3d& target_mm,
                                const Eigen::Ref<const Eigen::VectorXd>& q_start, const IkOptions& options) {
  chain.checkPosture(q_start, "inverse kinematics: start posture");
  return ikSearch(chain, data, target_mm, q_start, options);
}

IkResult inverseKinematics(const Chain& chain, ChainData& data, const Eigen::Vector3d& target_mm,
                           const Eigen::Ref<const Eigen::VectorXd>& q_start, const IkOptions& options) {
  IkResult result = solveInverseKinematics(chain, data, target_mm, q_start, options);
  if (result.converged) return result;
  const std::string where = format("inverse kinematics (%s): target (%.3f, %.3f, %.3f) mm", chain.model().name.c_str(),
                                   target_mm.x(), target_mm.y(), target_mm.z());
  if (options.respect_limits) {
    IkOptions free_options = options;
    free_options.respect_limits = false;
    const IkResult unlimited = ikSearch(chain, data, target_mm, q_start, free_options);
    forwardKinematics(chain, data, result.q);
    if (unlimited.converged) {
      throw UnreachableError(format(
          "%s is reachable only outside the joint limits; inside them the closest end position is %.3f mm "
          "away (hint: move the point or widen the model's ranges of motion)",
          where.c_str(), result.residual_mm));
    }
    throw UnreachableError(format("%s is out of reach; the closest end position is %.3f mm away, even "
                                  "without joint limits %.3f mm (hint: move the point closer to the subject)",
                                  where.c_str(), result.residual_mm, unlimited.residual_mm));
  }
  throw UnreachableError(format("%s is out of reach; the closest end position is %.3f mm away (hint: move the "
                                "point closer to the subject)",
                                where.c_str(), result.residual_mm));
}

}  // namespace kincal
