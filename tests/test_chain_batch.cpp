// The batch forward kinematics (a whole swing at once) against forwardKinematics sample by sample,
// against Orocos KDL (positions, and speeds through ChainFkSolverVel_recursive), and its own sine
// and cosine at the exact home, large angles and non-finite input.
#include <doctest/doctest.h>

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainfksolvervel_recursive.hpp>
#include <kdl/frames.hpp>
#include <random>

#include "builtin_models.hpp"
#include "kdl_support.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "test_support.hpp"

using namespace kincal;
using kincal::test::toKdl;

namespace {

/// N random postures (N × dof) inside the ranges of motion.
Eigen::MatrixXd randomSwing(const Chain& chain, Eigen::Index count, std::mt19937_64& rng) {
  Eigen::MatrixXd q(count, chain.dof());
  for (Eigen::Index j = 0; j < count; ++j) q.row(j) = test::randomPosture(chain, rng).transpose();
  return q;
}

/// The largest difference between the batch and forwardKinematics sample by sample (mm).
double worstAgainstScalar(const Chain& chain, const Eigen::MatrixXd& q) {
  ChainData data(chain);
  Eigen::MatrixXd end(q.rows(), 3);
  forwardKinematicsBatch(chain, q, end);
  double worst = 0.0;
  for (Eigen::Index j = 0; j < q.rows(); ++j) {
    forwardKinematics(chain, data, q.row(j).transpose());
    worst = std::max(worst, (end.row(j).transpose() - data.endPosition()).cwiseAbs().maxCoeff());
  }
  return worst;
}

}  // namespace

TEST_CASE(
    "batch forward kinematics equals forwardKinematics sample by sample, every shipped model") {
  for (const std::string name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    Chain chain(builtin::byName(name));
    std::mt19937_64 rng(5);
    for (const Eigen::Index count : {Eigen::Index{0}, Eigen::Index{1}, Eigen::Index{63},
                                     Eigen::Index{64}, Eigen::Index{65}, Eigen::Index{2000}}) {
      CAPTURE(count);
      chain.setParameters(test::randomParameters(chain, rng));
      CHECK(worstAgainstScalar(chain, randomSwing(chain, count, rng)) < 1e-9);
    }
  }
}

TEST_CASE("batch forward kinematics keeps offsets, scales and frozen joints, and the exact home") {
  Chain chain(builtin::dh6());
  std::mt19937_64 rng(6);
  // q = 0: the thesis' closed form, exactly (the home's exact right angles, not sincos(pi/2)).
  Eigen::MatrixXd home = Eigen::MatrixXd::Zero(3, 6);
  Eigen::MatrixXd end(3, 3);
  forwardKinematicsBatch(chain, home, end);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
  for (int j = 0; j < 3; ++j) CHECK(end.row(j).transpose() == data.endPosition());
  Eigen::VectorXd offsets(6), scales(6);
  offsets << 0.05, -0.03, 0.02, 0.1, -0.07, 0.0;
  scales << 1.02, 0.97, 1.0, 1.05, 0.99, 1.0;
  chain.setJointOffsets(offsets);
  chain.setJointScales(scales);
  chain.freezeJoint(4, 0.3);
  const Eigen::MatrixXd q = randomSwing(chain, 300, rng);
  CHECK(worstAgainstScalar(chain, q) < 1e-9);
  // Frozen: the q given for joint 5 does not matter.
  Eigen::MatrixXd q2 = q;
  q2.col(4).setConstant(-1.0);
  Eigen::MatrixXd a(300, 3), b(300, 3);
  forwardKinematicsBatch(chain, q, a);
  forwardKinematicsBatch(chain, q2, b);
  CHECK(a == b);
}

TEST_CASE("batch positions and speeds agree with Orocos KDL") {
  for (const std::string name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    Chain chain(builtin::byName(name));
    std::mt19937_64 rng(7);
    chain.setParameters(test::randomParameters(chain, rng));
    const KDL::Chain kdl = toKdl(chain);
    KDL::ChainFkSolverPos_recursive pos_solver(kdl);
    KDL::ChainFkSolverVel_recursive vel_solver(kdl);
    const Eigen::Index count = 500;
    const Eigen::MatrixXd q = randomSwing(chain, count, rng);
    Eigen::MatrixXd rate(count, chain.dof());
    std::normal_distribution<double> normal(0.0, 10.0);  // rad/s, swing-like
    for (Eigen::Index j = 0; j < count; ++j) {
      for (int k = 0; k < chain.dof(); ++k) rate(j, k) = normal(rng);
    }
    Eigen::MatrixXd end(count, 3), end2(count, 3);
    Eigen::VectorXd speed(count);
    forwardKinematicsBatch(chain, q, end);
    forwardKinematicsBatch(chain, q, rate, end2, speed);
    double worst_position = 0.0, worst_speed = 0.0, fastest = 0.0;
    KDL::JntArray q_kdl(kdl.getNrOfJoints());
    KDL::JntArrayVel qv_kdl(kdl.getNrOfJoints());
    for (Eigen::Index j = 0; j < count; ++j) {
      for (int k = 0; k < chain.dof(); ++k) {
        q_kdl(static_cast<unsigned>(k)) = q(j, k);
        qv_kdl.q(static_cast<unsigned>(k)) = q(j, k);
        qv_kdl.qdot(static_cast<unsigned>(k)) = rate(j, k);
      }
      KDL::Frame frame;
      REQUIRE(pos_solver.JntToCart(q_kdl, frame) >= 0);
      KDL::FrameVel frame_vel;
      REQUIRE(vel_solver.JntToCart(qv_kdl, frame_vel) >= 0);
      for (int i = 0; i < 3; ++i) {
        worst_position = std::max(worst_position, std::abs(end(j, i) - frame.p(i)));
        worst_position = std::max(worst_position, std::abs(end2(j, i) - frame.p(i)));
      }
      const double kdl_speed = frame_vel.GetTwist().vel.Norm() * 1e-3;  // mm/s → m/s
      worst_speed = std::max(worst_speed, std::abs(speed[j] - kdl_speed));
      fastest = std::max(fastest, kdl_speed);
    }
    MESSAGE(name << ": worst position " << worst_position << " mm, worst speed " << worst_speed
                 << " m/s (fastest " << fastest << " m/s)");
    CHECK(worst_position < 1e-9);
    CHECK(worst_speed < 1e-9);
    CHECK(fastest > 1.0);  // the speeds are not trivially zero
  }
}

TEST_CASE("batch sine and cosine hold for large and non-finite angles") {
  Chain chain(builtin::dh6());
  std::mt19937_64 rng(8);
  Eigen::MatrixXd q = randomSwing(chain, 200, rng);
  // Several turns, beyond the reduced range (glibc's path), and the far end of both.
  q.col(5) = Eigen::VectorXd::LinSpaced(200, -40.0, 40.0);
  q(0, 5) = 3.0e5;
  q(1, 5) = -1.0e9;
  CHECK(worstAgainstScalar(chain, q) < 1e-9);
  // Both kincal paths against KDL (glibc's sin and cos) at these angles.
  const KDL::Chain kdl = toKdl(chain);
  KDL::ChainFkSolverPos_recursive solver(kdl);
  ChainData data(chain);
  Eigen::MatrixXd batch_end(200, 3);
  forwardKinematicsBatch(chain, q, batch_end);
  double worst = 0.0;
  for (Eigen::Index j = 0; j < q.rows(); ++j) {
    KDL::JntArray q_kdl(kdl.getNrOfJoints());
    q_kdl.data = q.row(j).transpose();
    KDL::Frame frame;
    REQUIRE(solver.JntToCart(q_kdl, frame) >= 0);
    forwardKinematics(chain, data, q.row(j).transpose());
    for (int i = 0; i < 3; ++i) {
      worst = std::max(worst, std::abs(batch_end(j, i) - frame.p(i)));
      worst = std::max(worst, std::abs(data.endPosition()[i] - frame.p(i)));
      for (int m = 0; m < 3; ++m)
        worst = std::max(worst, 1e3 * std::abs(data.endRotation()(i, m) - frame.M(i, m)));
    }
  }
  CHECK(worst < 1e-9);  // 1e-9 mm in position, 1e-12 in rotation
  q(2, 1) = std::numeric_limits<double>::quiet_NaN();
  Eigen::MatrixXd end(200, 3);
  forwardKinematicsBatch(chain, q, end);
  CHECK(std::isnan(end(2, 0)));
  CHECK(std::isfinite(end(3, 0)));
}

TEST_CASE("batch forward kinematics refuses mismatched sizes") {
  Chain chain(builtin::dh6());
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(10, 6), end(10, 3), rate = Eigen::MatrixXd::Zero(10, 6);
  Eigen::VectorXd speed(10);
  Eigen::MatrixXd q_bad = Eigen::MatrixXd::Zero(10, 5), end_bad(9, 3);
  Eigen::VectorXd speed_bad(11);
  CHECK_THROWS_WITH_AS(
      forwardKinematicsBatch(chain, q_bad, end),
      "forwardKinematicsBatch (dh6): q must be N × 6 (one row per sample); got 10 × 5", InputError);
  CHECK_THROWS_WITH_AS(forwardKinematicsBatch(chain, q, end_bad),
                       "forwardKinematicsBatch (dh6): end positions must be 10 × 3; got 9 × 3",
                       InputError);
  CHECK_THROWS_WITH_AS(
      forwardKinematicsBatch(chain, q, q_bad, end, speed),
      "forwardKinematicsBatch (dh6): joint rates must be 10 × 6 like q; got 10 × 5", InputError);
  CHECK_THROWS_WITH_AS(forwardKinematicsBatch(chain, q, rate, end, speed_bad),
                       "forwardKinematicsBatch (dh6): speeds must have 10 entries; got 11",
                       InputError);
}
