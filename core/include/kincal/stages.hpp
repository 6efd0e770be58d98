/// @file
/// The estimation stages: identify (coarse, ≥ 2 touches; the thesis' direct and staged methods)
/// and calibrate (fine, ≥ 4 further touches; lengths plus, when asked, joint zero offsets and
/// angle scale factors). Stages are plain functions of their inputs: a model description, the
/// touches, an options struct with `validate()`, and a solver plugin.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "kincal/estimate.hpp"
#include "kincal/integrator.hpp"
#include "kincal/model.hpp"
#include "kincal/problem.hpp"
#include "kincal/recording.hpp"
#include "kincal/solver_plugin.hpp"

namespace kincal {

/// Where the start values come from.
enum class InitialSource {
  kDefaults,  ///< the model's defaults (the thesis subject)
  kConfig,    ///< the model's defaults, overridden by `values_mm` (which must not be empty)
  kStature    ///< predicted from stature (core/include/kincal/anthropometry.hpp), overridden by
              ///< `values_mm`
};
/// "defaults", "config", "stature".
KINCAL_API const char* toString(InitialSource source);
/// Parses "defaults", "config", "stature"; throws ConfigError naming `where` otherwise.
KINCAL_API InitialSource initialSourceFromString(const std::string& text, const std::string& where);

/// The initial guess of the body parameters.
struct InitialGuess {
  InitialSource source = InitialSource::kDefaults;  ///< where the values come from
  std::map<std::string, double> values_mm;  ///< explicit values by name (override the source)
  double stature_mm = 0.0;                  ///< for kStature: the subject's stature
  double club_mm = 720.0;                   ///< for kStature: grip to contact point of the club
};

/// The anthropometric prior: each free length's prediction from stature, with its spread, is an
/// extra residual (a maximum-a-posteriori estimate). Why: two touches alone identify little.
struct PriorOptions {
  bool enabled = false;      ///< add the prior
  double stature_mm = 0.0;   ///< the subject's stature (1000..2500 mm)
  /// The stature is the session's `subject_info.stature_mm` (a run config's `"stature_mm":
  /// "session"`, or no `stature_mm`): the run sets `stature_mm` from the recording before the stage.
  bool stature_from_session = false;
  double club_mm = 720.0;    ///< the club's grip-to-contact length
  double sigma_scale = 1.0;  ///< multiplies every prior σ (> 0); larger is a weaker prior
};

/// How the touches are weighed.
struct NoiseModel {
  /// Touch imprecision σ_p (mm per axis); 0: each touch's own `position_sigma_mm`, if any.
  double position_sigma_mm = 0.0;
  /// Joint-angle noise σ_q (rad); 0: each touch's `q_spread`, if any, floored by
  /// `angle_sigma_floor_rad`.
  double angle_sigma_rad = 0.0;
  /// The floor of a touch's angle σ when it comes from its `q_spread` (rad): what the integrated
  /// angles keep from the sensors' unmodelled errors.
  double angle_sigma_floor_rad = 0.0;
  /// Errors-in-variables (the implicit-loop method): estimate the true angles at every touch too.
  /// Needs σ_p and σ_q. Why: plain least squares is biased when the angles are noisy.
  bool errors_in_variables = false;
  /// Plain form: weight each touch by its position covariance when σ_p or σ_q is known.
  bool weight_touches = true;
};

/// One stage of the staged identification method: a model, the parameters it frees and the touches
/// it uses. Touches with more joint angles than the stage's model has joints are truncated to the
/// first `dof` angles (a dh6 touch made with the wrist at home is a dh4 touch).
struct IdentifyStage {
  ModelDescription model;            ///< e.g. dh4
  std::vector<std::string> free;     ///< e.g. {"shoulder_offset", "shoulder_height"}
  std::vector<std::string> touches;  ///< touch ids; empty: see `IdentifyOptions::stages`
};

/// Options of `identify`.
struct IdentifyOptions {
  /// "direct" (the thesis' first method: every free parameter at once) or "staged" (the second).
  std::string method = "direct";
  /// Touch ids to use (direct); empty: every touch given.
  std::vector<std::string> touches;
  /// Parameters to free (direct); empty: every body parameter of the model.
  std::vector<std::string> free;
  /// The stages (staged). Empty: the thesis default for dh6 — dh4 {shoulder_offset,
  /// shoulder_height} on the touches made with the wrist at home, then dh6 {upper_arm, forearm,
  /// club} on the others. A stage with no touches takes the same split.
  std::vector<IdentifyStage> stages;
  /// Staged: passes over the stages; 0 = repeat until no estimate moves by more than
  /// `pass_tolerance_mm` (at most `max_passes`); 1 = the thesis' single pass (biased when the
  /// lengths a stage holds fixed are off).
  int passes = 0;
  int max_passes = 500;             ///< staged, passes = 0: give up (not converged) after this many
  double pass_tolerance_mm = 1e-9;  ///< staged, passes = 0: the change that counts as converged
  InitialGuess initial;             ///< start values
  PriorOptions prior;               ///< optional anthropometric prior
  NoiseModel noise;                 ///< touch weighting / errors-in-variables
  RobustLoss loss;                  ///< robust loss of the touch residuals
  nlohmann::json solver_options = nlohmann::json::object();  ///< passed to the solver as is

  /// Every problem, one per entry (empty when fine).
  std::vector<std::string> validate() const;
};

/// Self-calibration of the gyros inside `calibrate`: which sensor parameters
/// (kincal/integrator.hpp) are estimated with the lengths, re-integrating the session's gyro
/// stream at every outer iteration. Needs a recording with a gyro stream.
struct SensorCalibration {
  bool enabled = false;
  /// Joints (1-based) whose zero posture ("zero_<joint>") is estimated. Why: the subject stands in
  /// the zero posture only to a degree or two, and the whole session is integrated from it.
  std::vector<int> zero_posture;
  /// Gyros (by name, or "all") whose gain error ("gyro_scale_<gyro>") is estimated. Why: a gyro's
  /// gain error reaches every joint the mount model couples it to.
  std::vector<std::string> gyro_scales;
  /// Gyros (by name, or "all") whose residual bias ("gyro_bias_<gyro>") is estimated.
  std::vector<std::string> gyro_biases;
  /// Gyros (by name, or "all") whose axis misalignment, both tilts ("gyro_tilt1_<gyro>",
  /// "gyro_tilt2_<gyro>", rad; kincal/integrator.hpp), is estimated. Why: a mounting tilt of about
  /// 1° mixes the other axes' rates into the gyro's and reaches the joints like a gain error does.
  std::vector<std::string> gyro_tilts;
  /// Prior 1σ of each gain error from the gyros' data sheet (0: none). Keeps a gain that the
  /// protocol hardly sees at its nominal value instead of letting it wander.
  double scale_prior_sigma = 0.0;
  /// Prior 1σ of each zero-posture angle (rad; 0: none).
  double zero_prior_sigma_rad = 0.0;
  /// Prior 1σ of each residual bias (rad/s; 0: none).
  double bias_prior_sigma = 0.0;
  /// Prior 1σ of each misalignment tilt (rad; 0: none).
  double tilt_prior_sigma_rad = 0.0;
  /// Use the session's returns to the zero posture as known-posture observations.
  bool zero_returns = true;
  /// The subject's repeatability of the zero posture at a return (rad per joint).
  double zero_return_sigma_rad = 0.01;
  /// Each touch's angle σ also carries the white rate noise integrated since the previous touch
  /// (the stream's measured per-sample rate noise through the bias sensitivities): the part of
  /// the angle error that is the touch's own. What accumulated before is shared with the later
  /// touches; the zero posture and the gains absorb much of it.
  bool rate_noise = true;
  /// Re-integrations before giving up (each solves the linearised problem to convergence).
  int max_iterations = 30;
  /// The change of every sensor parameter that counts as converged.
  double tolerance = 1e-9;
  /// Also converged: every sensor parameter changed by at most this fraction of its own σ in the
  /// last re-integration (0: only `tolerance`). The passes converge linearly (on s02 each change
  /// 1/7 to 1/100 of the one before): the default stops the demo after 4 passes instead of 6,
  /// every value within 3.3e-6 of its σ of the fixed point (docs/estimation.md).
  double tolerance_sigma = 1e-3;
  /// Parameters whose whitened Jacobian column is below this fraction of the largest are not
  /// observed by the protocol and are left at their nominal value (named in the report).
  double observability_threshold = 1e-6;
};

/// Options of `calibrate`.
struct CalibrateOptions {
  /// Touch ids to use; empty: every touch given that the identification did not use.
  std::vector<std::string> touches;
  /// Body parameters to free; empty: all of the model's.
  std::vector<std::string> free;
  /// Joints (1-based) whose zero offsets to estimate (gyro mounting errors).
  std::vector<int> joint_offsets;
  /// Joints (1-based) whose angle scale factors to estimate (gyro gain errors).
  std::vector<int> joint_scales;
  int min_touches = 4;  ///< fewer calibration touches are refused (thesis: at least four)
  /// Also fit the identification's touches (their angles integrated again with the calibrated
  /// sensors, each with its own σ). The identification hands on start values only, never its
  /// estimate as a prior, so no touch counts twice; `min_touches` still counts the others.
  bool include_identify_touches = false;
  PriorOptions prior;   ///< optional anthropometric prior
  NoiseModel noise;     ///< touch weighting / errors-in-variables
  RobustLoss loss;      ///< robust loss of the touch residuals
  SensorCalibration sensor;  ///< gyro self-calibration (off unless enabled)
  nlohmann::json solver_options = nlohmann::json::object();  ///< passed to the solver as is

  /// Every problem, one per entry (empty when fine).
  std::vector<std::string> validate() const;
};

/// The sensor block (kincal/problem.hpp) calibrate solves for: the sensor parameters `columns`
/// (indices in the integrator's pack order, whose names are `names`) at their values in `s` (the
/// whole packed vector), with calibrate's bounds (±0.5; tilts ±0.3 rad) and the priors of `c`, and
/// the sensitivities of the first `touches` windows of `window_dq_dp` (dof × P each).
KINCAL_API SensorBlock sensorBlock(const SensorCalibration& c, const std::vector<std::string>& names,
                                   const Eigen::VectorXd& s, const std::vector<int>& columns, int dof, int gyros,
                                   const std::vector<Eigen::MatrixXd>& window_dq_dp, std::size_t touches);

/// Adds each touch's own part of the angle noise to its spread (`Touch::q_spread`, in quadrature):
/// the white rate noise σ_g of every gyro (per sample, `gyro.rate_noise`) integrated over the ΔN
/// rows since the previous touch (in session order; from the zero window for the first), mapped
/// through the bias sensitivities dq/db_g of the touch's window (columns dof + gyros + g of
/// `window_dq_dp[i]`): a constant bias over the N rows from the zero row moves the angles by
/// dq/db_g, white noise over ΔN rows moves them like a constant bias of σ_g·√ΔN/N, so
/// var = Σ_g σ_g² ΔN/N² (dq/db_g)²; and the bias walk's part of the angle gathered from the previous
/// touch's end to the touch's centre (`angleVariance`, kincal/angle_noise.hpp) over the span from the
/// zero row squared, the same way. With `session`, the previous touch is the session's latest one
/// that ends before the touch starts (for touches held out of the others' list), not the list's.
KINCAL_API void addTouchRateNoise(std::vector<Touch>& touches, const GyroStream& gyro,
                                  const std::vector<Eigen::MatrixXd>& window_dq_dp, int dof, int gyros,
                                  const std::vector<Touch>* session = nullptr);

/// The two halves of addTouchRateNoise: per touch (in `touches` order) and gyro, the variance of
/// the constant bias that errs as much as the touch's own rate noise and walk (rad²/s²; from the
/// stream and the windows alone, so it can be computed once for repeated re-integrations) ...
KINCAL_API std::vector<Eigen::VectorXd> touchRateNoise(const std::vector<Touch>& touches, const GyroStream& gyro,
                                                       int gyros, const std::vector<Touch>* session = nullptr);
/// ... and that variance added to each touch's spread through its window's bias sensitivities.
KINCAL_API void addTouchRateNoise(std::vector<Touch>& touches, const std::vector<Eigen::VectorXd>& bias_variance,
                                  const std::vector<Eigen::MatrixXd>& window_dq_dp, int dof, int gyros);

/// The integration windows from `first_window` on (the zero returns after the touches' windows) as
/// known-posture observations of the sensor parameters `columns` (pack order): each window's
/// integrated posture, its sensitivities, the zero posture `target` and the repeatability
/// `sigma_rad` per joint.
KINCAL_API std::vector<PostureObservation> zeroReturnObservations(const IntegrationResult& res, std::size_t first_window,
                                                                  const std::vector<int>& columns,
                                                                  const Eigen::VectorXd& target, double sigma_rad);

/// The start values of every body parameter of `model` (mm). Throws ConfigError on unknown names.
KINCAL_API Eigen::VectorXd initialValues(const ModelDescription& model, const InitialGuess& guess);

/// The four-DOF model derived from a six-DOF description: joints 1–4 with the last link
/// `a4 + d6` (the wrist held at home). Equals the shipped dh4.
KINCAL_API ModelDescription wristAtHomeModel(const ModelDescription& six);

/// Identifies body parameters from touches. Throws ConfigError on bad options, InputError on bad
/// touches, IdentifiabilityError when the data cannot determine what was asked. Not converged is
/// reported in `Estimate::report.converged`.
KINCAL_API Estimate identify(const ModelDescription& model, const std::vector<Touch>& touches,
                             const IdentifyOptions& options, const SolverPlugin& solver);

/// Calibrates from ≥ `min_touches` touches distinct from those of `identified` (with
/// `include_identify_touches`, its touches as well), starting from its values. With `options.sensor.enabled`, `gyro` (the recording's stream; the touches need their
/// rows in it) is re-integrated with the estimated sensor parameters until they stop moving, and
/// `zero_returns` (row windows of the stream) are used as known-posture observations.
/// Throws like `identify`.
KINCAL_API Estimate calibrate(const ModelDescription& model, const std::vector<Touch>& touches,
                              const Estimate& identified, const CalibrateOptions& options,
                              const SolverPlugin& solver, const GyroStream* gyro = nullptr,
                              const std::vector<std::pair<long, long>>& zero_returns = {});

}  // namespace kincal
