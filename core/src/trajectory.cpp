#include "kincal/trajectory.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

namespace {

struct RuleName {
  ImpactRule rule;
  const char* name;
};
constexpr RuleName kRuleNames[] = {
    {ImpactRule::kAuto, "auto"}, {ImpactRule::kBall, "ball"}, {ImpactRule::kMarker, "marker"}};

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

const char* toString(ImpactRule rule) {
  for (const auto& r : kRuleNames) {
    if (r.rule == rule) return r.name;
  }
  return "?";
}

bool impactRuleFromString(const std::string& text, ImpactRule& rule) {
  for (const auto& r : kRuleNames) {
    if (text == r.name) {
      rule = r.rule;
      return true;
    }
  }
  return false;
}

Eigen::VectorXd pathSpeed(const Eigen::MatrixXd& path_mm, const Eigen::VectorXd& t_s) {
  const Eigen::Index n = path_mm.rows();
  if (n < 2 || t_s.size() != n) {
    throw InputError(format("trajectory: expected at least 2 samples with one time each, got %ld "
                            "samples and %ld times",
                            static_cast<long>(n), static_cast<long>(t_s.size())));
  }
  for (Eigen::Index i = 1; i < n; ++i) {
    if (!(t_s[i] > t_s[i - 1])) {
      throw InputError(format("trajectory: sample %ld: time stamps must increase; got %.9g after "
                              "%.9g",
                              static_cast<long>(i), t_s[i], t_s[i - 1]));
    }
  }
  Eigen::VectorXd speed(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index a = i == 0 ? 0 : i - 1;
    const Eigen::Index b = i == n - 1 ? n - 1 : i + 1;
    // mm/s → m/s
    speed[i] = (path_mm.row(b) - path_mm.row(a)).norm() / (t_s[b] - t_s[a]) / 1000.0;
  }
  return speed;
}

PathFigures pathFigures(const Eigen::MatrixXd& path_mm, const Eigen::VectorXd& speed_mps,
                        const std::optional<Eigen::Vector3d>& ball_mm, ImpactRule rule,
                        std::optional<int> marker, const std::string& where) {
  const Eigen::Index n = path_mm.rows();
  PathFigures f;
  const bool use_marker = rule == ImpactRule::kMarker || (rule == ImpactRule::kAuto && marker);
  if (use_marker) {
    if (!marker) {
      throw InputError(where + ": impact \"marker\": the swing has no impact marker (hint: use "
                               "\"ball\" or \"auto\")");
    }
    if (*marker < 0 || *marker >= n) {
      throw InputError(format("%s: impact marker at sample %d; expected 0..%ld", where.c_str(),
                              *marker, static_cast<long>(n - 1)));
    }
    f.impact_index = *marker;
  } else {
    if (!ball_mm) {
      throw InputError(where + ": impact \"" + toString(rule) +
                       "\": the session has no ball position and the swing no impact marker "
                       "(hint: give ball_mm in session.json)");
    }
    // The swing starts at address, at the ball: impact is the sample nearest the ball after the
    // top of the backswing (the sample farthest from the ball).
    const Eigen::VectorXd dist = (path_mm.rowwise() - ball_mm->transpose()).rowwise().norm();
    Eigen::Index top = 0;
    dist.maxCoeff(&top);
    Eigen::Index best = 0;
    dist.tail(n - top).minCoeff(&best);
    f.impact_index = static_cast<int>(top + best);
  }
  const Eigen::Index k = f.impact_index;
  f.impact_position_mm = path_mm.row(k).transpose();
  f.impact_speed_mps = speed_mps[k];
  f.impact_fraction = 0.0;
  if (ball_mm && !use_marker) {
    // Closest approach on the segments beside the impact sample (the path is sampled, at 40 m/s
    // and 100 Hz the club head moves 400 mm between samples).
    double best = (f.impact_position_mm - *ball_mm).norm();
    for (const Eigen::Index a : {k - 1, k}) {
      if (a < 0 || a + 1 >= n) continue;
      const Eigen::Vector3d p0 = path_mm.row(a).transpose(), p1 = path_mm.row(a + 1).transpose();
      const Eigen::Vector3d d = p1 - p0;
      const double len2 = d.squaredNorm();
      const double u = len2 > 0 ? std::clamp((*ball_mm - p0).dot(d) / len2, 0.0, 1.0) : 0.0;
      const Eigen::Vector3d p = p0 + u * d;
      const double dist = (p - *ball_mm).norm();
      if (dist < best) {
        best = dist;
        f.impact_position_mm = p;
        f.impact_fraction = static_cast<double>(a - k) + u;
        f.impact_speed_mps = (1 - u) * speed_mps[a] + u * speed_mps[a + 1];
      }
    }
  }
  f.miss_mm = ball_mm ? (f.impact_position_mm - *ball_mm).norm() : kNaN;
  f.impact_speed_mph = f.impact_speed_mps * kMpsToMph;
  f.peak_speed_mps = speed_mps.maxCoeff();
  // The top of the backswing: the sample before impact farthest from the impact position.
  Eigen::Index top = 0;
  if (k > 0) {
    (path_mm.topRows(k + 1).rowwise() - f.impact_position_mm.transpose())
        .rowwise()
        .squaredNorm()
        .maxCoeff(&top);
  }
  f.top_index = static_cast<int>(top);
  const Eigen::Index count = k - top + 1;
  if (count >= 3) {
    const Eigen::MatrixXd pts = path_mm.middleRows(top, count);
    const Eigen::RowVector3d centre = pts.colwise().mean();
    const Eigen::MatrixXd centred = pts.rowwise() - centre;
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(centred, Eigen::ComputeThinV);
    Eigen::Vector3d normal = svd.matrixV().col(2);
    if (normal.z() < 0) normal = -normal;
    f.plane_normal = normal;
    // The plane's angle to the ground (z = 0) is the angle between their normals.
    f.swing_plane_deg = std::acos(std::min(1.0, std::abs(normal.z()))) * 180.0 / M_PI;
  } else {
    f.plane_normal = Eigen::Vector3d::Constant(kNaN);
    f.swing_plane_deg = kNaN;
  }
  return f;
}

Trajectory reconstructTrajectory(const Chain& chain, const Recording& recording,
                                 const TrajectoryOptions& options) {
  if (recording.swings.empty()) {
    throw InputError("trajectory: the recording has no swing (hint: leave the trajectory stage "
                     "out)");
  }
  const Swing* swing = nullptr;
  std::string known;
  for (const auto& s : recording.swings) {
    known += (known.empty() ? "" : ", ") + s.id;
    if (options.swing.empty() ? swing == nullptr : s.id == options.swing) swing = &s;
  }
  if (!swing) {
    throw InputError("trajectory: unknown swing \"" + options.swing + "\"; known: " + known);
  }
  const std::string where = "trajectory (swing " + swing->id + ")";
  if (swing->q.cols() != chain.dof()) {
    throw InputError(format("%s: expected %d joint angles per sample for %s, got %ld",
                            where.c_str(), chain.dof(), chain.model().name.c_str(),
                            static_cast<long>(swing->q.cols())));
  }
  Trajectory out;
  out.swing = swing->id;
  out.t_s = swing->t_s;
  out.q = swing->q;
  out.ball_mm = recording.ball_mm;
  const Eigen::Index n = swing->q.rows();
  out.club_head_mm.resize(n, 3);
  ChainData data(chain);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::VectorXd q = swing->q.row(i).transpose();
    chain.checkPosture(q, format("%s: sample %ld", where.c_str(), static_cast<long>(i)));
    forwardKinematics(chain, data, q);
    out.club_head_mm.row(i) = data.endPosition().transpose();
  }
  out.speed_mps = pathSpeed(out.club_head_mm, out.t_s);
  out.figures = pathFigures(out.club_head_mm, out.speed_mps, out.ball_mm, options.impact,
                            swing->impact_marker, where);
  if (recording.truth) {
    const auto it = recording.truth->swing_club_head_mm.find(swing->id);
    if (it != recording.truth->swing_club_head_mm.end() && it->second.rows() == n &&
        it->second.cols() == 3) {
      out.truth_known = true;
      out.truth_club_head_mm = it->second;
      out.truth_speed_mps = pathSpeed(out.truth_club_head_mm, out.t_s);
      out.truth_figures = pathFigures(out.truth_club_head_mm, out.truth_speed_mps, out.ball_mm,
                                      options.impact, swing->impact_marker, where + " (truth)");
      out.errors_mm = (out.club_head_mm - out.truth_club_head_mm).rowwise().norm();
      out.rms_error_mm = std::sqrt(out.errors_mm.squaredNorm() / static_cast<double>(n));
      out.max_error_mm = out.errors_mm.maxCoeff();
    }
  }
  return out;
}

}  // namespace kincal
