// The mount model: gyro rates from joint rates and back, against numerical differentiation of the
// link rotations and against analytic joint-angle trajectories.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/mount_model.hpp"
#include "test_support.hpp"

using namespace kincal;

namespace {

/// Angular velocity of link L in its own frame, by central differences of R_L(q + t·dq).
Eigen::Vector3d numericBodyRate(const Chain& chain, const Eigen::VectorXd& q, const Eigen::VectorXd& dq, int link) {
  ChainData a(chain), b(chain);
  const double h = 1e-6;
  forwardKinematics(chain, a, q - h * dq);
  forwardKinematics(chain, b, q + h * dq);
  ChainData c(chain);
  forwardKinematics(chain, c, q);
  const Eigen::Matrix3d R = c.base_T[static_cast<std::size_t>(link)].leftCols<3>();
  const Eigen::Matrix3d dR = (b.base_T[static_cast<std::size_t>(link)].leftCols<3>() -
                              a.base_T[static_cast<std::size_t>(link)].leftCols<3>()) / (2 * h);
  const Eigen::Matrix3d W = R.transpose() * dR;  // skew(omega_body)
  return {0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1))};
}

/// q(t) = A ∘ sin(w t + phase): several joints moving at once, with analytic rates.
struct Motion {
  Eigen::VectorXd A, w, phase;
  Eigen::VectorXd q(double t) const { return (A.array() * (w.array() * t + phase.array()).sin() - A.array() * phase.array().sin()).matrix(); }
  Eigen::VectorXd dq(double t) const { return (A.array() * w.array() * (w.array() * t + phase.array()).cos()).matrix(); }
};

Motion motion(int dof, double amplitude) {
  Motion m;
  m.A.resize(dof);
  m.w.resize(dof);
  m.phase.resize(dof);
  for (int k = 0; k < dof; ++k) {
    m.A[k] = amplitude * (1.0 + 0.1 * k);
    m.w[k] = 1.0 + 0.37 * k;
    m.phase[k] = 0.3 * k;
  }
  return m;
}

}  // namespace

TEST_CASE("mount matrix rows equal the gyro axis dotted into the numerically differentiated link rate") {
  std::mt19937_64 rng(7);
  for (const char* name : {"dh6", "dh12", "dh4"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    ChainData data(chain);
    Eigen::MatrixXd M(static_cast<Eigen::Index>(model.gyros.size()), chain.dof());
    for (int trial = 0; trial < 5; ++trial) {
      const Eigen::VectorXd q = test::randomPosture(chain, rng);
      Eigen::VectorXd dq = Eigen::VectorXd::Random(chain.dof());
      forwardKinematics(chain, data, q);
      mountMatrix(chain, data, model.gyros, M);
      const Eigen::VectorXd omega = M * dq;
      for (std::size_t g = 0; g < model.gyros.size(); ++g) {
        const double expected = model.gyros[g].axis.dot(numericBodyRate(chain, q, dq, model.gyros[g].link));
        CHECK(omega[static_cast<Eigen::Index>(g)] == doctest::Approx(expected).epsilon(1e-7));
      }
      // The solve inverts the forward model.
      const Eigen::VectorXd back = jointRatesFromGyros(chain, data, model.gyros, omega, "test");
      CHECK((back - dq).norm() < 1e-9);
      CHECK((gyroRates(chain, data, model.gyros, dq) - omega).norm() < 1e-12);
    }
  }
}

TEST_CASE("integrating the solve recovers a multi-joint motion; subtracting gyro angles does not") {
  // dh12's gyros sit one per joint on the joint's own axis. Subtracting the integrated angle of the
  // parent's gyro from the child's would be right if all axes were parallel; here they are not.
  const ModelDescription model = builtin::dh12();
  Chain chain(model);
  const Motion m = motion(chain.dof(), 0.4);
  const double fs = 1000.0, T = 2.0;
  const auto n = static_cast<Eigen::Index>(T * fs) + 1;
  Eigen::VectorXd t(n);
  Eigen::MatrixXd omega(n, static_cast<Eigen::Index>(model.gyros.size()));
  MountSolver forward(chain, model.gyros, "forward");
  for (Eigen::Index i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) / fs;
    omega.row(i) = forward.forward(m.q(t[i]), m.dq(t[i])).transpose();
  }
  MountSolver solver(chain, model.gyros, "solve");
  const Eigen::MatrixXd q = solver.integrate(t, omega, Eigen::VectorXd::Zero(chain.dof()));
  double solve_error = 0, naive_error = 0;
  Eigen::VectorXd gyro_angle = Eigen::VectorXd::Zero(omega.cols());
  for (Eigen::Index i = 0; i < n; ++i) {
    if (i > 0) gyro_angle += 0.5 * (t[i] - t[i - 1]) * (omega.row(i) + omega.row(i - 1)).transpose();
    const Eigen::VectorXd truth = m.q(t[i]);
    solve_error = std::max(solve_error, (q.row(i).transpose() - truth).cwiseAbs().maxCoeff());
    Eigen::VectorXd naive(chain.dof());
    for (int k = 0; k < chain.dof(); ++k) naive[k] = gyro_angle[k] - (k > 0 ? gyro_angle[k - 1] : 0.0);
    naive_error = std::max(naive_error, (naive - truth).cwiseAbs().maxCoeff());
  }
  MESSAGE("max |q - truth|: solve " << solve_error << " rad, naive subtraction " << naive_error << " rad");
  CHECK(solve_error < 1e-5);
  CHECK(naive_error > 0.1);
}

TEST_CASE("on the six-DOF gyro set the per-sample solve tracks a motion of every joint") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  Motion m = motion(chain.dof(), 0.3);
  m.phase.setZero();
  // Start at the natural start posture, away from the home posture's special alignments.
  Eigen::VectorXd q0(6);
  for (int k = 0; k < 6; ++k) q0[k] = model.start_posture[static_cast<std::size_t>(k)];
  const double fs = 1000.0;
  const auto n = static_cast<Eigen::Index>(1.5 * fs) + 1;
  Eigen::VectorXd t(n);
  Eigen::MatrixXd omega(n, 6);
  MountSolver forward(chain, model.gyros, "forward");
  for (Eigen::Index i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) / fs;
    omega.row(i) = forward.forward(q0 + m.q(t[i]), m.dq(t[i])).transpose();
  }
  MountSolver solver(chain, model.gyros, "solve");
  const Eigen::MatrixXd q = solver.integrate(t, omega, q0);
  double err = 0;
  for (Eigen::Index i = 0; i < n; ++i) err = std::max(err, (q.row(i).transpose() - q0 - m.q(t[i])).cwiseAbs().maxCoeff());
  MESSAGE("dh6: max |q - truth| = " << err << " rad");
  CHECK(err < 1e-5);
}

TEST_CASE("a joint no gyro sees is a clear error, as are bad mounts") {
  ModelDescription model = builtin::dh6();
  Chain chain(model);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
  std::vector<GyroMount> five(model.gyros.begin(), model.gyros.begin() + 5);
  CHECK_THROWS_WITH_AS(jointRatesFromGyros(chain, data, five, Eigen::VectorXd::Zero(5), "s01"),
                       "s01: the gyros do not determine the joint rates; expected rank 6, got 5 at q = [0, 0, 0, 0, 0, 0] "
                       "(hint: every free joint needs a gyro on or beyond its link with an axis not perpendicular to it)",
                       InputError);
  // g5 lies along the club (z5), perpendicular to the wrist hinge's axis z4: without g6 the hinge
  // is unseen. g1–g4 with g6 determine everything but the club's roll; freezing the roll is enough.
  std::vector<GyroMount> no_roll(model.gyros.begin(), model.gyros.begin() + 4);
  no_roll.push_back(model.gyros[5]);
  five = no_roll;
  chain.freezeJoint(5, 0.0);
  forwardKinematics(chain, data, Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), 6));
  CHECK_NOTHROW(jointRatesFromGyros(chain, data, five, Eigen::VectorXd::Zero(5), "s01"));

  std::vector<GyroMount> bad = {{"gx", 7, Eigen::Vector3d::UnitZ()}};
  CHECK_THROWS_WITH_AS(MountSolver(chain, bad, "s02"), "s02: gyro 1 (\"gx\"): link out of range; expected 1..6, got 7",
                       InputError);
  bad = {{"gy", 2, Eigen::Vector3d(1, 1, 0)}};
  CHECK_THROWS_WITH_AS(MountSolver(chain, bad, "s03"),
                       "s03: gyro 1 (\"gy\"): axis is not a unit vector; expected norm 1, got 1.4142135623730951",
                       InputError);
}
