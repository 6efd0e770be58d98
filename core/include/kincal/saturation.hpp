/// @file
/// Saturation repair: the rates a gyro clipped at its limit, reconstructed under the kinematic
/// model from what the session still knows (docs/saturation.md).
///
/// A gyro at its limit says only that its true rate is beyond the limit, on the clipped side. Over a
/// saturated stretch (rows [first, last) of one gyro, neighbours first − 1 and last unclipped) the
/// repaired rate is a curve through the neighbours plus one amplitude A per stretch, never below
/// the clipped rate on its side (u = (t − t_{first−1}) / (t_last − t_{first−1}) ∈ (0, 1)):
///   - `kHermite` (the default): the cubic Hermite curve through the neighbours' values and slopes
///     (one-sided, second order over three unclipped samples outside each edge, else first order
///     over two) plus sign · A · 16 u²(1 − u)²;
///   - `kSine`: the same curve with first-order slopes plus sign · A · sin(π u): how much the
///     figures depend on the edges' slopes;
///   - `kEarly`, `kLate`: the `kHermite` curve with the excess peaking at a third and at two thirds
///     of the stretch, sign · A · (27/4) u (1 − u)² and sign · A · (27/4) u² (1 − u): how much they
///     depend on where inside the stretch the clipped excess lay, which the return does not tell.
/// The amplitudes are what brings the body back to the zero posture at the first return to it after
/// the stretches (session.json `zero_returns`): the mean posture integrated over that still window
/// (the calibrated sensors, kincal/integrator.hpp) must equal the zero posture q0 up to the
/// subject's repeatability σ_r per joint. Integrating from the zero row gives angles that differ
/// from the truth by the zero posture's error at the zero row and at the return alike, so the fit
/// does not depend on it. Gauss–Newton (Levenberg–Marquardt damping) on
/// r = [(q̄_return(A) − q0)/σ_r; A/σ_A] with a prior σ_A = half the gyro's limit (1 rad/s without
/// one), which decides only what the return cannot (more stretches than joints); the Jacobian by
/// central differences (each evaluation integrates only from the first stretch to the return). The
/// amplitudes' covariance is (JᵀJ)⁻¹ of that whitened problem.
#pragma once

#include <Eigen/Core>
#include <string>
#include <utility>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/integrator.hpp"
#include "kincal/model.hpp"
#include "kincal/recording.hpp"

namespace kincal {

/// The shape of the excess over the limit inside a stretch.
enum class RepairShape { kHermite, kSine, kEarly, kLate };

/// One gyro's stretch at its limit.
struct SaturatedStretch {
  int gyro = 0;          ///< the gyro (index into the stream's columns)
  long first = 0;        ///< first saturated row
  long last = 0;         ///< one past the last saturated row
  double sign = 1.0;     ///< +1 at the upper limit, −1 at the lower
  double amplitude_rad_s = 0.0;  ///< fitted A (kHermite), rad/s
  double sigma_rad_s = 0.0;      ///< its 1σ from the return's repeatability, rad/s
  double sine_amplitude_rad_s = 0.0;  ///< fitted A with the kSine shape, rad/s
  double early_amplitude_rad_s = 0.0; ///< fitted A with the kEarly shape, rad/s
  double late_amplitude_rad_s = 0.0;  ///< fitted A with the kLate shape, rad/s
  double peak_rad_s = 0.0;       ///< the largest |repaired rate| inside (kHermite), rad/s
};

/// What `repairSaturation` found and did.
struct SaturationRepair {
  bool needed = false;    ///< saturated rows in the rows asked about
  bool repaired = false;  ///< amplitudes fitted (then `reason` is empty)
  std::string reason;     ///< why not repaired, in words
  std::vector<SaturatedStretch> stretches;
  std::pair<long, long> return_rows{-1, -1};  ///< the zero return used, rows [first, last)
  double return_sigma_rad = 0.0;              ///< σ_r used
  /// q̄_return − q0 (dof, rad): with the clipped rates, and repaired (kHermite).
  Eigen::VectorXd return_residual_before_rad, return_residual_rad;
  /// χ² of the repaired return residual (Σ (residual/σ_r)²) and its degrees of freedom
  /// (dof − stretches, ≥ 0; 0: as many stretches as joints, an exact fit).
  double chi2 = 0.0;
  int chi2_dof = 0;
  Eigen::MatrixXd amplitude_covariance;  ///< of the kHermite amplitudes (stretches²), (rad/s)²
  int iterations = 0;
};

/// Finds every gyro's saturated stretches that start in rows [first_row, last_row) of `stream`
/// (needs `saturated_by_gyro`; without it, every gyro of a saturated row counts as saturated) and
/// fits their amplitudes from the first of `zero_returns` (row ranges) that begins after the last of
/// them, integrating with `p` through `mounts` on `home` (the integrator's chain). Not repaired, with
/// the reason, when there is no such return, a stretch touches the stream's first or last two rows,
/// or the solve does not settle. Throws InputError naming `where` on inconsistent sizes.
SaturationRepair repairSaturation(const Chain& home, const std::vector<GyroMount>& mounts, const GyroStream& stream,
                                  const SensorParameters& p, long first_row, long last_row,
                                  const std::vector<std::pair<long, long>>& zero_returns, double return_sigma_rad,
                                  const std::string& where);

/// `stream` with the stretches' excess added to `omega`: amplitude k from `amplitudes` (one per
/// stretch) in `shape`. `saturated` and `saturated_by_gyro` are kept (the rows were saturated).
GyroStream repairedStream(const GyroStream& stream, const std::vector<SaturatedStretch>& stretches,
                          const Eigen::VectorXd& amplitudes, RepairShape shape);

/// The amplitudes of `repair` in `shape` (one per stretch).
Eigen::VectorXd repairAmplitudes(const SaturationRepair& repair, RepairShape shape);

/// The zero returns of `stream` that saturated rows do not separate from the zero row (between the
/// zero row and the window no gyro is at its limit): those a posture integrated from the zero row
/// still sees truly.
std::vector<std::pair<long, long>> returnsClearOfSaturation(const GyroStream& stream);

}  // namespace kincal
