// The link rotations of the mount-model solve at a posture (forwardKinematics' operations, so the
// same bits), the posture actually used, and M for the QR from them. Internal header of
// core/src/mount/solver.cpp.
#pragma once

#include <cmath>
#include <cstddef>
#include <vector>

#include "dh_step.hpp"
#include "kincal/model.hpp"
#include "sincos.hpp"

namespace kincal::mount {

// forwardKinematics' own sine and cosine (core/src/sincos.hpp): the rotations below have the same
// bits as its frames.
using detail::sinCosReduced;
using detail::kSinCosLimit;

/// The rotations of frames 0..max_link at posture q: forwardKinematics' operations without the
/// frame origins, so the same bits. K > 0: max_link = K and no frozen joint (loops of fixed length).
template <int K, class W>
void rotations(const double* q, W& w) {
  const int links = K > 0 ? K : w.max_link;
  // Per joint: the angle's change from home, the angle, its sine and cosine (on the stack for a
  // fixed K, so nothing aliases and the loops unroll).
  constexpr int kLocal = K > 0 ? K : 1;
  double delta_local[kLocal], theta_local[kLocal], sn_local[kLocal], cs_local[kLocal];
  double* const delta = K > 0 ? delta_local : w.delta.data();
  double* const theta = K > 0 ? theta_local : w.theta.data();
  double* const sn = K > 0 ? sn_local : w.sn.data();
  double* const cs = K > 0 ? cs_local : w.cs.data();
  const double* offset = w.offset.data();
  const double* scale = w.scale.data();
  const double* home = w.home.data();
  if (K > 0 || w.frozen_joints.empty()) {
    for (int k = 0; k < links; ++k) {
      delta[k] = offset[k] + scale[k] * q[k];
      theta[k] = home[k] + delta[k];
    }
  } else {
    for (int k = 0; k < links; ++k) {
      const double qk = w.frozen[static_cast<std::size_t>(k)] ? w.frozen_q[static_cast<std::size_t>(k)] : q[k];
      delta[k] = offset[k] + scale[k] * qk;
      theta[k] = home[k] + delta[k];
    }
  }
  // Every joint's sine and cosine at once (independent: they vectorise and overlap), then the
  // home angle's exact values where the joint is at home, glibc for huge or non-finite angles.
  for (int k = 0; k < links; ++k) sinCosReduced(theta[k], sn[k], cs[k]);
  for (int k = 0; k < links; ++k) {
    if (delta[k] == 0.0) {
      sn[k] = w.sin_home[static_cast<std::size_t>(k)], cs[k] = w.cos_home[static_cast<std::size_t>(k)];
    } else if (!(std::abs(theta[k]) < kSinCosLimit)) [[unlikely]] {
      ::sincos(theta[k], &sn[k], &cs[k]);
    }
  }
  detail::Axes f;
  double* rot = w.rot.data();
  const double* cos_alpha = w.cos_alpha.data();
  const double* sin_alpha = w.sin_alpha.data();
  auto step = [&](int k) {
    detail::rotateStep(cs[k], sn[k], cos_alpha[k], sin_alpha[k], f);  // forwardKinematics' step
    double* R = rot + 9 * (k + 1);
    R[0] = f.x0, R[1] = f.x1, R[2] = f.x2, R[3] = f.y0, R[4] = f.y1, R[5] = f.y2;
    R[6] = f.z0, R[7] = f.z1, R[8] = f.z2;
  };
  if constexpr (K > 0) {
#pragma GCC unroll 16
    for (int k = 0; k < K; ++k) step(k);
  } else {
    for (int k = 0; k < links; ++k) step(k);
  }
}

/// The posture forward kinematics would use (frozen joints at their values), for messages.
template <class W>
const double* usedPosture(const double* q, W& w) {
  for (int k = 0; k < w.dof; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    w.q_used[kk] = w.frozen[kk] ? w.frozen_q[kk] : q[k];
  }
  return w.q_used.data();
}

/// The mount matrix M (the mounts' order, for the QR) from the rotations, as fillMatrix: row g =
/// (R_L u) · z_j · scale_j for the free joints j below the gyro's link L.
template <class W>
void fillQrMatrix(const std::vector<GyroMount>& mounts, W& w) {
  const double* rot = w.rot.data();
  const int rows = w.rows;
  for (int g = 0; g < rows; ++g) {
    const GyroMount& m = mounts[static_cast<std::size_t>(g)];
    const double* R = rot + 9 * m.link;
    const double u0 = m.axis[0], u1 = m.axis[1], u2 = m.axis[2];
    const double a0 = R[0] * u0 + R[3] * u1 + R[6] * u2;
    const double a1 = R[1] * u0 + R[4] * u1 + R[7] * u2;
    const double a2 = R[2] * u0 + R[5] * u1 + R[8] * u2;
    double* out = w.M.data() + g;
    for (int j = 0; j < m.link; ++j) {
      if (w.frozen[static_cast<std::size_t>(j)]) continue;
      const double* Z = rot + 9 * j + 6;
      out[static_cast<std::ptrdiff_t>(j) * rows] = (a0 * Z[0] + a1 * Z[1] + a2 * Z[2]) * w.scale[static_cast<std::size_t>(j)];
    }
  }
}

}  // namespace kincal::mount
