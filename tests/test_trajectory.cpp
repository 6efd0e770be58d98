// The trajectory stage's figures on synthetic paths with known answers.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <cmath>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/trajectory.hpp"

using namespace kincal;

TEST_CASE("speed by central differences on uneven time stamps") {
  Eigen::MatrixXd p(4, 3);
  p << 0, 0, 0, 1000, 0, 0, 3000, 0, 0, 6000, 0, 0;
  Eigen::VectorXd t(4);
  t << 0, 1, 2, 4;
  const Eigen::VectorXd v = pathSpeed(p, t);
  CHECK(v[0] == doctest::Approx(1.0));
  CHECK(v[1] == doctest::Approx(1.5));  // (3000 - 0) mm / 2 s
  CHECK(v[2] == doctest::Approx(5000.0 / 3.0 / 1000.0));
  CHECK(v[3] == doctest::Approx(1.5));
  t[2] = 1;
  CHECK_THROWS_WITH_AS(pathSpeed(p, t), "trajectory: sample 2: time stamps must increase; got 1 after 1",
                       InputError);
}

TEST_CASE("a circular swing in a tilted plane: impact, miss, speed, plane angle") {
  // Radius 1000 mm, 1 rev/s, in a plane tilted 60 degrees from the ground, starting at the ball.
  const int n = 201;
  const double tilt = 60.0 * M_PI / 180.0;
  const Eigen::Vector3d u(1, 0, 0), w(0, std::cos(tilt), std::sin(tilt));
  Eigen::MatrixXd p(n, 3);
  Eigen::VectorXd t(n);
  for (int i = 0; i < n; ++i) {
    t[i] = 0.005 * i;
    const double a = 2 * M_PI * t[i];  // one revolution in 1 s
    p.row(i) = (1000 * (std::cos(a) - 1) * w + 1000 * std::sin(a) * u).transpose();
  }
  const Eigen::VectorXd v = pathSpeed(p, t);
  CHECK(v[50] == doctest::Approx(2 * M_PI).epsilon(1e-3));  // 2π m/s
  const PathFigures f = pathFigures(p, v, Eigen::Vector3d::Zero(), ImpactRule::kBall, std::nullopt, "test");
  CHECK(f.top_index == 100);     // opposite the ball
  CHECK(f.impact_index == 200);  // back at the ball at the end
  CHECK(f.miss_mm < 1.0);
  CHECK(f.impact_speed_mph == doctest::Approx(f.impact_speed_mps * 2.2369362920544));
  CHECK(f.swing_plane_deg == doctest::Approx(60.0).epsilon(1e-6));
  CHECK_THROWS_WITH_AS(pathFigures(p, v, std::nullopt, ImpactRule::kMarker, std::nullopt, "test"),
                       "test: impact \"marker\": the swing has no impact marker (hint: use \"ball\" or \"auto\")",
                       InputError);
}

namespace {

// A swing on a vertical circle (radius 1 m, centre 1 m above the ball): a slow backswing from the
// ball to 0.8π (1.90 m from the ball), a downswing from rest at constant angular acceleration
// that crosses the ball at 40 m/s at t = kCrossing (between two 100 Hz samples), then a
// follow-through along the tangent, braking to a stop 2.5 m from the ball — farther from it than
// the top of the backswing.
constexpr double kCrossing = 1.0 + 2 * 0.8 * M_PI / 40.0;  // s
constexpr double kCrossingSpeed = 40.0;                     // m/s

void farFollowThrough(Eigen::MatrixXd& p, Eigen::VectorXd& t) {
  const int n = 201;  // 2 s at 100 Hz
  const double r = 1000.0, top = -0.8 * M_PI;
  const double alpha = kCrossingSpeed / (kCrossing - 1.0);  // rad/s² (r = 1 m)
  const double brake = kCrossingSpeed * kCrossingSpeed / (2 * 2.5);  // m/s², stops after 2.5 m
  p.resize(n, 3);
  t.resize(n);
  for (int i = 0; i < n; ++i) {
    t[i] = 0.01 * i;
    if (t[i] < kCrossing) {
      const double phi = t[i] < 1.0 ? top * (1 - std::cos(M_PI * t[i])) / 2
                                    : top + 0.5 * alpha * (t[i] - 1.0) * (t[i] - 1.0);
      p.row(i) << r * std::sin(phi), 0.0, r - r * std::cos(phi);
    } else {
      const double s = std::min(t[i] - kCrossing, kCrossingSpeed / brake);
      p.row(i) << 1000.0 * (kCrossingSpeed * s - 0.5 * brake * s * s), 0.0, 0.0;
    }
  }
}

}  // namespace

TEST_CASE("rule ball: impact at the crossing when the follow-through ends farther than the top") {
  Eigen::MatrixXd p;
  Eigen::VectorXd t;
  farFollowThrough(p, t);
  const Eigen::Vector3d ball = Eigen::Vector3d::Zero();
  REQUIRE((p.row(p.rows() - 1).transpose() - ball).norm() == doctest::Approx(2500.0));
  REQUIRE((p.row(100).transpose() - ball).norm() == doctest::Approx(2000.0 * std::sin(0.4 * M_PI)));
  const Eigen::VectorXd v = pathSpeed(p, t);
  const PathFigures f = pathFigures(p, v, ball, ImpactRule::kBall, std::nullopt, "test");
  // The crossing lies between samples 112 and 113.
  CHECK(f.impact_index >= 112);
  CHECK(f.impact_index <= 113);
  const double impact_t = 0.01 * (f.impact_index + f.impact_fraction);
  CHECK(impact_t == test::absolute(kCrossing, 0.005));  // s
  CHECK(f.miss_mm < 15.0);  // the chord between the two samples passes 11 mm from the ball
  CHECK(f.miss_at_impact_mm == doctest::Approx(f.miss_mm));
  // Central differences at 100 Hz across the bend into the follow-through read 37.7 m/s.
  CHECK(f.impact_speed_mps == doctest::Approx(kCrossingSpeed).epsilon(0.08));
  CHECK(f.top_index == 100);  // the top of the backswing, not the end of the follow-through
  CHECK(f.peak_speed_mps == doctest::Approx(kCrossingSpeed).epsilon(0.08));
  // A marker elsewhere moves the impact instant, not the closest approach.
  const PathFigures m = pathFigures(p, v, ball, ImpactRule::kAuto, 110, "test");
  CHECK(m.impact_index == 110);
  CHECK(m.miss_mm == doctest::Approx(f.miss_mm));
  CHECK(m.miss_at_impact_mm == doctest::Approx(p.row(110).norm()));
  CHECK(m.miss_at_impact_mm > 100.0);
}

TEST_CASE("figures at a given impact instant, and the sample of a time") {
  Eigen::MatrixXd p;
  Eigen::VectorXd t;
  farFollowThrough(p, t);
  const Eigen::VectorXd v = pathSpeed(p, t);
  CHECK(impactSample(t, 1.1234, "test") == doctest::Approx(112.34));
  CHECK(impactSample(t, 0.0, "test") == 0.0);
  CHECK(impactSample(t, 2.0, "test") == doctest::Approx(200.0));
  CHECK_THROWS_WITH_AS(impactSample(t, 2.5, "test"),
                       "test: impact at t = 2.500000 s; expected a time within the swing "
                       "(0.000000 .. 2.000000 s)",
                       InputError);
  const PathFigures f = pathFiguresAt(p, v, Eigen::Vector3d::Zero(), 112.75, "test");
  CHECK(f.impact_index == 113);
  CHECK(f.impact_fraction == test::relative(-0.25, 1e-12));
  const Eigen::Vector3d expected = (0.25 * p.row(112) + 0.75 * p.row(113)).transpose();
  CHECK((f.impact_position_mm - expected).norm() < 1e-9);
  CHECK(f.impact_speed_mps == doctest::Approx(0.25 * v[112] + 0.75 * v[113]));
  CHECK(f.miss_at_impact_mm == doctest::Approx(expected.norm()));
  CHECK(f.miss_mm < 15.0);  // still the closest approach
  CHECK_THROWS_WITH_AS(pathFiguresAt(p, v, Eigen::Vector3d::Zero(), 200.5, "test"),
                       "test: impact at sample 200.5; expected 0..200", InputError);
}

TEST_CASE("the true figures take the truth's impact time, not the rule") {
  // dh6 turning at the waist: a slow backswing, then through the home posture fast; the ball sits
  // at the home club-head position.
  const Chain chain(builtin::dh6());
  const int n = 121;
  Recording rec;
  rec.model = "dh6";
  Swing swing;
  swing.id = "swing1";
  swing.t_s.resize(n);
  swing.q = Eigen::MatrixXd::Zero(n, 6);
  for (int i = 0; i < n; ++i) {
    const double t = 0.01 * i;
    swing.t_s[i] = t;
    swing.q(i, 0) = t < 1.0 ? -0.8 * std::sin(0.5 * M_PI * t) : -0.8 + 8.0 * (t - 1.0);
  }
  rec.swings.push_back(swing);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
  rec.ball_mm = data.endPosition();
  Truth truth;
  Eigen::MatrixXd path(n, 3);
  for (int i = 0; i < n; ++i) {
    forwardKinematics(chain, data, swing.q.row(i).transpose());
    path.row(i) = data.endPosition().transpose();
  }
  truth.swing_club_head_mm["swing1"] = path;
  truth.swing_q["swing1"] = swing.q;  // the true speed from the true angles, like the estimate's
  for (std::size_t k = 0; k < chain.model().parameters.size(); ++k)
    truth.lengths_mm[chain.model().parameters[k].name] = chain.parameters()[static_cast<Eigen::Index>(k)];
  rec.truth = truth;
  TrajectoryOptions options;
  options.impact = ImpactRule::kBall;

  // Without a true impact time the truth goes through the same rule: the same figures.
  const Trajectory same = reconstructTrajectory(chain, rec, options);
  REQUIRE(same.truth_known);
  CHECK_FALSE(same.truth_impact_known);
  CHECK(same.figures.impact_index == 110);  // q1 crosses 0 at t = 1.1 s
  CHECK(same.truth_figures.impact_index == same.figures.impact_index);
  CHECK(same.truth_figures.impact_speed_mps == doctest::Approx(same.figures.impact_speed_mps));

  // The truth knows the impact 17.5 ms later and its speed: the true figures are taken there.
  rec.truth->swing_impact_t_s["swing1"] = 1.1175;
  rec.truth->swing_impact_speed_mps["swing1"] = 2.5;
  const Trajectory tr = reconstructTrajectory(chain, rec, options);
  CHECK(tr.truth_impact_known);
  const PathFigures& g = tr.truth_figures;
  CHECK(g.impact_index == 112);
  CHECK(g.impact_fraction == test::relative(-0.25, 1e-12));
  const Eigen::Vector3d expected = (0.25 * path.row(111) + 0.75 * path.row(112)).transpose();
  CHECK((g.impact_position_mm - expected).norm() < 1e-9);
  CHECK(g.miss_at_impact_mm == doctest::Approx((expected - *rec.ball_mm).norm()));
  CHECK(g.miss_at_impact_mm > 10.0);
  CHECK(g.miss_mm < 1e-6);  // the true path still passes through the ball
  CHECK(g.impact_speed_mps == 2.5);
  CHECK(g.impact_speed_mph == doctest::Approx(2.5 * kMpsToMph));
  // The reconstructed figures keep the rule; the errors are against the truth's impact.
  CHECK(tr.figures.impact_index == 110);
  CHECK(tr.figures.impact_speed_mps - g.impact_speed_mps ==
        test::relative(same.figures.impact_speed_mps - 2.5, 1e-12));

  rec.truth->swing_impact_t_s["swing1"] = 7.0;
  CHECK_THROWS_WITH_AS(reconstructTrajectory(chain, rec, options),
                       "trajectory (swing swing1) (truth): impact at t = 7.000000 s; expected a "
                       "time within the swing (0.000000 .. 1.200000 s)",
                       InputError);
}
