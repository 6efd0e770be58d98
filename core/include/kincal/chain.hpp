/// @file
/// Serial DH chains: forward kinematics, Jacobians and position inverse kinematics.
///
/// Conventions: standard DH, `base_T_k = A_1 ⋯ A_k`, `A_k = Rz(theta_k)·Tz(d_k)·Tx(a_k)·Rx(alpha_k)`,
/// `theta_k = home_k + offset_k + scale_k·q_k` (offset 0 and scale 1 unless set). Lengths mm,
/// angles rad. Frame 0 is the base (foot/floor frame, z up); frame n carries the end point (the
/// club's contact point). A `Chain` is the description (Pinocchio's Model); a `ChainData` is the
/// workspace of one evaluation (Pinocchio's Data); the algorithms are free functions and do not
/// allocate.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "kincal/model.hpp"

namespace kincal {

/// A rigid transform stored as the top 3×4 block `[R | p]` (the last row is always 0 0 0 1).
using Affine34 = Eigen::Matrix<double, 3, 4>;

/// A serial DH chain with current body-parameter values, joint offsets, scales and frozen joints.
class Chain {
 public:
  /// The most DH rows (joints plus a tool row) a chain can have.
  static constexpr int kMaxRows = 64;

  /// Builds the chain with the description's default parameter values. Throws InputError when the
  /// description is inconsistent.
  explicit Chain(ModelDescription model);

  /// The description this chain was built from.
  const ModelDescription& model() const { return *model_; }
  /// Number of joints.
  int dof() const { return dof_; }
  /// Number of DH rows: dof, plus one for a fixed tool row.
  int rowCount() const { return rows_; }
  /// DH row k (0-based; k == dof is the tool row when there is one).
  const DhJoint& row(int k) const;
  /// Number of body parameters.
  int parameterCount() const { return static_cast<int>(parameters_.size()); }

  /// Sets all body parameters (mm, in the description's order). Throws InputError on a size mismatch.
  void setParameters(const Eigen::Ref<const Eigen::VectorXd>& values_mm);
  /// Sets one body parameter by name or alias (mm). Throws InputError naming the known parameters.
  void setParameter(const std::string& name_or_alias, double value_mm);
  /// Current body parameters (mm).
  const Eigen::VectorXd& parameters() const { return parameters_; }

  /// Sets the joint zero offsets (rad), size dof: `theta = home + offset + scale·q`.
  void setJointOffsets(const Eigen::Ref<const Eigen::VectorXd>& offsets_rad);
  /// Sets the joint-angle scale factors (1 = ideal), size dof.
  void setJointScales(const Eigen::Ref<const Eigen::VectorXd>& scales);
  /// Current joint zero offsets (rad).
  const Eigen::VectorXd& jointOffsets() const { return offset_; }
  /// Current joint-angle scale factors.
  const Eigen::VectorXd& jointScales() const { return scale_; }

  /// Freezes joint `joint` (0-based) at `q_rad`: forward kinematics then ignores the q given for
  /// it, its Jacobian column is zero and inverse kinematics does not move it.
  void freezeJoint(int joint, double q_rad = 0.0);
  /// Releases a frozen joint.
  void releaseJoint(int joint);
  /// True when joint `joint` (0-based) is frozen.
  bool isFrozen(int joint) const { return frozen_[static_cast<std::size_t>(joint)] != 0; }

  /// Current d of row k (0-based, tool row included), mm.
  double d(int k) const { return d_[k]; }
  /// Current a of row k (0-based), mm.
  double a(int k) const { return a_[k]; }
  /// Lower and upper joint limits of q (rad), from the model's ranges of motion.
  const Eigen::VectorXd& lowerLimits() const { return q_min_; }
  const Eigen::VectorXd& upperLimits() const { return q_max_; }
  /// Throws InputError unless `q` has dof entries, all finite.
  void checkPosture(const Eigen::Ref<const Eigen::VectorXd>& q, const std::string& where) const;

 private:
  friend class ChainData;
  friend void forwardKinematics(const Chain&, class ChainData&, const Eigen::Ref<const Eigen::VectorXd>&);
  friend void parameterJacobian(const Chain&, const ChainData&, Eigen::Ref<Eigen::Matrix3Xd>);
  friend void updatePositions(const Chain&, std::span<Affine34>);
  friend void thetaJacobian(const Chain&, const ChainData&, Eigen::Ref<Eigen::Matrix3Xd>);
  friend void jointJacobian(const Chain&, const ChainData&, Eigen::Ref<Eigen::Matrix3Xd>);
  friend void forwardKinematicsBatch(const Chain&, const Eigen::Ref<const Eigen::MatrixXd>&,
                                     Eigen::Ref<Eigen::MatrixXd>);
  friend void forwardKinematicsBatch(const Chain&, const Eigen::Ref<const Eigen::MatrixXd>&,
                                     const Eigen::Ref<const Eigen::MatrixXd>&, Eigen::Ref<Eigen::MatrixXd>,
                                     Eigen::Ref<Eigen::VectorXd>);
  void updateLengths();

  // Shared and immutable: copying a chain (every problem and stage does) copies no strings.
  std::shared_ptr<const ModelDescription> model_;
  int dof_ = 0;
  int rows_ = 0;
  Eigen::VectorXd parameters_;
  // Per-row values in fixed-capacity storage: copying a chain (every problem does) allocates only
  // the vectors the accessors hand out.
  using RowValues = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxRows, 1>;
  RowValues d_, a_, sin_alpha_, cos_alpha_, home_, cos_home_, sin_home_, frozen_q_;
  Eigen::VectorXd offset_, scale_;
  Eigen::VectorXd q_min_, q_max_;
  std::vector<char> frozen_;
};

/// The workspace of one forward-kinematics evaluation: every frame of the last posture.
class ChainData {
 public:
  /// Allocates the workspace for `chain` (once; the algorithms never allocate).
  explicit ChainData(const Chain& chain);

  /// `base_T[k]` = pose of frame k in the base, k = 0 (identity) … rows (the end frame; rows =
  /// dof, or dof + 1 with a tool row).
  std::vector<Affine34> base_T;
  /// The joint angles theta (rad) of the last evaluation, including home, offset, scale, frozen.
  Eigen::VectorXd theta;
  /// The q actually used (frozen joints replaced by their frozen values), rad.
  Eigen::VectorXd q;
  /// When set, forward kinematics keeps, per joint, the theta of its last sincos call (NaN: none)
  /// and its sine and cosine in `trig_cache`, and the next evaluation at the same theta reuses them
  /// (the same bits). For workspaces that see the same postures again (a touch problem varies the
  /// lengths, not the postures); off by default, where the check would only cost.
  bool reuse_trig = false;
  Eigen::Matrix<double, 3, Eigen::Dynamic> trig_cache;

  /// End position (mm) of the last evaluation.
  Eigen::Vector3d endPosition() const { return base_T.back().col(3); }
  /// End rotation of the last evaluation.
  Eigen::Matrix3d endRotation() const { return base_T.back().leftCols<3>(); }
};

/// Forward kinematics: fills `data.base_T` for posture `q` (rad, size dof; checked only by an
/// assert — call `Chain::checkPosture` on untrusted input).
void forwardKinematics(const Chain& chain, ChainData& data, const Eigen::Ref<const Eigen::VectorXd>& q);

/// The frame origins of `base_T` (rows + 1 frames, as in `ChainData::base_T`) for the chain's
/// current lengths, keeping their rotations: for frames that `forwardKinematics` computed at a
/// posture whose joint angles (theta) have not changed since, only the lengths. Gives the same bits
/// as `forwardKinematics` at that posture, with the same operations in the same order, for a small
/// part of its cost (no trigonometry, no rotation products). Why: a touch problem that frees only
/// lengths evaluates the same postures again and again.
void updatePositions(const Chain& chain, std::span<Affine34> base_T);

/// Forward kinematics of many postures at once (a whole swing): the end position of every sample,
/// with the same semantics as `forwardKinematics` (home, offsets, scales, frozen joints, tool row)
/// and without its frames. The trigonometry and the chain product run over blocks of 64 samples
/// in stack arrays, so they vectorise (SSE2, two samples per instruction); sin and cos of
/// `offset + scale·q` are kincal's own (≤ 2 ulp), turned by the home angle's exact sine and cosine,
/// so a position agrees with `forwardKinematics` to rounding (~1e-12 mm), not bit for bit, and
/// q = 0 gives the home posture exactly.
/// `q`: N × dof, rad, one row per sample (`Swing::q`'s layout). `end_mm`: N × 3 (out), mm, base
/// frame. Throws InputError on a size mismatch; values are not checked (non-finite in, non-finite
/// out). Does not allocate.
void forwardKinematicsBatch(const Chain& chain, const Eigen::Ref<const Eigen::MatrixXd>& q,
                            Eigen::Ref<Eigen::MatrixXd> end_mm);

/// Like the above, with the end point's speed: `q_rate` N × dof (rad/s, the joint rates dq/dt of
/// each sample; frozen joints' rates are ignored, the others scaled like q), `speed_mps` N (out),
/// |d(end)/dt| in m/s, computed exactly from the rates (the velocity recursion, not differences).
void forwardKinematicsBatch(const Chain& chain, const Eigen::Ref<const Eigen::MatrixXd>& q,
                            const Eigen::Ref<const Eigen::MatrixXd>& q_rate, Eigen::Ref<Eigen::MatrixXd> end_mm,
                            Eigen::Ref<Eigen::VectorXd> speed_mps);

/// ∂(end position)/∂q (mm/rad), 3×dof, at the posture of the last `forwardKinematics` call.
/// Columns of frozen joints are zero; each column carries its joint's scale factor.
void jointJacobian(const Chain& chain, const ChainData& data, Eigen::Ref<Eigen::Matrix3Xd> J);

/// ∂(end position)/∂theta (mm/rad), 3×dof: also ∂p/∂offset_k; ∂p/∂scale_k is column k times q_k.
void thetaJacobian(const Chain& chain, const ChainData& data, Eigen::Ref<Eigen::Matrix3Xd> J);

/// ∂(end position)/∂(body parameters) (mm/mm), 3×parameterCount, at the last posture:
/// `∂p/∂d_k = z_{k-1}`, `∂p/∂a_k = x_k`, chained through each row's linear length map.
void parameterJacobian(const Chain& chain, const ChainData& data, Eigen::Ref<Eigen::Matrix3Xd> J);

/// Options of the position inverse kinematics.
struct IkOptions {
  int max_iterations = 500;         ///< per start posture
  double tolerance_mm = 1e-9;       ///< success when |target − end| is below this
  bool respect_limits = true;       ///< keep q inside the model's ranges of motion
  int restarts = 64;                ///< further start postures tried (deterministic) when the first fails
  unsigned seed = 20110101u;        ///< seed of the restart postures
};

/// What inverse kinematics found.
struct IkResult {
  Eigen::VectorXd q;                ///< the posture (rad)
  double residual_mm = -1.0;        ///< |target − end position| at q
  int iterations = -1;              ///< iterations over all starts
  int starts = -1;                  ///< start postures tried
  bool converged = false;           ///< residual below the tolerance
};

/// Damped-least-squares position IK from `q_start`, never throwing: returns the best posture found.
IkResult solveInverseKinematics(const Chain& chain, ChainData& data, const Eigen::Vector3d& target_mm,
                                const Eigen::Ref<const Eigen::VectorXd>& q_start,
                                const IkOptions& options = {});

/// Like `solveInverseKinematics`, but throws UnreachableError when the target cannot be reached,
/// naming the target, the distance left and why (out of reach, or only outside the joint limits).
IkResult inverseKinematics(const Chain& chain, ChainData& data, const Eigen::Vector3d& target_mm,
                           const Eigen::Ref<const Eigen::VectorXd>& q_start,
                           const IkOptions& options = {});

/// The 4×4 homogeneous form of a 3×4 transform.
Eigen::Matrix4d toMatrix4(const Affine34& T);

}  // namespace kincal
