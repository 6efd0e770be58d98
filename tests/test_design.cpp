// The designed protocol: its criterion against an independent computation (the Fisher
// information of each touch from central differences of forward kinematics in the lengths, zero
// offsets and scales, and of the angles, instead of the chain's analytic Jacobians), and the
// design against the thesis rig's points and random sets of the same candidates.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <vector>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/design.hpp"

using namespace kincal;

namespace {

/// The end position of `model` with lengths l, zero offsets z and scales (1 + s) at posture q.
Eigen::Vector3d endAt(const ModelDescription& model, const Eigen::VectorXd& l, const Eigen::VectorXd& z,
                      const Eigen::VectorXd& s, const Eigen::VectorXd& q) {
  Chain chain(model);
  chain.setParameters(l);
  chain.setJointOffsets(z);
  chain.setJointScales(Eigen::VectorXd::Ones(model.dof()) + s);
  ChainData data(chain);
  forwardKinematics(chain, data, q);
  return data.endPosition();
}

/// The criterion of touches at postures `qs` of one body, by central differences.
double criterionByDifferences(const ModelDescription& model, const Eigen::VectorXd& lengths,
                              const std::vector<Eigen::VectorXd>& qs, const DesignOptions& o) {
  const int nl = static_cast<int>(lengths.size()), dof = model.dof(), P = nl + 2 * dof;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(P, P);
  for (int i = 0; i < nl; ++i) A(i, i) = 1.0 / (o.length_prior_sigma_mm * o.length_prior_sigma_mm);
  for (int i = 0; i < dof; ++i) {
    A(nl + i, nl + i) = 1.0 / (o.zero_prior_sigma_rad * o.zero_prior_sigma_rad);
    A(nl + dof + i, nl + dof + i) = 1.0 / (o.scale_prior_sigma * o.scale_prior_sigma);
  }
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(dof);
  for (const auto& q : qs) {
    Eigen::MatrixXd J(3, P), Jq(3, dof);
    for (int k = 0; k < P; ++k) {
      Eigen::VectorXd lp = lengths, lm = lengths, zp = zero, zm = zero, sp = zero, sm = zero;
      const double h = k < nl ? 1e-3 : 1e-6;
      if (k < nl) lp[k] += h, lm[k] -= h;
      else if (k < nl + dof) zp[k - nl] += h, zm[k - nl] -= h;
      else sp[k - nl - dof] += h, sm[k - nl - dof] -= h;
      J.col(k) = (endAt(model, lp, zp, sp, q) - endAt(model, lm, zm, sm, q)) / (2 * h);
    }
    for (int j = 0; j < dof; ++j) {
      Eigen::VectorXd qp = q, qm = q;
      qp[j] += 1e-6, qm[j] -= 1e-6;
      Jq.col(j) = (endAt(model, lengths, zero, zero, qp) - endAt(model, lengths, zero, zero, qm)) / 2e-6;
    }
    const Eigen::Matrix3d S = o.position_sigma_mm * o.position_sigma_mm * Eigen::Matrix3d::Identity() +
                              o.angle_sigma_rad * o.angle_sigma_rad * Jq * Jq.transpose();
    A += J.transpose() * S.inverse() * J;
  }
  const Eigen::MatrixXd C = A.inverse();
  return std::sqrt(C.topLeftCorner(nl, nl).trace() / nl);
}

}  // namespace

TEST_CASE("design: the criterion equals the Fisher information by central differences") {
  const ModelDescription model = builtin::byName("dh6");
  DesignOptions o;
  o.bodies = 1;
  o.touches = 6;
  o.candidates = 120;
  o.random_sets = 0;
  const DesignResult r = designProtocol(model, o, {});
  REQUIRE(r.chosen.size() == 6);
  // Compared on the model's default body, whose postures at the chosen points the design returns.
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::VectorXd> qs;
  std::vector<HeldJoints> held;
  for (const auto& c : r.chosen) points.push_back(c.position_mm), qs.push_back(c.q_nominal), held.push_back(c.held);
  Eigen::VectorXd per_length;
  int reached = 0;
  const double ours = protocolCriterion(model, {model.defaults()}, points, o, &per_length, &reached, held);
  CHECK(reached == 1);
  const double theirs = criterionByDifferences(model, model.defaults(), qs, o);
  CHECK(ours == test::relative(theirs, 1e-5));
  CHECK(per_length.size() == static_cast<Eigen::Index>(model.parameters.size()));
}

TEST_CASE("design: better than the thesis rig's points and than the median random set, deterministic") {
  const ModelDescription model = builtin::byName("dh6");
  // configs/simulate_demo.json's calibration points C1..C12 (the thesis rig).
  const std::vector<Eigen::Vector3d> rig = {{600, 600, 600},  {100, 900, 800},  {600, 1000, 400}, {-100, 800, 500},
                                            {900, 700, 1100}, {800, 1000, 1100}, {300, 1000, 500}, {300, 900, 1100},
                                            {500, 500, 900},  {-300, 700, 700}, {750, 650, 500},  {-200, 1000, 600}};
  DesignOptions o;
  o.bodies = 4;
  o.candidates = 1000;
  o.check_bodies = 20;
  o.random_sets = 20;
  const DesignResult r = designProtocol(model, o, rig);
  REQUIRE(r.chosen.size() == 12);
  REQUIRE(r.random_criteria_mm.size() == 20);
  CHECK(r.baseline_bodies >= 1);
  MESSAGE("designed ", r.criterion_mm, " mm, thesis rig ", r.baseline_criterion_mm, " mm, random median ",
          r.random_criteria_mm[10], " mm");
  CHECK(r.criterion_mm < r.baseline_criterion_mm / 2);
  CHECK(r.criterion_mm < r.random_criteria_mm.front());
  for (const auto& c : r.chosen) CHECK(c.position_mm.z() >= o.min_height_mm);
  // The same seed gives the same points.
  const DesignResult again = designProtocol(model, o, rig);
  REQUIRE(again.chosen.size() == r.chosen.size());
  for (std::size_t k = 0; k < r.chosen.size(); ++k) CHECK(again.chosen[k].position_mm == r.chosen[k].position_mm);
  CHECK_THROWS_WITH(designProtocol(model, DesignOptions{0}, rig), "design: --touches: expected at least 1, got 0");
}

TEST_CASE("design: bodies it never saw make every designed point on the nominal posture's branch") {
  const ModelDescription model = builtin::byName("dh6");
  DesignOptions o;
  o.bodies = 4;
  o.candidates = 1000;
  o.random_sets = 1;
  // Another population, drawn like the design's own (another seed): how often a body cannot make a
  // designed point, or makes it on another branch of the inverse kinematics (some joint more than
  // max_branch_rad from the nominal posture: through a singular posture, in the simulator).
  DesignOptions other = o;
  other.bodies = 200;
  other.seed = 77;
  const std::vector<Eigen::VectorXd> unseen = designPopulation(model, other);
  auto offBranch = [&](const DesignResult& r) {
    int off = 0, total = 0;
    for (const auto& lengths : unseen) {
      for (const auto& c : r.chosen) {
        Eigen::VectorXd q;
        ++total;
        if (!touchPosture(model, lengths, c.position_mm, q, c.held) || (q - c.q_nominal).cwiseAbs().maxCoeff() > o.max_branch_rad) ++off;
      }
    }
    return static_cast<double>(off) / total;
  };
  DesignOptions unchecked = o;
  unchecked.check_bodies = 0;
  const double with_check = offBranch(designProtocol(model, o, {})), without = offBranch(designProtocol(model, unchecked, {}));
  MESSAGE("designed points off the nominal branch or out of reach for 200 unseen bodies: " << 100 * with_check
                                                                                          << " % (checked on 200 bodies), "
                                                                                          << 100 * without
                                                                                          << " % (4 bodies only)");
  CHECK(with_check <= 0.005);
  CHECK(without > with_check);
}

TEST_CASE("design: posture instructions lower the bound, and each is a held angle the posture keeps") {
  const ModelDescription model = builtin::byName("dh6");
  DesignOptions o;
  o.bodies = 4;
  o.candidates = 1000;
  o.check_bodies = 20;
  o.random_sets = 0;
  DesignOptions points_only = o;
  points_only.posture_instructions = false;
  const DesignResult with = designProtocol(model, o, {}), without = designProtocol(model, points_only, {});
  MESSAGE("predicted RMS sigma of the lengths: ", with.criterion_mm, " mm with posture instructions, ", without.criterion_mm,
          " mm with the points alone");
  CHECK(with.criterion_mm < 0.8 * without.criterion_mm);
  for (const auto& c : without.chosen) CHECK(c.held.empty());
  int instructed = 0;
  for (const auto& c : with.chosen) {
    instructed += c.held.empty() ? 0 : 1;
    for (const auto& [j, v] : c.held) {
      const std::string& name = model.joints[static_cast<std::size_t>(j)].name;
      CHECK((name == "elbow_flexion" || name == "wrist_hinge"));
      // Told to 5°, inside the range, and kept by the nominal posture.
      CHECK(std::abs(v / o.instruction_step_rad - std::round(v / o.instruction_step_rad)) < 1e-9);
      CHECK(c.q_nominal[j] == v);
    }
    // The instructed posture reaches the point, for the nominal body and for an unseen one.
    Eigen::VectorXd q;
    REQUIRE(touchPosture(model, model.defaults(), c.position_mm, q, c.held));
    CHECK((q - c.q_nominal).norm() < 1e-6);
    Chain chain(model);
    chain.setParameters(model.defaults() * 1.05);
    REQUIRE(touchPosture(model, model.defaults() * 1.05, c.position_mm, q, c.held));
    ChainData data(chain);
    forwardKinematics(chain, data, q);
    CHECK((data.endPosition() - c.position_mm).norm() < 1e-6);
    for (const auto& [j, v] : c.held) CHECK(q[j] == v);
    // Followed 2σ off either way, the instruction still makes the point on the same branch.
    for (const double sign : {-2.0, 2.0}) {
      HeldJoints off = c.held;
      for (auto& [j, v] : off) v += sign * o.instruction_sigma_rad;
      Eigen::VectorXd qo;
      CHECK(touchPosture(model, model.defaults(), c.position_mm, qo, off));
      CHECK((qo - c.q_nominal).cwiseAbs().maxCoeff() <= o.max_branch_rad);
    }
  }
  CHECK(instructed > 0);
}
