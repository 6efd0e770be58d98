#include "kincal/linalg.hpp"

#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <limits>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

namespace {
// QR first only for matrices much taller than wide: for a few rows per column the rotations on
// the m rows cost less than the factorisation (callgrind, 12 x 5 and 24 x 5).
constexpr Eigen::Index kQrRatio = 3;
}  // namespace

void ThinSvd::compute(const Eigen::Ref<const Eigen::MatrixXd>& A) {
  const Eigen::Index m = A.rows(), n = A.cols();
  if (m < n) {
    throw InputError(format("thin SVD: expected at least as many rows as columns, got %d x %d",
                            static_cast<int>(m), static_cast<int>(n)));
  }
  // A = Q·R first, then the rotations on the n × n R (same singular values and V): each rotation
  // then touches n rows instead of m (dgejsv's preconditioning, without its pivoting).
  if (m > kQrRatio * n) {
    qr_.compute(A);
    work_ = qr_.matrixQR().topRows(n).triangularView<Eigen::Upper>();
  } else {
    work_ = A;
  }
  const Eigen::Index rows = work_.rows();
  V.setIdentity(n, n);
  norms_.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) norms_[j] = work_.col(j).squaredNorm();
  // Two columns count as orthogonal when their cosine is below this (LAPACK's dgesvj uses
  // sqrt(m)·eps).
  const double tolerance = std::sqrt(static_cast<double>(rows)) * std::numeric_limits<double>::epsilon();
  constexpr int kMaxSweeps = 60;
  sweeps = 0;
  bool rotated = true;
  double* a = work_.data();  // column-major: column j at a + j·rows
  double* v = V.data();
  while (rotated && sweeps < kMaxSweeps) {
    rotated = false;
    ++sweeps;
    for (Eigen::Index p = 0; p + 1 < n; ++p) {
      for (Eigen::Index q = p + 1; q < n; ++q) {
        const double alpha = norms_[p], beta = norms_[q];
        if (alpha == 0.0 || beta == 0.0) continue;
        double* ap = a + p * rows;
        double* aq = a + q * rows;
        double gamma = 0.0;
        for (Eigen::Index i = 0; i < rows; ++i) gamma += ap[i] * aq[i];
        if (!(std::abs(gamma) > tolerance * std::sqrt(alpha) * std::sqrt(beta))) continue;
        rotated = true;
        // The rotation that makes columns p and q orthogonal (Rutishauser's formulas).
        const double zeta = (beta - alpha) / (2.0 * gamma);
        const double t = std::abs(zeta) > 1e150
                             ? 0.5 / zeta
                             : std::copysign(1.0, zeta) / (std::abs(zeta) + std::sqrt(1.0 + zeta * zeta));
        const double c = 1.0 / std::sqrt(1.0 + t * t);
        const double sn = c * t;
        double np = 0.0, nq = 0.0;
        for (Eigen::Index i = 0; i < rows; ++i) {
          const double x = ap[i], y = aq[i];
          ap[i] = c * x - sn * y;
          aq[i] = sn * x + c * y;
          np += ap[i] * ap[i];
          nq += aq[i] * aq[i];
        }
        // Recomputed rather than updated (alpha - t·gamma): the update loses the small ones.
        norms_[p] = np;
        norms_[q] = nq;
        double* vp = v + p * n;
        double* vq = v + q * n;
        for (Eigen::Index i = 0; i < n; ++i) {
          const double x = vp[i], y = vq[i];
          vp[i] = c * x - sn * y;
          vq[i] = sn * x + c * y;
        }
      }
    }
  }
  // Singular values are the column norms; sort them (and V's columns) descending. Selection sort:
  // n is small and this keeps the permutation in place without allocating.
  s.resize(n);
  for (Eigen::Index j = 0; j < n; ++j) s[j] = std::sqrt(norms_[j]);
  for (Eigen::Index j = 0; j + 1 < n; ++j) {
    Eigen::Index best = j;
    for (Eigen::Index k = j + 1; k < n; ++k) {
      if (s[k] > s[best]) best = k;
    }
    if (best != j) {
      std::swap(s[j], s[best]);
      V.col(j).swap(V.col(best));
    }
  }
}

}  // namespace kincal
