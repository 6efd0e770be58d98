// An example solver plugin a lab would write: plain Gauss-Newton on the problem's residuals and
// analytic Jacobian, steps clipped to the bounds. It knows nothing about bodies.
#include <Eigen/QR>
#include <chrono>
#include <kincal/error.hpp>
#include <kincal/format.hpp>
#include <kincal/solver_plugin.hpp>

namespace {

class GaussNewton final : public kincal::SolverPlugin {
 public:
  std::vector<std::string> validateOptions(const nlohmann::json& options, const std::string& where) const override {
    kincal::OptionsReader reader(options, where);
    reader.integer("max_iterations", 50, 1, 10000);
    reader.number("step_tolerance", 1e-10, 0.0, 1.0, true);
    return reader.finish();
  }

  kincal::SolveReport solve(const kincal::Problem& problem, const nlohmann::json& options, const std::string& where,
                            Eigen::VectorXd& x) const override {
    checkOptions(options, where);
    kincal::OptionsReader reader(options, where);
    const int max_iterations = reader.integer("max_iterations", 50, 1, 10000);
    const double step_tolerance = reader.number("step_tolerance", 1e-10, 0.0, 1.0, true);
    if (x.size() != problem.parameterCount()) {
      throw kincal::InputError(kincal::format("%s: start point: expected %d values, got %d", where.c_str(),
                                              problem.parameterCount(), static_cast<int>(x.size())));
    }
    const auto t0 = std::chrono::steady_clock::now();
    kincal::SolveReport report;
    report.solver = "gauss_newton";
    Eigen::VectorXd r;
    Eigen::MatrixXd J;
    problem.evaluate(x, r, &J);
    report.initial_cost = 0.5 * r.squaredNorm();
    report.evaluations = 1;
    report.iterations = 0;
    report.termination = "iteration limit reached";
    for (int k = 0; k < max_iterations; ++k) {
      const Eigen::VectorXd step = J.colPivHouseholderQr().solve(-r);
      const Eigen::VectorXd next = (x + step).cwiseMax(problem.lower()).cwiseMin(problem.upper());
      const double moved = (next - x).norm();
      x = next;
      problem.evaluate(x, r, &J);
      ++report.evaluations;
      ++report.iterations;
      if (moved <= step_tolerance * (1.0 + x.norm())) {
        report.converged = true;
        report.termination = "step below step_tolerance";
        break;
      }
    }
    report.final_cost = 0.5 * r.squaredNorm();
    report.x = x;
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }
};

}  // namespace

KINCAL_PLUGIN(GaussNewton, "solver", "gauss_newton", "1.0.0",
              "example: plain Gauss-Newton with steps clipped to the bounds (built out of tree)")
