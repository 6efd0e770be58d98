/// @file
/// How far a gyro's integrated angle strays because of its rate noise, under the bias model the
/// sensor used: what the error at the ball adds for the swing's own angles.
///
/// A gyro's bias-corrected rate is ω − b̂(t) with b̂ the means of the still windows (linear between
/// their centres, constant outside; or the zero window's mean throughout). Integrated from the zero
/// row to row r, three independent parts err:
/// - the white noise of every sample (σ per sample): σ²·Δt²·N over the N rows;
/// - the noise of each window's mean (σ²/n_k over its n_k rows), weighted by how much of the
///   integral its interpolation weight h_k covers (W_k = Σ_rows h_k·Δt), less its correlation with
///   the white noise of its own m_k rows inside the integral: σ²·Σ_k (W_k² − 2·W_k·m_k·Δt)/n_k;
/// - the bias walk (q = walk², rad²/s³) between the window centres: a Brownian bridge on each
///   segment [c_k, c_k+1] whose integral over [u, v] (times from the segment's start) has the
///   variance q·(u·L² + L³/3 − (v² − u²)²/(4T)), L = v − u, T the segment's length; beyond the
///   first and the last centre the walk is not pinned: q·(a·L² + L³/3) for a stretch of length L
///   starting a from the centre.
/// The result is given as the variance of the constant bias that moves the angle as much (the
/// angle's variance over the integral's span squared), so that the integrator's bias
/// sensitivities dq/db carry it to the joint angles.
#pragma once

#include <Eigen/Core>

#include "kincal/recording.hpp"

namespace kincal {

/// The parts of one gyro's angle-noise variance at one row, each as the variance of the constant
/// bias (rad²/s²) that errs as much.
struct AngleNoise {
  double white = 0.0;   ///< the samples' own white noise
  double windows = 0.0; ///< the noise of the window means the bias was taken from (with its correlation to the white noise)
  double walk = 0.0;    ///< the bias walk between (and beyond) the window centres
  double total() const { return white + windows + walk; }
};

/// The angle noise of gyro `g` of `stream` integrated from its zero row to `row` (either side).
/// Uses stream.rate_noise[g] (0 when absent), stream.bias_windows (the zero window when empty) and
/// stream.bias_walk[g] (0 when absent). Throws std::out_of_range for a row outside the stream.
AngleNoise angleNoise(const GyroStream& stream, int g, long row);

/// The same parts for the angle gyro `g` gathers between rows `from` and `to` (either order), as
/// variances of that angle increment itself (rad², not bias-equivalent): the integral over the
/// rows between them under the same bias model. angleNoise(s, g, r) is angleVariance(s, g,
/// s.zero_index, r) over the span's duration squared.
AngleNoise angleVariance(const GyroStream& stream, int g, long from, long to);

/// What angleVariance computes from the rows and the bias windows alone, the same for every gyro
/// of the stream (one pass over the rows): the gyros' variances between `from` and `to` follow
/// from it by angleVariance(stream, g, weights), with the same bits as angleVariance(stream, g,
/// from, to). Throws std::out_of_range for a row outside the stream.
struct AngleNoiseWeights {
  long rows = 0;         ///< N, the rows of the integral (0: no rows between, or no time)
  double dt = 0.0;       ///< its mean sample spacing (s)
  double noise2 = 0.0;   ///< Σ of the squared white-noise weights over the rows
  double walk2 = 0.0;    ///< Σ of the squared walk-step weights
  bool empty() const { return rows == 0; }  ///< every part 0
};
AngleNoiseWeights angleNoiseWeights(const GyroStream& stream, long from, long to);
AngleNoise angleVariance(const GyroStream& stream, int g, const AngleNoiseWeights& weights);

/// The bias walk of each gyro (rad/s/√s) from the means of its still windows: the spread of
/// consecutive means beyond their own noise, q = max(0, Σ (d_k² − σ²/n_k − σ²/n_k+1)) / Σ Δc_k,
/// walk = √q. `means` holds one row per window (rad/s) and `noise` each gyro's σ per sample;
/// 0 for fewer than three windows.
Eigen::VectorXd biasWalkFromWindows(const std::vector<BiasWindow>& windows, const Eigen::MatrixXd& means,
                                    const Eigen::VectorXd& noise);

}  // namespace kincal
