/// @file
/// Held-out validation: touches that neither identify nor calibrate used, predicted with the final
/// estimate. Each touch's residual (the model's contact point less the rig point, mm) is compared
/// with its predicted covariance
///
///   Σ = Σ_touch + G C Gᵀ
///
/// where Σ_touch is the touch's own noise exactly as the estimate weighed its own touches (the
/// TouchProblem's weight: σ_p² I + J_q diag(σ_q²) J_qᵀ, σ_q the still window's spread floored by
/// the stage's `angle_sigma_floor_rad`, plus the white rate noise integrated since the previous
/// touch when `calibrate.sensor.rate_noise` is on), C the final estimate's covariance and G = ∂p/∂θ
/// the TouchProblem's Jacobian at the estimate (lengths, joint offsets and scales, and the sensor
/// parameters through the integrator's sensitivities of the touch's still window). With the
/// gyros calibrated, the held-out touches are integrated again with the calibrated sensor
/// parameters, as calibrate's own touches are.
///
/// A touch's normalised residual is z = L⁻¹ r (Σ = L Lᵀ): three values that are N(0, 1) when the
/// estimate and the noise model are right; its χ² = |z|² has 3 degrees of freedom. "Beyond 3σ"
/// is χ² above the value that a one-dimensional residual beyond 3σ has the probability of
/// (0.27 %: χ²₃ > 14.16); `sigma_equivalent` is that one-dimensional figure.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "kincal/estimate.hpp"
#include "kincal/model.hpp"
#include "kincal/plugin.hpp"
#include "kincal/recording.hpp"
#include "kincal/results.hpp"
#include "kincal/stages.hpp"
#include "kincal/status.hpp"

namespace kincal {

/// The config's `validate`: which touches to hold out.
struct ValidateOptions {
  /// Touch ids held out of identify and calibrate and predicted with the final estimate. Empty:
  /// every touch of the session that neither stage uses (they must then list theirs).
  std::vector<std::string> touches;
};

/// The one-dimensional σ beyond which a held-out touch is a warning.
inline constexpr double kValidateSigma = 3.0;

/// One held-out touch.
struct ValidatedTouch {
  std::string id;
  Eigen::Vector3d target_mm = Eigen::Vector3d::Zero();     ///< the rig point, mm
  Eigen::Vector3d predicted_mm = Eigen::Vector3d::Zero();  ///< the model's contact point, mm
  Eigen::Vector3d residual_mm = Eigen::Vector3d::Zero();   ///< predicted − target, mm
  Eigen::Matrix3d covariance_mm2 = Eigen::Matrix3d::Zero();       ///< Σ, mm²
  Eigen::Matrix3d touch_covariance_mm2 = Eigen::Matrix3d::Zero(); ///< Σ_touch, mm²
  Eigen::Matrix3d estimate_covariance_mm2 = Eigen::Matrix3d::Zero(); ///< G C Gᵀ, mm²
  Eigen::Vector3d normalised = Eigen::Vector3d::Zero();    ///< z = L⁻¹ r, 1
  double chi2 = 0.0;              ///< |z|², 3 degrees of freedom
  double sigma_equivalent = 0.0;  ///< the 1-D σ of the same tail probability as chi2
  Eigen::VectorXd q;              ///< the posture it was predicted at (rad)
};

/// What the validate stage gives.
struct Validation {
  std::string estimate_stage;       ///< the estimate predicted with: "calibrate" or "identify"
  bool noise_model_known = false;   ///< false: Σ is the estimate's part alone (χ² not meaningful)
  bool sensors_reintegrated = false;  ///< the touches were integrated with the calibrated gyros
  std::vector<ValidatedTouch> touches;
  std::vector<std::string> left_out;  ///< listed touches that were flagged untrustworthy, not predicted
  double chi2 = 0.0;  ///< Σ of the touches' χ²
  int dof = 0;        ///< 3 × touches
  /// Residual norms (mm) and their RMS over the touches.
  double rms_mm = 0.0;
};

/// Ids of the touches to hold out: `options.touches`, or when empty every touch of `recording`
/// that `identify` and `calibrate` (their explicit lists; an empty list takes every other touch)
/// leave. Appends to `problems` (`/validate/touches/N: ...` for a touch a stage lists explicitly or
/// listed twice, `/validate: ...` when nothing is left).
KINCAL_API std::vector<std::string> heldOutTouches(const ValidateOptions& options, const Recording& recording,
                                                   const std::optional<IdentifyOptions>& identify,
                                                   const std::optional<CalibrateOptions>& calibrate,
                                                   std::vector<std::string>& problems);

/// `touches` without those whose ids are in `ids` (what identify and calibrate are given).
KINCAL_API std::vector<Touch> withoutTouches(const std::vector<Touch>& touches, const std::vector<std::string>& ids);

/// Predicts the touches `ids` of `recording` with `estimate` (the final one: calibrate's, else
/// identify's) and its stage's `noise`; `sensor` is calibrate's self-calibration (for the rate
/// noise), `gyro` the stream (null without one). Ids not in `recording.touches` (left out as
/// flagged) are listed in `left_out`. Throws InputError naming "validate" on sizes that disagree.
KINCAL_API Validation validateTouches(const ModelDescription& model, const Recording& recording,
                                      const std::vector<std::string>& ids, const Estimate& estimate,
                                      const NoiseModel& noise, const SensorCalibration& sensor,
                                      const GyroStream* gyro);

/// `/validate` of the result file.
KINCAL_API ResultGroup validationTree(const Validation& v);

/// What `run` prints: one line per touch and the χ² line.
KINCAL_API std::string validationSummary(const Validation& v);

/// The rules on the held-out touches (docs/quality.md): a touch beyond kValidateSigma, or the
/// touches' χ² outside its `rules.chi2_interval` interval → warning.
KINCAL_API StageQuality assessValidation(const Validation& v, const QualityRules& rules);

}  // namespace kincal
