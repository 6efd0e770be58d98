// The mount matrix M (gyros × dof) and its least-squares solve by column-pivoted QR: what the
// public functions of kincal/mount_model.hpp and MountSolver's general path share. Internal
// header (core/src only; not installed).
#pragma once

#include <Eigen/Core>
#include <Eigen/QR>
#include <string>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/model.hpp"

namespace kincal::mount {

/// Throws InputError naming `where` when a mount names a link outside 1..dof or has a non-unit axis.
void checkMounts(const Chain& chain, const std::vector<GyroMount>& mounts, const std::string& where);

/// M at the posture of the last forwardKinematics call into `data`: row g = (R_L u) · z_{j-1} ·
/// scale_j for the free joints j ≤ the gyro's link L, zero elsewhere.
void fillMatrix(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                Eigen::Ref<Eigen::MatrixXd> M);

/// The chain's joints that are not frozen.
int freeJoints(const Chain& chain);

/// A pivot counts as nonzero above this times the largest pivot (the rank; Eigen's
/// setThreshold).
constexpr double kRankThreshold = 1e-10;

/// Throws the InputError of gyros that do not determine the joint rates (with the posture `q`,
/// dof values, when given).
[[noreturn]] void throwRankDeficient(const std::string& where, int need, int rank, const double* q, int dof);

/// Factorises `M` (rows × dof, column-major) by Eigen's column-pivoted Householder QR, throws when
/// it does not determine the free joints' rates, solves (least squares through the nonzero pivots);
/// frozen joints get 0. `rcond` (optional) gets min |R_kk| / max |R_kk| over the first `need`
/// pivots. `qr` keeps its storage between calls (sized for rows × dof once).
void solveMatrix(Eigen::ColPivHouseholderQR<Eigen::MatrixXd>& qr, const Chain& chain, int need, const double* M,
                 int rows, const double* omega, double* dq, const std::string& where, const double* q, double* rcond);

}  // namespace kincal::mount
