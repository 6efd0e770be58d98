// linear_qr: the exact one-step solution of a linear least-squares Problem by column-pivoted QR.
#include <Eigen/Dense>
#include <chrono>
#include <nlohmann/json.hpp>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/solver_plugin.hpp"

namespace {

constexpr int kSmallRows = 64, kSmallCols = 16;
using SmallMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kSmallRows, kSmallCols>;
constexpr double kRankTolerance = 1e-12;  // relative, on the column-scaled Jacobian

/// Two column-pivoted QR steps from x (the second against round-off; the residual is affine, so in
/// exact arithmetic it is a no-op) with the Jacobian J and residual r at x; r holds the residual at
/// the result. False (x unchanged, the termination set) when J is rank-deficient.
template <typename Matrix>
bool solveWith(const kincal::Problem& problem, const Eigen::MatrixXd& J, Eigen::VectorXd& r,
               Eigen::VectorXd& x, kincal::SolveReport& report) {
  // Column scaling keeps millimetres and radians comparable for the rank decision.
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, Matrix::MaxColsAtCompileTime, 1> scale(J.cols());
  for (Eigen::Index c = 0; c < J.cols(); ++c) {
    const double norm = J.col(c).norm();
    scale[c] = norm > 0 ? 1.0 / norm : 1.0;
  }
  Eigen::ColPivHouseholderQR<Matrix> qr(J * scale.asDiagonal());
  qr.setThreshold(kRankTolerance);
  if (qr.rank() < J.cols()) {
    report.termination = kincal::format("rank-deficient Jacobian: rank %d of %d",
                                        static_cast<int>(qr.rank()), static_cast<int>(J.cols()));
    return false;
  }
  // Right-hand sides and steps in the same (stack) storage class as the factorisation.
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, Matrix::MaxRowsAtCompileTime, 1> rhs = -r;
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, Matrix::MaxColsAtCompileTime, 1> step = qr.solve(rhs);
  x += scale.asDiagonal() * step;
  problem.evaluate(x, r, nullptr);
  rhs = -r;
  step = qr.solve(rhs);
  x += scale.asDiagonal() * step;
  problem.evaluate(x, r, nullptr);
  return true;
}

class LinearQr final : public kincal::SolverPlugin {
 public:
  std::vector<std::string> validateOptions(const nlohmann::json& options,
                                           const std::string& where) const override {
    // linear_qr takes no options: every key is unknown.
    kincal::OptionsReader reader(options, where);
    return reader.finish();
  }

  kincal::SolveReport solve(const kincal::Problem& problem, const nlohmann::json& options,
                            const std::string& where, Eigen::VectorXd& x) const override {
    // linear_qr takes no options: only a non-empty object has something to report.
    if (!(options.is_null() || (options.is_object() && options.empty()))) checkOptions(options, where);
    if (!problem.isLinear()) {
      throw kincal::InputError(
          where +
          ": linear_qr solves only linear problems; this one is nonlinear (joint "
          "offsets, scale factors, errors-in-variables or a robust loss) (hint: use "
          "ceres_lm or nlopt_simplex)");
    }
    if (x.size() != problem.parameterCount()) {
      throw kincal::InputError(kincal::format("%s: start point: expected %d values, got %d",
                                              where.c_str(), problem.parameterCount(),
                                              static_cast<int>(x.size())));
    }
    const auto t0 = std::chrono::steady_clock::now();
    kincal::SolveReport report;
    report.solver = "linear_qr";
    Eigen::VectorXd r;
    Eigen::MatrixXd J;
    problem.evaluate(x, r, &J);
    report.initial_cost = 0.5 * r.squaredNorm();
    // The usual problem (a few touches, a few lengths) fits in stack storage: no allocation in
    // the factorisation.
    const bool small = J.rows() <= kSmallRows && J.cols() <= kSmallCols;
    const bool full_rank = small ? solveWith<SmallMatrix>(problem, J, r, x, report)
                                 : solveWith<Eigen::MatrixXd>(problem, J, r, x, report);
    if (!full_rank) {
      report.converged = false;
      report.iterations = 0;
      report.evaluations = 1;
      report.final_cost = report.initial_cost;
      report.x = x;
      report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return report;
    }
    report.final_cost = 0.5 * r.squaredNorm();
    report.iterations = 1;
    report.evaluations = 3;
    report.converged = true;
    report.termination = "exact linear least-squares solution (column-pivoted QR)";
    const auto& lo = problem.lower();
    const auto& hi = problem.upper();
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      if (x[i] < lo[i] || x[i] > hi[i]) {
        report.converged = false;
        report.termination = kincal::format(
            "the solution puts %s = %g outside its bounds [%g, %g]",
            problem.parameterNames()[static_cast<std::size_t>(i)].c_str(), x[i], lo[i], hi[i]);
        break;
      }
    }
    report.x = x;
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return report;
  }
};

}  // namespace

KINCAL_PLUGIN(
    LinearQr, "solver", "linear_qr", "1.0.0",
    "exact one-step solution of a linear least-squares problem (column-pivoted QR, Eigen)")
