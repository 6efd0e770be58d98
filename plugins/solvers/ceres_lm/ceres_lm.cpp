// ceres_lm: Ceres' trust-region solver (Levenberg–Marquardt, or dogleg) with dense QR, the
// Problem's analytic Jacobian, bounds and an optional robust loss. The only translation unit of
// kincal that includes Ceres.
#include <ceres/ceres.h>

#include <memory>
#include <nlohmann/json.hpp>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/solver_plugin.hpp"

namespace {

/// The residual group g of a kincal::Problem as one Ceres residual block over one parameter block
/// x.
class GroupCost final : public ceres::CostFunction {
 public:
  GroupCost(const kincal::Problem& problem, int group) : problem_(problem), group_(group) {
    set_num_residuals(problem.groupSize(group));
    mutable_parameter_block_sizes()->push_back(problem.parameterCount());
  }
  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    problem_.evaluateGroup(group_, parameters[0], residuals,
                           jacobians != nullptr ? jacobians[0] : nullptr);
    return true;
  }

 private:
  const kincal::Problem& problem_;
  int group_;
};

struct Options {
  int max_iterations = 200;
  double function_tolerance = 1e-16;
  double gradient_tolerance = 1e-16;
  double parameter_tolerance = 1e-12;
  std::string strategy = "levenberg_marquardt";
  std::string loss;        // empty: the problem's
  double loss_scale = -1;  // < 0: the problem's
};

Options readOptions(const nlohmann::json& json, const std::string& where,
                    std::vector<std::string>& problems) {
  kincal::OptionsReader reader(json, where);
  Options o;
  o.max_iterations = reader.integer("max_iterations", o.max_iterations, 1, 1000000);
  o.function_tolerance = reader.number("function_tolerance", o.function_tolerance, 0.0, 1.0);
  o.gradient_tolerance = reader.number("gradient_tolerance", o.gradient_tolerance, 0.0, 1.0);
  o.parameter_tolerance = reader.number("parameter_tolerance", o.parameter_tolerance, 0.0, 1.0);
  o.strategy = reader.choice("strategy", o.strategy, {"levenberg_marquardt", "dogleg"});
  o.loss = reader.choice("loss", "", {"none", "huber", "cauchy"});
  o.loss_scale = reader.number("loss_scale", -1.0, 0.0, 1e12, true);
  problems = reader.finish();
  return o;
}

class CeresLm final : public kincal::SolverPlugin {
 public:
  std::vector<std::string> validateOptions(const nlohmann::json& options,
                                           const std::string& where) const override {
    std::vector<std::string> problems;
    readOptions(options, where, problems);
    return problems;
  }

  kincal::SolveReport solve(const kincal::Problem& problem, const nlohmann::json& json,
                            const std::string& where, Eigen::VectorXd& x) const override {
    std::vector<std::string> problems;
    const Options o = readOptions(json, where, problems);
    if (!problems.empty()) throw kincal::ConfigError(kincal::joinOptionProblems(problems));
    const int n = problem.parameterCount();
    if (x.size() != n) {
      throw kincal::InputError(kincal::format("%s: start point: expected %d values, got %d",
                                              where.c_str(), n, static_cast<int>(x.size())));
    }
    kincal::RobustLoss loss = problem.loss();
    if (!o.loss.empty()) loss.kind = kincal::lossKindFromString(o.loss, where + "/loss");
    if (o.loss_scale > 0) loss.scale = o.loss_scale;

    kincal::SolveReport report;
    report.solver = "ceres_lm";
    // Clamp the start into the bounds (Ceres refuses an infeasible start).
    for (int i = 0; i < n; ++i)
      x[i] = std::min(std::max(x[i], problem.lower()[i]), problem.upper()[i]);

    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem cp(problem_options);
    for (int g = 0; g < problem.groupCount(); ++g) {
      ceres::LossFunction* rho = nullptr;
      if (problem.groupRobust(g)) {
        if (loss.kind == kincal::LossKind::kHuber) rho = new ceres::HuberLoss(loss.scale);
        if (loss.kind == kincal::LossKind::kCauchy) rho = new ceres::CauchyLoss(loss.scale);
      }
      cp.AddResidualBlock(new GroupCost(problem, g), rho, x.data());
    }
    if (problem.groupCount() == 0) {
      throw kincal::InputError(where + ": the problem has no residuals");
    }
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(problem.lower()[i]))
        cp.SetParameterLowerBound(x.data(), i, problem.lower()[i]);
      if (std::isfinite(problem.upper()[i]))
        cp.SetParameterUpperBound(x.data(), i, problem.upper()[i]);
    }

    ceres::Solver::Options options;
    options.minimizer_type = ceres::TRUST_REGION;
    options.trust_region_strategy_type =
        o.strategy == "dogleg" ? ceres::DOGLEG : ceres::LEVENBERG_MARQUARDT;
    options.linear_solver_type = ceres::DENSE_QR;
    options.max_num_iterations = o.max_iterations;
    options.function_tolerance = o.function_tolerance;
    options.gradient_tolerance = o.gradient_tolerance;
    options.parameter_tolerance = o.parameter_tolerance;
    options.num_threads = 1;  // the Problem's workspace is not thread-safe
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    std::string why;
    if (!options.IsValid(&why)) throw kincal::ConfigError(where + ": " + why);

    ceres::Solver::Summary summary;
    ceres::Solve(options, &cp, &summary);
    report.converged = summary.termination_type == ceres::CONVERGENCE ||
                       summary.termination_type == ceres::USER_SUCCESS;
    report.termination = summary.message;
    if (summary.termination_type == ceres::NO_CONVERGENCE)
      report.termination = "no convergence: " + summary.message;
    if (summary.termination_type == ceres::FAILURE)
      report.termination = "failure: " + summary.message;
    report.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
    report.evaluations = summary.num_residual_evaluations;
    report.initial_cost = summary.initial_cost;
    report.final_cost = summary.final_cost;
    report.seconds = summary.total_time_in_seconds;
    report.x = x;
    return report;
  }
};

}  // namespace

KINCAL_PLUGIN(CeresLm, "solver", "ceres_lm", "1.0.0",
              "Ceres trust region (Levenberg-Marquardt or dogleg), dense QR, analytic Jacobian, "
              "bounds, robust loss")
