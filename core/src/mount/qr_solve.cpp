// The mount model's general solve: Eigen's column-pivoted Householder QR of M, its rank check
// (with the message naming the posture) and the least-squares joint rates.
#include <algorithm>
#include <string>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "mount/matrix.hpp"

namespace kincal::mount {

[[noreturn]] void throwRankDeficient(const std::string& where, int need, int rank, const double* q, int dof) {
  std::string posture;
  if (q) {
    for (int k = 0; k < dof; ++k) posture += format("%s%.6g", k ? ", " : "", q[k]);
  }
  throw InputError(format("%s: the gyros do not determine the joint rates; expected rank %d, got %d%s%s%s "
                          "(hint: every free joint needs a gyro on or beyond its link with an axis not "
                          "perpendicular to it)",
                          where.c_str(), need, rank, q ? " at q = [" : "", posture.c_str(), q ? "]" : ""));
}

void solveMatrix(Eigen::ColPivHouseholderQR<Eigen::MatrixXd>& qr, const Chain& chain, int need, const double* M,
                 int rows, const double* omega, double* dq, const std::string& where, const double* q, double* rcond) {
  const int dof = chain.dof();
  qr.compute(Eigen::Map<const Eigen::MatrixXd>(M, rows, dof));
  if (rcond) {
    const Eigen::Index k = std::min<Eigen::Index>(need, std::min(rows, dof));
    const Eigen::VectorXd diag = qr.matrixQR().diagonal().head(k).cwiseAbs();
    *rcond = k > 0 && diag.maxCoeff() > 0 ? diag.minCoeff() / diag.maxCoeff() : 0.0;
  }
  qr.setThreshold(kRankThreshold);
  const auto rank = static_cast<int>(qr.rank());
  if (rank < need) throwRankDeficient(where, need, rank, q, dof);
  Eigen::Map<Eigen::VectorXd>(dq, dof) = qr.solve(Eigen::Map<const Eigen::VectorXd>(omega, rows));
  for (int k = 0; k < dof; ++k) {
    if (chain.isFrozen(k)) dq[k] = 0.0;
  }
}

}  // namespace kincal::mount
