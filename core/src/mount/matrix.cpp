// The mount matrix: the mounts' check, M from a forward-kinematics result, and the public
// functions on it (mountMatrix, gyroRates, jointRatesFromGyros).
#include <cmath>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/mount_model.hpp"
#include "mount/matrix.hpp"

namespace kincal {

namespace mount {

void checkMounts(const Chain& chain, const std::vector<GyroMount>& mounts, const std::string& where) {
  for (std::size_t g = 0; g < mounts.size(); ++g) {
    const GyroMount& m = mounts[g];
    if (m.link < 1 || m.link > chain.dof()) {
      throw InputError(format("%s: gyro %zu (\"%s\"): link out of range; expected 1..%d, got %d", where.c_str(), g + 1,
                              m.name.c_str(), chain.dof(), m.link));
    }
    const double n = m.axis.norm();
    if (!(std::abs(n - 1.0) < 1e-9)) {
      throw InputError(format("%s: gyro %zu (\"%s\"): axis is not a unit vector; expected norm 1, got %.17g",
                              where.c_str(), g + 1, m.name.c_str(), n));
    }
  }
}

void fillMatrix(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                Eigen::Ref<Eigen::MatrixXd> M) {
  M.setZero();
  for (std::size_t g = 0; g < mounts.size(); ++g) {
    const GyroMount& m = mounts[g];
    // The gyro axis in the base frame: R_L · u. Row = (R_L u) · z_{j-1} for j ≤ L.
    const Eigen::Vector3d axis_base = data.base_T[static_cast<std::size_t>(m.link)].leftCols<3>() * m.axis;
    for (int j = 1; j <= m.link; ++j) {
      if (chain.isFrozen(j - 1)) continue;
      const Eigen::Vector3d z = data.base_T[static_cast<std::size_t>(j - 1)].col(2);
      M(static_cast<Eigen::Index>(g), j - 1) = axis_base.dot(z) * chain.jointScales()[j - 1];
    }
  }
}

int freeJoints(const Chain& chain) {
  int n = 0;
  for (int k = 0; k < chain.dof(); ++k) n += chain.isFrozen(k) ? 0 : 1;
  return n;
}

}  // namespace mount

void mountMatrix(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                 Eigen::Ref<Eigen::MatrixXd> M) {
  mount::checkMounts(chain, mounts, "mount model");
  if (M.rows() != static_cast<Eigen::Index>(mounts.size()) || M.cols() != chain.dof()) {
    throw InputError(format("mount model: matrix size; expected %zu x %d, got %ld x %ld", mounts.size(), chain.dof(),
                            static_cast<long>(M.rows()), static_cast<long>(M.cols())));
  }
  mount::fillMatrix(chain, data, mounts, M);
}

Eigen::VectorXd gyroRates(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                          const Eigen::Ref<const Eigen::VectorXd>& dq) {
  Eigen::MatrixXd M(static_cast<Eigen::Index>(mounts.size()), chain.dof());
  mountMatrix(chain, data, mounts, M);
  return M * dq;
}

Eigen::VectorXd jointRatesFromGyros(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                                    const Eigen::Ref<const Eigen::VectorXd>& omega, const std::string& where) {
  mount::checkMounts(chain, mounts, where);
  if (omega.size() != static_cast<Eigen::Index>(mounts.size())) {
    throw InputError(format("%s: gyro rates; expected %zu values, got %ld", where.c_str(), mounts.size(),
                            static_cast<long>(omega.size())));
  }
  Eigen::MatrixXd M(static_cast<Eigen::Index>(mounts.size()), chain.dof());
  mount::fillMatrix(chain, data, mounts, M);
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(M.rows(), M.cols());
  const Eigen::VectorXd w = omega;
  Eigen::VectorXd dq(chain.dof());
  mount::solveMatrix(qr, chain, mount::freeJoints(chain), M.data(), static_cast<int>(M.rows()), w.data(), dq.data(), where,
              data.q.data(), nullptr);
  return dq;
}

}  // namespace kincal
