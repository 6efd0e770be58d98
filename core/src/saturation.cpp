#include "kincal/saturation.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

namespace {

constexpr double kPi = 3.14159265358979323846;

bool gyroSaturated(const GyroStream& s, long row, int gyro) {
  const auto r = static_cast<std::size_t>(row);
  const auto ng = static_cast<std::size_t>(s.omega.cols());
  if (!s.saturated_by_gyro.empty()) return s.saturated_by_gyro[r * ng + static_cast<std::size_t>(gyro)] != 0;
  return r < s.saturated.size() && s.saturated[r] != 0;
}

bool anySaturated(const GyroStream& s, long first, long last) {
  for (long i = std::max(0L, first); i < last && i < static_cast<long>(s.saturated.size()); ++i) {
    if (s.saturated[static_cast<std::size_t>(i)]) return true;
  }
  return false;
}

/// The excess over the clipped rate at row i of a stretch, for amplitude A, in `shape`: the
/// repaired rate less the clipped one, never below zero (the true rate is beyond the limit).
double excess(const GyroStream& s, const SaturatedStretch& st, double A, RepairShape shape, long i) {
  const Eigen::VectorXd& t = s.t_s;
  const int g = st.gyro;
  const long a = st.first - 1, b = st.last;  // the unsaturated neighbours
  const double T = t[b] - t[a];
  const double u = (t[i] - t[a]) / T;
  const double wa = s.omega(a, g), wb = s.omega(b, g);
  // The slopes at the neighbours, one-sided over the samples outside each edge, in rate per unit
  // of u: kHermite second order over three (uniform steps assumed there) where the third is
  // unsaturated, else first order over two; kSine first order.
  const long n = static_cast<long>(t.size());
  const double ha = t[a] - t[a - 1], hb = t[b + 1] - t[b];
  const bool second = shape != RepairShape::kSine;
  // Where the sample outside a neighbour is itself clipped (a stretch of the other side one sample
  // away), the first-order slope over it is a lower bound of the slope's magnitude.
  const bool a3 = second && a - 2 >= 0 && !gyroSaturated(s, a - 1, g) && !gyroSaturated(s, a - 2, g);
  const bool b3 = second && b + 2 < n && !gyroSaturated(s, b + 1, g) && !gyroSaturated(s, b + 2, g);
  const double da = (a3 ? (3 * wa - 4 * s.omega(a - 1, g) + s.omega(a - 2, g)) / (2 * ha) : (wa - s.omega(a - 1, g)) / ha) * T;
  const double db = (b3 ? (-3 * wb + 4 * s.omega(b + 1, g) - s.omega(b + 2, g)) / (2 * hb) : (s.omega(b + 1, g) - wb) / hb) * T;
  const double u2 = u * u, u3 = u2 * u;
  double bump = 16.0 * u2 * (1 - u) * (1 - u);
  if (shape == RepairShape::kSine) bump = std::sin(kPi * u);
  if (shape == RepairShape::kEarly) bump = 6.75 * u * (1 - u) * (1 - u);
  if (shape == RepairShape::kLate) bump = 6.75 * u2 * (1 - u);
  const double v = (2 * u3 - 3 * u2 + 1) * wa + (u3 - 2 * u2 + u) * da + (-2 * u3 + 3 * u2) * wb + (u3 - u2) * db +
                   st.sign * A * bump;
  return std::max(0.0, st.sign * (v - s.omega(i, g)));
}

void applyExcess(GyroStream& out, const GyroStream& in, const std::vector<SaturatedStretch>& stretches,
                 const Eigen::VectorXd& amplitudes, RepairShape shape, long offset) {
  for (std::size_t k = 0; k < stretches.size(); ++k) {
    const SaturatedStretch& st = stretches[k];
    for (long i = st.first; i < st.last; ++i) {
      out.omega(i - offset, st.gyro) = in.omega(i, st.gyro) + st.sign * excess(in, st, amplitudes[static_cast<Eigen::Index>(k)], shape, i);
    }
  }
}

/// Rows [first, last) of `s` as a stream of their own whose zero row is its first.
GyroStream substream(const GyroStream& s, long first, long last) {
  GyroStream out;
  const long n = last - first;
  out.t_s = s.t_s.segment(first, n);
  out.omega = s.omega.middleRows(first, n);
  out.zero_index = 0;
  out.zero_end = 1;
  out.saturated.assign(s.saturated.begin() + first, s.saturated.begin() + last);
  out.rate_noise = s.rate_noise;
  out.limit = s.limit;
  return out;
}

}  // namespace

std::vector<std::pair<long, long>> returnsClearOfSaturation(const GyroStream& stream) {
  std::vector<std::pair<long, long>> out;
  for (const auto& w : stream.zero_returns) {
    const bool after = w.first >= stream.zero_index;
    if (!(after ? anySaturated(stream, stream.zero_index, w.second) : anySaturated(stream, w.first, stream.zero_index))) {
      out.push_back(w);
    }
  }
  return out;
}

GyroStream repairedStream(const GyroStream& stream, const std::vector<SaturatedStretch>& stretches,
                          const Eigen::VectorXd& amplitudes, RepairShape shape) {
  GyroStream out = stream;
  applyExcess(out, stream, stretches, amplitudes, shape, 0);
  return out;
}

Eigen::VectorXd repairAmplitudes(const SaturationRepair& repair, RepairShape shape) {
  Eigen::VectorXd a(static_cast<Eigen::Index>(repair.stretches.size()));
  for (std::size_t k = 0; k < repair.stretches.size(); ++k) {
    const SaturatedStretch& st = repair.stretches[k];
    double v = st.amplitude_rad_s;
    if (shape == RepairShape::kSine) v = st.sine_amplitude_rad_s;
    if (shape == RepairShape::kEarly) v = st.early_amplitude_rad_s;
    if (shape == RepairShape::kLate) v = st.late_amplitude_rad_s;
    a[static_cast<Eigen::Index>(k)] = v;
  }
  return a;
}

SaturationRepair repairSaturation(const Chain& home, const std::vector<GyroMount>& mounts, const GyroStream& stream,
                                  const SensorParameters& p, long first_row, long last_row,
                                  const std::vector<std::pair<long, long>>& zero_returns, double return_sigma_rad,
                                  const std::string& where) {
  SaturationRepair out;
  const long n = static_cast<long>(stream.t_s.size());
  const int ng = static_cast<int>(stream.omega.cols());
  const int dof = home.dof();
  if (stream.omega.rows() != n || static_cast<long>(stream.saturated.size()) != n ||
      (!stream.saturated_by_gyro.empty() && static_cast<long>(stream.saturated_by_gyro.size()) != n * ng)) {
    throw InputError(where + ": the gyro stream's rates, times and saturation flags differ in length");
  }
  if (!(return_sigma_rad > 0)) throw InputError(where + format(": expected a return repeatability > 0 rad, got %g", return_sigma_rad));
  first_row = std::max(0L, first_row);
  last_row = std::min(n, last_row);
  out.return_sigma_rad = return_sigma_rad;

  // The stretches, gyro by gyro, split where the side of the limit changes.
  for (int g = 0; g < ng; ++g) {
    long i = first_row;
    while (i < last_row) {
      if (!gyroSaturated(stream, i, g)) {
        ++i;
        continue;
      }
      SaturatedStretch st;
      st.gyro = g;
      st.first = i;
      st.sign = stream.omega(i, g) >= 0 ? 1.0 : -1.0;
      while (i < n && gyroSaturated(stream, i, g) && (stream.omega(i, g) >= 0 ? 1.0 : -1.0) == st.sign) ++i;
      st.last = i;
      out.stretches.push_back(st);
    }
  }
  out.needed = !out.stretches.empty();
  if (!out.needed) return out;
  long lo = n, hi = 0;
  for (const auto& st : out.stretches) {
    lo = std::min(lo, st.first);
    hi = std::max(hi, st.last);
    if (st.first < 2 || st.last + 1 >= n) {
      out.reason = "a saturated stretch reaches the recording's first or last samples";
      return out;
    }
    // Each stretch needs an unsaturated neighbour on both sides (its value is the curve's end); a
    // stretch of the other side one sample beyond it still gives a slope (see excess()).
    if (gyroSaturated(stream, st.first - 1, st.gyro) || gyroSaturated(stream, st.last, st.gyro)) {
      out.reason = "a gyro's rate jumps from one limit to the other between two samples (no unsaturated sample "
                   "between its stretches)";
      return out;
    }
  }
  if (lo <= stream.zero_index) {
    out.reason = "the gyros saturate before the zero window ends";
    return out;
  }
  for (const auto& w : zero_returns) {
    if (w.first >= hi && w.second > w.first) {
      out.return_rows = w;
      break;
    }
  }
  if (out.return_rows.first < 0) {
    out.reason = "no return to the zero posture after the saturated samples (session.json zero_returns; the "
                 "protocol's return after the swing) to tell how far the gyros turned";
    return out;
  }
  if (anySaturated(stream, hi, out.return_rows.second)) {
    out.reason = "the gyros saturate again after the swing, before the return to the zero posture";
    return out;
  }

  // The angles up to the first stretch, and the posture at the return with the clipped rates.
  const PostureIntegrator integrator(home, mounts, where);
  IntegrationRequest full;
  full.sensitivities = false;
  full.windows.push_back(out.return_rows);
  const IntegrationResult base =
      integrator.integrate(stream, p, full, IntegrationScope{.condition = false});
  out.return_residual_before_rad = base.window_q[0] - p.zero_posture_rad;

  const long r0 = lo - 1;
  const GyroStream sub0 = substream(stream, r0, out.return_rows.second);
  SensorParameters ps = p;
  ps.zero_posture_rad = base.q.row(r0).transpose();
  IntegrationRequest request;
  request.sensitivities = false;
  request.windows.emplace_back(out.return_rows.first - r0, out.return_rows.second - r0);

  const auto K = static_cast<Eigen::Index>(out.stretches.size());
  // The prior on each amplitude: half its gyro's limit (1 rad/s without one), around the Hermite
  // curve the neighbours predict; it decides only what the return cannot.
  Eigen::VectorXd prior_sigma(K);
  for (Eigen::Index k = 0; k < K; ++k) {
    const int g = out.stretches[static_cast<std::size_t>(k)].gyro;
    prior_sigma[k] = stream.limit.size() > g && stream.limit[g] > 0 ? 0.5 * stream.limit[g] : 1.0;
  }
  GyroStream work = sub0;
  auto residual = [&](const Eigen::VectorXd& A, RepairShape shape) {
    applyExcess(work, stream, out.stretches, A, shape, r0);
    const IntegrationResult res =
        integrator.integrate(work, ps, request, IntegrationScope{.condition = false});
    Eigen::VectorXd r(dof + K);
    r.head(dof) = (res.window_q[0] - p.zero_posture_rad) / return_sigma_rad;
    r.tail(K) = A.cwiseQuotient(prior_sigma);
    return r;
  };
  // `cov`: the amplitudes' covariance, wanted for the default shape only (the alternatives give
  // figures, not their spread).
  auto fit = [&](RepairShape shape, Eigen::VectorXd& A, Eigen::MatrixXd* cov, int& iterations) {
    A = Eigen::VectorXd::Zero(K);
    Eigen::VectorXd r = residual(A, shape);
    double cost = r.squaredNorm(), lambda = 1e-3;
    Eigen::MatrixXd J(dof + K, K);
    auto jacobian = [&] {
      for (Eigen::Index k = 0; k < K; ++k) {
        const double h = 1e-3 * std::max(1.0, std::abs(A[k]));
        Eigen::VectorXd ap = A, am = A;
        ap[k] += h;
        am[k] -= h;
        J.col(k) = (residual(ap, shape) - residual(am, shape)) / (2 * h);
      }
    };
    bool settled = false;
    for (iterations = 1; iterations <= 40 && !settled; ++iterations) {
      jacobian();
      const Eigen::MatrixXd H = J.transpose() * J;
      const Eigen::VectorXd gvec = J.transpose() * r;
      for (int tries = 0; tries < 12; ++tries) {
        Eigen::MatrixXd Hd = H;
        Hd.diagonal() += lambda * H.diagonal().cwiseMax(1e-12);
        const Eigen::VectorXd step = -Hd.ldlt().solve(gvec);
        const Eigen::VectorXd trial = A + step;
        const Eigen::VectorXd rt = residual(trial, shape);
        const double ct = rt.squaredNorm();
        if (std::isfinite(ct) && ct <= cost) {
          settled = step.norm() <= 1e-7 * (1.0 + A.norm()) || cost - ct <= 1e-4 * (1.0 + cost);
          A = trial;
          r = rt;
          cost = ct;
          lambda = std::max(1e-9, lambda / 10);
          break;
        }
        lambda *= 10;
        if (tries == 11) settled = true;  // no step lowers the cost: a minimum to the solver's precision
      }
    }
    if (cov) {
      jacobian();
      *cov = (J.transpose() * J).ldlt().solve(Eigen::MatrixXd::Identity(K, K));
    }
    // Settled, or still creeping along what only the weak prior decides with the return matched.
    const double data = r.head(dof).squaredNorm();
    return settled || data <= 1.0 + 5.0 * std::sqrt(2.0 * dof);
  };

  Eigen::VectorXd A, A_sine, A_early, A_late;
  Eigen::MatrixXd cov;
  int it_alternative = 0;
  const bool ok = fit(RepairShape::kHermite, A, &cov, out.iterations);
  const bool ok_sine = fit(RepairShape::kSine, A_sine, nullptr, it_alternative);
  const bool ok_early = fit(RepairShape::kEarly, A_early, nullptr, it_alternative);
  const bool ok_late = fit(RepairShape::kLate, A_late, nullptr, it_alternative);
  if (!ok || !ok_sine || !ok_early || !ok_late || !A.allFinite() || !A_sine.allFinite() || !A_early.allFinite() ||
      !A_late.allFinite()) {
    out.reason = "the amplitudes that return the body to the zero posture did not settle";
    return out;
  }
  const Eigen::VectorXd r = residual(A, RepairShape::kHermite);
  out.return_residual_rad = r.head(dof) * return_sigma_rad;
  out.chi2 = r.head(dof).squaredNorm();
  int moving = 0;
  for (int j = 0; j < dof; ++j) moving += home.isFrozen(j) ? 0 : 1;
  out.chi2_dof = std::max(0, moving - static_cast<int>(K));
  out.amplitude_covariance = cov;
  for (Eigen::Index k = 0; k < K; ++k) {
    SaturatedStretch& st = out.stretches[static_cast<std::size_t>(k)];
    st.amplitude_rad_s = A[k];
    st.sine_amplitude_rad_s = A_sine[k];
    st.early_amplitude_rad_s = A_early[k];
    st.late_amplitude_rad_s = A_late[k];
    st.sigma_rad_s = std::sqrt(std::max(0.0, cov(k, k)));
    double peak = 0.0;
    for (long i = st.first; i < st.last; ++i) {
      peak = std::max(peak, std::abs(stream.omega(i, st.gyro) + st.sign * excess(stream, st, A[k], RepairShape::kHermite, i)));
    }
    st.peak_rad_s = peak;
  }
  out.repaired = true;
  return out;
}

}  // namespace kincal
