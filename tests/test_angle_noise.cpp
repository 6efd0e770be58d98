// A gyro's integrated angle noise under its bias model (kincal/angle_noise.hpp) against Monte
// Carlo runs of the process it models: white rate noise and a bias random walk, the bias taken as
// the means of still windows and interpolated between their centres, the rate integrated from
// the zero row. And the bias walk measured from window means against the walk that made them.
#include <doctest/doctest.h>

#include <cmath>
#include <random>
#include <utility>
#include <vector>

#include "kincal/angle_noise.hpp"

using namespace kincal;

namespace {

/// doctest's Approx is relative to max(1, |value|) unless its scale is 0: these figures are ≪ 1.
doctest::Approx relative(double value, double epsilon) { return doctest::Approx(value).epsilon(epsilon).scale(0.0); }

constexpr double kDt = 0.01;  // 100 Hz
constexpr long kRows = 3000;  // 30 s

/// A stream of kRows rows whose zero window is rows [0, 200) and whose bias came from it and three
/// more still windows (interpolated).
GyroStream stream(double sigma, double walk) {
  GyroStream s;
  s.t_s.resize(kRows);
  for (long i = 0; i < kRows; ++i) s.t_s[i] = 5.0 + static_cast<double>(i) * kDt;
  s.omega = Eigen::MatrixXd::Zero(kRows, 1);
  s.zero_index = 0;
  s.zero_end = 200;
  for (const auto& [a, b] : std::vector<std::pair<long, long>>{{0, 200}, {800, 900}, {1500, 1650}, {2200, 2300}}) {
    s.bias_windows.push_back({a, b, 0.5 * (s.t_s[a] + s.t_s[b - 1])});
  }
  s.bias_interpolated = true;
  s.rate_noise = Eigen::VectorXd::Constant(1, sigma);
  s.bias_walk = Eigen::VectorXd::Constant(1, walk);
  return s;
}

/// The variance (rad²) of the angle integrated over rows [from, to) of each span, over `trials`
/// runs of white noise σ and a bias walk, the bias subtracted as the sensor does.
std::vector<double> monteCarlo(const GyroStream& s, const std::vector<std::pair<long, long>>& spans, int trials) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double sigma = s.rate_noise[0], walk = s.bias_walk[0];
  std::vector<double> var(spans.size(), 0.0);
  Eigen::VectorXd rate(kRows), b_hat(kRows);
  for (int k = 0; k < trials; ++k) {
    double bias = 0.0;
    for (long i = 0; i < kRows; ++i) {
      bias += walk * std::sqrt(kDt) * normal(rng);
      rate[i] = bias + sigma * normal(rng);
    }
    std::vector<double> means;
    for (const auto& w : s.bias_windows) means.push_back(rate.segment(w.first, w.last - w.first).mean());
    std::size_t seg = 0;
    const auto& W = s.bias_windows;
    for (long i = 0; i < kRows; ++i) {
      const double t = s.t_s[i];
      if (t <= W.front().centre_s) {
        b_hat[i] = means.front();
      } else if (t >= W.back().centre_s) {
        b_hat[i] = means.back();
      } else {
        while (W[seg + 1].centre_s < t) ++seg;
        const double f = (t - W[seg].centre_s) / (W[seg + 1].centre_s - W[seg].centre_s);
        b_hat[i] = (1 - f) * means[seg] + f * means[seg + 1];
      }
    }
    for (std::size_t r = 0; r < spans.size(); ++r) {
      const auto [from, to] = spans[r];
      const double angle = (rate.segment(from, to - from) - b_hat.segment(from, to - from)).sum() * kDt;
      var[r] += angle * angle / trials;
    }
  }
  return var;
}

/// The same from the zero row to each of `rows`.
std::vector<double> monteCarlo(const GyroStream& s, const std::vector<long>& rows, int trials) {
  std::vector<std::pair<long, long>> spans;
  for (long r : rows) spans.emplace_back(0, r);
  return monteCarlo(s, spans, trials);
}

}  // namespace

TEST_CASE("white noise, the window means and the bias walk each match a Monte Carlo of the integrated angle") {
  const std::vector<long> rows = {1200, 1900, 2700};  // inside two segments, and beyond the last centre
  const int trials = 4000;                            // the variance's own spread: sqrt(2/4000) = 2.2 %
  struct Case {
    const char* name;
    double sigma, walk;
  };
  for (const Case c : {Case{"white noise alone", 0.003, 0.0}, Case{"bias walk alone", 0.0, 0.002},
                       Case{"both", 0.003, 0.002}}) {
    CAPTURE(c.name);
    const GyroStream s = stream(c.sigma, c.walk);
    const std::vector<double> mc = monteCarlo(s, rows, trials);
    for (std::size_t r = 0; r < rows.size(); ++r) {
      CAPTURE(rows[r]);
      const AngleNoise an = angleNoise(s, 0, rows[r]);
      const double span = s.t_s[rows[r]] - s.t_s[0];
      const double predicted = an.total() * span * span;
      MESSAGE(c.name << ", row " << rows[r] << ": predicted " << std::sqrt(predicted) << " rad (white "
                     << std::sqrt(an.white) * span << ", windows " << an.windows * span * span << " rad², walk "
                     << std::sqrt(an.walk) * span << "), Monte Carlo " << std::sqrt(mc[r]) << " rad");
      CHECK(predicted == relative(mc[r], 0.08));
      if (c.walk == 0.0) CHECK(an.walk == 0.0);
      if (c.sigma == 0.0) CHECK(an.white + an.windows == 0.0);
    }
  }
}

TEST_CASE("the angle gathered between two rows: its variance against a Monte Carlo, and angleNoise as its special case") {
  // Inside one segment, across a window, and from a window's end to beyond the last centre: the
  // increments a touch's σ takes from the previous touch.
  const std::vector<std::pair<long, long>> spans = {{1000, 1400}, {600, 1200}, {2300, 2900}};
  const GyroStream s = stream(0.003, 0.002);
  const std::vector<double> mc = monteCarlo(s, spans, 4000);
  for (std::size_t r = 0; r < spans.size(); ++r) {
    CAPTURE(spans[r].first);
    const AngleNoise an = angleVariance(s, 0, spans[r].first, spans[r].second);
    MESSAGE("rows " << spans[r].first << "-" << spans[r].second << ": predicted " << std::sqrt(an.total())
                    << " rad (walk " << std::sqrt(an.walk) << "), Monte Carlo " << std::sqrt(mc[r]) << " rad");
    CHECK(an.total() == relative(mc[r], 0.08));
    // Either order: the same integral.
    CHECK(angleVariance(s, 0, spans[r].second, spans[r].first).total() == relative(an.total(), 1e-12));
  }
  const double span = s.t_s[1900] - s.t_s[0];
  CHECK(angleNoise(s, 0, 1900).walk == relative(angleVariance(s, 0, 0, 1900).walk / (span * span), 1e-12));
  CHECK(angleVariance(s, 0, 700, 700).total() == 0.0);
  CHECK_THROWS_AS(angleVariance(s, 0, 0, kRows), std::out_of_range);
}

TEST_CASE("the rows' weights, computed once, give every gyro the variances of its own call") {
  // Two gyros of different noise and walk on the same rows and windows: one pass over the rows
  // (angleNoiseWeights) serves both, with the bits of angleVariance per gyro.
  GyroStream s = stream(0.003, 0.002);
  s.rate_noise = Eigen::Vector2d(0.003, 0.011);
  s.bias_walk = Eigen::Vector2d(0.002, 0.0005);
  for (const auto& [from, to] : std::vector<std::pair<long, long>>{{1000, 1400}, {2900, 600}, {0, 2999}}) {
    const AngleNoiseWeights w = angleNoiseWeights(s, from, to);
    CHECK_FALSE(w.empty());
    CHECK(w.rows == std::labs(to - from));
    for (int g = 0; g < 2; ++g) {
      const AngleNoise once = angleVariance(s, g, w), own = angleVariance(s, g, from, to);
      CHECK(once.white == own.white);
      CHECK(once.windows == own.windows);
      CHECK(once.walk == own.walk);
    }
    // The walk part scales with the walk's square, the rest with the noise's.
    CHECK(angleVariance(s, 1, w).walk == relative(angleVariance(s, 0, w).walk * 0.0625, 1e-12));
    CHECK(angleVariance(s, 1, w).white == relative(angleVariance(s, 0, w).white * (0.011 * 0.011) / (0.003 * 0.003), 1e-12));
  }
  CHECK(angleNoiseWeights(s, 700, 700).empty());
  CHECK(angleVariance(s, 1, angleNoiseWeights(s, 700, 700)).total() == 0.0);
  CHECK_THROWS_AS(angleNoiseWeights(s, -1, 10), std::out_of_range);
}

TEST_CASE("the zero window alone: the closed form sigma^2 (1/N - 2k/(n0 N) + 1/n0)") {
  GyroStream s = stream(0.003, 0.0);
  s.bias_windows.clear();  // the sensor does not say: the zero window [0, 200) is assumed
  s.bias_interpolated = false;
  for (const long row : {150L, 1900L}) {
    const double N = static_cast<double>(row), n0 = 200, k = std::min(N, n0);  // rows of the window inside the integral
    const double expected = 0.003 * 0.003 * (1 / N - 2 * k / (n0 * N) + 1 / n0);
    CHECK(angleNoise(s, 0, row).total() == relative(expected, 1e-12));
  }
  // A constant bias from the first window even when more windows are listed, without interpolation.
  GyroStream listed = stream(0.003, 0.0);
  listed.bias_interpolated = false;
  CHECK(angleNoise(listed, 0, 1900).total() == relative(angleNoise(s, 0, 1900).total(), 1e-12));
  CHECK_THROWS_AS(angleNoise(s, 0, kRows), std::out_of_range);
}

TEST_CASE("the bias walk measured from window means comes back to the walk that made them") {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  const double walk = 0.002, sigma = 0.05;  // rad/s/√s; rad/s per sample over windows of 1000 rows
  std::vector<BiasWindow> windows;
  for (int k = 0; k < 16; ++k) windows.push_back({k * 6000L, k * 6000L + 1000, 0.5 + 6.0 * k});
  double sum = 0.0;
  const int trials = 400;
  for (int t = 0; t < trials; ++t) {
    Eigen::MatrixXd means(16, 1);
    double bias = 0.0;
    for (int k = 0; k < 16; ++k) {
      if (k > 0) bias += walk * std::sqrt(6.0) * normal(rng);
      means(k, 0) = bias + sigma / std::sqrt(1000.0) * normal(rng);
    }
    const Eigen::VectorXd w = biasWalkFromWindows(windows, means, Eigen::VectorXd::Constant(1, sigma));
    sum += w[0] * w[0] / trials;
  }
  MESSAGE("walk " << walk << " rad/s/sqrt(s): measured sqrt(mean q) " << std::sqrt(sum));
  // The window means' own noise (σ/√1000 = 0.0016 rad/s against a walk step of 0.0049 rad/s)
  // taken off; left in, the estimate would read 10 % high.
  CHECK(std::sqrt(sum) == relative(walk, 0.04));
  const Eigen::MatrixXd two = Eigen::MatrixXd::Ones(2, 1);
  CHECK(biasWalkFromWindows({windows[0], windows[1]}, two, Eigen::VectorXd::Constant(1, sigma))[0] == 0.0);
}
