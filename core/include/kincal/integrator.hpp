/// @file
/// The posture integrator: joint angles from a session's gyro rates for given sensor parameters,
/// with their exact forward sensitivities.
///
/// Sensor parameters p, in this order (`SensorParameters::pack`):
///   - the zero posture q0 (dof values, rad): the joint angles at the zero window's first row
///     (the subject stands in the zero posture only approximately);
///   - each gyro's relative gain error e_g: the gyro measures (1 + e_g) · its true rate;
///   - each gyro's residual bias b_g (rad/s): what the still-window bias left, constant;
///   - each gyro's axis misalignment (rad): first m1_g of every gyro, then m2_g of every gyro.
///     Gyro g's true sensitive axis is `u'_g = normalize(u_g + m1_g·t1_g + m2_g·t2_g)` with u_g the
///     mount's nominal axis (in its link's frame) and (t1_g, t2_g) the fixed orthonormal basis
///     perpendicular to it of `gyroTiltBasis`; for small tilts m1, m2 are the tilt angles about
///     −t2 and t1. With m1 = m2 = 0 the axis is u_g as given, bit for bit.
/// The true rate of gyro g at row i is `(omega(i, g) − b_g) / (1 + e_g)`, about u'_g (the gyro
/// measures `(1 + e_g) · (u'_g · omega_link) + b_g`); the mount model `M(q) · dq = omega_true`
/// (kincal/mount_model.hpp) with the mounts' axes u'_g gives the joint rates.
///
/// Integration runs from the zero row forwards to the last row and backwards to the first, with the
/// trapezoidal rule and one predictor and one corrector step per sample, exactly as
/// `MountSolver::integrate` (with p = 0 and the zero row 0 the angles are its angles, bit for bit).
/// The sensitivities dq/dp are those of this discrete scheme (differentiated step by step, not
/// by finite differences of the whole session), so they match central differences of
/// `integrate` to the differencing error.
///
/// How (core/src/integrator.cpp): the angles are `MountSolver::integrate`'s, forwards from the zero
/// row and, for the rows before it, the same call in reversed, negated time with negated rates
/// (IEEE arithmetic is symmetric under negation: the bits of the scheme with negative steps). The
/// sensitivities then retrace every step, each direction only as far as its farthest window or
/// row: at each of its three postures x (predictor, corrector, sample)
/// d f(x)/dp = ∂f/∂q · dx/dp + ∂f/∂p with f = M(q)⁻¹ ω_true(p), ∂f/∂q = −M⁻¹ (∂M/∂q) f from
/// the analytic derivative of M (plus the residual term (MᵀM)⁻¹ (∂M/∂q)ᵀ r of the least-squares
/// solve when there are more gyros than free joints). The misalignments enter through M only:
/// ∂f/∂m = −M⁻¹ (∂M/∂m) f (plus (MᵀM)⁻¹ (∂M/∂m)ᵀ r), ∂M/∂m nonzero in gyro g's row only, from the
/// exact derivative of the normalised axis, ∂u'/∂m_i = (t_i − u' (u'·t_i)) / |u + m1 t1 + m2 t2|.
/// Frozen joints have zero rates, keep q0 and have zero columns in ∂f/∂q.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/model.hpp"
#include "kincal/recording.hpp"

namespace kincal {

/// The sensor parameters the integrator applies.
struct SensorParameters {
  Eigen::VectorXd zero_posture_rad;  ///< dof: joint angles at the zero row, rad
  Eigen::VectorXd gyro_scale;        ///< gyros: relative gain error e (measured = (1 + e) · true)
  Eigen::VectorXd gyro_bias;         ///< gyros: residual constant bias, rad/s
  /// 2·gyros: axis misalignment, rad: m1 of every gyro, then m2 of every gyro (see above)
  Eigen::VectorXd gyro_tilt;

  /// All zero (the nominal sensors, the zero posture at home).
  static SensorParameters zero(int dof, int gyros);
  /// [zero_posture_rad, gyro_scale, gyro_bias, gyro_tilt] as one vector (size dof + 4·gyros).
  Eigen::VectorXd pack() const;
  /// The inverse of pack; `dof` and `gyros` give the split. Throws InputError on a wrong size.
  static SensorParameters unpack(const Eigen::Ref<const Eigen::VectorXd>& p, int dof, int gyros);
};

/// The fixed orthonormal basis (t1, t2) perpendicular to a gyro's nominal unit axis u in which its
/// misalignment is given: with e_k the coordinate axis least parallel to u (smallest |u_k|, the
/// first on a tie), t1 = normalize(u × e_k), t2 = normalize(u × t1).
void gyroTiltBasis(const Eigen::Vector3d& u, Eigen::Vector3d& t1, Eigen::Vector3d& t2);

/// The misaligned axis normalize(u + m1·t1 + m2·t2) of gyroTiltBasis(u); exactly u when
/// m1 = m2 = 0.
Eigen::Vector3d tiltedGyroAxis(const Eigen::Vector3d& u, double m1, double m2);

/// `mounts` with their axes misaligned by `gyro_tilt` (2·mounts, SensorParameters order).
std::vector<GyroMount> tiltedMounts(const std::vector<GyroMount>& mounts,
                                    const Eigen::Ref<const Eigen::VectorXd>& gyro_tilt);

/// What to integrate and which sensitivities to return.
struct IntegrationRequest {
  /// Row ranges [first, last) whose mean posture, spread and mean sensitivity are wanted (the
  /// touches' still windows).
  std::vector<std::pair<long, long>> windows;
  /// Single rows whose posture sensitivity is wanted (e.g. the impact sample).
  std::vector<long> rows;
  /// False: angles only (no sensitivities; as fast as MountSolver::integrate).
  bool sensitivities = true;
  /// The columns of dq/dp wanted (SensorParameters::pack order); empty: all. Each column is
  /// computed independently of the others, so those asked for have the bits of a request for
  /// all; the rest are NaN. With every joint free and as many gyros, block triangular in link
  /// order (the shipped models), a group of parameters none of whose columns is asked for (zero
  /// posture, gains, biases, first tilts, second tilts) is not propagated at all.
  std::vector<int> columns;
};

/// What `PostureIntegrator::integrate` computes besides what the request asks for.
struct IntegrationScope {
  /// IntegrationResult::rcond, per row (false: rcond is empty and the solves make no condition
  /// estimate, a sixth of a quiet step's cost).
  bool condition = true;
  /// The angles of every row (false: of the rows from the first to the last that the request's
  /// windows and rows name, the zero row with them, and NaN elsewhere; rcond too). A row's angles
  /// depend only on the steps between it and the zero row, so those rows have the same bits,
  /// except in the one case below.
  ///
  /// Both false, with sensitivities (calibrate's passes, the error at the ball, the touch
  /// validation) and a model whose mount matrix is block triangular with blocks of 1 or 2 (every
  /// shipped one): the sensitivity pass integrates the angles itself, the mount solver's scheme with
  /// its own rates at the same postures, instead of after a pass of the solver (half the solves). Its
  /// rates round differently from the solver's: the angles agree to ~1e-16 rad (test_integrator:
  /// 5.6e-17 over 700 rows). Where a posture fails the solver's condition bound the solver makes the
  /// angles after all (its QR there, or its rank error), with their bits.
  bool every_row = true;
};

/// What `PostureIntegrator::integrate` returns.
struct IntegrationResult {
  Eigen::MatrixXd q;      ///< joint angles of every row (N × dof; see IntegrationScope), rad
  Eigen::VectorXd rcond;  ///< reciprocal condition estimate of M per row (N; see IntegrationScope)
  std::vector<Eigen::VectorXd> window_q;       ///< per window: mean posture (dof), rad
  std::vector<Eigen::VectorXd> window_spread;  ///< per window: standard deviation per joint (dof), rad
  std::vector<Eigen::MatrixXd> window_dq_dp;   ///< per window: mean of dq/dp over its rows (dof × P)
  std::vector<Eigen::MatrixXd> row_dq_dp;      ///< per requested row: dq/dp (dof × P)
  // window_q and window_spread follow `windows`; window_dq_dp and row_dq_dp follow `windows`
  // and `rows` and are empty when the request asked for no sensitivities. Columns of dq/dp in
  // SensorParameters::pack order.
};

/// The steps where the stream's gyros turn by at most this angle (dt · max |ω| at either end;
/// quietSteps in kincal/mount_model.hpp) take one solve instead of three: Heun's method (also
/// second order) whose rates at the predicted posture also start the next step. On a 1 kHz stream
/// that is every step below 1 rad/s: the holds and slow moves, 90 % of the demo's steps, not the
/// fast part of a swing; on a 100 Hz stream below 0.1 rad/s. Measured on the virtual subject:
/// the same error figures, but for one trial whose saturation repair had failed (docs/decisions.md).
inline constexpr double kQuietStepRad = 1e-3;

/// Integrates a GyroStream through the mount model of a chain. The chain's joint offsets and
/// scales are used as set (its lengths do not matter: the mount model is rotations only).
/// The integrator keeps a reference to `chain` (which must outlive it) and reads its offsets,
/// scales and frozen joints at every `integrate` call. `integrate` keeps its workspace per call
/// (sized once; nothing is allocated per sample), so concurrent calls on one integrator are safe.
class PostureIntegrator {
 public:
  /// Checks that the mounts fit the chain (throws InputError naming `where`).
  PostureIntegrator(const Chain& chain, std::vector<GyroMount> mounts, std::string where);
  ~PostureIntegrator();
  PostureIntegrator(PostureIntegrator&&) noexcept;

  /// Number of sensor parameters P = dof + 4 · gyros.
  int parameterCount() const;
  /// Names of the sensor parameters in pack order: "zero_<joint>", "gyro_scale_<gyro>",
  /// "gyro_bias_<gyro>", "gyro_tilt1_<gyro>", "gyro_tilt2_<gyro>".
  std::vector<std::string> parameterNames() const;

  /// Integrates `stream` with sensor parameters `p`. Throws InputError naming `where` when the
  /// stream's sizes disagree with the mounts, a window or row is outside 0..N, the zero row is
  /// outside the stream, or a gain makes 1 + e ≤ 0 (or the sizes of `p` are wrong; a window must
  /// hold at least one row). A posture where the gyros do not determine the joint rates throws
  /// MountSolver's InputError, naming `where`.
  IntegrationResult integrate(const GyroStream& stream, const SensorParameters& p,
                              const IntegrationRequest& request) const;
  /// The same, within `scope` (the three-argument call is the default scope): the angles, rcond,
  /// the windows' and rows' figures and dq/dp it computes have the bits of the default scope's,
  /// but for the sensitivity pass's own angles (IntegrationScope::every_row).
  IntegrationResult integrate(const GyroStream& stream, const SensorParameters& p,
                              const IntegrationRequest& request, IntegrationScope scope) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace kincal
