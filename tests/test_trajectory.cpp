// The trajectory stage's figures on synthetic paths with known answers.
#include <doctest/doctest.h>

#include <cmath>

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
