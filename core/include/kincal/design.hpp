/// @file
/// A designed calibration protocol: the rig points whose touches minimise the expected error of
/// the lengths, averaged over a population of bodies (docs/protocol_design.md).
///
/// The model of one calibration touch (what calibrate sees): the club's contact point at a known
/// rig point p, the posture q the subject takes there under its posture instruction (the
/// simulator's rule: the instructed joints held, the others by inverse kinematics from the model's
/// start posture, the club's roll at home, inside the ranges of motion), the
/// residual r = FK(θ, q_measured) − p with θ = the body lengths, every joint's zero offset (the
/// zero posture's error) and every joint's scale (a proxy for the gyros' gain errors, which reach
/// the angles in proportion to how far each joint turned). Errors in variables: the angles carry
/// σ_q per joint, the point σ_p per axis, so a touch's residual covariance is
/// Σ = σ_p² I + σ_q² J_q J_qᵀ and its Fisher information J_θᵀ Σ⁻¹ J_θ (J from the chain's analytic
/// Jacobians, kincal/chain.hpp). The priors are calibrate's: the zero offsets N(0, σ_zero²), the
/// scales N(0, σ_scale²), and the lengths a weak N(·, σ_length²) — what the identify stage hands on.
///
/// The criterion (A-optimal on the lengths): for each body b of the population the covariance
/// C_b = (Λ₀ + Σ_touches I_b,touch)⁻¹; the criterion is the RMS over the lengths and the bodies of
/// √diag(C_b) (mm), i.e. √(mean_b trace(C_b,lengths) / n_lengths). The design chooses K of the
/// candidate (point, instruction) pairs, greedily (each step the point that lowers the criterion most), then exchanges
/// points while that lowers it (Fedorov's exchange). The chosen points are put in session order by
/// nearest neighbour in joint space from the start posture, which keeps the moves between touches
/// short.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "kincal/model.hpp"

namespace kincal {

/// What `designProtocol` is asked.
struct DesignOptions {
  int touches = 12;               ///< K: calibration touches to choose
  int candidates = 5000;          ///< random candidate postures tried (before the reach filter)
  int bodies = 60;                ///< population size
  std::uint64_t seed = 2026;      ///< candidates, bodies and random sets come from it
  double scale_min = 0.9, scale_max = 1.1;  ///< body scale f ~ U(min, max) of the model's defaults
  double length_sigma = 0.03;     ///< per length × (1 + σ z)
  double position_sigma_mm = 1.34;  ///< σ_p per axis (a 3 mm touch ball: 3/√5)
  double angle_sigma_rad = 0.002;   ///< σ_q per joint
  double zero_prior_sigma_rad = 0.02;  ///< prior on each joint's zero offset
  double scale_prior_sigma = 0.03;     ///< prior on each joint's scale
  double length_prior_sigma_mm = 50.0; ///< the weak prior identify hands on
  int random_sets = 50;           ///< random K-subsets of the candidates, for the comparison
  double min_height_mm = 300.0;   ///< candidate points below this (z) are left out
  /// Candidates whose posture (any body) or whose move from the start posture (the nominal body)
  /// has a mount model worse conditioned than this are left out: 12.5× gyro_adc's `min_rcond` (with 0.05, 25–40 % of the simulated sessions crossed near-singular postures).
  double min_rcond = 0.25;
  /// Every candidate is also checked on a second, larger population (drawn like the first, this
  /// many): each of those bodies reaches it, well conditioned, on the nominal body's IK branch. Without it a
  /// body near the edge of its reach took another branch through a singular posture, and every
  /// touch after it was left out (1 of 40 simulated sessions of the K = 12 design).
  int check_bodies = 200;
  /// The IK branch: no joint of a body's posture more than this from the nominal body's.
  double max_branch_rad = 0.8;
  /// Posture instructions as a design variable: each candidate point is also offered with the
  /// wrist held at home, the elbow held at the candidate posture's angle, and both (the angles
  /// rounded to `instruction_step_rad`, as a subject is told them). Off: the points alone, each
  /// reached with only the club's roll at home.
  bool posture_instructions = true;
  double instruction_step_rad = 0.08726646259971647;  ///< 5°
  /// How closely a subject follows a told angle (1σ, rad): an instructed pair must also be made the
  /// same way, well conditioned, with every held angle 2σ off (both ways), by every body.
  double instruction_sigma_rad = 0.05;
};

/// A posture instruction: the joints the subject holds at given angles while touching (besides
/// the club's roll, always at home); the others follow from the point (inverse kinematics from
/// the model's start posture).
using HeldJoints = std::vector<std::pair<int, double>>;

/// One designed (or compared) point, with the nominal body's posture there.
struct DesignPoint {
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::VectorXd q_nominal;  ///< the posture of the model's default body (rad)
  HeldJoints held;            ///< the posture instruction (empty: only the club's roll at home)
};

/// What `designProtocol` found.
struct DesignResult {
  std::vector<DesignPoint> chosen;          ///< in session order
  double criterion_mm = 0.0;                ///< the chosen set's criterion
  std::vector<std::string> length_names;    ///< the model's lengths
  Eigen::VectorXd length_sigma_mm;          ///< per length: RMS over the bodies of its predicted σ
  double baseline_criterion_mm = -1.0;      ///< the baseline set's criterion (-1 without one)
  Eigen::VectorXd baseline_length_sigma_mm; ///< per length for the baseline
  int baseline_bodies = 0;                  ///< bodies that can reach every baseline point
  std::vector<double> random_criteria_mm;   ///< one per random set, sorted
  int candidates_reachable = 0;             ///< candidates every body can reach, well conditioned
  int unconditioned_moves = 0;              ///< moves of the session order that pass a poorly conditioned posture
  int bodies = 0;                           ///< population used
};

/// The design for `model` (its default lengths are the nominal body). `baseline` (may be empty):
/// a protocol's calibration points to compare with, evaluated over the bodies that can reach all of
/// them. `start_points` (may be empty): the identify touches made before (the wrist at home); the
/// session order starts at the last. Throws InputError when fewer than K candidates are reachable
/// by every body or K < 1.
DesignResult designProtocol(const ModelDescription& model, const DesignOptions& options,
                            const std::vector<Eigen::Vector3d>& baseline,
                            const std::vector<Eigen::Vector3d>& start_points = {});

/// The criterion (mm) of `points` over bodies given by their length vectors, with `options`'
/// noise and priors; `per_length` (optional) gets the RMS σ per length. Bodies that cannot reach
/// a point are left out; `reached` (optional) gets how many were used; `held` (empty, or one per
/// point) the posture instructions. Throws InputError when no body reaches every point.
double protocolCriterion(const ModelDescription& model, const std::vector<Eigen::VectorXd>& bodies,
                         const std::vector<Eigen::Vector3d>& points, const DesignOptions& options,
                         Eigen::VectorXd* per_length = nullptr, int* reached = nullptr,
                         const std::vector<HeldJoints>& held = {});

/// The posture a subject with `lengths` (mm) takes to touch `point` as the simulator's subject does
/// (inverse kinematics from the model's start posture, the club's roll at home and the joints of
/// `held` at their angles); false when it cannot reach it.
bool touchPosture(const ModelDescription& model, const Eigen::VectorXd& lengths, const Eigen::Vector3d& point,
                  Eigen::VectorXd& q, const HeldJoints& held = {});

/// The population of `options` for `model`: `bodies` length vectors (mm), deterministic in the seed.
std::vector<Eigen::VectorXd> designPopulation(const ModelDescription& model, const DesignOptions& options);

}  // namespace kincal
