// One DH step of forward kinematics, shared by forwardKinematics, updatePositions and the mount
// model, so that their frames have the same bits. Internal header (core/src only; not installed).
#pragma once

namespace kincal::detail {

/// A frame's axes, column by column: x = (x0, x1, x2), y, z (the base's at first).
struct Axes {
  double x0 = 1, x1 = 0, x2 = 0, y0 = 0, y1 = 1, y2 = 0, z0 = 0, z1 = 0, z2 = 1;
};

/// Frame k's axes from frame k−1's: x_k = c·x + s·y, u = c·y − s·x, y_k = ca·u + sa·z,
/// z_k = ca·z − sa·u (c, s of theta_k; ca, sa of alpha_k). DH tables are mostly right angles:
/// alpha = 0 and alpha = ±pi/2 (whose sine and cosine are exact 0 and ±1) take the short forms,
/// which give the general form's values up to the sign of a zero. The branches follow the table,
/// the same on every call, so they predict.
inline void rotateStep(double c, double s, double ca, double sa, Axes& f) {
  const double nx0 = c * f.x0 + s * f.y0, nx1 = c * f.x1 + s * f.y1, nx2 = c * f.x2 + s * f.y2;
  const double u0 = c * f.y0 - s * f.x0, u1 = c * f.y1 - s * f.x1, u2 = c * f.y2 - s * f.x2;
  if (sa == 0.0 && ca == 1.0) {
    f.y0 = u0, f.y1 = u1, f.y2 = u2;
  } else if (ca == 0.0) {
    f.y0 = sa * f.z0, f.y1 = sa * f.z1, f.y2 = sa * f.z2;
    f.z0 = -sa * u0, f.z1 = -sa * u1, f.z2 = -sa * u2;
  } else {
    f.y0 = ca * u0 + sa * f.z0, f.y1 = ca * u1 + sa * f.z1, f.y2 = ca * u2 + sa * f.z2;
    const double nz0 = ca * f.z0 - sa * u0, nz1 = ca * f.z1 - sa * u1, nz2 = ca * f.z2 - sa * u2;
    f.z0 = nz0, f.z1 = nz1, f.z2 = nz2;
  }
  f.x0 = nx0, f.x1 = nx1, f.x2 = nx2;
}

/// The origin's step p_k = p_{k−1} + d_k·z_{k−1} + a_k·x_k, with the short forms for d = 0 or a = 0.
inline void translateStep(double dk, double ak, const double* z_prev, const double* x_k, double* p) {
  if (dk != 0.0 && ak != 0.0) {
    p[0] += dk * z_prev[0] + ak * x_k[0];
    p[1] += dk * z_prev[1] + ak * x_k[1];
    p[2] += dk * z_prev[2] + ak * x_k[2];
  } else if (ak != 0.0) {
    p[0] += ak * x_k[0], p[1] += ak * x_k[1], p[2] += ak * x_k[2];
  } else if (dk != 0.0) {
    p[0] += dk * z_prev[0], p[1] += dk * z_prev[1], p[2] += dk * z_prev[2];
  }
}

}  // namespace kincal::detail
