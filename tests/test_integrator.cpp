// The posture integrator: the mount solver's angles bit for bit, the truth recovered with the true
// sensor parameters from either side of the zero row, and its sensitivities against central
// differences of the whole integration.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <string>
#include <vector>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/integrator.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/recording.hpp"
#include "integrator_support.hpp"

using namespace kincal;
using namespace kincal::test;

namespace {

/// The analytic sensitivities against central differences of `integrate` over each parameter
/// (fourth order, (−q(+2h) + 8 q(+h) − 8 q(−h) + q(−2h)) / 12h, step h = 1e-4 relative to
/// max(1, |p_j|): truncation O(h⁴), and rounding small enough for the columns of order 1e-4 that
/// the misalignments and some biases have, where the second-order difference with h = 1e-6 is
/// limited to ~1e-6 by rounding): the largest error per column relative to that column's largest
/// entry, over every window mean and requested row.
double sensitivityError(const PostureIntegrator& integrator, const GyroStream& stream,
                        const SensorParameters& p, const IntegrationRequest& request, int dof,
                        int gyros) {
  const IntegrationResult analytic = integrator.integrate(stream, p, request);
  REQUIRE(analytic.window_dq_dp.size() == request.windows.size());
  REQUIRE(analytic.row_dq_dp.size() == request.rows.size());
  IntegrationRequest angles_only = request;
  angles_only.sensitivities = false;
  const Eigen::VectorXd p0 = p.pack();
  double worst = 0.0;
  for (Eigen::Index j = 0; j < p0.size(); ++j) {
    const double h = 1e-4 * std::max(1.0, std::abs(p0[j]));
    auto at = [&](double step) {
      Eigen::VectorXd moved = p0;
      moved[j] += step;
      return integrator.integrate(stream, SensorParameters::unpack(moved, dof, gyros), angles_only);
    };
    const IntegrationResult a = at(h), b = at(-h), a2 = at(2 * h), b2 = at(-2 * h);
    CHECK(a.window_dq_dp.empty());
    CHECK(a.row_dq_dp.empty());
    auto difference = [&](const Eigen::VectorXd& p1, const Eigen::VectorXd& m1,
                          const Eigen::VectorXd& p2, const Eigen::VectorXd& m2) {
      return Eigen::VectorXd((8.0 * (p1 - m1) - (p2 - m2)) / (12 * h));
    };
    Eigen::MatrixXd fd(dof,
                       static_cast<Eigen::Index>(request.windows.size() + request.rows.size()));
    Eigen::MatrixXd an(fd.rows(), fd.cols());
    Eigen::Index c = 0;
    for (std::size_t w = 0; w < request.windows.size(); ++w, ++c) {
      fd.col(c) = difference(a.window_q[w], b.window_q[w], a2.window_q[w], b2.window_q[w]);
      an.col(c) = analytic.window_dq_dp[w].col(j);
    }
    for (std::size_t r = 0; r < request.rows.size(); ++r, ++c) {
      const long row = request.rows[r];
      fd.col(c) = difference(a.q.row(row).transpose(), b.q.row(row).transpose(),
                             a2.q.row(row).transpose(), b2.q.row(row).transpose());
      an.col(c) = analytic.row_dq_dp[r].col(j);
    }
    const double scale = fd.cwiseAbs().maxCoeff();
    if (scale == 0.0) {
      CHECK(an.cwiseAbs().maxCoeff() == 0.0);
      continue;
    }
    worst = std::max(worst, (an - fd).cwiseAbs().maxCoeff() / scale);
  }
  return worst;
}

}  // namespace

TEST_CASE(
    "with nominal sensors and the zero row first the angles are the mount solver's, bit for bit") {
  for (const std::string name : {"dh6", "dh12"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    const int gyros = static_cast<int>(model.gyros.size());
    const SensorParameters p = SensorParameters::zero(chain.dof(), gyros);
    SensorParameters motion_start = p;
    motion_start.zero_posture_rad =
        startPosture(model);  // the stream's motion, not the integrator's q0
    const GyroStream stream =
        simulate(chain, model.gyros, motion(chain.dof(), 0.3), motion_start, 1.0, 0);
    PostureIntegrator integrator(chain, model.gyros, "test");
    MountSolver solver(chain, model.gyros, "test");
    Eigen::VectorXd rc;
    const std::vector<unsigned char> quiet = quietSteps(stream.t_s, stream.omega, kQuietStepRad);
    const Eigen::MatrixXd q = solver.integrate(stream.t_s, stream.omega, p.zero_posture_rad, &rc, quiet);
    for (const bool sensitivities : {false, true}) {
      IntegrationRequest request;
      request.sensitivities = sensitivities;
      request.windows.emplace_back(200, 260);
      const IntegrationResult r = integrator.integrate(stream, p, request);
      CHECK(r.q == q);
      CHECK(r.rcond == rc);
      // Without the condition estimates: no rcond, the same bits of everything else.
      const IntegrationResult none = integrator.integrate(stream, p, request, IntegrationScope{.condition = false});
      CHECK(none.rcond.size() == 0);
      CHECK(none.q == r.q);
      CHECK(none.window_q[0] == r.window_q[0]);
      CHECK(none.window_dq_dp.size() == r.window_dq_dp.size());
      if (sensitivities) CHECK(none.window_dq_dp[0] == r.window_dq_dp[0]);
    }
    // The mount solver without rcond: the same angles, and no estimate made (lastRcond is still
    // the one of the solve before).
    const Eigen::VectorXd unit = Eigen::VectorXd::Unit(gyros, 0);
    solver.solve(startPosture(model), unit);
    const double before = solver.lastRcond();
    CHECK(before > 0.0);
    CHECK(before != rc[rc.size() - 1]);
    CHECK(solver.integrate(stream.t_s, stream.omega, p.zero_posture_rad, nullptr, quiet) == q);
    CHECK(solver.lastRcond() == before);
  }
}

TEST_CASE("only the rows the request names: the solver's angles, or the pass's own, NaN beyond them") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const int gyros = static_cast<int>(model.gyros.size());
  const SensorParameters truth_p = someParameters(model, gyros);
  PostureIntegrator integrator(chain, model.gyros, "test");
  const long zero_index = 700;
  const GyroStream stream = simulate(chain, model.gyros, motion(chain.dof(), 0.3), truth_p, 1.5, zero_index);
  const long n = static_cast<long>(stream.t_s.size());
  IntegrationRequest request;
  request.windows.emplace_back(300, 350);
  request.windows.emplace_back(900, 950);
  request.rows.push_back(1000);
  const IntegrationResult all = integrator.integrate(stream, truth_p, request);
  for (const bool condition : {true, false}) {
    CAPTURE(condition);
    const IntegrationResult some =
        integrator.integrate(stream, truth_p, request, IntegrationScope{.condition = condition, .every_row = false});
    CHECK(some.q.topRows(300).array().isNaN().all());
    CHECK(some.q.bottomRows(n - 1001).array().isNaN().all());
    const Eigen::MatrixXd span = some.q.middleRows(300, 701);
    if (condition) {
      // With the estimates the mount solver makes the angles: rows 300..1000 (the first window's
      // first row to the requested row) as the whole pass has them, and everything from them.
      CHECK(span == all.q.middleRows(300, 701));
      CHECK(some.rcond.segment(300, 701) == all.rcond.segment(300, 701));
      CHECK(std::isnan(some.rcond[299]));
      CHECK(std::isnan(some.rcond[1001]));
      for (std::size_t w = 0; w < 2; ++w) {
        CHECK(some.window_q[w] == all.window_q[w]);
        CHECK(some.window_spread[w] == all.window_spread[w]);
        CHECK(some.window_dq_dp[w] == all.window_dq_dp[w]);
      }
      CHECK(some.row_dq_dp[0] == all.row_dq_dp[0]);
    } else {
      // Without them the pass integrates the angles itself: the solver's scheme with the rates of
      // the sensitivity kernel, the same to rounding (the shortcut's and the kernel's solves
      // round differently), and the sensitivities at those angles.
      CHECK(some.rcond.size() == 0);
      const double angles = (span - all.q.middleRows(300, 701)).cwiseAbs().maxCoeff();
      double windows = 0.0, sensitivities = 0.0;
      for (std::size_t w = 0; w < 2; ++w) {
        windows = std::max(windows, (some.window_q[w] - all.window_q[w]).cwiseAbs().maxCoeff());
        windows = std::max(windows, (some.window_spread[w] - all.window_spread[w]).cwiseAbs().maxCoeff());
        sensitivities = std::max(sensitivities, (some.window_dq_dp[w] - all.window_dq_dp[w]).cwiseAbs().maxCoeff());
      }
      sensitivities = std::max(sensitivities, (some.row_dq_dp[0] - all.row_dq_dp[0]).cwiseAbs().maxCoeff());
      MESSAGE("own angles against the solver's: " << angles << " rad, windows " << windows << " rad, dq/dp "
                                                    << sensitivities);
      CHECK(angles > 0.0);  // its own: not the solver's bits
      CHECK(angles < 1e-13);
      CHECK(windows < 1e-13);
      CHECK(sensitivities < 1e-12);
    }
  }
}

TEST_CASE("a pass with its own angles hands a near-singular stretch to the mount solver, with its bits") {
  // dh6 with shoulder flexion swept through 90°, where g2 and g3 see joints 2 and 3 in one plane:
  // the solver's bound fails there and it takes the QR; the pass then takes the solver's angles.
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const int gyros = static_cast<int>(model.gyros.size());
  SensorParameters p = SensorParameters::zero(chain.dof(), gyros);
  p.zero_posture_rad = startPosture(model);
  Motion m = motion(6, 0.1);
  m.phase.setZero();
  m.A[2] = 1.25;  // shoulder flexion from 20° through 90° (at t ≈ 1.2 s after the zero row)
  m.w[2] = 1.0;
  const GyroStream stream = simulate(chain, model.gyros, m, p, 1.6, 0);
  PostureIntegrator integrator(chain, model.gyros, "test");
  IntegrationRequest request;
  request.windows.emplace_back(1400, 1500);
  const IntegrationResult all = integrator.integrate(stream, p, request);
  const IntegrationResult some =
      integrator.integrate(stream, p, request, IntegrationScope{.condition = false, .every_row = false});
  REQUIRE(all.rcond.size() == 1601);
  CHECK(all.rcond.head(1500).minCoeff() < 0.02);  // the reader flags such samples ill_conditioned
  CHECK(some.q.topRows(1500) == all.q.topRows(1500));
  CHECK(some.window_q[0] == all.window_q[0]);
  CHECK(some.window_dq_dp[0] == all.window_dq_dp[0]);
  // The same request on the stream's first second, before the singular posture: its own angles.
  request.windows[0] = {400, 500};
  const IntegrationResult early =
      integrator.integrate(stream, p, request, IntegrationScope{.condition = false, .every_row = false});
  CHECK(early.q.topRows(500) != all.q.topRows(500));
  CHECK((early.q.topRows(500) - all.q.topRows(500)).cwiseAbs().maxCoeff() < 1e-13);
}

TEST_CASE(
    "with the true sensor parameters the true path comes back from either side of the zero row") {
  for (const std::string name : {"dh6", "dh12"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    const int gyros = static_cast<int>(model.gyros.size());
    const SensorParameters truth_p = someParameters(model, gyros);
    PostureIntegrator integrator(chain, model.gyros, "test");
    for (const long zero_index : {0L, 700L}) {
      CAPTURE(zero_index);
      Eigen::MatrixXd truth;
      const GyroStream stream =
          simulate(chain, model.gyros, motion(chain.dof(), 0.3), truth_p, 1.5, zero_index, &truth);
      IntegrationRequest request;
      request.sensitivities = false;
      const IntegrationResult r = integrator.integrate(stream, truth_p, request);
      const long n = static_cast<long>(truth.rows());
      CHECK(r.q.row(zero_index) == truth.row(zero_index));
      const double after =
          (r.q.bottomRows(n - zero_index) - truth.bottomRows(n - zero_index)).cwiseAbs().maxCoeff();
      const double before =
          zero_index > 0
              ? (r.q.topRows(zero_index) - truth.topRows(zero_index)).cwiseAbs().maxCoeff()
              : 0.0;
      // The nominal sensors (only the zero posture right) drift away.
      SensorParameters nominal = SensorParameters::zero(chain.dof(), gyros);
      nominal.zero_posture_rad = truth_p.zero_posture_rad;
      const double nominal_error =
          (integrator.integrate(stream, nominal, request).q - truth).cwiseAbs().maxCoeff();
      MESSAGE(name << ", zero row " << zero_index << ": max |q - truth| before " << before
                   << ", after " << after << " rad; nominal sensors " << nominal_error << " rad");
      CHECK(after < 1e-5);
      CHECK(before < 1e-5);
      if (zero_index > 0) CHECK(before > 0.0);  // the backward half was integrated, not copied
      CHECK(nominal_error > 1e-3);
      CHECK((r.rcond.array() > 0.0).all());
    }
  }
}

TEST_CASE("window means and spreads are those of the angles over the window's rows") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const SensorParameters p = someParameters(model, 6);
  const GyroStream stream = simulate(chain, model.gyros, motion(6, 0.3), p, 0.5, 200);
  PostureIntegrator integrator(chain, model.gyros, "test");
  IntegrationRequest request;
  request.windows = {{150, 260}, {0, 1}, {400, 501}};
  request.rows = {200, 7, 200};
  const IntegrationResult r = integrator.integrate(stream, p, request);
  REQUIRE(r.window_q.size() == 3);
  REQUIRE(r.window_spread.size() == 3);
  for (std::size_t w = 0; w < 3; ++w) {
    const auto [first, last] = request.windows[w];
    const Eigen::MatrixXd block = r.q.middleRows(first, last - first);
    const Eigen::VectorXd mean = block.colwise().mean();
    CHECK((r.window_q[w] - mean).cwiseAbs().maxCoeff() < 1e-15);
    for (int k = 0; k < 6; ++k) {
      const double sd = std::sqrt((block.col(k).array() - mean[k]).square().mean());
      CHECK(r.window_spread[w][k] == test::relative(sd, 1e-12));
    }
  }
  CHECK((r.window_spread[1].array() == 0.0).all());
  // A one-row window's sensitivity is that row's; the zero row's is the identity on q0.
  REQUIRE(r.row_dq_dp.size() == 3);
  CHECK(r.row_dq_dp[0] == r.row_dq_dp[2]);
  Eigen::MatrixXd at_zero = Eigen::MatrixXd::Zero(6, 30);
  at_zero.leftCols(6).setIdentity();
  CHECK(r.row_dq_dp[0] == at_zero);
  CHECK(integrator.parameterCount() == 30);
  const std::vector<std::string> names = integrator.parameterNames();
  REQUIRE(names.size() == 30);
  CHECK(names[0] == "zero_" + model.joints[0].name);
  CHECK(names[6] == "gyro_scale_g1_waist");
  CHECK(names[17] == "gyro_bias_g6_club_z4");
  CHECK(names[18] == "gyro_tilt1_g1_waist");
  CHECK(names[23] == "gyro_tilt1_g6_club_z4");
  CHECK(names[24] == "gyro_tilt2_g1_waist");
  CHECK(names[29] == "gyro_tilt2_g6_club_z4");
}

TEST_CASE("the tilt basis is orthonormal and perpendicular to the axis; zero tilt is the axis") {
  for (const Eigen::Vector3d& u :
       {Eigen::Vector3d(Eigen::Vector3d::UnitZ()), Eigen::Vector3d(Eigen::Vector3d::UnitX()),
        Eigen::Vector3d(0.6, 0.0, 0.8), Eigen::Vector3d(0.48, 0.6, 0.64)}) {
    CAPTURE(u.transpose());
    Eigen::Vector3d t1, t2;
    gyroTiltBasis(u, t1, t2);
    CHECK(std::abs(t1.norm() - 1.0) < 1e-15);
    CHECK(std::abs(t2.norm() - 1.0) < 1e-15);
    CHECK(std::abs(t1.dot(u)) < 1e-15);
    CHECK(std::abs(t2.dot(u)) < 1e-15);
    CHECK(std::abs(t1.dot(t2)) < 1e-15);
    CHECK((u.cross(t1) - t2).norm() < 1e-15);  // right-handed (u, t1, t2)
    CHECK(tiltedGyroAxis(u, 0.0, 0.0) == u);
    // A small tilt m1 turns the axis by |m1| towards t1.
    const Eigen::Vector3d a = tiltedGyroAxis(u, 0.01, 0.0);
    CHECK(std::abs(a.norm() - 1.0) < 1e-15);
    CHECK(std::acos(a.dot(u)) == test::relative(std::atan(0.01), 1e-9));
    CHECK(a.dot(t1) > 0.0);
    CHECK(std::abs(a.dot(t2)) < 1e-15);
  }
  Eigen::Vector3d t1, t2;
  gyroTiltBasis(Eigen::Vector3d::UnitZ(), t1, t2);  // e_k = x: t1 = z × x = y, t2 = z × y = −x
  CHECK((t1 - Eigen::Vector3d::UnitY()).norm() < 1e-15);
  CHECK((t2 + Eigen::Vector3d::UnitX()).norm() < 1e-15);
}

TEST_CASE("with the true misalignments the true path comes back; assuming the nominal axes not") {
  for (const std::string name : {"dh6", "dh12"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    const int gyros = static_cast<int>(model.gyros.size());
    const SensorParameters truth_p = tiltedParameters(model, gyros, 0.02);
    PostureIntegrator integrator(chain, model.gyros, "test");
    for (const long zero_index : {0L, 700L}) {
      CAPTURE(zero_index);
      Eigen::MatrixXd truth;
      const GyroStream stream =
          simulate(chain, model.gyros, motion(chain.dof(), 0.3), truth_p, 1.5, zero_index, &truth);
      IntegrationRequest request;
      request.sensitivities = false;
      const double error = (integrator.integrate(stream, truth_p, request).q - truth).cwiseAbs().maxCoeff();
      // Gains, biases and zero posture right, the axes assumed nominal.
      SensorParameters untilted = truth_p;
      untilted.gyro_tilt.setZero();
      const double untilted_error =
          (integrator.integrate(stream, untilted, request).q - truth).cwiseAbs().maxCoeff();
      MESSAGE(name << ", zero row " << zero_index << ": max |q - truth| " << error
                   << " rad with the true tilts, " << untilted_error << " rad with tilt 0");
      CHECK(error < 1e-5);
      CHECK(untilted_error > 1e-3);
    }
  }
}

TEST_CASE("sensitivities agree with central differences of the integration") {
  for (const std::string name : {"dh6", "dh12", "dh4", "dh11"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    const int gyros = static_cast<int>(model.gyros.size());
    const SensorParameters truth_p = tiltedParameters(model, gyros, 0.02);
    const GyroStream stream =
        simulate(chain, model.gyros, motion(chain.dof(), 0.3), truth_p, 0.6, 250);
    PostureIntegrator integrator(chain, model.gyros, "test");
    IntegrationRequest request;
    request.windows = {{20, 120}, {230, 300}, {480, 600}};
    request.rows = {0, 250, 251, 249, 600};
    // At the truth (consistent rates, tilts of 0.02 rad), away from it, and at zero tilt.
    SensorParameters off = truth_p;
    off.gyro_scale *= -1.0;
    off.gyro_bias.setConstant(0.01);
    off.gyro_tilt *= -1.5;
    SensorParameters untilted = off;
    untilted.gyro_tilt.setZero();
    const double at_truth =
        sensitivityError(integrator, stream, truth_p, request, chain.dof(), gyros);
    const double away = sensitivityError(integrator, stream, off, request, chain.dof(), gyros);
    const double at_zero_tilt =
        sensitivityError(integrator, stream, untilted, request, chain.dof(), gyros);
    MESSAGE(name << ": max relative |dq/dp - central difference| " << at_truth << " at the truth, "
                 << away << " away, " << at_zero_tilt << " at zero tilt");
    CHECK(at_truth < 1e-7);
    CHECK(away < 1e-7);
    CHECK(at_zero_tilt < 1e-7);
  }
}

namespace {

/// Still, then every joint moving (a raised cosine of amplitude A_k over [t0, t0 + T]), then
/// still: steps both quiet and not (kQuietStepRad).
struct HoldMoveHold {
  Eigen::VectorXd A;
  double t0, T;
  double s(double t) const { return std::clamp((t - t0) / T, 0.0, 1.0); }
  Eigen::VectorXd q(double t) const { return A * 0.5 * (1.0 - std::cos(3.141592653589793 * s(t))); }
  Eigen::VectorXd dq(double t) const {
    const double u = s(t);
    return u <= 0.0 || u >= 1.0 ? Eigen::VectorXd::Zero(A.size())
                                : Eigen::VectorXd(A * 0.5 * 3.141592653589793 / T * std::sin(3.141592653589793 * u));
  }
};

}  // namespace

TEST_CASE("sensitivities across quiet and moving steps agree with central differences, both ways from the zero row") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const SensorParameters p = tiltedParameters(model, 6, 0.02);
  HoldMoveHold m{Eigen::VectorXd::LinSpaced(6, 0.5, 0.8), 0.1, 0.3};
  const GyroStream stream = simulate(chain, model.gyros, m, p, 0.6, 200);
  const std::vector<unsigned char> quiet = quietSteps(stream.t_s, stream.omega, kQuietStepRad);
  const long quiet_count = std::count(quiet.begin(), quiet.end(), 1);
  MESSAGE("quiet steps: " << quiet_count << " of " << quiet.size() - 1);
  CHECK(quiet_count > 100);
  CHECK(static_cast<long>(quiet.size()) - 1 - quiet_count > 100);
  PostureIntegrator integrator(chain, model.gyros, "test");
  IntegrationRequest request;
  request.windows = {{10, 60}, {250, 300}, {500, 601}};
  request.rows = {0, 150, 350, 600};
  SensorParameters off = p;
  off.gyro_scale *= -1.0;
  off.gyro_bias.setConstant(0.01);
  const double at_truth = sensitivityError(integrator, stream, p, request, 6, 6);
  const double away = sensitivityError(integrator, stream, off, request, 6, 6);
  MESSAGE("max relative |dq/dp - central difference| " << at_truth << " at the truth, " << away << " away");
  CHECK(at_truth < 1e-7);
  CHECK(away < 1e-7);
}

TEST_CASE(
    "sensitivities with more gyros than joints (least squares), a frozen joint, a dense mount "
    "matrix") {
  const ModelDescription model = builtin::dh6();
  const SensorParameters base = tiltedParameters(model, 6, 0.02);
  {
    // g1 on the shoulder link instead of the waist: one gyro for joints 1 and 2, so M is not block
    // triangular by link (the dense kernel), but still of full rank on this motion.
    Chain chain(model);
    std::vector<GyroMount> moved = model.gyros;
    moved[0] = {"g1_shoulder", 2, Eigen::Vector3d(0.6, 0.0, 0.8)};
    const GyroStream stream = simulate(chain, moved, motion(6, 0.3), base, 0.4, 150);
    PostureIntegrator integrator(chain, moved, "test");
    IntegrationRequest request;
    request.windows = {{10, 60}, {300, 401}};
    request.rows = {0, 400};
    const double error = sensitivityError(integrator, stream, base, request, 6, 6);
    MESSAGE("dh6, g1 on link 2: max relative |dq/dp - central difference| " << error);
    CHECK(error < 1e-7);
  }
  {
    Chain chain(model);
    std::vector<GyroMount> seven = model.gyros;
    seven.push_back({"g7_forearm_x", 4, Eigen::Vector3d::UnitX()});
    SensorParameters truth_p = SensorParameters::zero(6, 7);
    truth_p.zero_posture_rad = base.zero_posture_rad;
    truth_p.gyro_scale.head(6) = base.gyro_scale;
    truth_p.gyro_bias.head(6) = base.gyro_bias;
    truth_p.gyro_scale[6] = 0.02;
    truth_p.gyro_bias[6] = -0.003;
    truth_p.gyro_tilt.head(6) = base.gyro_tilt.head(6);
    truth_p.gyro_tilt.segment(7, 6) = base.gyro_tilt.tail(6);
    truth_p.gyro_tilt[6] = -0.015;
    truth_p.gyro_tilt[13] = 0.025;
    const GyroStream stream = simulate(chain, seven, motion(6, 0.3), truth_p, 0.4, 150);
    PostureIntegrator integrator(chain, seven, "test");
    IntegrationRequest request;
    request.windows = {{10, 60}, {300, 401}};
    request.rows = {0, 400};
    // Away from the truth the rates are inconsistent: the least-squares residual matters.
    SensorParameters off = truth_p;
    off.gyro_scale.setZero();
    off.gyro_bias.setZero();
    off.gyro_tilt *= -1.0;
    const double at_truth = sensitivityError(integrator, stream, truth_p, request, 6, 7);
    const double away = sensitivityError(integrator, stream, off, request, 6, 7);
    MESSAGE("dh6 + g7: max relative |dq/dp - central difference| " << at_truth << " at the truth, "
                                                                   << away << " away");
    CHECK(at_truth < 1e-7);
    CHECK(away < 1e-7);
  }
  {
    Chain chain(model);
    chain.freezeJoint(5, 0.1);
    std::vector<GyroMount> no_roll(model.gyros.begin(), model.gyros.begin() + 4);
    no_roll.push_back(model.gyros[5]);
    Motion m = motion(6, 0.3);
    m.A[5] = 0.0;
    SensorParameters p = SensorParameters::zero(6, 5);
    p.zero_posture_rad = base.zero_posture_rad;
    p.gyro_scale = base.gyro_scale.head(5);
    p.gyro_bias = base.gyro_bias.head(5);
    p.gyro_tilt << base.gyro_tilt.head(5), base.gyro_tilt.segment(6, 5);
    const GyroStream stream = simulate(chain, no_roll, m, p, 0.4, 100);
    PostureIntegrator integrator(chain, no_roll, "test");
    IntegrationRequest request;
    request.windows = {{0, 50}, {200, 401}};
    request.rows = {3, 399};
    const double error = sensitivityError(integrator, stream, p, request, 6, 5);
    MESSAGE("dh6, roll frozen: max relative |dq/dp - central difference| " << error);
    CHECK(error < 1e-7);
    const IntegrationResult r = integrator.integrate(stream, p, request);
    // The frozen joint does not move: its angle is q0's, its only sensitivity is to q0 itself.
    CHECK((r.q.col(5).array() == p.zero_posture_rad[5]).all());
    Eigen::RowVectorXd unit = Eigen::RowVectorXd::Zero(26);
    unit[5] = 1.0;
    CHECK(r.row_dq_dp[1].row(5) == unit);
  }
}

TEST_CASE("each direction's sensitivities stop at its farthest window or row, with the bits of a whole pass") {
  // A request whose windows and rows end well inside the stream on both sides of the zero row, and
  // the same request with the stream's first and last rows added, which walks every step: the
  // sensitivities asked for are the same to the bit. A pass stopped one step short would leave a
  // window's last row, or the row farthest from the zero row, unaccumulated.
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const SensorParameters p = tiltedParameters(model, 6, 0.02);
  const GyroStream stream = simulate(chain, model.gyros, motion(6, 0.3), p, 1.0, 400);
  const long n = static_cast<long>(stream.t_s.size());
  REQUIRE(n > 900);
  PostureIntegrator integrator(chain, model.gyros, "test");
  IntegrationRequest bounded;
  bounded.windows = {{150, 220}, {500, 611}};
  bounded.rows = {120, 640};
  IntegrationRequest whole = bounded;
  whole.rows.push_back(0);
  whole.rows.push_back(n - 1);
  const IntegrationResult a = integrator.integrate(stream, p, bounded);
  const IntegrationResult b = integrator.integrate(stream, p, whole);
  CHECK(a.q == b.q);
  for (std::size_t w = 0; w < bounded.windows.size(); ++w) CHECK(a.window_dq_dp[w] == b.window_dq_dp[w]);
  for (std::size_t r = 0; r < bounded.rows.size(); ++r) CHECK(a.row_dq_dp[r] == b.row_dq_dp[r]);
  // The zero row alone asked for: dq/dp there is [I 0] (dq/dq0 = I).
  IntegrationRequest zero_only;
  zero_only.rows = {400};
  Eigen::MatrixXd unit = Eigen::MatrixXd::Zero(6, integrator.parameterCount());
  unit.leftCols(6).setIdentity();
  CHECK(integrator.integrate(stream, p, zero_only).row_dq_dp[0] == unit);
}

TEST_CASE("the columns of dq/dp asked for have the bits of a request for all; the others are NaN") {
  // dh6 (the block-triangular kernel, which then propagates only the groups asked for) and dh6 with
  // a seventh gyro (least squares: every column computed, the others set to NaN after).
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  for (const int gyros : {6, 7}) {
    CAPTURE(gyros);
    std::vector<GyroMount> mounts = model.gyros;
    if (gyros == 7) mounts.push_back({"g7_forearm_x", 4, Eigen::Vector3d::UnitX()});
    SensorParameters p = SensorParameters::zero(6, gyros);
    p.gyro_scale.setConstant(0.01);
    p.gyro_bias.setConstant(0.002);
    p.gyro_tilt.setConstant(0.01);
    const GyroStream stream = simulate(chain, mounts, motion(6, 0.3), p, 0.6, 100);
    PostureIntegrator integrator(chain, mounts, "test");
    IntegrationRequest all;
    all.windows = {{20, 80}, {300, 420}};
    all.rows = {10, 500};
    IntegrationRequest some = all;
    const int P = integrator.parameterCount();
    some.columns = {6 + gyros + 2, 6 + gyros, 6 + 2 * gyros + 1};  // two biases and a first tilt
    const IntegrationResult a = integrator.integrate(stream, p, all);
    const IntegrationResult b = integrator.integrate(stream, p, some);
    CHECK(a.q == b.q);
    std::vector<Eigen::MatrixXd> got = b.window_dq_dp, want = a.window_dq_dp;
    got.insert(got.end(), b.row_dq_dp.begin(), b.row_dq_dp.end());
    want.insert(want.end(), a.row_dq_dp.begin(), a.row_dq_dp.end());
    REQUIRE(got.size() == 4);
    for (std::size_t m = 0; m < got.size(); ++m) {
      for (int c = 0; c < P; ++c) {
        CAPTURE(c);
        const bool asked = std::find(some.columns.begin(), some.columns.end(), c) != some.columns.end();
        if (asked) {
          CHECK(got[m].col(c) == want[m].col(c));
        } else {
          CHECK(got[m].col(c).array().isNaN().all());
        }
      }
      CHECK(want[m].allFinite());
    }
  }
}

TEST_CASE("bad streams, windows, rows and gains are errors naming the integrator") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const SensorParameters p = someParameters(model, 6);
  GyroStream stream = simulate(chain, model.gyros, motion(6, 0.3), p, 0.1, 10);  // 101 rows
  PostureIntegrator integrator(chain, model.gyros, "s07: integrator");
  IntegrationRequest request;

  GyroStream narrow = stream;
  narrow.omega.conservativeResize(101, 5);
  CHECK_THROWS_WITH_AS(integrator.integrate(narrow, p, request),
                       "s07: integrator: gyro stream: omega has the wrong size; expected 101 x 6 "
                       "(rows of t_s x gyros), "
                       "got 101 x 5",
                       InputError);
  GyroStream zero_outside = stream;
  zero_outside.zero_index = 101;
  CHECK_THROWS_WITH_AS(integrator.integrate(zero_outside, p, request),
                       "s07: integrator: gyro stream: zero row outside the stream; expected a row "
                       "in [0, 101), got 101",
                       InputError);
  request.windows = {{0, 10}, {95, 102}};
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, p, request),
                       "s07: integrator: window 2 outside the stream; expected rows [first, last) "
                       "with 0 <= first < last <= 101, got [95, 102)",
                       InputError);
  request.windows = {{5, 5}};
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, p, request),
                       "s07: integrator: window 1 outside the stream; expected rows [first, last) "
                       "with 0 <= first < last <= 101, got [5, 5)",
                       InputError);
  request.windows.clear();
  request.rows = {3, -1};
  CHECK_THROWS_WITH_AS(
      integrator.integrate(stream, p, request),
      "s07: integrator: row 2 outside the stream; expected a row in [0, 101), got -1", InputError);
  request.rows.clear();
  request.columns = {0, 30};
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, p, request),
                       "s07: integrator: column 2 of dq/dp outside the sensor parameters; expected a column in [0, 30), "
                       "got 30",
                       InputError);
  request.columns.clear();
  SensorParameters bad_gain = p;
  bad_gain.gyro_scale[3] = -1.0;
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, bad_gain, request),
                       "s07: integrator: gyro 4 (\"g4_forearm\"): gain error out of range; "
                       "expected 1 + e > 0, got e = -1",
                       InputError);
  bad_gain.gyro_scale[3] = -1.5;
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, bad_gain, request),
                       "s07: integrator: gyro 4 (\"g4_forearm\"): gain error out of range; "
                       "expected 1 + e > 0, got e = -1.5",
                       InputError);
  SensorParameters short_p = p;
  short_p.gyro_bias.resize(5);
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, short_p, request),
                       "s07: integrator: sensor parameters: wrong sizes; expected zero posture 6, "
                       "gyro scale 6, gyro bias 6 and gyro tilt 12, got 6, 6, 5 and 12",
                       InputError);
  SensorParameters short_tilt = p;
  short_tilt.gyro_tilt.resize(6);
  CHECK_THROWS_WITH_AS(integrator.integrate(stream, short_tilt, request),
                       "s07: integrator: sensor parameters: wrong sizes; expected zero posture 6, "
                       "gyro scale 6, gyro bias 6 and gyro tilt 12, got 6, 6, 6 and 6",
                       InputError);
  CHECK_THROWS_WITH_AS(
      SensorParameters::unpack(Eigen::VectorXd::Zero(17), 6, 6),
      "SensorParameters::unpack: wrong size; expected 30 (6 joints + 4 x 6 gyros), got 17",
      InputError);
  const SensorParameters tilted = tiltedParameters(model, 6, 0.02);
  CHECK(SensorParameters::unpack(tilted.pack(), 6, 6).pack() == tilted.pack());
  CHECK(SensorParameters::unpack(tilted.pack(), 6, 6).gyro_tilt == tilted.gyro_tilt);
  CHECK(SensorParameters::unpack(p.pack(), 6, 6).pack() == p.pack());
  std::vector<GyroMount> bad = {{"gx", 7, Eigen::Vector3d::UnitZ()}};
  CHECK_THROWS_WITH_AS(PostureIntegrator(chain, bad, "s08"),
                       "s08: gyro 1 (\"gx\"): link out of range; expected 1..6, got 7", InputError);
}

TEST_CASE("a 60 s session at 1 kHz on dh6, with sensitivities (timing)") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  const SensorParameters p = someParameters(model, 6);
  Eigen::MatrixXd truth;
  const GyroStream stream = simulate(chain, model.gyros, motion(6, 0.15), p, 60.0, 5000, &truth);
  PostureIntegrator integrator(chain, model.gyros, "test");
  IntegrationRequest request;
  for (long w = 0; w < 10; ++w) request.windows.emplace_back(6000 * w + 1000, 6000 * w + 1300);
  request.rows = {5000, 30000, 59999};
  request.sensitivities = false;
  // Wall time and this process's CPU time (the machine may be shared), best of 3 each.
  auto time = [&](IntegrationResult& out, double& wall_ms, double& cpu_ms) {
    wall_ms = cpu_ms = 1e300;
    for (int repeat = 0; repeat < 3; ++repeat) {
      const auto wall = std::chrono::steady_clock::now();
      const std::clock_t cpu = std::clock();
      out = integrator.integrate(stream, p, request);
      cpu_ms = std::min(cpu_ms, 1e3 * static_cast<double>(std::clock() - cpu) / CLOCKS_PER_SEC);
      wall_ms = std::min(wall_ms, std::chrono::duration<double, std::milli>(
                                      std::chrono::steady_clock::now() - wall)
                                      .count());
    }
  };
  IntegrationResult angles, full;
  double angles_wall = 0, angles_cpu = 0, full_wall = 0, full_cpu = 0;
  time(angles, angles_wall, angles_cpu);
  request.sensitivities = true;
  time(full, full_wall, full_cpu);
  MESSAGE("dh6, 60 s at 1 kHz: angles "
          << angles_wall << " ms wall / " << angles_cpu << " ms CPU, with sensitivities "
          << full_wall << " ms wall / " << full_cpu << " ms CPU (best of 3); max |q - truth| "
          << (full.q - truth).cwiseAbs().maxCoeff() << " rad");
  CHECK(full.q == angles.q);
  CHECK((full.q - truth).cwiseAbs().maxCoeff() < 1e-5);
  CHECK(full.window_dq_dp.size() == 10);
  CHECK(full.row_dq_dp.size() == 3);
  CHECK(full.row_dq_dp[2].allFinite());
}
