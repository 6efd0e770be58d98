/// @file
/// The mount model: how single-axis gyros on the links of a DH chain see the joint rates.
///
/// A gyro on link L (1-based; the link joint L moves, carrying DH frame L) with unit axis u in
/// frame L measures the absolute angular rate of that link about u:
///   `omega_g = u · (R_L^T · Σ_{j≤L} z_{j-1} · dtheta_j)`,  `dtheta_j = scale_j · dq_j`,
/// where z_{j-1} is the rotation axis of joint j in the base frame and R_L the rotation of frame L
/// (both at the current posture). Stacking all gyros gives `omega = M(q) · dq` with the mount
/// matrix M (gyros × dof). The simulator uses it forwards; a reader recovers the joint rates from
/// the gyro rates by solving it at every sample. Subtracting the rates of neighbouring gyros is the
/// same only when every axis is parallel to the joint axes it spans; in general it is wrong.
/// Frozen joints contribute nothing (their column is zero).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/model.hpp"

namespace kincal {

/// Fills the mount matrix `M` (mounts.size() × dof, rad/s of gyro per rad/s of joint) at the
/// posture of the last `forwardKinematics(chain, data, q)` call. Throws InputError when a mount
/// names a link outside 1..dof or has a non-unit axis, or `M` has the wrong size.
void mountMatrix(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                 Eigen::Ref<Eigen::MatrixXd> M);

/// The gyro rates (rad/s, one per mount) for joint rates `dq` (rad/s) at the last posture.
Eigen::VectorXd gyroRates(const Chain& chain, const ChainData& data, const std::vector<GyroMount>& mounts,
                          const Eigen::Ref<const Eigen::VectorXd>& dq);

/// Solves `M(q)·dq = omega` by column-pivoted QR at the posture of the last forward-kinematics call
/// (least squares when there are more gyros than free joints); frozen joints get dq = 0.
/// Throws InputError naming `where` when the gyros do not determine every free joint's rate
/// (rank of M below the number of free joints, e.g. a joint no gyro sees).
Eigen::VectorXd jointRatesFromGyros(const Chain& chain, const ChainData& data,
                                    const std::vector<GyroMount>& mounts,
                                    const Eigen::Ref<const Eigen::VectorXd>& omega, const std::string& where);

/// The steps of a stream where the gyros hardly turn: `quiet[i]` is 1 when the step from sample
/// i − 1 to i turns no gyro by more than `angle_rad` at either end (dt · max(|ω_{i−1}|, |ω_i|) over
/// the gyros; `omega` N × gyros, rad/s, `t_s` N, s); quiet[0] = 0. MountSolver::integrate makes
/// such a step with one solve (see kQuietStepRad in kincal/integrator.hpp).
std::vector<unsigned char> quietSteps(const Eigen::Ref<const Eigen::VectorXd>& t_s,
                                      const Eigen::Ref<const Eigen::MatrixXd>& omega, double angle_rad);

/// Reusable workspace of the per-sample solve (no allocation per sample after construction).
///
/// How it solves (docs/decisions.md, "MountSolver: block-triangular solves"): M comes from the link
/// rotations alone, with forwardKinematics' operations and sine, so it has the same bits as
/// `mountMatrix`. With the gyros grouped by link, M is block lower triangular when every group
/// adds as many free joints as it has gyros; with 1×1 and 2×2 diagonal blocks (dh4, dh6, dh11,
/// dh12) `integrate` solves it by block forward substitution, after a cheap bound has shown
/// cond₂(M) ≤ 1e4 (so the QR would have found full rank, and the two agree to rounding), and
/// computes the condition estimate of the column-pivoted QR without the QR, from the pivoted
/// LDLᵀ of MᵀM (the same |R_kk|² in exact arithmetic, same pivot rule). Everything else —
/// near-singular postures, more gyros than free joints, other mounts, and `solve` — takes the
/// column-pivoted Householder QR (Eigen's ColPivHouseholderQR, its storage sized once), with its
/// rank check and message.
class MountSolver {
 public:
  /// Checks that the mounts fit the chain (throws InputError naming `where`).
  MountSolver(const Chain& chain, std::vector<GyroMount> mounts, std::string where);
  ~MountSolver();
  MountSolver(MountSolver&&) noexcept;
  /// Joint rates (rad/s) from gyro rates `omega` (rad/s, one per mount) at posture `q` (rad).
  /// Throws InputError naming `where` and the posture when M(q) is rank deficient.
  const Eigen::VectorXd& solve(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& omega);
  /// Gyro rates (rad/s) for joint rates dq at posture q (the forward model).
  const Eigen::VectorXd& forward(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& dq);
  /// Integrates gyro rates into joint angles: `omega` is N × mounts (rad/s) sampled at `t_s` (N,
  /// increasing); q(t_0) = q0 (size dof). Trapezoidal rule per sample: an Euler predictor, the
  /// trapezoid at its rates, and the trapezoid again at the rates of that posture (two
  /// corrections), so M is evaluated at the posture the rates belong to. Returns N × dof (rad).
  /// When `rcond` is given it receives, per sample, the reciprocal condition estimate of M at the
  /// sample's posture (see lastRcond): near 0 the gyros hardly see some joint-rate combination.
  /// Without it no estimate is made (a sixth of a quiet step's cost; the same angles).
  Eigen::MatrixXd integrate(const Eigen::Ref<const Eigen::VectorXd>& t_s, const Eigen::Ref<const Eigen::MatrixXd>& omega,
                            const Eigen::Ref<const Eigen::VectorXd>& q0, Eigen::VectorXd* rcond = nullptr);
  /// The same, except that a step i − 1 → i with `quiet[i]` nonzero (N flags; see quietSteps)
  /// is Heun's method with one solve instead of three: the rates at the predicted posture
  /// q_{i−1} + dt·f end the step and also start the next one (in place of the rates at q_i), and
  /// the step's condition estimate is theirs.
  Eigen::MatrixXd integrate(const Eigen::Ref<const Eigen::VectorXd>& t_s, const Eigen::Ref<const Eigen::MatrixXd>& omega,
                            const Eigen::Ref<const Eigen::VectorXd>& q0, Eigen::VectorXd* rcond,
                            const std::vector<unsigned char>& quiet);
  /// Reciprocal condition estimate of M at the last solve that made one (`solve`, or `integrate`
  /// with `rcond`): min |R_kk| / max |R_kk| of its column-pivoted QR over the free joints (1 = well
  /// conditioned; 0 = singular).
  double lastRcond() const { return rcond_; }
  const std::vector<GyroMount>& mounts() const { return mounts_; }
  /// How many solves of the last `integrate` took the block-triangular shortcut, and how many the
  /// QR (for tests and benchmarks).
  long shortcutSolves() const { return shortcut_solves_; }
  long qrSolves() const { return qr_solves_; }

 private:
  struct Workspace;
  const Chain& chain_;
  ChainData data_;
  std::vector<GyroMount> mounts_;
  std::string where_;
  Eigen::MatrixXd M_;
  Eigen::VectorXd dq_, omega_;
  double rcond_ = -1.0;
  long shortcut_solves_ = 0, qr_solves_ = 0;
  std::unique_ptr<Workspace> ws_;
};

}  // namespace kincal
