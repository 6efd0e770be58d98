/// @file
/// The error at the ball: the covariance of every estimated parameter (lengths, joint offsets and
/// scales, the gyros' zero posture, gains, biases and tilts) and the swing's own angle noise,
/// carried to the club head at the impact instant — its position ± σ, the miss ± σ and the impact
/// speed ± σ — with the part of each source.
///
/// How: the figures at impact are a function F of the parameters θ (the calibrated chain for the
/// body parameters and joint offsets/scales, the swing's joint angles for the sensor parameters);
/// its Jacobian G = ∂F/∂θ is taken by central differences on F itself, where the angles of the
/// samples around impact move with the sensor parameters through the integrator's exact
/// sensitivities dq/dp (kincal/integrator.hpp) — the session is integrated once. Then
/// Σ_F = G C Gᵀ + Σ_noise with C the estimate's covariance. The angle noise of the swing: each
/// gyro's white rate noise, the noise of the still windows' means its bias was taken from and its
/// bias walk, integrated from the zero row to impact (kincal/angle_noise.hpp), as the constant bias
/// that errs as much, reaching the club head through the integrator's bias sensitivities (exact for
/// a constant bias; noise at different times passes through the mount model of its own time).
/// A first-order (linear) propagation: right while the errors are small against the curvature of
/// the path (mm against the metre-radius arc of the club head).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/estimate.hpp"
#include "kincal/model.hpp"
#include "kincal/recording.hpp"
#include "kincal/trajectory.hpp"

namespace kincal {

/// One source's part of the error at the ball: what it alone (its own block of the covariance)
/// gives. The sources' variances add up to the total but for the cross-covariances between them.
struct ImpactErrorSource {
  std::string name;            ///< "lengths", "joint offsets", "joint scales", "zero posture",
                               ///< "gyro gains", "gyro biases", "gyro tilts", "angle noise"
  double position_sigma_mm = 0.0;  ///< √trace of its position covariance, mm
  double miss_sigma_mm = 0.0;      ///< its 1σ of the miss, mm
  double speed_sigma_mps = 0.0;    ///< its 1σ of the impact speed, m/s
  double share = 0.0;  ///< its part of the miss variance: σ²_source / Σ σ²_sources (0..1)
};

/// The error at the ball of one trajectory.
struct ImpactError {
  bool known = false;  ///< false when the estimate has no valid covariance (then the rest is empty)
  Eigen::Matrix3d position_covariance_mm2 = Eigen::Matrix3d::Zero();  ///< club head at impact, mm²
  double position_sigma_mm = 0.0;  ///< √trace of it, mm
  /// 1σ of the miss at impact (the distance to the ball), mm: along the direction from the ball to
  /// the club head; NaN without a ball or when the club head is at the ball.
  double miss_sigma_mm = 0.0;
  /// The same covariance across the path (the velocity direction projected out, mm²): what decides
  /// where the club passes the ball, whatever the timing.
  Eigen::Matrix3d across_covariance_mm2 = Eigen::Matrix3d::Zero();
  double speed_sigma_mps = 0.0;    ///< 1σ of the impact speed, m/s
  Eigen::Vector3d path_direction = Eigen::Vector3d::Zero();  ///< unit direction of the path at impact
  /// Unit direction from the ball to the club head at impact (NaN without a ball).
  Eigen::Vector3d miss_direction = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  std::vector<ImpactErrorSource> sources;
  /// The Jacobians: ∂(position)/∂θ (3 × n, mm per unit) and ∂(speed)/∂θ (n, m/s per unit), θ the
  /// estimate's names in order.
  Eigen::MatrixXd position_jacobian;
  Eigen::VectorXd speed_gradient;
  std::vector<std::string> notes;  ///< what is not counted, in words
};

/// The error at the ball of `trajectory`, reconstructed on `chain` (the calibrated chain) from
/// `estimate` (names, values, covariance; `sensor_parameters` when the gyros were calibrated) and
/// the session's gyro stream (`gyro`, null when the recording has none; the swing is rows
/// [first_sample, first_sample + N) of it). `model` gives the gyros' mounts. Throws InputError
/// (naming `where`) when the sizes disagree.
ImpactError impactError(const Chain& chain, const ModelDescription& model, const Estimate& estimate,
                        const Trajectory& trajectory, const GyroStream* gyro, long first_sample,
                        const std::string& where);

/// Adds a source that is not among the estimate's parameters (e.g. the saturation repair): its
/// position covariance (mm²) and speed variance ((m/s)²) join the totals — the miss σ, the across
/// covariance and every source's share are updated; independent of the other sources.
void addImpactErrorSource(ImpactError& error, const std::string& name, const Eigen::Matrix3d& position_covariance_mm2,
                          double speed_variance);

/// The squared Mahalanobis distance of `error` (mm) under `covariance` (mm²) across the path:
/// both with the direction `velocity` projected out (2 degrees of freedom; χ²₂ ≤ 5.991 holds 95 %).
double acrossPathMahalanobis2(const Eigen::Vector3d& error, const Eigen::Matrix3d& covariance,
                              const Eigen::Vector3d& velocity);

}  // namespace kincal
