#include "kincal/chain.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <limits>
#include <sstream>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "dh_step.hpp"
#include "sincos.hpp"

namespace kincal {

Chain::Chain(ModelDescription model)
    : model_(std::make_shared<const ModelDescription>(std::move(model))) {
  model_->validate("model \"" + model_->name + "\"");
  dof_ = model_->dof();
  rows_ = dof_ + (model_->tool ? 1 : 0);
  if (rows_ > kMaxRows) {
    throw InputError(format("model \"%s\": %d DH rows; kincal's chains have at most %d",
                            model_->name.c_str(), rows_, kMaxRows));
  }
  const auto n = static_cast<Eigen::Index>(rows_);
  parameters_ = model_->defaults();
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
  return k < dof_ ? model_->joints[static_cast<std::size_t>(k)] : *model_->tool;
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
                            model_->name.c_str(), parameterCount(), model_->parameterList().c_str(),
                            static_cast<int>(values_mm.size())));
  }
  parameters_ = values_mm;
  updateLengths();
}

void Chain::setParameter(const std::string& name_or_alias, double value_mm) {
  const int index = model_->parameterIndex(name_or_alias);
  if (index < 0) {
    throw InputError(format("%s: unknown parameter \"%s\"; known: %s", model_->name.c_str(),
                            name_or_alias.c_str(), model_->parameterList().c_str()));
  }
  parameters_[index] = value_mm;
  updateLengths();
}

void Chain::setJointOffsets(const Eigen::Ref<const Eigen::VectorXd>& offsets_rad) {
  if (offsets_rad.size() != dof_) {
    throw InputError(format("%s: joint offsets: expected %d values, got %d", model_->name.c_str(), dof_,
                            static_cast<int>(offsets_rad.size())));
  }
  offset_ = offsets_rad;
}

void Chain::setJointScales(const Eigen::Ref<const Eigen::VectorXd>& scales) {
  if (scales.size() != dof_) {
    throw InputError(format("%s: joint scales: expected %d values, got %d", model_->name.c_str(), dof_,
                            static_cast<int>(scales.size())));
  }
  scale_ = scales;
}

void Chain::freezeJoint(int joint, double q_rad) {
  if (joint < 0 || joint >= dof_) {
    throw InputError(format("%s: freezeJoint: joint %d does not exist; expected 1..%d", model_->name.c_str(),
                            joint + 1, dof_));
  }
  frozen_[static_cast<std::size_t>(joint)] = 1;
  frozen_q_[joint] = q_rad;
}

void Chain::releaseJoint(int joint) {
  if (joint < 0 || joint >= dof_) {
    throw InputError(format("%s: releaseJoint: joint %d does not exist; expected 1..%d", model_->name.c_str(),
                            joint + 1, dof_));
  }
  frozen_[static_cast<std::size_t>(joint)] = 0;
}

void Chain::checkPosture(const Eigen::Ref<const Eigen::VectorXd>& q, const std::string& where) const {
  if (q.size() != dof_) {
    throw InputError(format("%s: wrong number of joint values for %s; expected %d, got %d", where.c_str(),
                            model_->name.c_str(), dof_, static_cast<int>(q.size())));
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
      q(Eigen::VectorXd::Zero(chain.dof())),
      trig_cache(3, chain.dof()) {
  trig_cache.row(0).setConstant(std::numeric_limits<double>::quiet_NaN());
  trig_cache.bottomRows(2).setZero();
  base_T[0].leftCols<3>().setIdentity();
}

namespace {

using detail::sinCos;
using detail::sinCosReduced;
using detail::kSinCosLimit;

/// Rows whose sine and cosine are computed together before the chain product (stack workspace;
/// longer chains are done in pieces of this many rows).
constexpr int kRowBlock = 16;

}  // namespace

void forwardKinematics(const Chain& chain, ChainData& data, const Eigen::Ref<const Eigen::VectorXd>& q) {
  assert(q.size() == chain.dof_);
  assert(static_cast<int>(data.base_T.size()) == chain.rows_ + 1);
  // The previous frame lives in registers (its axes f and origin p; core/src/dh_step.hpp).
  // base_T_k = base_T_{k-1}·A_k with x_k = c·x + s·y, u = c·y − s·x, y_k = ca·u + sa·z,
  // z_k = ca·z − sa·u, p_k = p + d·z + a·x_k: 3×4 affine, no 4×4 product, no allocation.
  detail::Axes f;
  double p[3] = {0.0, 0.0, 0.0};
  const double* home = chain.home_.data();
  const double* cos_home = chain.cos_home_.data();
  const double* sin_home = chain.sin_home_.data();
  const double* cos_alpha = chain.cos_alpha_.data();
  const double* sin_alpha = chain.sin_alpha_.data();
  const double* offset = chain.offset_.data();
  const double* scale = chain.scale_.data();
  const double* frozen_q = chain.frozen_q_.data();
  const char* frozen = chain.frozen_.data();
  const double* d = chain.d_.data();
  const double* a = chain.a_.data();
  const double* qv = q.data();
  double* data_q = data.q.data();
  double* data_theta = data.theta.data();
  double* trig = data.trig_cache.data();  // per joint: theta, sin, cos
  const bool reuse_trig = data.reuse_trig;
  const int dof = chain.dof_;
  double sin_theta[kRowBlock], cos_theta[kRowBlock];
  for (int k0 = 0; k0 < chain.rows_; k0 += kRowBlock) {
    const int k1 = std::min(chain.rows_, k0 + kRowBlock);
    // First every joint's sine and cosine: independent of each other, so they overlap in the
    // pipeline instead of waiting on the product.
    for (int k = k0; k < k1; ++k) {
      // theta = home + delta; at delta = 0 the home's exact cos and sin, so that q = 0 gives the
      // DH table's exact right angles.
      double c = cos_home[k];
      double s = sin_home[k];
      if (k < dof) {
        const double qk = frozen[k] ? frozen_q[k] : qv[k];
        data_q[k] = qk;
        const double delta = offset[k] + scale[k] * qk;
        const double theta = home[k] + delta;
        if (delta != 0.0) {
          if (!reuse_trig) {
            sinCos(theta, s, c);
          } else {
            // The same angle as last time (a touch problem varies the lengths, not the postures):
            // the sine and cosine computed then, the same bits.
            double* cached = trig + 3 * k;
            if (theta == cached[0]) {
              s = cached[1];
              c = cached[2];
            } else {
              sinCos(theta, s, c);
              cached[0] = theta;
              cached[1] = s;
              cached[2] = c;
            }
          }
        }
        data_theta[k] = theta;
      }
      sin_theta[k - k0] = s;
      cos_theta[k - k0] = c;
    }
    for (int k = k0; k < k1; ++k) {
      const double pz[3] = {f.z0, f.z1, f.z2};  // z_{k-1}, which d_k runs along
      detail::rotateStep(cos_theta[k - k0], sin_theta[k - k0], cos_alpha[k], sin_alpha[k], f);
      const double nx[3] = {f.x0, f.x1, f.x2};
      detail::translateStep(d[k], a[k], pz, nx, p);
      double* T = data.base_T[static_cast<std::size_t>(k) + 1].data();  // column-major 3×4
      T[0] = f.x0, T[1] = f.x1, T[2] = f.x2, T[3] = f.y0, T[4] = f.y1, T[5] = f.y2;
      T[6] = f.z0, T[7] = f.z1, T[8] = f.z2, T[9] = p[0], T[10] = p[1], T[11] = p[2];
    }
  }
}

void updatePositions(const Chain& chain, std::span<Affine34> base_T) {
  assert(static_cast<int>(base_T.size()) == chain.rows_ + 1);
  const double* d = chain.d_.data();
  const double* a = chain.a_.data();
  double p[3] = {0.0, 0.0, 0.0};
  for (int k = 0; k < chain.rows_; ++k) {
    const double* P = base_T[static_cast<std::size_t>(k)].data();  // frame k-1: its z at P + 6
    double* T = base_T[static_cast<std::size_t>(k) + 1].data();     // frame k: its x at T, p at T + 9
    detail::translateStep(d[k], a[k], P + 6, T, p);  // forwardKinematics' position step
    T[9] = p[0], T[10] = p[1], T[11] = p[2];
  }
}

namespace {

/// Samples per block of the batch: the frames of a block live in stack arrays (SoA), so every
/// step below is a loop over the block's samples that the compiler vectorises.
constexpr int kSampleBlock = 64;

/// The batch forward kinematics of samples [j0, j0 + n) (n ≤ kSampleBlock); velocities when
/// `q_rate` is not null.
void batchBlock(const Chain& chain, const double* const* home_sc, const Eigen::Ref<const Eigen::MatrixXd>& q,
                const Eigen::Ref<const Eigen::MatrixXd>* q_rate, Eigen::Index j0, int n,
                Eigen::Ref<Eigen::MatrixXd>& end_mm, Eigen::Ref<Eigen::VectorXd>* speed_mps) {
  alignas(16) double x[3][kSampleBlock], y[3][kSampleBlock], z[3][kSampleBlock], p[3][kSampleBlock];
  alignas(16) double w[3][kSampleBlock], v[3][kSampleBlock];
  alignas(16) double s[kSampleBlock], c[kSampleBlock], rate[kSampleBlock], delta[kSampleBlock];
  const bool with_speed = q_rate != nullptr;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < n; ++j) {
      x[i][j] = i == 0 ? 1.0 : 0.0, y[i][j] = i == 1 ? 1.0 : 0.0, z[i][j] = i == 2 ? 1.0 : 0.0;
      p[i][j] = 0.0, w[i][j] = 0.0, v[i][j] = 0.0;
    }
  }
  const int dof = chain.dof();
  for (int k = 0; k < chain.rowCount(); ++k) {
    const double cos_home = home_sc[1][k], sin_home = home_sc[2][k];
    if (k < dof) {
      const bool frozen = chain.isFrozen(k);
      const double home = home_sc[0][k];
      const double offset = chain.jointOffsets()[k], scale = chain.jointScales()[k];
      const double frozen_q = frozen ? home_sc[3][k] : 0.0;
      const double* qk = q.col(k).data() + j0;
      // Separate branch-free loops, each of which the compiler vectorises.
      if (frozen) {
        for (int j = 0; j < n; ++j) delta[j] = offset + scale * frozen_q;
      } else {
        for (int j = 0; j < n; ++j) delta[j] = offset + scale * qk[j];
      }
      double wide = 0.0;
      // sin and cos of delta, turned by the home's exact values: delta = 0 gives sin 0 = 0 and
      // cos 0 = 1 exactly, so q = 0 gives the table's exact right angles without a select (which
      // plain SSE2 cannot vectorise).
      for (int j = 0; j < n; ++j) {
        double sd, cd;
        sinCosReduced(delta[j], sd, cd);
        wide += std::abs(delta[j]) < kSinCosLimit ? 0.0 : 1.0;  // NaN counts too
        s[j] = sin_home * cd + cos_home * sd;
        c[j] = cos_home * cd - sin_home * sd;
      }
      if (wide != 0.0) [[unlikely]] {
        for (int j = 0; j < n; ++j) {
          if (delta[j] != 0.0) sinCos(home + delta[j], s[j], c[j]);
          if (delta[j] == 0.0) s[j] = sin_home, c[j] = cos_home;
        }
      }
      if (with_speed) {
        // The joint turns the rest of the chain about z_{k-1} at theta' = scale·q'.
        const double* rk = q_rate->col(k).data() + j0;
        for (int j = 0; j < n; ++j) rate[j] = frozen ? 0.0 : scale * rk[j];
        for (int i = 0; i < 3; ++i) {
          for (int j = 0; j < n; ++j) w[i][j] += rate[j] * z[i][j];
        }
      }
    } else {
      for (int j = 0; j < n; ++j) s[j] = sin_home, c[j] = cos_home;
    }
    const double ca = home_sc[4][k], sa = home_sc[5][k];
    const double dk = chain.d(k), ak = chain.a(k);
    for (int i = 0; i < 3; ++i) {
      double* xi = x[i];
      double* yi = y[i];
      double* zi = z[i];
      double* pi = p[i];
      for (int j = 0; j < n; ++j) {
        const double nx = c[j] * xi[j] + s[j] * yi[j];
        const double u = c[j] * yi[j] - s[j] * xi[j];
        const double dp = dk * zi[j] + ak * nx;
        if (with_speed) pi[j] = dp;  // keep the step for the velocity below
        xi[j] = nx;
        if (sa == 0.0 && ca == 1.0) {
          yi[j] = u;
        } else {
          const double ny = ca * u + sa * zi[j];
          zi[j] = ca * zi[j] - sa * u;
          yi[j] = ny;
        }
        if (!with_speed) pi[j] += dp;
      }
    }
    if (with_speed) {
      // v_k = v_{k-1} + w_k × (p_k − p_{k-1}); p holds the step, end_mm accumulates below.
      for (int j = 0; j < n; ++j) {
        const double d0 = p[0][j], d1 = p[1][j], d2 = p[2][j];
        v[0][j] += w[1][j] * d2 - w[2][j] * d1;
        v[1][j] += w[2][j] * d0 - w[0][j] * d2;
        v[2][j] += w[0][j] * d1 - w[1][j] * d0;
      }
      for (int i = 0; i < 3; ++i) {
        double* out = end_mm.col(i).data() + j0;
        for (int j = 0; j < n; ++j) out[j] = (k == 0 ? 0.0 : out[j]) + p[i][j];
      }
    }
  }
  if (with_speed) {
    double* out = speed_mps->data() + j0;
    for (int j = 0; j < n; ++j) {
      out[j] = std::sqrt(v[0][j] * v[0][j] + v[1][j] * v[1][j] + v[2][j] * v[2][j]) * 1e-3;
    }
  } else {
    for (int i = 0; i < 3; ++i) {
      double* out = end_mm.col(i).data() + j0;
      for (int j = 0; j < n; ++j) out[j] = p[i][j];
    }
  }
}

void batchChecked(const Chain& chain, const Eigen::Ref<const Eigen::MatrixXd>& q,
                  const Eigen::Ref<const Eigen::MatrixXd>* q_rate, Eigen::Ref<Eigen::MatrixXd>& end_mm,
                  Eigen::Ref<Eigen::VectorXd>* speed_mps, const double* const* home_sc) {
  const Eigen::Index count = q.rows();
  const std::string& name = chain.model().name;
  if (q.cols() != chain.dof()) {
    throw InputError(format("forwardKinematicsBatch (%s): q must be N × %d (one row per sample); got %d × %d",
                            name.c_str(), chain.dof(), static_cast<int>(q.rows()), static_cast<int>(q.cols())));
  }
  if (end_mm.rows() != count || end_mm.cols() != 3) {
    throw InputError(format("forwardKinematicsBatch (%s): end positions must be %d × 3; got %d × %d", name.c_str(),
                            static_cast<int>(count), static_cast<int>(end_mm.rows()),
                            static_cast<int>(end_mm.cols())));
  }
  if (q_rate && (q_rate->rows() != count || q_rate->cols() != chain.dof())) {
    throw InputError(format("forwardKinematicsBatch (%s): joint rates must be %d × %d like q; got %d × %d",
                            name.c_str(), static_cast<int>(count), chain.dof(), static_cast<int>(q_rate->rows()),
                            static_cast<int>(q_rate->cols())));
  }
  if (speed_mps && speed_mps->size() != count) {
    throw InputError(format("forwardKinematicsBatch (%s): speeds must have %d entries; got %d", name.c_str(),
                            static_cast<int>(count), static_cast<int>(speed_mps->size())));
  }
  for (Eigen::Index j0 = 0; j0 < count; j0 += kSampleBlock) {
    const int n = static_cast<int>(std::min<Eigen::Index>(kSampleBlock, count - j0));
    batchBlock(chain, home_sc, q, q_rate, j0, n, end_mm, speed_mps);
  }
}

}  // namespace

void forwardKinematicsBatch(const Chain& chain, const Eigen::Ref<const Eigen::MatrixXd>& q,
                            Eigen::Ref<Eigen::MatrixXd> end_mm) {
  const double* home_sc[6] = {chain.home_.data(),      chain.cos_home_.data(),  chain.sin_home_.data(),
                              chain.frozen_q_.data(), chain.cos_alpha_.data(), chain.sin_alpha_.data()};
  batchChecked(chain, q, nullptr, end_mm, nullptr, home_sc);
}

void forwardKinematicsBatch(const Chain& chain, const Eigen::Ref<const Eigen::MatrixXd>& q,
                            const Eigen::Ref<const Eigen::MatrixXd>& q_rate, Eigen::Ref<Eigen::MatrixXd> end_mm,
                            Eigen::Ref<Eigen::VectorXd> speed_mps) {
  const double* home_sc[6] = {chain.home_.data(),      chain.cos_home_.data(),  chain.sin_home_.data(),
                              chain.frozen_q_.data(), chain.cos_alpha_.data(), chain.sin_alpha_.data()};
  batchChecked(chain, q, &q_rate, end_mm, &speed_mps, home_sc);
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
