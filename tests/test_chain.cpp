// Forward kinematics against the thesis' closed forms, model relations, Jacobians against
// central finite differences, and the inverse kinematics.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/model.hpp"
#include <nlohmann/json.hpp>
#include "test_support.hpp"

using namespace kincal;
using kincal::builtin::kDeg;

namespace {

Eigen::Matrix<double, 3, 4> dh6HomeClosedForm(const Eigen::VectorXd& p) {
  // Thesis 2.3.3: [[0,1,0,a1],[1,0,0,0],[0,0,-1,d1-a3-a4-d6]] with d1 = shoulder_height,
  // a1 = shoulder_offset, a3 = upper_arm, a4 = forearm, d6 = club.
  Eigen::Matrix<double, 3, 4> T;
  T << 0, 1, 0, p[1], 1, 0, 0, 0, 0, 0, -1, p[0] - p[2] - p[3] - p[4];
  return T;
}

}  // namespace

TEST_CASE("dh6 at home equals the thesis closed form for 100 random parameter sets") {
  Chain chain(builtin::dh6());
  ChainData data(chain);
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd p = test::randomParameters(chain, rng, 0.3);
    chain.setParameters(p);
    forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
    const Eigen::Matrix<double, 3, 4> expected = dh6HomeClosedForm(p);
    CHECK((data.base_T.back() - expected).cwiseAbs().maxCoeff() < 1e-12);
  }
  // The thesis subject: the club head 40 mm below the floor plane at home, at x = a1.
  chain.setParameters(chain.model().defaults());
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
  CHECK(data.endPosition().x() == doctest::Approx(230.0).epsilon(1e-15));
  CHECK(data.endPosition().z() == doctest::Approx(-40.0).epsilon(1e-15));
}

TEST_CASE("dh12 at home ends at (a3, a6 + a9 + d12, a2); DOF 12 does not move the end; dh11 = dh12") {
  Chain twelve(builtin::dh12());
  Chain eleven(builtin::dh11());
  ChainData d12(twelve), d11(eleven);
  std::mt19937_64 rng(2);
  CHECK(twelve.dof() == 12);
  CHECK(eleven.dof() == 11);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd p = test::randomParameters(twelve, rng, 0.3);
    twelve.setParameters(p);
    eleven.setParameters(p);
    forwardKinematics(twelve, d12, Eigen::VectorXd::Zero(12));
    const Eigen::Vector3d expected(p[1], p[2] + p[3] + p[4], p[0]);
    CHECK((d12.endPosition() - expected).norm() < 1e-12);

    const Eigen::VectorXd q = test::randomPosture(twelve, rng);
    forwardKinematics(twelve, d12, q);
    const Eigen::Vector3d p_end = d12.endPosition();
    Eigen::VectorXd q_turned = q;
    q_turned[11] += std::uniform_real_distribution<double>(-3.0, 3.0)(rng);
    forwardKinematics(twelve, d12, q_turned);
    CHECK((d12.endPosition() - p_end).norm() < 1e-9);

    Eigen::VectorXd q_home12 = q;
    q_home12[11] = 0.0;
    forwardKinematics(twelve, d12, q_home12);
    forwardKinematics(eleven, d11, q.head(11));
    CHECK((d11.base_T.back() - d12.base_T.back()).cwiseAbs().maxCoeff() < 1e-12);
  }
}

TEST_CASE("dh4 equals dh6 with the wrist at home, at random postures") {
  Chain six(builtin::dh6());
  Chain four(builtin::dh4());
  ChainData d6(six), d4(four);
  std::mt19937_64 rng(3);
  REQUIRE(four.dof() == 4);
  for (int trial = 0; trial < 1000; ++trial) {
    const Eigen::VectorXd p = test::randomParameters(six, rng);
    six.setParameters(p);
    four.setParameters(p);
    Eigen::VectorXd q = test::randomPosture(six, rng);
    q[4] = 0.0;  // wrist hinge at home; the club's roll (q6) does not move the end
    forwardKinematics(six, d6, q);
    forwardKinematics(four, d4, q.head(4));
    CHECK((d6.endPosition() - d4.endPosition()).norm() < 1e-9);
  }
  // ...and they differ once the wrist moves (the test can fail).
  Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  q[4] = 0.3;
  forwardKinematics(six, d6, q);
  forwardKinematics(four, d4, q.head(4));
  CHECK((d6.endPosition() - d4.endPosition()).norm() > 100.0);
}

namespace {

/// Central finite differences of the end position with respect to q, theta offsets or parameters.
template <class Setter>
Eigen::Matrix3Xd centralDifferences(Chain& chain, ChainData& data, const Eigen::VectorXd& q, int n, double h,
                                    Setter set) {
  Eigen::Matrix3Xd J(3, n);
  for (int i = 0; i < n; ++i) {
    set(i, +h);
    forwardKinematics(chain, data, q);
    const Eigen::Vector3d plus = data.endPosition();
    set(i, -h);
    forwardKinematics(chain, data, q);
    const Eigen::Vector3d minus = data.endPosition();
    set(i, 0.0);
    J.col(i) = (plus - minus) / (2 * h);
  }
  return J;
}

double relativeError(const Eigen::Matrix3Xd& analytic, const Eigen::Matrix3Xd& numeric) {
  return (analytic - numeric).norm() / std::max(1.0, numeric.norm());
}

}  // namespace

TEST_CASE("joint, theta and body-parameter Jacobians agree with central finite differences") {
  for (const char* name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    Chain chain(builtin::byName(name));
    ChainData data(chain);
    std::mt19937_64 rng(4);
    const int n = chain.dof();
    const int m = chain.parameterCount();
    Eigen::Matrix3Xd J(3, n), Jt(3, n), Jp(3, m);
    for (int trial = 0; trial < 200; ++trial) {
      chain.setParameters(test::randomParameters(chain, rng));
      Eigen::VectorXd offsets(n), scales(n);
      for (int k = 0; k < n; ++k) {
        offsets[k] = std::uniform_real_distribution<double>(-5 * kDeg, 5 * kDeg)(rng);
        scales[k] = std::uniform_real_distribution<double>(0.97, 1.03)(rng);
      }
      chain.setJointOffsets(offsets);
      chain.setJointScales(scales);
      Eigen::VectorXd q = test::randomPosture(chain, rng);
      forwardKinematics(chain, data, q);
      jointJacobian(chain, data, J);
      thetaJacobian(chain, data, Jt);
      parameterJacobian(chain, data, Jp);

      Eigen::Matrix3Xd Jq_num(3, n);
      for (int i = 0; i < n; ++i) {
        Eigen::VectorXd qp = q, qm = q;
        qp[i] += 1e-6;
        qm[i] -= 1e-6;
        forwardKinematics(chain, data, qp);
        const Eigen::Vector3d plus = data.endPosition();
        forwardKinematics(chain, data, qm);
        Jq_num.col(i) = (plus - data.endPosition()) / 2e-6;
      }
      CHECK(relativeError(J, Jq_num) < 1e-6);

      Eigen::VectorXd off = offsets;
      const Eigen::Matrix3Xd Jt_num = centralDifferences(chain, data, q, n, 1e-6, [&](int i, double h) {
        off[i] = offsets[i] + h;
        chain.setJointOffsets(off);
      });
      CHECK(relativeError(Jt, Jt_num) < 1e-6);

      Eigen::VectorXd par = chain.parameters();
      const Eigen::VectorXd par0 = par;
      const Eigen::Matrix3Xd Jp_num = centralDifferences(chain, data, q, m, 1e-3, [&](int i, double h) {
        par[i] = par0[i] + h;
        chain.setParameters(par);
      });
      CHECK(relativeError(Jp, Jp_num) < 1e-6);
      // The body-parameter Jacobian is exact: the end position is linear in the lengths.
      forwardKinematics(chain, data, q);
      const Eigen::Vector3d p0 = data.endPosition();
      Eigen::VectorXd shifted = par0;
      shifted.array() += 37.0;
      chain.setParameters(shifted);
      forwardKinematics(chain, data, q);
      CHECK((data.endPosition() - (p0 + Jp * Eigen::VectorXd::Constant(m, 37.0))).norm() < 1e-9);
      chain.setParameters(par0);
    }
  }
}

TEST_CASE("frozen joints ignore q, have a zero Jacobian column and stay put in the IK") {
  Chain chain(builtin::dh6());
  ChainData data(chain);
  chain.freezeJoint(4, 0.0);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(6);
  q[4] = 1.0;
  forwardKinematics(chain, data, q);
  CHECK(data.q[4] == 0.0);
  CHECK((data.endPosition() - Eigen::Vector3d(230, 0, -40)).norm() < 1e-12);
  Eigen::Matrix3Xd J(3, 6);
  jointJacobian(chain, data, J);
  CHECK(J.col(4).norm() == 0.0);
  CHECK(J.col(3).norm() > 100.0);
  chain.releaseJoint(4);
  forwardKinematics(chain, data, q);
  CHECK((data.endPosition() - Eigen::Vector3d(230, 0, -40)).norm() > 100.0);
  CHECK_THROWS_WITH_AS(chain.freezeJoint(6), "dh6: freezeJoint: joint 7 does not exist; expected 1..6", InputError);
}

TEST_CASE("inverse kinematics reaches 1000 random reachable points inside the joint limits") {
  for (const char* name : {"dh6", "dh12", "dh4"}) {
    CAPTURE(name);
    Chain chain(builtin::byName(name));
    ChainData data(chain);
    std::mt19937_64 rng(5);
    const Eigen::Map<const Eigen::VectorXd> start(chain.model().start_posture.data(), chain.dof());
    const int points = 1000;
    int reached = 0;
    double worst = 0.0;
    for (int trial = 0; trial < points; ++trial) {
      const Eigen::VectorXd q_true = test::randomPosture(chain, rng);
      forwardKinematics(chain, data, q_true);
      const Eigen::Vector3d target = data.endPosition();
      const IkResult result = inverseKinematics(chain, data, target, start);
      forwardKinematics(chain, data, result.q);
      const double miss = (data.endPosition() - target).norm();
      worst = std::max(worst, miss);
      bool inside = true;
      for (int k = 0; k < chain.dof(); ++k) {
        inside = inside && result.q[k] >= chain.lowerLimits()[k] && result.q[k] <= chain.upperLimits()[k];
      }
      if (miss < 1e-6 && inside && result.converged) ++reached;
    }
    CAPTURE(worst);
    CHECK(reached == points);
  }
}

TEST_CASE("inverse kinematics refuses unreachable points with a message that says why") {
  // A planar two-link arm (300 mm + 200 mm), both joints limited to 0..90 degrees.
  const ModelDescription planar = modelDescriptionFromJson(
      nlohmann::json::parse(R"({"name": "planar",
        "joints": [{"a": 300, "alpha": 0, "min": 0, "max": "pi/2"}, {"a": 200, "alpha": 0, "min": 0, "max": "pi/2"}]})"),
      "planar");
  Chain chain(planar);
  ChainData data(chain);
  const Eigen::Vector2d start(0.2, 0.2);
  // Beyond the 500 mm reach: 400 mm left, with or without limits.
  CHECK_THROWS_WITH_AS(inverseKinematics(chain, data, Eigen::Vector3d(900, 0, 0), start),
                       "inverse kinematics (planar): target (900.000, 0.000, 0.000) mm is out of reach; the closest "
                       "end position is 400.000 mm away, even without joint limits 400.000 mm (hint: move the point "
                       "closer to the subject)",
                       UnreachableError);
  // At -45 degrees: reachable with q1 = -45 deg, outside its range; inside, the closest end position
  // is the stretched arm at q = 0, 2·500·sin(22.5°) = 382.683 mm away.
  const double r = 500 * std::sqrt(0.5);
  CHECK_THROWS_WITH_AS(inverseKinematics(chain, data, Eigen::Vector3d(r, -r, 0), start),
                       "inverse kinematics (planar): target (353.553, -353.553, 0.000) mm is reachable only outside "
                       "the joint limits; inside them the closest end position is 382.683 mm away (hint: move the "
                       "point or widen the model's ranges of motion)",
                       UnreachableError);
  IkOptions free_options;
  free_options.respect_limits = false;
  const IkResult free_result = inverseKinematics(chain, data, Eigen::Vector3d(r, -r, 0), start, free_options);
  CHECK(free_result.residual_mm < 1e-6);
  // A point inside the limits is reached, and the posture found is inside them.
  const IkResult inside = inverseKinematics(chain, data, Eigen::Vector3d(300, 200, 0), start);
  CHECK(inside.residual_mm < 1e-6);
  CHECK(inside.q.minCoeff() >= 0.0);

  // The golfer: a point 5 m in front is out of reach, and the message says how far.
  Chain golfer(builtin::dh6());
  ChainData golfer_data(golfer);
  const Eigen::Map<const Eigen::VectorXd> golfer_start(golfer.model().start_posture.data(), 6);
  CHECK_THROWS_WITH_AS(inverseKinematics(golfer, golfer_data, Eigen::Vector3d(0, 5000, 1000), golfer_start),
                       doctest::Contains("inverse kinematics (dh6): target (0.000, 5000.000, 1000.000) mm is out of "
                                         "reach; the closest end position is"),
                       UnreachableError);
}

TEST_CASE("bad parameter and posture input gets a clear error") {
  Chain chain(builtin::dh6());
  CHECK_THROWS_WITH_AS(chain.setParameter("forarm", 300),
                       "dh6: unknown parameter \"forarm\"; known: shoulder_height (d1), shoulder_offset (a1), "
                       "upper_arm (a3), forearm (a4), club (d6)",
                       InputError);
  chain.setParameter("a4", 300);  // thesis alias
  CHECK(chain.parameters()[builtin::kForearm] == 300);
  CHECK_THROWS_WITH_AS(chain.checkPosture(Eigen::VectorXd::Zero(5), "test"),
                       "test: wrong number of joint values for dh6; expected 6, got 5", InputError);
  Eigen::VectorXd bad = Eigen::VectorXd::Zero(6);
  bad[2] = std::nan("");
  CHECK_THROWS_WITH_AS(chain.checkPosture(bad, "test"), "test: joint 3 is not a finite number", InputError);
  CHECK_THROWS_WITH_AS(chain.setParameters(Eigen::VectorXd::Zero(4)),
                       doctest::Contains("wrong number of body parameters; expected 5"), InputError);
}

TEST_CASE("forward kinematics' sincos cache and updatePositions give the bits of a fresh evaluation") {
  std::mt19937_64 rng(77);
  for (const auto& model : {builtin::dh6(), builtin::dh12(), builtin::dh11(), builtin::dh4()}) {
    CAPTURE(model.name);
    Chain chain(model);
    ChainData reused(chain);
    reused.reuse_trig = true;
    for (int trial = 0; trial < 200; ++trial) {
      const Eigen::VectorXd q = test::randomPosture(chain, rng);
      // The same posture twice in the reused workspace (the second reuses the sines and cosines),
      // against a fresh workspace: equal bit for bit.
      forwardKinematics(chain, reused, q);
      forwardKinematics(chain, reused, q);
      ChainData fresh(chain);
      forwardKinematics(chain, fresh, q);
      for (std::size_t k = 0; k < fresh.base_T.size(); ++k) CHECK((reused.base_T[k].array() == fresh.base_T[k].array()).all());
      // Other lengths, same posture: updatePositions on the old frames equals a fresh evaluation.
      chain.setParameters(test::randomParameters(chain, rng, 0.3));
      updatePositions(chain, reused.base_T);
      ChainData again(chain);
      forwardKinematics(chain, again, q);
      for (std::size_t k = 0; k < again.base_T.size(); ++k) CHECK((reused.base_T[k].array() == again.base_T[k].array()).all());
      // A posture with one joint exactly at home (delta 0) after a cached one: the home's exact
      // values, not the cache.
      Eigen::VectorXd q0 = q;
      q0[0] = 0.0;
      forwardKinematics(chain, reused, q0);
      ChainData home(chain);
      forwardKinematics(chain, home, q0);
      for (std::size_t k = 0; k < home.base_T.size(); ++k) CHECK((reused.base_T[k].array() == home.base_T[k].array()).all());
    }
  }
}
