// nlopt_simplex: NLopt on the cost ½ Σ ρ(‖r‖²): Nelder–Mead by default, Subplex, BOBYQA, COBYLA, or
// the gradient-based LBFGS, SLSQP and MMA with the analytic gradient Jᵀr. The only translation
// unit of kincal that includes NLopt.
#include <chrono>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <nlopt.hpp>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/solver_plugin.hpp"

namespace {

struct AlgorithmName {
  nlopt::algorithm algorithm;
  const char* name;
  bool gradient;
};
const AlgorithmName kAlgorithms[] = {
    {nlopt::LN_NELDERMEAD, "LN_NELDERMEAD", false},
    {nlopt::LN_SBPLX, "LN_SBPLX", false},
    {nlopt::LN_BOBYQA, "LN_BOBYQA", false},
    {nlopt::LN_COBYLA, "LN_COBYLA", false},
    {nlopt::LD_LBFGS, "LD_LBFGS", true},
    {nlopt::LD_SLSQP, "LD_SLSQP", true},
    {nlopt::LD_MMA, "LD_MMA", true},
};

struct Options {
  std::string algorithm = "LN_NELDERMEAD";
  double xtol_rel = 1e-13;
  double ftol_rel = 0.0;
  int maxeval = 200000;
  double initial_step = 0.05;
};

Options readOptions(const nlohmann::json& json, const std::string& where,
                    std::vector<std::string>& problems) {
  kincal::OptionsReader reader(json, where);
  Options o;
  std::vector<std::string> names;
  for (const auto& a : kAlgorithms) names.emplace_back(a.name);
  o.algorithm = reader.choice("algorithm", o.algorithm, names);
  o.xtol_rel = reader.number("xtol_rel", o.xtol_rel, 0.0, 1.0);
  o.ftol_rel = reader.number("ftol_rel", o.ftol_rel, 0.0, 1.0);
  o.maxeval = reader.integer("maxeval", o.maxeval, 1, 100000000);
  o.initial_step = reader.number("initial_step", o.initial_step, 0.0, 1.0, true);
  problems = reader.finish();
  return o;
}

struct Context {
  const kincal::Problem* problem;
  Eigen::VectorXd gradient;
  long evaluations = 0;
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  auto* c = static_cast<Context*>(data);
  ++c->evaluations;
  const Eigen::Map<const Eigen::VectorXd> xv(x, static_cast<Eigen::Index>(n));
  if (grad == nullptr) return c->problem->cost(xv);
  const double f = c->problem->costAndGradient(xv, c->gradient);
  for (unsigned i = 0; i < n; ++i) grad[i] = c->gradient[static_cast<Eigen::Index>(i)];
  return f;
}

const char* resultText(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS:
      return "success";
    case nlopt::STOPVAL_REACHED:
      return "stopval reached";
    case nlopt::FTOL_REACHED:
      return "ftol_rel reached";
    case nlopt::XTOL_REACHED:
      return "xtol_rel reached";
    case nlopt::MAXEVAL_REACHED:
      return "maxeval reached";
    case nlopt::MAXTIME_REACHED:
      return "maxtime reached";
    default:
      return "failure";
  }
}

class NloptSimplex final : public kincal::SolverPlugin {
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
    const auto t0 = std::chrono::steady_clock::now();
    nlopt::algorithm algorithm = nlopt::LN_NELDERMEAD;
    bool derivative_free = true;
    for (const auto& a : kAlgorithms) {
      if (o.algorithm == a.name) {
        algorithm = a.algorithm;
        derivative_free = !a.gradient;
      }
    }
    kincal::SolveReport report;
    report.solver = "nlopt_simplex";
    Context context{&problem, Eigen::VectorXd::Zero(n), 0};
    const auto un = static_cast<unsigned>(n);
    std::vector<double> lo(un), hi(un), step(un), xs(un);
    for (int i = 0; i < n; ++i) {
      const auto u = static_cast<std::size_t>(i);
      lo[u] = problem.lower()[i];
      hi[u] = problem.upper()[i];
      xs[u] = std::min(std::max(x[i], lo[u]), hi[u]);
      const double range = hi[u] - lo[u];
      step[u] = std::isfinite(range) && range > 0 ? o.initial_step * range
                                                  : o.initial_step * std::max(1.0, std::abs(xs[u]));
    }
    report.initial_cost = problem.cost(Eigen::Map<const Eigen::VectorXd>(xs.data(), n));
    double f = report.initial_cost;
    std::string termination;
    bool converged = false;
    // Derivative-free local methods stall now and then: restart from the best point while it
    // still improves (at most 20 runs, within maxeval in total).
    const int runs = derivative_free ? 20 : 1;
    for (int run = 0; run < runs; ++run) {
      const long left = o.maxeval - context.evaluations;
      if (left <= 0) break;
      nlopt::opt opt(algorithm, un);
      opt.set_min_objective(objective, &context);
      opt.set_lower_bounds(lo);
      opt.set_upper_bounds(hi);
      opt.set_xtol_rel(o.xtol_rel);
      opt.set_ftol_rel(o.ftol_rel);
      opt.set_maxeval(static_cast<int>(left));
      if (derivative_free) opt.set_initial_step(step);
      const double before = f;
      std::vector<double> trial = xs;
      double f_trial = f;
      try {
        const nlopt::result r = opt.optimize(trial, f_trial);
        termination = resultText(r);
        converged = r == nlopt::SUCCESS || r == nlopt::STOPVAL_REACHED ||
                    r == nlopt::FTOL_REACHED || r == nlopt::XTOL_REACHED;
      } catch (const nlopt::roundoff_limited&) {
        termination = "roundoff-limited: round-off errors stopped further progress";
        converged = true;
      } catch (const nlopt::forced_stop&) {
        termination = "forced stop";
        converged = false;
      } catch (const std::invalid_argument& e) {
        throw kincal::InputError(where + ": NLopt " + o.algorithm +
                                 " refused the problem: " + e.what());
      } catch (const std::exception& e) {
        termination = std::string("failure: ") + e.what();
        converged = false;
      }
      if (std::isfinite(f_trial) && f_trial <= f) {
        xs = trial;
        f = f_trial;
      }
      if (!converged || !(f < before - 1e-15 * std::abs(before)) || f == 0.0) break;
      // Next run: a smaller simplex around the new point.
      for (double& s : step) s *= 0.1;
    }
    for (int i = 0; i < n; ++i) x[i] = xs[static_cast<std::size_t>(i)];
    report.converged = converged;
    report.termination = termination;
    report.evaluations = static_cast<int>(context.evaluations);
    report.iterations = report.evaluations;  // NLopt counts evaluations only
    report.final_cost = problem.cost(x);
    report.x = x;
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }
};

}  // namespace

KINCAL_PLUGIN(NloptSimplex, "solver", "nlopt_simplex", "1.0.0",
              "NLopt on the least-squares cost: Nelder-Mead (default), Subplex, BOBYQA, COBYLA, "
              "LBFGS, SLSQP, MMA")
