// A gyro's integrated angle noise under its bias model (white noise, window means, bias walk).
#include "kincal/angle_noise.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace kincal {

AngleNoiseWeights angleNoiseWeights(const GyroStream& stream, long from, long to) {
  const long n = static_cast<long>(stream.t_s.size());
  if (from < 0 || from >= n || to < 0 || to >= n) throw std::out_of_range("angleNoise: row outside the stream");
  AngleNoiseWeights out;
  const long r0 = stream.zero_index;
  const long lo = std::min(from, to), hi = std::max(from, to);  // the integral's rows [lo, hi)
  const long N = hi - lo;
  if (N == 0 || r0 < 0 || r0 >= n) return out;
  const double span = std::abs(stream.t_s[hi] - stream.t_s[lo]);
  if (!(span > 0)) return out;
  const double dt = span / static_cast<double>(N);

  std::vector<BiasWindow> windows = stream.bias_windows;
  bool interpolated = stream.bias_interpolated;
  if (windows.empty()) {
    const long z1 = std::min(std::max(stream.zero_end, r0 + 1), n);
    windows.push_back({r0, z1, 0.5 * (stream.t_s[r0] + stream.t_s[z1 - 1])});
    interpolated = false;
  }
  if (!interpolated) windows.resize(1);
  const std::size_t K = windows.size();
  std::vector<double> size(K);
  for (std::size_t k = 0; k < K; ++k) {
    windows[k].first = std::clamp(windows[k].first, 0L, n);
    windows[k].last = std::clamp(windows[k].last, windows[k].first, n);
    size[k] = static_cast<double>(std::max(1L, windows[k].last - windows[k].first));
  }

  // How much of the integral each window's mean is subtracted over: W_k = Σ over [lo, hi) of h_k.
  std::vector<double> W(K, 0.0);
  std::size_t seg = 0;
  for (long j = lo; j < hi; ++j) {
    const double t = stream.t_s[j];
    if (K == 1 || t <= windows.front().centre_s) {
      W.front() += 1.0;
    } else if (t >= windows.back().centre_s) {
      W.back() += 1.0;
    } else {
      while (seg + 2 < K && windows[seg + 1].centre_s < t) ++seg;
      const double f = (t - windows[seg].centre_s) / (windows[seg + 1].centre_s - windows[seg].centre_s);
      W[seg] += 1.0 - f;
      W[seg + 1] += f;
    }
  }

  // The angle error is linear in every sample's noise n_i and every walk step ξ_l:
  //   Σ_i n_i·Δt·([i in the integral] − Σ_{k ∋ i} W_k/n_k)
  //   Σ_l ξ_l·Δt·(#{j ≥ l in the integral} − Σ_k W_k·#{i ≥ l in window k}/n_k)
  // (a step moves the bias of every later row): the variances are the sums of the squared weights.
  // Both weights come from one pass backwards over the rows, with w_i = Σ_{k ∋ i} W_k/n_k.
  long end = hi;
  for (const auto& w : windows) end = std::max(end, w.last);
  std::vector<double> in_window(static_cast<std::size_t>(end), 0.0);
  for (std::size_t k = 0; k < K; ++k) {
    for (long i = windows[k].first; i < windows[k].last; ++i) in_window[static_cast<std::size_t>(i)] += W[k] / size[k];
  }
  double noise2 = 0.0, walk2 = 0.0, later_in_windows = 0.0;
  for (long i = end - 1; i >= 0; --i) {
    const double w = in_window[static_cast<std::size_t>(i)];
    later_in_windows += w;
    const double c = (i >= lo && i < hi ? 1.0 : 0.0) - w;
    noise2 += c * c;
    if (i > 0) {
      const double a = static_cast<double>(std::max(0L, hi - std::max(i, lo))) - later_in_windows;
      walk2 += a * a;
    }
  }
  out.rows = N;
  out.dt = dt;
  out.noise2 = noise2;
  out.walk2 = walk2;
  return out;
}

AngleNoise angleVariance(const GyroStream& stream, int g, const AngleNoiseWeights& weights) {
  AngleNoise out;
  if (weights.empty()) return out;
  const double sigma = g < stream.rate_noise.size() ? stream.rate_noise[g] : 0.0;
  const double q = g < stream.bias_walk.size() ? stream.bias_walk[g] * stream.bias_walk[g] : 0.0;
  const double dt = weights.dt;
  const auto N = static_cast<double>(weights.rows);
  out.white = sigma * sigma * dt * dt * N;
  out.windows = sigma * sigma * dt * dt * (weights.noise2 - N);
  out.walk = q * dt * dt * dt * weights.walk2;
  return out;
}

AngleNoise angleVariance(const GyroStream& stream, int g, long from, long to) {
  return angleVariance(stream, g, angleNoiseWeights(stream, from, to));
}

AngleNoise angleNoise(const GyroStream& stream, int g, long row) {
  const long n = static_cast<long>(stream.t_s.size());
  if (row < 0 || row >= n || stream.zero_index < 0 || stream.zero_index >= n) {
    throw std::out_of_range("angleNoise: row outside the stream");
  }
  AngleNoise out = angleVariance(stream, g, stream.zero_index, row);
  const double span = std::abs(stream.t_s[row] - stream.t_s[stream.zero_index]);
  if (!(span > 0)) return AngleNoise{};
  const double to_bias = 1.0 / (span * span);
  out.white *= to_bias;
  out.windows *= to_bias;
  out.walk *= to_bias;
  return out;
}

Eigen::VectorXd biasWalkFromWindows(const std::vector<BiasWindow>& windows, const Eigen::MatrixXd& means,
                                    const Eigen::VectorXd& noise) {
  const auto G = means.cols();
  Eigen::VectorXd walk = Eigen::VectorXd::Zero(G);
  if (windows.size() < 3 || means.rows() != static_cast<Eigen::Index>(windows.size()) || noise.size() != G) return walk;
  for (Eigen::Index g = 0; g < G; ++g) {
    double excess = 0.0, time = 0.0;
    for (std::size_t k = 0; k + 1 < windows.size(); ++k) {
      const auto i = static_cast<Eigen::Index>(k);
      const double d = means(i + 1, g) - means(i, g);
      const double n0 = static_cast<double>(std::max(1L, windows[k].last - windows[k].first));
      const double n1 = static_cast<double>(std::max(1L, windows[k + 1].last - windows[k + 1].first));
      excess += d * d - noise[g] * noise[g] * (1.0 / n0 + 1.0 / n1);
      time += windows[k + 1].centre_s - windows[k].centre_s;
    }
    walk[g] = time > 0 && excess > 0 ? std::sqrt(excess / time) : 0.0;
  }
  return walk;
}

}  // namespace kincal
