// What the integrator's tests and the error-at-the-ball tests share: a smooth motion of every
// joint and a gyro session simulated from it through the mount model with given sensor errors.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/integrator.hpp"
#include "kincal/model.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/recording.hpp"

namespace kincal::test {

/// q(t) = A ∘ (sin(w t + phase) − sin(phase)): every joint moving, smooth, zero at t = 0.
struct Motion {
  Eigen::VectorXd A, w, phase;
  Eigen::VectorXd q(double t) const {
    return (A.array() * ((w.array() * t + phase.array()).sin() - phase.array().sin())).matrix();
  }
  Eigen::VectorXd dq(double t) const {
    return (A.array() * w.array() * (w.array() * t + phase.array()).cos()).matrix();
  }
};

inline Motion motion(int dof, double amplitude) {
  Motion m;
  m.A.resize(dof), m.w.resize(dof), m.phase.resize(dof);
  for (int k = 0; k < dof; ++k) {
    m.A[k] = amplitude * (1.0 + 0.1 * k);
    m.w[k] = 1.0 + 0.37 * k;
    m.phase[k] = 0.3 * k;
  }
  return m;
}

inline Eigen::VectorXd startPosture(const ModelDescription& model) {
  return Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), model.dof());
}

/// A session at 1 kHz: the body at q0 at the zero row, moving as q0 + m.q(t − t_zero) (any motion
/// with q(t) and dq(t), e.g. Motion); the gyros,
/// their axes misaligned by p's tilts, measure (1 + e) · true rate + b. `truth` gets the true
/// angles (N × dof).
template <class MotionT>
inline GyroStream simulate(const Chain& chain, const std::vector<GyroMount>& mounts, const MotionT& m,
                    const SensorParameters& p, double seconds, long zero_index,
                    Eigen::MatrixXd* truth = nullptr) {
  const auto n = static_cast<Eigen::Index>(seconds * 1000.0) + 1;
  GyroStream s;
  s.t_s.resize(n);
  s.omega.resize(n, static_cast<Eigen::Index>(mounts.size()));
  s.zero_index = zero_index;
  s.zero_end = zero_index + 1;
  s.saturated.assign(static_cast<std::size_t>(n), 0);
  if (truth) truth->resize(n, chain.dof());
  MountSolver forward(chain, tiltedMounts(mounts, p.gyro_tilt), "forward");
  for (Eigen::Index i = 0; i < n; ++i) s.t_s[i] = 0.25 + static_cast<double>(i) / 1000.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = s.t_s[i] - s.t_s[zero_index];
    const Eigen::VectorXd q = p.zero_posture_rad + m.q(t);
    const Eigen::VectorXd rates = forward.forward(q, m.dq(t));
    s.omega.row(i) =
        ((1.0 + p.gyro_scale.array()) * rates.array() + p.gyro_bias.array()).transpose();
    if (truth) truth->row(i) = q.transpose();
  }
  return s;
}

/// Sensor parameters away from the nominal ones: q0 near the start posture, gains of a few
/// percent, biases of a few mrad/s.
inline SensorParameters someParameters(const ModelDescription& model, int gyros) {
  SensorParameters p = SensorParameters::zero(model.dof(), gyros);
  p.zero_posture_rad = startPosture(model);
  for (int k = 0; k < model.dof(); ++k) p.zero_posture_rad[k] += 0.01 * (k % 3 - 1);
  for (int g = 0; g < gyros; ++g) {
    p.gyro_scale[g] = 0.03 * std::sin(1.0 + g);
    p.gyro_bias[g] = 0.004 * std::cos(2.0 + 1.7 * g);
  }
  return p;
}

/// someParameters with the gyro axes misaligned by about `tilt` rad (both tilts, signs varying).
inline SensorParameters tiltedParameters(const ModelDescription& model, int gyros, double tilt) {
  SensorParameters p = someParameters(model, gyros);
  for (int g = 0; g < 2 * gyros; ++g) p.gyro_tilt[g] = tilt * std::cos(0.7 + 2.3 * g);
  return p;
}

}  // namespace kincal::test
