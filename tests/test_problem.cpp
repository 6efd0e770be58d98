// The least-squares problem of touches: analytic Jacobian against central differences, linearity,
// weights, robust losses, diagnostics and the identifiability refusals.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <Eigen/Dense>
#include <random>

#include "estimation_fixtures.hpp"
#include "kincal/error.hpp"
#include "kincal/estimate.hpp"
#include "kincal/problem.hpp"
#include "kincal/stages.hpp"

using namespace kincal;
using fixtures::kDeg;

namespace {

/// max |J_analytic − J_central| / (1 + |J|) over the whole Jacobian.
double jacobianError(const Problem& problem, const Eigen::VectorXd& x) {
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  problem.evaluate(x, r, &J);
  const int n = problem.parameterCount();
  double worst = 0;
  for (int c = 0; c < n; ++c) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[c]));
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    xp[c] += h;
    xm[c] -= h;
    problem.evaluate(xp, rp, nullptr);
    problem.evaluate(xm, rm, nullptr);
    const Eigen::VectorXd fd = (rp - rm) / (2 * h);
    for (Eigen::Index i = 0; i < fd.size(); ++i) {
      worst = std::max(worst, std::abs(fd[i] - J(i, c)) / (1.0 + std::abs(J(i, c))));
    }
  }
  return worst;
}

std::vector<Touch> someTouches(const ModelDescription& model, int count, std::uint64_t seed) {
  fixtures::TouchSpec spec;
  spec.count = count;
  spec.use_ik = false;
  return fixtures::simulate(model, model.defaults(), spec, seed);
}

}  // namespace

TEST_CASE("analytic Jacobian against central differences: every kind of unknown, every model") {
  for (const std::string name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    Chain chain(model);
    Eigen::VectorXd offsets = Eigen::VectorXd::Constant(chain.dof(), 0.03);
    Eigen::VectorXd scales = Eigen::VectorXd::Constant(chain.dof(), 1.02);
    chain.setJointOffsets(offsets);
    chain.setJointScales(scales);
    auto touches = someTouches(model, 5, 7);
    std::mt19937_64 rng(3);
    touches = fixtures::addNoise(touches, 0.01, 1.0, rng);
    touches[1].q_spread = Eigen::VectorXd::Constant(chain.dof(), 0.004);
    touches[2].position_sigma_mm = 1.5;
    ProblemSpec spec;
    spec.free = {"shoulder_height", "upper_arm"};
    spec.joint_offsets = {1, 2, 3};
    spec.joint_scales = {2, 4};
    spec.priors = {{"upper_arm", 300.0, 20.0}};
    for (const bool eiv : {false, true}) {
      CAPTURE(eiv);
      spec.errors_in_variables = eiv;
      spec.angle_sigma_rad = 0.01;  // a prior needs the touches' noise model
      spec.position_sigma_mm = eiv ? 2.0 : 0.0;
      const TouchProblem problem(chain, touches, spec, "test");
      CHECK_FALSE(problem.isLinear());
      CHECK(problem.structuralCount() == 7);
      CHECK(problem.parameterCount() == 7 + (eiv ? 5 * chain.dof() : 0));
      CHECK(problem.residualCount() == 15 + (eiv ? 5 * chain.dof() : 0) + 1);
      Eigen::VectorXd x = problem.initial();
      for (Eigen::Index i = 0; i < x.size(); ++i) x[i] += 0.001 * static_cast<double>(i % 5);
      CHECK(jacobianError(problem, x) < 1e-6);
    }
  }
}

TEST_CASE("sensor parameters: postures linear in them, zero returns, priors; Jacobian against central differences") {
  for (const std::string name : {"dh6", "dh12"}) {
    CAPTURE(name);
    const ModelDescription model = builtin::byName(name);
    const Chain chain(model);
    const int dof = chain.dof();
    auto touches = someTouches(model, 6, 11);
    std::mt19937_64 rng(5);
    std::normal_distribution<double> z(0.0, 1.0);
    SensorBlock sb;
    sb.names = {"zero_" + model.joints[0].name, "zero_" + model.joints[2].name, "gyro_scale_a", "gyro_bias_b"};
    sb.reference = Eigen::Vector4d(0.01, -0.02, 0.03, 0.001);
    sb.lower = Eigen::Vector4d::Constant(-0.5);
    sb.upper = Eigen::Vector4d::Constant(0.5);
    sb.prior_mean = Eigen::Vector4d::Zero();
    sb.prior_sigma = Eigen::Vector4d(0.0, 0.0, 0.03, 0.0);  // one prior
    for (std::size_t i = 0; i < touches.size(); ++i) {
      Eigen::MatrixXd S(dof, 4);
      for (Eigen::Index r = 0; r < S.rows(); ++r)
        for (Eigen::Index c = 0; c < S.cols(); ++c) S(r, c) = z(rng);
      sb.touch_sensitivity.push_back(S);
    }
    std::vector<PostureObservation> returns(2);
    for (auto& o : returns) {
      o.id = "return";
      o.q = Eigen::VectorXd::Constant(dof, 0.02);
      o.sensitivity = Eigen::MatrixXd::Random(dof, 4);
      o.target = Eigen::VectorXd::Zero(dof);
      o.target[0] = 0.01;
      o.sigma_rad = 0.005;
    }
    ProblemSpec spec;
    spec.free = {"shoulder_height", "upper_arm", "club"};
    spec.angle_sigma_rad = 0.01;
    spec.position_sigma_mm = 2.0;
    spec.sensor = sb;
    spec.zero_returns = returns;
    for (const bool eiv : {false, true}) {
      CAPTURE(eiv);
      spec.errors_in_variables = eiv;
      const TouchProblem problem(chain, touches, spec, "test");
      CHECK_FALSE(problem.isLinear());
      CHECK(problem.structuralCount() == 7);
      CHECK(problem.sensorOffset() == 3);
      CHECK(problem.sensorCount() == 4);
      CHECK(problem.residualCount() == 18 + (eiv ? 6 * dof : 0) + 2 * dof + 1);
      // At the reference the postures are the touches' own; elsewhere q + S (s − reference).
      const Eigen::VectorXd x0 = problem.initial();
      CHECK((problem.touchPosture(2, x0) - touches[2].q).norm() == 0.0);
      Eigen::VectorXd x = x0;
      for (Eigen::Index i = 0; i < x.size(); ++i) x[i] += 0.001 * static_cast<double>(i % 5 + 1);
      if (!eiv) {
        const Eigen::VectorXd expect =
            touches[2].q + sb.touch_sensitivity[2] * (x.segment(3, 4) - sb.reference);
        CHECK((problem.touchPosture(2, x) - expect).norm() < 1e-15);
      }
      CHECK(jacobianError(problem, x) < 1e-6);
      // The zero-return residual follows the freed zero posture: (q(s) − (target + Δzero)) / σ.
      Eigen::VectorXd r;
      problem.evaluate(x, r, nullptr);
      const Eigen::Index at = 3 * 6 + (eiv ? 6 * dof : 0);
      const Eigen::VectorXd q_ret = returns[0].q + returns[0].sensitivity * (x.segment(3, 4) - sb.reference);
      CHECK(r[at] == test::relative((q_ret[0] - (0.01 + x[3] - 0.01)) / 0.005, 1e-12));
      CHECK(r[at + 1] == test::relative(q_ret[1] / 0.005, 1e-12));
      CHECK(r[at + 2] == test::relative((q_ret[2] - (x[4] + 0.02)) / 0.005, 1e-12));
      CHECK(r[r.size() - 1] == test::relative(x[5] / 0.03, 1e-12));
    }
    // No noise model: sensor parameters (like priors) cannot be weighed against raw millimetres.
    ProblemSpec raw = spec;
    raw.errors_in_variables = false;
    raw.angle_sigma_rad = 0.0;
    raw.position_sigma_mm = 0.0;
    for (auto& t : touches) {
      t.q_spread.resize(0);
      t.position_sigma_mm = 0.0;
    }
    CHECK_THROWS_WITH_AS(TouchProblem(chain, touches, raw, "test"),
                         "test: estimating sensor parameters needs the touches' noise model, and some touch has "
                         "neither an angle nor a position σ; expected angle_sigma_rad or position_sigma_mm (hint: "
                         "set noise.angle_sigma_rad and noise.position_sigma_mm, or --angle-sigma/--position-sigma)",
                         InputError);
  }
}

TEST_CASE("lengths alone give a linear problem; residuals are affine in them") {
  const ModelDescription model = builtin::dh6();
  const Chain chain(model);
  const auto touches = someTouches(model, 4, 9);
  ProblemSpec spec;
  spec.free = {"shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club"};
  const TouchProblem linear(chain, touches, spec, "t");
  CHECK(linear.isLinear());
  CHECK(linear.parameterNames() == std::vector<std::string>{"shoulder_height", "shoulder_offset",
                                                            "upper_arm", "forearm", "club"});
  // r(x0 + d) = r(x0) + J d exactly (to round-off) for a large step.
  Eigen::VectorXd r0, r1;
  Eigen::MatrixXd J;
  linear.evaluate(linear.initial(), r0, &J);
  Eigen::VectorXd d(5);
  d << 100, -50, 30, 20, -80;
  linear.evaluate(linear.initial() + d, r1, nullptr);
  CHECK((r1 - r0 - J * d).cwiseAbs().maxCoeff() < 1e-9);
  spec.loss = {LossKind::kHuber, 5.0};
  CHECK_FALSE(TouchProblem(chain, touches, spec, "t").isLinear());
  spec.loss = {};
  spec.joint_scales = {3};
  const TouchProblem scaled(chain, touches, spec, "t");
  CHECK_FALSE(scaled.isLinear());
  CHECK(scaled.parameterNames().back() == "scale_shoulder_flexion");
}

TEST_CASE(
    "touch weights: the position covariance from σ_p and the angle spread whitens the residual") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  auto touches = someTouches(model, 1, 13);
  touches[0].target_mm += Eigen::Vector3d(3, -4, 5);
  touches[0].position_sigma_mm = 2.0;
  touches[0].q_spread = Eigen::VectorXd::Constant(6, 0.01);
  ProblemSpec spec;
  spec.free = {"upper_arm"};
  const TouchProblem problem(chain, touches, spec, "t");
  CHECK(problem.noiseModelKnown());
  Eigen::VectorXd r;
  problem.evaluate(problem.initial(), r, nullptr);
  ChainData data(chain);
  forwardKinematics(chain, data, touches[0].q);
  Eigen::Matrix3Xd Jq(3, 6);
  jointJacobian(chain, data, Jq);
  const Eigen::Matrix3d cov = 4.0 * Eigen::Matrix3d::Identity() + 1e-4 * Jq * Jq.transpose();
  const Eigen::Vector3d e = data.endPosition() - touches[0].target_mm;
  // ‖W e‖² is the Mahalanobis distance eᵀ Σ⁻¹ e (Σ plus the 1e-3 mm floor).
  const double mahalanobis = e.dot((cov + 1e-6 * Eigen::Matrix3d::Identity()).inverse() * e);
  CHECK(r.squaredNorm() == doctest::Approx(mahalanobis).epsilon(1e-10));
  spec.weight_touches = false;
  const TouchProblem plain(chain, touches, spec, "t");
  CHECK_FALSE(plain.noiseModelKnown());
  plain.evaluate(plain.initial(), r, nullptr);
  CHECK(r.norm() == doctest::Approx(e.norm()).epsilon(1e-12));
}

TEST_CASE("robust losses: values and derivatives (Ceres' conventions)") {
  for (const LossKind kind : {LossKind::kNone, LossKind::kHuber, LossKind::kCauchy}) {
    CAPTURE(toString(kind));
    const RobustLoss loss{kind, 2.0};
    for (const double s : {0.5, 3.0, 10.0, 400.0}) {
      double rho[3], rp[3], rm[3];
      loss.evaluate(s, rho);
      const double h = 1e-5 * s;
      loss.evaluate(s + h, rp);
      loss.evaluate(s - h, rm);
      CHECK(rho[1] == test::relative((rp[0] - rm[0]) / (2 * h), 1e-6));
      CHECK(rho[2] == test::relative((rp[1] - rm[1]) / (2 * h), 1e-4));
      if (kind == LossKind::kNone || s < 4.0)
        CHECK(rho[0] == test::relative(kind == LossKind::kCauchy ? 4.0 * std::log1p(s / 4.0) : s, 1e-12));
    }
  }
  double rho[3];
  RobustLoss{LossKind::kHuber, 2.0}.evaluate(100.0, rho);
  CHECK(rho[0] == doctest::Approx(2 * 2.0 * 10.0 - 4.0));
  RobustLoss{LossKind::kCauchy, 2.0}.evaluate(100.0, rho);
  CHECK(rho[0] == doctest::Approx(4.0 * std::log(26.0)));
  CHECK(std::string(toString(lossKindFromString("huber", "/x"))) == "huber");
  CHECK_THROWS_WITH_AS(lossKindFromString("tukey", "/solver/options/loss"),
                       "/solver/options/loss: unknown loss \"tukey\"; expected none, huber, cauchy",
                       ConfigError);
}

TEST_CASE("robust cost and gradient") {
  const ModelDescription model = builtin::dh6();
  const Chain chain(model);
  std::mt19937_64 rng(17);
  const auto touches = fixtures::addNoise(someTouches(model, 6, 15), 0.02, 5.0, rng);
  ProblemSpec spec;
  spec.free = {"shoulder_height", "upper_arm", "club"};
  spec.joint_offsets = {2};
  spec.loss = {LossKind::kCauchy, 3.0};
  const TouchProblem problem(chain, touches, spec, "t");
  const Eigen::VectorXd x = problem.initial();
  Eigen::VectorXd g;
  const double f = problem.costAndGradient(x, g);
  CHECK(f == test::relative(problem.cost(x), 1e-12));
  for (int c = 0; c < problem.parameterCount(); ++c) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[c]));
    Eigen::VectorXd xp = x, xm = x;
    xp[c] += h;
    xm[c] -= h;
    CHECK(g[c] == test::relative((problem.cost(xp) - problem.cost(xm)) / (2 * h), 1e-5));
  }
}

TEST_CASE("diagnostics: covariance (JᵀJ)⁻¹σ̂², correlation, singular values, condition, O1, O3") {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  std::mt19937_64 rng(23);
  const auto touches = fixtures::addNoise(someTouches(model, 6, 19), 0.5 * kDeg, 2.0, rng);
  const Estimate e = identify(model, touches, IdentifyOptions{}, *fixtures::solver("linear_qr"));
  REQUIRE(e.report.converged);
  // Independent: the unscaled Jacobian at the solution.
  chain.setParameters(e.values);
  ProblemSpec spec;
  spec.free = e.names;
  const TouchProblem problem(chain, touches, spec, "t");
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  problem.evaluate(problem.initial(), r, &J);
  const double sigma2 = r.squaredNorm() / (18 - 5);
  const Eigen::MatrixXd cov = (J.transpose() * J).inverse() * sigma2;
  CHECK(e.sigma2 == test::relative(sigma2, 1e-9));
  CHECK((e.covariance - cov).cwiseAbs().maxCoeff() < 1e-9 * cov.cwiseAbs().maxCoeff());
  CHECK((e.sigma - cov.diagonal().cwiseSqrt()).cwiseAbs().maxCoeff() < 1e-9);
  for (int i = 0; i < 5; ++i) {
    CHECK(e.correlation(i, i) == doctest::Approx(1.0));
    for (int j = 0; j < 5; ++j)
      CHECK(e.correlation(i, j) == test::absolute(cov(i, j) / std::sqrt(cov(i, i) * cov(j, j)), 1e-9));
  }
  const Eigen::VectorXd scale = J.colwise().norm().cwiseInverse();
  const Eigen::VectorXd s =
      Eigen::JacobiSVD<Eigen::MatrixXd>(J * scale.asDiagonal()).singularValues();
  CHECK((e.singular_values - s).cwiseAbs().maxCoeff() < 1e-12);
  CHECK(e.condition == doctest::Approx(s[0] / s[4]));
  CHECK(e.o3 == test::relative(s[4], 1e-9));
  CHECK(e.o1 == test::relative(std::pow(s.prod(), 0.2) / std::sqrt(18.0), 1e-9));
  CHECK(e.residuals_mm.rows() == 6);
  CHECK(e.residualNorms().norm() == doctest::Approx(r.norm()));
  CHECK(e.touch_ids == std::vector<std::string>{"T1", "T2", "T3", "T4", "T5", "T6"});
}

TEST_CASE("refusals: each with its exact message") {
  const ModelDescription dh4 = builtin::dh4();
  const ModelDescription dh6 = builtin::dh6();
  const auto& lr = *fixtures::solver("linear_qr");
  IdentifyOptions o;
  o.free = {"forearm", "club"};
  CHECK_THROWS_WITH_AS(identify(dh4, someTouches(dh4, 4, 3), o, lr),
                       "identify: forearm and club are identifiable only as their sum in dh4 "
                       "(hint: free one of them, "
                       "or identify them on a model that separates them)",
                       IdentifiabilityError);
  auto touches = someTouches(dh6, 2, 5);
  touches[1].q = touches[0].q;
  touches[1].target_mm = touches[0].target_mm;
  o.free = {"upper_arm", "forearm"};
  CHECK_THROWS_WITH_AS(
      identify(dh6, touches, o, lr),
      "identify: touches T1 and T2 are identical (same target and joint angles); expected distinct "
      "touches (hint: touch another point or the same point in another posture)",
      IdentifiabilityError);
  o.free = {};
  CHECK_THROWS_WITH_AS(
      identify(dh6, someTouches(dh6, 1, 5), o, lr),
      "identify: 1 touches give 3 equations for 5 unknowns (shoulder_height, shoulder_offset, "
      "upper_arm, forearm and club); expected at least 5 equations (hint: add touches or free "
      "fewer "
      "parameters)",
      IdentifiabilityError);
  // A rank-deficient Jacobian: the club's roll offset never moves the end point.
  Estimate identified;
  identified.lengths_mm = fixtures::lengthsOf(dh6, dh6.defaults());
  CalibrateOptions c;
  c.free = {"upper_arm"};
  c.joint_offsets = {6};
  CHECK_THROWS_WITH_AS(
      calibrate(dh6, someTouches(dh6, 4, 8), identified, c, *fixtures::solver("ceres_lm")),
      "calibrate: the touches cannot identify offset_club_roll: it changes the end position at "
      "none "
      "of them (hint: add touches that move it, or do not free it)",
      IdentifiabilityError);
  // Scale factors with every measured angle zero cannot be told from the lengths.
  auto zero = someTouches(dh6, 4, 9);
  for (auto& t : zero) t.q[1] = 0.0;
  c.joint_offsets = {};
  c.joint_scales = {2};
  CHECK_THROWS_WITH_AS(calibrate(dh6, zero, identified, c, *fixtures::solver("ceres_lm")),
                       "calibrate: the touches cannot identify scale_shoulder_abduction: it "
                       "changes the end position "
                       "at none of them (hint: add touches that move it, or do not free it)",
                       IdentifiabilityError);
  // Collinear information: one touch, three lengths along the same line at home.
  Touch home;
  home.id = "H";
  home.q = Eigen::VectorXd::Zero(6);
  {
    Chain chain(dh6);
    ChainData data(chain);
    forwardKinematics(chain, data, home.q);
    home.target_mm = data.endPosition();
  }
  o.free = {"upper_arm", "forearm", "club"};
  CHECK_THROWS_WITH_AS(
      identify(dh6, {home}, o, lr),
      "identify: the touches cannot identify upper_arm, forearm and club separately: 2 "
      "combinations, "
      "e.g. -0.5·upper_arm - 0.5·forearm + 1·club does not change any touch residual (smallest scaled singular "
      "value "
      "0, largest 1.73; hint: add touches in other postures or free fewer parameters)",
      IdentifiabilityError);
  // Bad inputs are InputErrors, not identifiability.
  o.free = {"forarm"};
  CHECK_THROWS_WITH_AS(identify(dh6, someTouches(dh6, 3, 1), o, lr),
                       "identify: free parameter 1: unknown parameter \"forarm\" for dh6; known: "
                       "shoulder_height (d1), "
                       "shoulder_offset (a1), upper_arm (a3), forearm (a4), club (d6)",
                       InputError);
  o.free = {};
  o.touches = {"T1", "X9"};
  CHECK_THROWS_WITH_AS(identify(dh6, someTouches(dh6, 3, 1), o, lr),
                       "identify: touch 2: unknown touch \"X9\"; known: T1, T2, T3", InputError);
}

TEST_CASE("cached evaluations give the bits of a fresh problem's, in any order of calls") {
  // The touch problem keeps each touch's last frames, residual and Jacobian; a solver that comes
  // back to a point, or asks for the Jacobian after the residuals, gets copies. Every result must
  // equal a fresh problem's evaluation at that point, bit for bit.
  const ModelDescription model = builtin::dh6();
  std::mt19937_64 rng(41);
  const auto touches = fixtures::addNoise(someTouches(model, 5, 43), 0.3 * kDeg, 1.0, rng);
  std::vector<ProblemSpec> specs(4);
  for (auto& spec : specs) spec.free = {"shoulder_height", "upper_arm", "forearm", "club"};
  specs[1].joint_offsets = {1, 3, 5};
  specs[1].joint_scales = {2, 4};
  specs[2].errors_in_variables = true;
  specs[2].angle_sigma_rad = 0.01;
  specs[2].position_sigma_mm = 2.0;
  specs[3].position_sigma_mm = 2.0;  // weighted
  specs[3].angle_sigma_rad = 0.01;
  specs[3].priors = {{"club", 900.0, 30.0}};
  for (std::size_t which = 0; which < specs.size(); ++which) {
    CAPTURE(which);
    Chain chain(model);
    const TouchProblem problem(chain, touches, specs[which], "t");
    std::vector<Eigen::VectorXd> points;
    for (int i = 0; i < 6; ++i) {
      Eigen::VectorXd x = problem.initial();
      for (Eigen::Index k = 0; k < x.size(); ++k) x[k] += (i == 0 ? 0.0 : 1e-3 * (1 + std::abs(x[k]))) * std::normal_distribution<double>()(rng);
      points.push_back(x);
    }
    // Residuals then Jacobian, repeats, returns to earlier points, residuals only, touch errors.
    const int order[] = {0, 0, 1, 2, 1, 0, 3, 4, 4, 5, 2, 0};
    for (int step = 0; step < 12; ++step) {
      const Eigen::VectorXd& x = points[static_cast<std::size_t>(order[step])];
      CAPTURE(step);
      Eigen::VectorXd r, r_fresh;
      Eigen::MatrixXd J, J_fresh;
      const bool with_jacobian = step % 3 != 1;
      problem.evaluate(x, r, with_jacobian ? &J : nullptr);
      const TouchProblem fresh(chain, touches, specs[which], "t");
      fresh.evaluate(x, r_fresh, with_jacobian ? &J_fresh : nullptr);
      CHECK((r.array() == r_fresh.array()).all());
      if (with_jacobian) CHECK((J.array() == J_fresh.array()).all());
      CHECK((problem.touchErrors(x).array() == fresh.touchErrors(x).array()).all());
      CHECK(problem.cost(x) == fresh.cost(x));
    }
    problem.forgetEvaluations();
    Eigen::VectorXd r, r_fresh;
    problem.evaluate(points[3], r, nullptr);
    const TouchProblem fresh(chain, touches, specs[which], "t");
    fresh.evaluate(points[3], r_fresh, nullptr);
    CHECK((r.array() == r_fresh.array()).all());
  }
}
