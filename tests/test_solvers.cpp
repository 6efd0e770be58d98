// The solver plugins against the exact answers of noise-free touches, against each other, and
// their options.
#include <doctest/doctest.h>

#include <random>

#include "estimation_fixtures.hpp"
#include "kincal/error.hpp"
#include "kincal/stages.hpp"

using namespace kincal;
using fixtures::kDeg;

namespace {

Estimate identifyWith(const std::string& solver_name, const ModelDescription& model,
                      const std::vector<Touch>& touches, const std::map<std::string, double>& start,
                      nlohmann::json options = nlohmann::json::object()) {
  IdentifyOptions o;
  o.initial.source = InitialSource::kConfig;
  o.initial.values_mm = start;
  o.solver_options = std::move(options);
  return identify(model, touches, o, *fixtures::solver(solver_name));
}

}  // namespace

TEST_CASE("every solver recovers the thesis subject from noise-free touches (direct)") {
  const ModelDescription model = builtin::dh6();
  const Eigen::VectorXd truth = model.defaults();
  fixtures::TouchSpec spec;
  spec.count = 4;
  const auto touches = fixtures::simulate(model, truth, spec, 11);
  const auto start = fixtures::offBy15(model, truth);
  for (const std::string name : {"linear_qr", "ceres_lm", "nlopt_simplex"}) {
    CAPTURE(name);
    const Estimate e = identifyWith(name, model, touches, start);
    CHECK(e.report.converged);
    CHECK(e.report.solver == name);
    const double tolerance = name == "nlopt_simplex" ? 1e-4 : 1e-6;
    CHECK(fixtures::maxLengthError(e.lengths_mm, model, truth) < tolerance);
    CHECK(e.residualNorms().maxCoeff() < tolerance);
    CHECK(e.report.iterations >= 1);
    CHECK(e.report.evaluations >= 1);
    CHECK(e.report.initial_cost > e.report.final_cost);
    CHECK(e.report.seconds >= 0.0);
    CHECK(e.report.x.size() == 5);
  }
}

TEST_CASE("every solver recovers 200 random subjects (lengths ±20 %) started 15 % off") {
  const ModelDescription model = builtin::dh6();
  std::mt19937_64 rng(2024);
  std::uniform_real_distribution<double> factor(0.8, 1.2);
  double worst[3] = {0, 0, 0};
  int not_converged = 0;
  const char* names[3] = {"linear_qr", "ceres_lm", "nlopt_simplex"};
  for (int subject = 0; subject < 200; ++subject) {
    Eigen::VectorXd truth = model.defaults();
    for (Eigen::Index i = 0; i < truth.size(); ++i) truth[i] *= factor(rng);
    fixtures::TouchSpec spec;
    spec.count = 4;
    const auto touches =
        fixtures::simulate(model, truth, spec, 1000 + static_cast<std::uint64_t>(subject));
    const auto start = fixtures::offBy15(model, truth);
    for (int s = 0; s < 3; ++s) {
      const Estimate e = identifyWith(names[s], model, touches, start);
      if (!e.report.converged) ++not_converged;
      worst[s] = std::max(worst[s], fixtures::maxLengthError(e.lengths_mm, model, truth));
    }
  }
  MESSAGE("worst error over 200 subjects: linear_qr " << worst[0] << " mm, ceres_lm " << worst[1]
                                                      << " mm, nlopt_simplex " << worst[2]
                                                      << " mm");
  CHECK(not_converged == 0);
  CHECK(worst[0] < 1e-6);
  CHECK(worst[1] < 1e-6);
  CHECK(worst[2] < 1e-4);
}

TEST_CASE("swapping the solver changes nothing but the report on a well-posed noisy problem") {
  const ModelDescription model = builtin::dh6();
  const Eigen::VectorXd truth = model.defaults();
  fixtures::TouchSpec spec;
  spec.count = 8;
  std::mt19937_64 rng(5);
  const auto touches =
      fixtures::addNoise(fixtures::simulate(model, truth, spec, 21), 0.5 * kDeg, 2.0, rng);
  const auto start = fixtures::offBy15(model, truth);
  const Estimate qr = identifyWith("linear_qr", model, touches, start);
  const Estimate lm = identifyWith("ceres_lm", model, touches, start);
  const Estimate dogleg = identifyWith("ceres_lm", model, touches, start, {{"strategy", "dogleg"}});
  const Estimate nm = identifyWith("nlopt_simplex", model, touches, start);
  const Estimate lbfgs =
      identifyWith("nlopt_simplex", model, touches, start, {{"algorithm", "LD_LBFGS"}});
  REQUIRE(qr.report.converged);
  REQUIRE(lm.report.converged);
  REQUIRE(dogleg.report.converged);
  CHECK((qr.values - lm.values).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((qr.values - dogleg.values).cwiseAbs().maxCoeff() < 1e-6);
  CHECK((qr.values - nm.values).cwiseAbs().maxCoeff() < 1e-3);
  CHECK((qr.values - lbfgs.values).cwiseAbs().maxCoeff() < 1e-3);
  CHECK((qr.sigma - lm.sigma).cwiseAbs().maxCoeff() < 1e-6);
  CHECK(std::abs(qr.condition - lm.condition) < 1e-6 * qr.condition);
  // the noise is real: the residuals are not zero
  CHECK(qr.residualNorms().maxCoeff() > 0.1);
}

TEST_CASE("every NLopt algorithm runs and reports") {
  const ModelDescription model = builtin::dh6();
  const Eigen::VectorXd truth = model.defaults();
  fixtures::TouchSpec spec;
  spec.count = 4;
  const auto touches = fixtures::simulate(model, truth, spec, 31);
  const auto start = fixtures::offBy15(model, truth);
  for (const std::string algorithm :
       {"LN_NELDERMEAD", "LN_SBPLX", "LN_BOBYQA", "LN_COBYLA", "LD_LBFGS", "LD_SLSQP", "LD_MMA"}) {
    CAPTURE(algorithm);
    const Estimate e = identifyWith("nlopt_simplex", model, touches, start,
                                    {{"algorithm", algorithm}, {"maxeval", 50000}});
    CHECK(!e.report.termination.empty());
    CHECK(e.report.evaluations >= 1);
    CHECK(e.report.evaluations <= 50000);
    CHECK(e.report.final_cost < e.report.initial_cost);
    CHECK(fixtures::maxLengthError(e.lengths_mm, model, truth) < 1.0);
  }
}

TEST_CASE("a solve that stops on its limit is reported as not converged") {
  const ModelDescription model = builtin::dh6();
  const Eigen::VectorXd truth = model.defaults();
  fixtures::TouchSpec spec;
  spec.count = 6;
  const auto touches = fixtures::simulate(model, truth, spec, 41);
  const auto start = fixtures::offBy15(model, truth);
  const Estimate nm = identifyWith("nlopt_simplex", model, touches, start, {{"maxeval", 20}});
  CHECK_FALSE(nm.report.converged);
  CHECK(nm.report.termination == "maxeval reached");
  CalibrateOptions c;
  c.joint_offsets = {1, 2, 3};
  c.solver_options = {{"max_iterations", 1}};
  Estimate identified;
  identified.lengths_mm = start;
  const Estimate lm = calibrate(model, touches, identified, c, *fixtures::solver("ceres_lm"));
  CHECK_FALSE(lm.report.converged);
  CHECK(lm.report.termination.rfind("no convergence: ", 0) == 0);
}

TEST_CASE("options: unknown keys and out-of-range values are errors naming the key") {
  auto lm = fixtures::solver("ceres_lm");
  auto nm = fixtures::solver("nlopt_simplex");
  auto qr = fixtures::solver("linear_qr");
  CHECK(lm->validateOptions(nlohmann::json::object(), "/solver/options").empty());
  CHECK(lm->validateOptions(nullptr, "/solver/options").empty());
  CHECK(lm->validateOptions({{"max_iterations", 50},
                             {"function_tolerance", 1e-10},
                             {"gradient_tolerance", 1e-12},
                             {"parameter_tolerance", 1e-10},
                             {"strategy", "dogleg"},
                             {"loss", "huber"},
                             {"loss_scale", 3.0}},
                            "/solver/options")
            .empty());
  const auto problems = lm->validateOptions(
      {{"max_iteration", 5}, {"max_iterations", 0}, {"strategy", "newton"}}, "/solver/options");
  REQUIRE(problems.size() == 3);
  CHECK(problems[0] == "/solver/options/max_iterations: expected an integer in 1..1000000, got 0");
  CHECK(problems[1] ==
        "/solver/options/strategy: expected one of levenberg_marquardt, dogleg, got \"newton\"");
  CHECK(problems[2] ==
        "/solver/options/max_iteration: unknown option \"max_iteration\"; known: max_iterations, "
        "function_tolerance, "
        "gradient_tolerance, parameter_tolerance, strategy, loss, loss_scale, "
        "initial_trust_region_radius");
  CHECK(nm->validateOptions({{"algorithm", "LN_NELDERMEAD"},
                             {"xtol_rel", 1e-8},
                             {"ftol_rel", 1e-10},
                             {"maxeval", 10},
                             {"initial_step", 0.1}},
                            "/solver/options")
            .empty());
  const auto nm_problems =
      nm->validateOptions({{"algorithm", "GN_DIRECT"}, {"initial_step", 0}}, "/o");
  REQUIRE(nm_problems.size() == 2);
  CHECK(nm_problems[0] ==
        "/o/algorithm: expected one of LN_NELDERMEAD, LN_SBPLX, LN_BOBYQA, LN_COBYLA, LD_LBFGS, "
        "LD_SLSQP, LD_MMA, got "
        "\"GN_DIRECT\"");
  CHECK(nm_problems[1] == "/o/initial_step: expected a number in (0, 1], got 0");
  const auto qr_problems = qr->validateOptions({{"max_iterations", 3}}, "/o");
  REQUIRE(qr_problems.size() == 1);
  CHECK(qr_problems[0] ==
        "/o/max_iterations: unknown option \"max_iterations\"; known: none (this solver takes no "
        "options)");
  CHECK_THROWS_WITH_AS(lm->checkOptions({{"loss_scale", -1}}, "/solver/options"),
                       "/solver/options/loss_scale: expected a number in (0, 1e+12], got -1",
                       ConfigError);
}

TEST_CASE("linear_qr refuses a nonlinear problem") {
  const ModelDescription model = builtin::dh6();
  fixtures::TouchSpec spec;
  spec.count = 6;
  const auto touches = fixtures::simulate(model, model.defaults(), spec, 51);
  Estimate identified;
  identified.lengths_mm = fixtures::lengthsOf(model, model.defaults());
  CalibrateOptions c;
  c.joint_offsets = {2};
  CHECK_THROWS_WITH_AS(
      calibrate(model, touches, identified, c, *fixtures::solver("linear_qr")),
      "calibrate: linear_qr solves only linear problems; this one is nonlinear (joint offsets, "
      "scale "
      "factors, errors-in-variables or a robust loss) (hint: use ceres_lm or nlopt_simplex)",
      InputError);
}

TEST_CASE("ceres_lm: a robust loss resists an outlier touch") {
  const ModelDescription model = builtin::dh6();
  const Eigen::VectorXd truth = model.defaults();
  fixtures::TouchSpec spec;
  spec.count = 10;
  auto touches = fixtures::simulate(model, truth, spec, 61);
  touches[3].target_mm.x() += 80.0;  // a touch on the wrong point
  const auto start = fixtures::offBy15(model, truth);
  const Estimate plain = identifyWith("ceres_lm", model, touches, start);
  const Estimate huber =
      identifyWith("ceres_lm", model, touches, start, {{"loss", "cauchy"}, {"loss_scale", 1.0}});
  const double plain_error = fixtures::maxLengthError(plain.lengths_mm, model, truth);
  const double robust_error = fixtures::maxLengthError(huber.lengths_mm, model, truth);
  MESSAGE("outlier: plain " << plain_error << " mm, cauchy " << robust_error << " mm");
  CHECK(plain_error > 5.0);
  CHECK(robust_error < 0.1 * plain_error);
  CHECK(huber.residualNorms()[3] > 50.0);
}

TEST_CASE(
    "bounds: ceres_lm and nlopt_simplex stop at a bound; linear_qr reports a solution outside "
    "them") {
  const ModelDescription model = builtin::dh6();
  Eigen::VectorXd truth = model.defaults();
  truth[builtin::kUpperArm] = 600.0;  // beyond the model's plausible 200..500 mm
  fixtures::TouchSpec spec;
  spec.count = 5;
  spec.use_ik = false;
  const auto touches = fixtures::simulate(model, truth, spec, 81);
  const auto start = fixtures::lengthsOf(model, model.defaults());
  const Estimate lm = identifyWith("ceres_lm", model, touches, start);
  CHECK(lm.lengths_mm.at("upper_arm") == doctest::Approx(500.0));
  const Estimate nm = identifyWith("nlopt_simplex", model, touches, start);
  CHECK(nm.lengths_mm.at("upper_arm") <= 500.0);
  CHECK(nm.lengths_mm.at("upper_arm") == doctest::Approx(500.0).epsilon(1e-6));
  const Estimate qr = identifyWith("linear_qr", model, touches, start);
  CHECK_FALSE(qr.report.converged);
  CHECK(qr.report.termination == "the solution puts upper_arm = 600 outside its bounds [200, 500]");
}
