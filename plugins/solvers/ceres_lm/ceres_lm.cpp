// ceres_lm: Ceres' trust-region solver (Levenberg–Marquardt, or dogleg) with dense QR, the
// Problem's analytic Jacobian, bounds and an optional robust loss. The only translation unit of
// kincal that includes Ceres. Per-solve overhead is cut three ways (docs/decisions.md): one
// residual block for all the non-robust groups, a one-point evaluation cache, and bounds handed to
// Ceres only when the solve comes near one.
#include <ceres/ceres.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/solver_plugin.hpp"

namespace {

/// Whether a solve without Ceres bounds ever came near the bounds: every point Ceres evaluates is
/// checked against [lower + margin, upper - margin].
struct BoundsWatch {
  const double* lower = nullptr;
  const double* upper = nullptr;
  double margin = 0.0;
  bool touched = false;

  void check(const double* x, int n) {
    for (int i = 0; i < n; ++i) {
      if (x[i] <= lower[i] + margin || x[i] >= upper[i] - margin) touched = true;
    }
  }
};

/// Residual groups of a kincal::Problem as one Ceres residual block over the one parameter block
/// x, their rows stacked in the order given. It remembers its last evaluation, Jacobian included:
/// Ceres evaluates each point up to three times (the bounded line search with its gradient, the
/// candidate's cost, the Jacobian once the step is accepted), and `evaluateGroup` is a pure
/// function of x whose residuals do not depend on whether the Jacobian is asked for, so a repeat at
/// the same bits is answered from the copy, bit for bit what a fresh evaluation returns. A
/// cost-only call computes the Jacobian too (most candidates are accepted, and then Ceres asks for
/// it at the same point).
class GroupsCost final : public ceres::CostFunction {
 public:
  GroupsCost(const kincal::Problem& problem, std::vector<int> groups, BoundsWatch* watch)
      : problem_(problem), groups_(std::move(groups)), watch_(watch), n_(problem.parameterCount()) {
    int rows = 0;
    for (int g : groups_) rows += problem.groupSize(g);
    set_num_residuals(rows);
    mutable_parameter_block_sizes()->push_back(n_);
    const auto m = static_cast<std::size_t>(rows), n = static_cast<std::size_t>(n_);
    x_.resize(n);
    r_.resize(m);
    J_.resize(m * n);
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const double* x = parameters[0];
    double* J = jacobians != nullptr ? jacobians[0] : nullptr;
    const std::size_t n = x_.size();
    if (!have_ || std::memcmp(x, x_.data(), n * sizeof(double)) != 0) {
      if (watch_ != nullptr) watch_->check(x, n_);
      have_ = false;
      std::size_t row = 0;
      for (int g : groups_) {
        problem_.evaluateGroup(g, x, r_.data() + row, J_.data() + row * n);
        row += static_cast<std::size_t>(problem_.groupSize(g));
      }
      std::memcpy(x_.data(), x, n * sizeof(double));
      have_ = true;
    }
    std::memcpy(residuals, r_.data(), r_.size() * sizeof(double));
    if (J != nullptr) std::memcpy(J, J_.data(), J_.size() * sizeof(double));
    return true;
  }

 private:
  const kincal::Problem& problem_;
  std::vector<int> groups_;
  BoundsWatch* watch_;
  int n_;
  mutable std::vector<double> x_, r_, J_;
  mutable bool have_ = false;
};

/// Stops a solve as soon as the BoundsWatch has seen a bound.
class StopAtBound final : public ceres::IterationCallback {
 public:
  explicit StopAtBound(const BoundsWatch& watch) : watch_(watch) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    return watch_.touched ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
  }

 private:
  const BoundsWatch& watch_;
};

struct Options {
  int max_iterations = 200;
  double function_tolerance = 1e-16;
  double gradient_tolerance = 1e-16;
  double parameter_tolerance = 1e-12;
  std::string strategy = "levenberg_marquardt";
  std::string loss;        // empty: the problem's
  double loss_scale = -1;  // < 0: the problem's
  // < 0: 1e4 (Ceres' default) for a nonlinear problem, 1e12 for a linear one, whose Gauss–Newton
  // step is the minimiser (an undamped first step then lands on it; with Ceres' default the damping
  // costs two or three more iterations to converge to the same point).
  double initial_trust_region_radius = -1;
};

Options readOptions(const nlohmann::json& json, const std::string& where,
                    std::vector<std::string>& problems) {
  Options o;
  problems.clear();
  // No options (the usual call): the defaults, without the reader's string work.
  if (json.is_null() || (json.is_object() && json.empty())) return o;
  kincal::OptionsReader reader(json, where);
  o.max_iterations = reader.integer("max_iterations", o.max_iterations, 1, 1000000);
  o.function_tolerance = reader.number("function_tolerance", o.function_tolerance, 0.0, 1.0);
  o.gradient_tolerance = reader.number("gradient_tolerance", o.gradient_tolerance, 0.0, 1.0);
  o.parameter_tolerance = reader.number("parameter_tolerance", o.parameter_tolerance, 0.0, 1.0);
  o.strategy = reader.choice("strategy", o.strategy, {"levenberg_marquardt", "dogleg"});
  o.loss = reader.choice("loss", "", {"none", "huber", "cauchy"});
  o.loss_scale = reader.number("loss_scale", -1.0, 0.0, 1e12, true);
  o.initial_trust_region_radius =
      reader.number("initial_trust_region_radius", -1.0, 0.0, 1e16, true);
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

    if (problem.groupCount() == 0) {
      throw kincal::InputError(where + ": the problem has no residuals");
    }

    // Bounds. Ceres' trust-region minimizer runs a projected Armijo line search on every step of a
    // bounded problem (one more cost-and-gradient evaluation per iteration and its bookkeeping,
    // about a fifth of a small solve) whether or not a bound is active. So a bounded problem
    // is first solved without Ceres bounds, watching every point Ceres evaluates; if one comes
    // within the gradient tolerance of a bound (where the bounded solve would project a step or
    // its gradient), that solve stops and the problem is solved again from the start with the
    // bounds (docs/decisions.md). A result of the first solve never came near a bound.
    const Eigen::VectorXd x0 = x;
    BoundsWatch watch;
    watch.lower = problem.lower().data();
    watch.upper = problem.upper().data();
    watch.margin = o.gradient_tolerance;
    bool bounded = false;
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(problem.lower()[i]) || std::isfinite(problem.upper()[i])) bounded = true;
    }
    if (bounded) watch.check(x.data(), n);  // a start on a bound goes straight to the bounded solve

    ceres::Problem::Options problem_options;
    problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
    problem_options.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem cp(problem_options);
    // One residual block per robust group (the loss applies to each group's norm), one for all the
    // others together (Ceres' per-block overhead is per evaluation).
    std::vector<int> plain;
    for (int g = 0; g < problem.groupCount(); ++g) {
      ceres::LossFunction* rho = nullptr;
      if (problem.groupRobust(g)) {
        if (loss.kind == kincal::LossKind::kHuber) rho = new ceres::HuberLoss(loss.scale);
        if (loss.kind == kincal::LossKind::kCauchy) rho = new ceres::CauchyLoss(loss.scale);
      }
      if (rho == nullptr) {
        plain.push_back(g);
      } else {
        cp.AddResidualBlock(new GroupsCost(problem, {g}, bounded ? &watch : nullptr), rho,
                            x.data());
      }
    }
    if (!plain.empty()) {
      cp.AddResidualBlock(new GroupsCost(problem, std::move(plain), bounded ? &watch : nullptr),
                          nullptr, x.data());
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
    const bool linear = problem.isLinear() && loss.kind == kincal::LossKind::kNone;
    options.initial_trust_region_radius =
        o.initial_trust_region_radius > 0 ? o.initial_trust_region_radius : (linear ? 1e12 : 1e4);
    options.num_threads = 1;  // the Problem's workspace is not thread-safe
    options.logging_type = ceres::SILENT;
    options.minimizer_progress_to_stdout = false;
    std::string why;
    if (!options.IsValid(&why)) throw kincal::ConfigError(where + ": " + why);

    ceres::Solver::Summary summary;
    double seconds = 0.0;
    StopAtBound stop(watch);
    if (!watch.touched) {
      if (bounded) options.callbacks.push_back(&stop);
      ceres::Solve(options, &cp, &summary);
      seconds += summary.total_time_in_seconds;
    }
    if (watch.touched) {
      // The report is this solve's (the aborted one's work is only in `seconds`).
      options.callbacks.clear();
      x = x0;
      for (int i = 0; i < n; ++i) {
        if (std::isfinite(problem.lower()[i]))
          cp.SetParameterLowerBound(x.data(), i, problem.lower()[i]);
        if (std::isfinite(problem.upper()[i]))
          cp.SetParameterUpperBound(x.data(), i, problem.upper()[i]);
      }
      summary = ceres::Solver::Summary();
      ceres::Solve(options, &cp, &summary);
      seconds += summary.total_time_in_seconds;
    }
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
    report.seconds = seconds;
    report.x = x;
    return report;
  }
};

}  // namespace

KINCAL_PLUGIN(CeresLm, "solver", "ceres_lm", "1.0.0",
              "Ceres trust region (Levenberg-Marquardt or dogleg), dense QR, analytic Jacobian, "
              "bounds, robust loss")
