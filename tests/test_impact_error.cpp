// The error at the ball: its Jacobians against central differences of the whole reconstruction
// (re-integrating the session with each sensor parameter moved, rebuilding the chain with each
// length moved, the impact instant held), its covariance against G C Gᵀ by hand, and the angle
// noise term against a Monte Carlo of white rate noise integrated through the same session.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "builtin_models.hpp"
#include "integrator_support.hpp"
#include "kincal/chain.hpp"
#include "kincal/impact_error.hpp"
#include "kincal/integrator.hpp"
#include "kincal/trajectory.hpp"

using namespace kincal;
using namespace kincal::test;

namespace {

constexpr double kAt = 700.3;  // the impact instant (a fractional sample) every case holds

struct Setup {
  ModelDescription model = builtin::byName("dh6");
  int gyros = static_cast<int>(model.gyros.size());
  SensorParameters p = tiltedParameters(model, gyros, 0.01);
  GyroStream stream;
  Recording recording;
  Estimate estimate;
  Setup() {
    Chain chain(model);
    stream = simulate(chain, model.gyros, motion(chain.dof(), 0.3), p, 1.2, 200);
    recording.gyro = stream;
    recording.ball_mm = Eigen::Vector3d(0, 0, 0);
    // An estimate over a length, two offsets of the zero posture, a gain and a tilt, with a
    // covariance that correlates them.
    estimate.names = {"upper_arm", "zero_" + model.joints[1].name, "zero_" + model.joints[4].name,
                      "gyro_scale_" + model.gyros[2].name, "gyro_tilt1_" + model.gyros[0].name};
    const Eigen::Index n = static_cast<Eigen::Index>(estimate.names.size());
    Eigen::MatrixXd A = Eigen::MatrixXd::Random(n, n);
    Eigen::VectorXd sd(n);
    sd << 3.0, 0.004, 0.006, 0.01, 0.005;
    const Eigen::MatrixXd corr = (A * A.transpose() + n * Eigen::MatrixXd::Identity(n, n));
    const Eigen::VectorXd d = sd.cwiseQuotient(corr.diagonal().cwiseSqrt());
    estimate.covariance = d.asDiagonal() * corr * d.asDiagonal();
    estimate.sensor_parameters = p.pack();
  }
  /// The swing: every row of the session, integrated with sensor parameters `s`, on `chain`.
  Trajectory trajectory(const Chain& chain, const SensorParameters& s, double impact_sample) const {
    const Chain home(model);
    const PostureIntegrator integrator(home, model.gyros, "test");
    IntegrationRequest request;
    request.sensitivities = false;
    Recording r = recording;
    Swing swing;
    swing.id = "swing1";
    swing.t_s = stream.t_s;
    swing.q = integrator.integrate(stream, s, request).q;
    swing.first_sample = 0;
    swing.impact_marker = 700;
    r.swings = {swing};
    Trajectory t = reconstructTrajectory(chain, r, TrajectoryOptions{"swing1", ImpactRule::kMarker});
    t.figures = pathFiguresAt(t.club_head_mm, t.speed_mps, t.ball_mm, impact_sample, "test");
    return t;
  }
};

}  // namespace

TEST_CASE("the Jacobians at impact agree with central differences of the whole reconstruction") {
  Setup s;
  const Chain chain(s.model);
  const Trajectory tr = s.trajectory(chain, s.p, kAt);
  const double at = kAt;
  const ImpactError ie = impactError(chain, s.model, s.estimate, tr, &s.stream, 0, "test");
  REQUIRE(ie.known);
  const auto n = static_cast<Eigen::Index>(s.estimate.names.size());
  REQUIRE(ie.position_jacobian.cols() == n);
  const std::vector<std::string> pack = PostureIntegrator(chain, s.model.gyros, "t").parameterNames();
  for (Eigen::Index j = 0; j < n; ++j) {
    const std::string& name = s.estimate.names[static_cast<std::size_t>(j)];
    CAPTURE(name);
    auto moved = [&](double h) {
      Chain c = chain;
      SensorParameters q = s.p;
      if (name == "upper_arm") {
        c.setParameter(name, chain.parameters()[s.model.parameterIndex(name)] + h);
      } else {
        Eigen::VectorXd v = s.p.pack();
        v[std::find(pack.begin(), pack.end(), name) - pack.begin()] += h;
        q = SensorParameters::unpack(v, s.model.dof(), s.gyros);
      }
      return s.trajectory(c, q, at).figures;
    };
    const double h = name == "upper_arm" ? 1e-2 : 1e-5;
    const PathFigures a = moved(h), b = moved(-h);
    const Eigen::Vector3d dx = (a.impact_position_mm - b.impact_position_mm) / (2 * h);
    const double dv = (a.impact_speed_mps - b.impact_speed_mps) / (2 * h);
    MESSAGE(name << ": dx/dθ " << ie.position_jacobian.col(j).transpose() << " (differences " << dx.transpose()
                 << "), dv/dθ " << ie.speed_gradient[j] << " (" << dv << ")");
    CHECK((ie.position_jacobian.col(j) - dx).norm() <= 1e-5 * std::max(1.0, dx.norm()));
    CHECK(std::abs(ie.speed_gradient[j] - dv) <= 1e-5 * std::max(1.0, std::abs(dv)));
  }
  // Without rate noise in the stream the covariance is G C Gᵀ, and each source its own block.
  const Eigen::Matrix3d expected = ie.position_jacobian * s.estimate.covariance * ie.position_jacobian.transpose();
  CHECK((ie.position_covariance_mm2 - expected).norm() <= 1e-12 * expected.norm());
  CHECK(ie.speed_sigma_mps == test::relative(std::sqrt(ie.speed_gradient.dot(s.estimate.covariance * ie.speed_gradient)), 1e-12));
  REQUIRE(ie.sources.size() == 4);  // lengths, zero posture, gyro gains, gyro tilts
  CHECK(ie.sources[0].name == "lengths");
  CHECK(ie.sources[0].position_sigma_mm ==
        test::relative(ie.position_jacobian.col(0).norm() * std::sqrt(s.estimate.covariance(0, 0)), 1e-12));
  const Eigen::Vector3d u = (tr.figures.impact_position_mm - *tr.ball_mm).normalized();
  CHECK(ie.miss_sigma_mm == test::relative(std::sqrt(u.dot(expected * u)), 1e-9));
  double share = 0.0;
  for (const auto& src : ie.sources) share += src.share;
  CHECK(share == doctest::Approx(1.0));
}

TEST_CASE("the angle noise term matches a Monte Carlo of white rate noise through the session") {
  Setup s;
  const Chain chain(s.model);
  const double sigma = 0.002;  // rad/s per sample
  s.stream.rate_noise = Eigen::VectorXd::Constant(s.gyros, sigma);
  s.stream.zero_end = s.stream.zero_index + 100;  // the bias estimated over 100 rows
  s.recording.gyro = s.stream;
  Estimate e = s.estimate;
  e.covariance = Eigen::MatrixXd::Zero(e.covariance.rows(), e.covariance.cols());  // the noise alone
  const Trajectory tr = s.trajectory(chain, s.p, kAt);
  const double at = kAt;
  const ImpactError ie = impactError(chain, s.model, e, tr, &s.stream, 0, "test");
  REQUIRE(ie.known);
  REQUIRE(ie.sources.back().name == "angle noise");
  // Monte Carlo: white noise on every sample plus the zero window's bias estimate from the same
  // noise over its rows, integrated as the sensor would.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int trials = 400;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  const Eigen::Vector3d x0 = tr.figures.impact_position_mm;
  for (int k = 0; k < trials; ++k) {
    GyroStream noisy = s.stream;
    Eigen::MatrixXd noise(noisy.omega.rows(), noisy.omega.cols());
    for (Eigen::Index i = 0; i < noise.size(); ++i) noise.data()[i] = sigma * normal(rng);
    const Eigen::RowVectorXd bias =
        noise.middleRows(noisy.zero_index, noisy.zero_end - noisy.zero_index).colwise().mean();
    noisy.omega += noise;
    noisy.omega.rowwise() -= bias;
    Setup t = s;
    t.stream = noisy;
    const Eigen::Vector3d d = t.trajectory(chain, s.p, at).figures.impact_position_mm - x0;
    cov += d * d.transpose() / trials;
  }
  const double mc = std::sqrt(cov.trace()), predicted = ie.position_sigma_mm;
  MESSAGE("angle noise at impact: predicted " << predicted << " mm, Monte Carlo " << mc << " mm (" << trials
                                              << " trials)");
  // The Monte Carlo's own spread at 400 trials is ~3.5 % in σ; the model maps the noise through
  // the bias sensitivity (white noise at different times reaches the club head through the mount
  // model of its own time): within 10 %. Without the window's correlation with the integrated
  // noise it would read 22 % high here (1/n0 + 1/N against 1/n0 − 1/N).
  CHECK(predicted == test::relative(mc, 0.10));
}

TEST_CASE("without a valid covariance the error at the ball is unknown and says why") {
  Setup s;
  const Chain chain(s.model);
  const Trajectory tr = s.trajectory(chain, s.p, kAt);
  Estimate e = s.estimate;
  e.covariance(0, 0) = std::numeric_limits<double>::quiet_NaN();
  const ImpactError ie = impactError(chain, s.model, e, tr, &s.stream, 0, "test");
  CHECK_FALSE(ie.known);
  REQUIRE(ie.notes.size() == 1);
  CHECK(ie.notes[0] == "the estimate has no valid covariance: the error at the ball is not known");
}

TEST_CASE("across the path: the Mahalanobis distance ignores the along-path error") {
  const Eigen::Matrix3d C = Eigen::Vector3d(4.0, 9.0, 1.0).asDiagonal();
  const Eigen::Vector3d v(0, 0, 1);  // moving along z
  CHECK(acrossPathMahalanobis2(Eigen::Vector3d(2, 3, 100), C, v) == doctest::Approx(1.0 + 1.0));
  CHECK(std::isnan(acrossPathMahalanobis2(Eigen::Vector3d(1, 1, 1), C, Eigen::Vector3d::Zero())));
}
