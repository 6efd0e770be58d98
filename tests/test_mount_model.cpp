// The mount model: gyro rates from joint rates and back, against numerical differentiation of the
// link rotations and against analytic joint-angle trajectories.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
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
        CHECK(omega[static_cast<Eigen::Index>(g)] == test::relative(expected, 1e-7));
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

// ---- MountSolver against the straightforward solve it replaces ---------------------------------

namespace {

/// The solve as it was before the workspace kernels: forward kinematics, the mount matrix, Eigen's
/// ColPivHouseholderQR (threshold 1e-10) per sample, the same integration loop.
struct ReferenceSolver {
  const Chain& chain;
  std::vector<GyroMount> mounts;
  std::string where;
  ChainData data{chain};
  double rcond = -1;

  Eigen::VectorXd solve(const Eigen::VectorXd& q, const Eigen::VectorXd& omega) {
    forwardKinematics(chain, data, q);
    Eigen::MatrixXd M(static_cast<Eigen::Index>(mounts.size()), chain.dof());
    mountMatrix(chain, data, mounts, M);
    Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(M);
    qr.setThreshold(1e-10);
    int need = 0;
    for (int k = 0; k < chain.dof(); ++k) need += chain.isFrozen(k) ? 0 : 1;
    const Eigen::Index k = std::min<Eigen::Index>(need, std::min(M.rows(), M.cols()));
    const auto diag = qr.matrixQR().diagonal().head(k).cwiseAbs();
    rcond = k > 0 && diag.maxCoeff() > 0 ? diag.minCoeff() / diag.maxCoeff() : 0.0;
    if (qr.rank() < need) {
      std::string posture;
      for (Eigen::Index j = 0; j < data.q.size(); ++j) posture += format("%s%.6g", j ? ", " : "", data.q[j]);
      throw InputError(format("%s: the gyros do not determine the joint rates; expected rank %d, got %d at q = [%s] "
                              "(hint: every free joint needs a gyro on or beyond its link with an axis not "
                              "perpendicular to it)",
                              where.c_str(), need, static_cast<int>(qr.rank()), posture.c_str()));
    }
    Eigen::VectorXd dq = qr.solve(omega);
    for (int j = 0; j < chain.dof(); ++j) {
      if (chain.isFrozen(j)) dq[j] = 0.0;
    }
    return dq;
  }

  /// `quiet` (when given): the steps of one solve, at the Euler prediction, whose rates and
  /// condition estimate also start the next step.
  Eigen::MatrixXd integrate(const Eigen::VectorXd& t, const Eigen::MatrixXd& omega, const Eigen::VectorXd& q0,
                            Eigen::VectorXd& rc, const std::vector<unsigned char>* quiet = nullptr) {
    const Eigen::Index n = t.size();
    Eigen::MatrixXd q(n, chain.dof());
    rc.resize(n);
    q.row(0) = q0.transpose();
    Eigen::VectorXd qi = q0, rate_prev = solve(qi, omega.row(0).transpose()), pred, rate_pred;
    rc[0] = rcond;
    for (Eigen::Index i = 1; i < n; ++i) {
      const double dt = t[i] - t[i - 1];
      pred = qi + dt * rate_prev;
      rate_pred = solve(pred, omega.row(i).transpose());
      if (quiet && (*quiet)[static_cast<std::size_t>(i)]) {
        qi += 0.5 * dt * (rate_prev + rate_pred);
        rate_prev = rate_pred;
      } else {
        pred = qi + 0.5 * dt * (rate_prev + rate_pred);
        rate_pred = solve(pred, omega.row(i).transpose());
        qi += 0.5 * dt * (rate_prev + rate_pred);
        rate_prev = solve(qi, omega.row(i).transpose());
      }
      rc[i] = rcond;
      q.row(i) = qi.transpose();
    }
    return q;
  }
};

/// Gyro rates of `mounts` for the motion q0 + m.q(t), 1 kHz over `seconds`.
void simulateRates(const Chain& chain, const std::vector<GyroMount>& mounts, const Motion& m, const Eigen::VectorXd& q0,
                   double seconds, Eigen::VectorXd& t, Eigen::MatrixXd& omega) {
  const auto n = static_cast<Eigen::Index>(seconds * 1000.0) + 1;
  t.resize(n);
  omega.resize(n, static_cast<Eigen::Index>(mounts.size()));
  MountSolver forward(chain, mounts, "forward");
  for (Eigen::Index i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) / 1000.0;
    omega.row(i) = forward.forward(q0 + m.q(t[i]), m.dq(t[i])).transpose();
  }
}

struct Agreement {
  double angles = 0;  // max |q − q_ref| / max(1, max |q_ref|)
  double rcond = 0;   // max |rcond − rcond_ref| / rcond_ref
  double min_rcond = 0;
  long shortcut = 0, qr = 0;  // solves by the block-triangular shortcut and by the QR
};

Agreement compareWithReference(const Chain& chain, const std::vector<GyroMount>& mounts, const Motion& m,
                               const Eigen::VectorXd& q0, double seconds) {
  Eigen::VectorXd t, rc, rc_ref;
  Eigen::MatrixXd omega;
  simulateRates(chain, mounts, m, q0, seconds, t, omega);
  MountSolver solver(chain, mounts, "solve");
  const Eigen::MatrixXd q = solver.integrate(t, omega, q0, &rc);
  ReferenceSolver reference{chain, mounts, "solve"};
  const Eigen::MatrixXd q_ref = reference.integrate(t, omega, q0, rc_ref);
  Agreement a;
  a.angles = (q - q_ref).cwiseAbs().maxCoeff() / std::max(1.0, q_ref.cwiseAbs().maxCoeff());
  a.rcond = ((rc - rc_ref).array().abs() / rc_ref.array()).maxCoeff();
  a.min_rcond = rc_ref.minCoeff();
  a.shortcut = solver.shortcutSolves();
  a.qr = solver.qrSolves();
  CHECK(solver.lastRcond() == rc[rc.size() - 1]);
  return a;
}

}  // namespace

TEST_CASE("integrate agrees with the per-sample QR solve: angles to rounding, the same condition estimate") {
  for (const std::string name : {"dh6", "dh4", "dh12", "dh11"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    Motion m = motion(chain.dof(), 0.3);
    Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), chain.dof());
    const Agreement a = compareWithReference(chain, model.gyros, m, q0, 1.5);
    MESSAGE(name << ": angles " << a.angles << " relative, rcond " << a.rcond << " relative (min " << a.min_rcond
                 << "); shortcut " << a.shortcut << ", QR " << a.qr);
    CHECK(a.angles < 1e-12);
    CHECK(a.rcond < 1e-8);
    // Every shipped gyro set is block triangular by link: no solve needs the QR on this motion.
    CHECK(a.shortcut == 3 * 1500 + 1);
    CHECK(a.qr == 0);
  }
}

TEST_CASE("quiet steps take one solve, at the prediction: the reference's angles, two solves fewer each") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), 6);
  Eigen::VectorXd t, rc, rc_ref, rc_none;
  Eigen::MatrixXd omega;
  simulateRates(chain, model.gyros, motion(6, 0.3), q0, 1.5, t, omega);
  std::vector<unsigned char> quiet(static_cast<std::size_t>(t.size()), 0);
  long quiet_count = 0;
  for (std::size_t i = 1; i < quiet.size(); ++i) {
    quiet[i] = i % 3 != 0;
    quiet_count += quiet[i];
  }
  MountSolver solver(chain, model.gyros, "solve");
  const Eigen::MatrixXd q = solver.integrate(t, omega, q0, &rc, quiet);
  CHECK(solver.shortcutSolves() == 3 * 1500 + 1 - 2 * quiet_count);
  ReferenceSolver reference{chain, model.gyros, "solve"};
  const Eigen::MatrixXd q_ref = reference.integrate(t, omega, q0, rc_ref, &quiet);
  CHECK((q - q_ref).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(((rc - rc_ref).array().abs() / rc_ref.array()).maxCoeff() < 1e-8);
  // No step quiet: the bits of the plain integrate; and the two schemes differ on this motion.
  const Eigen::MatrixXd q_plain = solver.integrate(t, omega, q0, &rc_none);
  CHECK(solver.integrate(t, omega, q0, &rc_none, std::vector<unsigned char>(quiet.size(), 0)) == q_plain);
  CHECK((q - q_plain).cwiseAbs().maxCoeff() > 1e-12);
  CHECK_THROWS_WITH_AS(solver.integrate(t, omega, q0, nullptr, std::vector<unsigned char>(3, 0)),
                       "solve: integrate: 3 quiet-step flags for 1501 samples; expected one per sample", InputError);
}

TEST_CASE("quietSteps: a step is quiet when dt times the largest gyro rate at either end is within the angle") {
  Eigen::VectorXd t(6);
  t << 0.0, 0.001, 0.002, 0.003, 0.004, 0.014;
  Eigen::MatrixXd omega(6, 2);
  omega << 0.0, 0.0,     //
      0.5, -1.0,         // step 1: 1e-3 * 1.0 = 1e-3, quiet at 1e-3
      0.2, 1.2,          // step 2: 1.2e-3, not quiet
      0.1, -0.3,         // step 3: 1e-3 * max(1.2, 0.3), not quiet
      0.05, 0.08,        // step 4: 1e-3 * 0.3 = 3e-4, quiet
      0.05, 0.09;        // step 5: dt 0.01 * 0.09 = 9e-4, quiet
  const std::vector<unsigned char> quiet = quietSteps(t, omega, 1e-3);
  CHECK(quiet == std::vector<unsigned char>{0, 1, 0, 0, 1, 1});
  CHECK(quietSteps(t, omega, 9.9e-4) == std::vector<unsigned char>{0, 0, 0, 0, 1, 1});
  CHECK_THROWS_WITH_AS(quietSteps(t, omega.topRows(2), 1e-3), "quietSteps: sizes; expected omega with 6 rows, got 2",
                       InputError);
}

TEST_CASE("near a singular posture the solves fall back to the QR, with the same result and estimate") {
  // dh6 with shoulder flexion swept through 90°, where g2 and g3 see joints 2 and 3 in one plane.
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  Motion m = motion(6, 0.1);
  m.phase.setZero();
  m.A[2] = 1.25;  // shoulder flexion from 20° through 90° (at t ≈ 1.47 s)
  m.w[2] = 1.0;
  Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), 6);
  const Agreement a = compareWithReference(chain, model.gyros, m, q0, 1.6);
  MESSAGE("near-singular dh6: angles " << a.angles << ", rcond " << a.rcond << " (min " << a.min_rcond << "); shortcut "
                                       << a.shortcut << ", QR " << a.qr);
  CHECK(a.qr > 0);
  CHECK(a.shortcut > 0);
  CHECK(a.min_rcond < 0.02);  // the reader flags these samples ill_conditioned
  CHECK(a.angles < 1e-10);
  CHECK(a.rcond < 1e-6);
}

TEST_CASE("more gyros than joints and frozen joints: least squares and zero rates as before") {
  const ModelDescription model = builtin::dh6();
  Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), 6);
  Motion m = motion(6, 0.3);
  {
    Chain chain(model);
    std::vector<GyroMount> seven = model.gyros;
    seven.push_back({"g7_forearm_x", 4, Eigen::Vector3d::UnitX()});
    const Agreement a = compareWithReference(chain, seven, m, q0, 0.5);
    CHECK(a.angles < 1e-12);
    CHECK(a.rcond < 1e-8);
    CHECK(a.qr == 3 * 500 + 1);  // not square: the QR every time
  }
  {
    Chain chain(model);
    chain.freezeJoint(5, 0.1);  // the club's roll, seen only by g5
    std::vector<GyroMount> no_roll(model.gyros.begin(), model.gyros.begin() + 4);
    no_roll.push_back(model.gyros[5]);
    m.A[5] = 0.0;
    const Agreement a = compareWithReference(chain, no_roll, m, q0, 0.5);
    CHECK(a.angles < 1e-12);
    CHECK(a.rcond < 1e-8);
    CHECK(a.shortcut == 3 * 500 + 1);  // still block triangular (the general kernel)
  }
}

TEST_CASE("solve and integrate refuse a rank-deficient mount matrix with the QR's message") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  std::vector<GyroMount> twice = model.gyros;
  twice[5].axis = twice[4].axis;  // g6 along the club like g5: joint 5 unseen, at every posture
  Eigen::VectorXd q0 = Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), 6);
  ReferenceSolver reference{chain, twice, "s04: mount model of dh6"};
  std::string expected;
  try {
    reference.solve(q0, Eigen::VectorXd::Zero(6));
  } catch (const InputError& e) {
    expected = e.what();
  }
  REQUIRE(expected.find("expected rank 6, got 5 at q = [0, 0, 0.349066, 0.261799, 0.349066, 0]") != std::string::npos);
  MountSolver solver(chain, twice, "s04: mount model of dh6");
  CHECK_THROWS_WITH_AS(solver.solve(q0, Eigen::VectorXd::Zero(6)), expected.c_str(), InputError);
  const Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(3, 0.0, 0.002);
  CHECK_THROWS_WITH_AS(solver.integrate(t, Eigen::MatrixXd::Zero(3, 6), q0), expected.c_str(), InputError);
}

TEST_CASE("solve: the rates and the condition estimate of the QR at any posture") {
  std::mt19937_64 rng(11);
  for (const std::string name : {"dh6", "dh12"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    MountSolver solver(chain, model.gyros, "solve");
    ReferenceSolver reference{chain, model.gyros, "solve"};
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::VectorXd q = trial == 0 ? Eigen::VectorXd::Zero(chain.dof()) : test::randomPosture(chain, rng);
      const Eigen::VectorXd omega = Eigen::VectorXd::Random(static_cast<Eigen::Index>(model.gyros.size()));
      Eigen::VectorXd expected;
      try {
        expected = reference.solve(q, omega);
      } catch (const InputError&) {
        CHECK_THROWS_AS(solver.solve(q, omega), InputError);
        continue;
      }
      const Eigen::VectorXd dq = solver.solve(q, omega);
      CHECK((dq - expected).norm() <= 1e-9 * std::max(1.0, expected.norm()));
      CHECK(solver.lastRcond() == test::relative(reference.rcond, 1e-9));
    }
  }
}
