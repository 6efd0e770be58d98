/// @file
/// Small dense linear algebra the estimation diagnostics need on every solve.
#pragma once

#include <Eigen/Core>
#include <Eigen/QR>

#include "kincal/plugin.hpp"

namespace kincal {

/// The thin singular value decomposition A = U·diag(s)·Vᵀ of a tall matrix (m ≥ n) by one-sided
/// Jacobi rotations (Hestenes' method): `s` descending, `V` n × n orthogonal (column j belongs to
/// s[j]). Why not Eigen's JacobiSVD: for the 6–100 × 5–30 Jacobians of a touch problem it spends
/// most of its time in generic two-sided sweeps; one-sided Jacobi on the columns is a few times
/// cheaper (after a Householder QR, the rotations work on the n × n R) and, on the column-scaled Jacobians it is given, accurate to a few ulps relative even for
/// the small singular values (Demmel & Veselić 1992). Throws InputError when m < n.
struct KINCAL_API ThinSvd {
  Eigen::VectorXd s;  ///< singular values, descending
  Eigen::MatrixXd V;  ///< right singular vectors (columns)
  int sweeps = 0;     ///< Jacobi sweeps taken

  /// Decomposes A. Does not allocate once s, V and the workspace have their sizes.
  void compute(const Eigen::Ref<const Eigen::MatrixXd>& A);

 private:
  Eigen::HouseholderQR<Eigen::MatrixXd> qr_;
  Eigen::MatrixXd work_;
  Eigen::VectorXd norms_;
};

}  // namespace kincal
