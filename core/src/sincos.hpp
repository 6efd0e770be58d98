// kincal's own sine and cosine: forward kinematics and the mount model share it, so that their
// rotations have the same bits. Internal header (core/src only; not installed).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

namespace kincal::detail {

// ---- sine and cosine -------------------------------------------------------------------------
// One sincos per joint is most of forward kinematics, and glibc's is an out-of-line call that
// branches on the argument's size. Joint angles are small (a few turns at most), so a short
// Cody–Waite reduction (pi/2 in three parts, the reduced argument kept as a double-double) and
// fdlibm's minimax kernels (__kernel_sin / __kernel_cos with the tail, < 1 ulp on [-pi/4, pi/4])
// give ≤ 2 ulp (measured: within 1 ulp of glibc over 10^7 arguments in [-20, 20], equal in 94 %),
// branch-free, inlinable and vectorisable across samples with plain SSE2 (no FMA: the results are
// the same on every x86-64). Arguments beyond kSinCosLimit, and NaN and inf, go to glibc.

constexpr double kTwoOverPi = 0x1.45f306dc9c883p-1;
constexpr double kPio2Hi = 0x1.921fb544p+0;            // pi/2, first 33 bits (fdlibm pio2_1)
constexpr double kPio2Mid = 0x1.0b4611a6p-34;          // next 33 bits (fdlibm pio2_2)
constexpr double kPio2Lo = 0x1.3198a2e037073p-69;      // the rest (fdlibm pio2_2t)
constexpr double kRoundMagic = 0x1.8p52;               // x + 1.5·2^52 − 1.5·2^52 rounds to nearest
// n·kPio2Hi and n·kPio2Mid are exact and x − n·kPio2Hi is exact (Sterbenz) for |n| < 2^20.
constexpr double kSinCosLimit = 1.0e5;

constexpr double kS1 = -1.66666666666666324348e-01, kS2 = 8.33333333332248946124e-03,
                 kS3 = -1.98412698298579493134e-04, kS4 = 2.75573137070700676789e-06,
                 kS5 = -2.50507602534068634195e-08, kS6 = 1.58969099521155010221e-10;
constexpr double kC1 = 4.16666666666666019037e-02, kC2 = -1.38888888888741095749e-03,
                 kC3 = 2.48015872894767294178e-05, kC4 = -2.75573143513906633035e-07,
                 kC5 = 2.08757232129817482790e-09, kC6 = -1.13596475577881948265e-11;

inline std::uint64_t bitsOf(double v) {
  std::uint64_t u;
  std::memcpy(&u, &v, sizeof u);
  return u;
}
inline double fromBits(std::uint64_t u) {
  double v;
  std::memcpy(&v, &u, sizeof v);
  return v;
}

/// sin and cos of x for |x| < kSinCosLimit (≤ 2 ulp); branch-free.
inline void sinCosReduced(double x, double& s_out, double& c_out) {
  const double shifted = x * kTwoOverPi + kRoundMagic;
  const std::uint64_t quadrant = bitsOf(shifted);  // low bits: n mod 2^k (two's complement)
  const double n = shifted - kRoundMagic;
  // r = x − n·pi/2 as r + r_tail (double-double): t − n·kPio2Mid is exact, its rounding and
  // n·kPio2Lo go to the tail (fdlibm's medium-argument path).
  const double t = x - n * kPio2Hi;
  const double w_mid = n * kPio2Mid;
  const double r = t - (w_mid + n * kPio2Lo);
  const double r_tail = ((t - r) - w_mid) - n * kPio2Lo;
  // fdlibm's kernels with the tail: __kernel_sin(r, r_tail, 1) and __kernel_cos(r, r_tail).
  const double z = r * r;
  const double v = z * r;
  const double sr = kS2 + z * (kS3 + z * (kS4 + z * (kS5 + z * kS6)));
  const double sin_r = r - ((z * (0.5 * r_tail - v * sr) - r_tail) - v * kS1);
  const double cr = z * (kC1 + z * (kC2 + z * (kC3 + z * (kC4 + z * (kC5 + z * kC6)))));
  const double hz = 0.5 * z;
  const double w = 1.0 - hz;
  const double cos_r = w + (((1.0 - w) - hz) + (z * cr - r * r_tail));
  // Quadrant n: sin x = (sin r, cos r, −sin r, −cos r)[n & 3], cos x = (cos r, −sin r, −cos r, sin r).
  const std::uint64_t swap = 0 - (quadrant & 1u);  // all ones for odd n
  const std::uint64_t sin_sign = (quadrant & 2u) << 62;
  const std::uint64_t cos_sign = ((quadrant + 1u) & 2u) << 62;
  const std::uint64_t bs = bitsOf(sin_r), bc = bitsOf(cos_r);
  s_out = fromBits(((bs & ~swap) | (bc & swap)) ^ sin_sign);
  c_out = fromBits(((bc & ~swap) | (bs & swap)) ^ cos_sign);
}

/// sin and cos of any x: the reduced path, glibc beyond its range.
inline void sinCos(double x, double& s, double& c) {
  if (std::abs(x) < kSinCosLimit) [[likely]] {
    sinCosReduced(x, s, c);
  } else {
    ::sincos(x, &s, &c);
  }
}

}  // namespace kincal::detail
