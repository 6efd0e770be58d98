/// @file
/// The trajectory stage: the club-head path of a swing from its joint angles and a (calibrated)
/// chain; impact, the miss at the ball, the club-head speed and the swing plane; with the truth of
/// a simulated session, the same figures from the true path and the errors.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/recording.hpp"

namespace kincal {

/// How the impact sample is chosen.
enum class ImpactRule {
  kAuto,    ///< the swing's impact marker when it has one, else the sample nearest the ball
  kBall,    ///< nearest the ball after the top of the backswing (the swing starts at the ball)
  kMarker   ///< the swing's impact marker (an error when it has none)
};
/// "auto", "ball", "marker".
const char* toString(ImpactRule rule);
/// Parses "auto", "ball", "marker"; returns false on anything else.
bool impactRuleFromString(const std::string& text, ImpactRule& rule);

/// Options of the trajectory stage.
struct TrajectoryOptions {
  std::string swing;                    ///< swing id; "" = the recording's first swing
  ImpactRule impact = ImpactRule::kAuto;  ///< how impact is found
};

/// Metres per second to miles per hour.
inline constexpr double kMpsToMph = 3600.0 / 1609.344;

/// The figures of one club-head path.
struct PathFigures {
  int impact_index = -1;                      ///< impact sample
  /// Impact between samples: impact_index + impact_fraction (in −1..1) is where the piecewise
  /// linear path passes closest to the ball (0 with a marker or without a ball).
  double impact_fraction = 0.0;
  Eigen::Vector3d impact_position_mm = Eigen::Vector3d::Zero();  ///< club head at impact (interpolated), mm
  double miss_mm = -1.0;  ///< closest approach of the path to the ball, mm (NaN without a ball)
  double impact_speed_mps = -1.0;  ///< club-head speed at impact (interpolated), m/s
  double impact_speed_mph = -1.0;             ///< the same, mph
  int top_index = -1;                         ///< top of the backswing: farthest from impact before it
  Eigen::Vector3d plane_normal = Eigen::Vector3d::UnitZ();  ///< unit normal of the swing plane (z ≥ 0)
  double swing_plane_deg = -1.0;              ///< angle between the swing plane and the ground, degrees
  double peak_speed_mps = -1.0;               ///< highest speed along the path, m/s
};

/// What the trajectory stage returns.
struct Trajectory {
  std::string swing;                 ///< swing id
  Eigen::VectorXd t_s;               ///< sample times (N), s
  Eigen::MatrixXd q;                 ///< joint angles (N × dof), rad
  Eigen::MatrixXd club_head_mm;      ///< club-head path (N × 3), mm
  Eigen::VectorXd speed_mps;         ///< club-head speed (N), m/s
  std::optional<Eigen::Vector3d> ball_mm;  ///< ball position, mm
  PathFigures figures;               ///< from the reconstructed path
  bool truth_known = false;          ///< the fields below are filled
  Eigen::MatrixXd truth_club_head_mm;  ///< true path (N × 3), mm
  Eigen::VectorXd truth_speed_mps;   ///< true speed (N), m/s
  PathFigures truth_figures;         ///< from the true path (same impact rule)
  Eigen::VectorXd errors_mm;         ///< |club head − true club head| per sample (N), mm
  double rms_error_mm = -1.0;        ///< RMS of errors_mm
  double max_error_mm = -1.0;        ///< maximum of errors_mm
};

/// Club-head speed (m/s) along a path (N × 3, mm) sampled at `t_s` (N, s, increasing): central
/// differences on the time stamps inside, one-sided differences at the ends. Throws InputError
/// when N < 2 or the times do not increase.
Eigen::VectorXd pathSpeed(const Eigen::MatrixXd& path_mm, const Eigen::VectorXd& t_s);

/// The figures of a path: impact by `rule` (`marker`: the marker sample), miss, speeds, swing plane
/// (least-squares plane of the downswing, top → impact, by SVD; at least 3 samples).
PathFigures pathFigures(const Eigen::MatrixXd& path_mm, const Eigen::VectorXd& speed_mps,
                        const std::optional<Eigen::Vector3d>& ball_mm, ImpactRule rule,
                        std::optional<int> marker, const std::string& where);

/// Reconstructs the club-head path of a swing on `chain` (its lengths, offsets and scales) and its
/// figures; fills the truth part when `truth` has this swing's true path. Throws InputError
/// (naming the swing) on an unknown swing, a joint-count mismatch, too few samples, or a missing
/// ball (rule ball) or marker (rule marker).
Trajectory reconstructTrajectory(const Chain& chain, const Recording& recording,
                                 const TrajectoryOptions& options);

}  // namespace kincal
