/// @file
/// The solver plugin kind: a plugin that minimises a `Problem`, and the report every solver
/// returns. Solvers know nothing about bodies; options are a JSON object checked key by key.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kincal/plugin.hpp"
#include "kincal/problem.hpp"

namespace kincal {

/// What a solve did (Ceres' Solver::Summary in small). Counters start at -1 so "never filled"
/// shows.
struct KINCAL_API SolveReport {
  std::string solver;      ///< plugin name
  bool converged = false;  ///< a convergence criterion was met (never true on a failure or a limit)
  std::string termination;     ///< why it stopped, in words
  int iterations = -1;         ///< solver iterations
  int evaluations = -1;        ///< residual (or cost) evaluations
  double initial_cost = -1.0;  ///< ½ Σ ρ(‖r‖²) at the start
  double final_cost = -1.0;    ///< the same at the end
  double seconds = -1.0;       ///< wall time of the solve
  Eigen::VectorXd x;           ///< the final parameters

  /// One line: solver, converged or not, termination, counts and costs.
  std::string briefReport() const;
  /// {"converged", "termination", "iterations", "evaluations", "initial_cost", "final_cost",
  /// "seconds"}.
  nlohmann::ordered_json toJson() const;
};

/// A solver plugin. `options` is the config's `solver.options` object (null or an object);
/// `where` is its JSON pointer (e.g. "/solver/options"), used in every error.
class KINCAL_API SolverPlugin : public Plugin {
 public:
  /// Every problem with `options`, one per entry, each starting with `<where>/<key>`: unknown keys
  /// (listing the known ones), wrong types, out-of-range values. Empty when the options are good.
  virtual std::vector<std::string> validateOptions(const nlohmann::json& options,
                                                   const std::string& where) const = 0;

  /// Minimises `problem` from `x` (size n, in/out: the start on entry, the result on return).
  /// Throws ConfigError (all option problems at once) on bad options and InputError when the
  /// solver cannot take this problem (e.g. linear_qr on a nonlinear one). A solve that does not
  /// converge is not an exception: the report says so.
  virtual SolveReport solve(const Problem& problem, const nlohmann::json& options,
                            const std::string& where, Eigen::VectorXd& x) const = 0;

  /// Throws ConfigError listing every problem `validateOptions` finds.
  void checkOptions(const nlohmann::json& options, const std::string& where) const;
};

/// Joins option problems into one ConfigError message (one per line when several).
KINCAL_API std::string joinOptionProblems(const std::vector<std::string>& problems);

/// Reads a solver's options, collecting every problem rather than stopping at the first. Each
/// getter returns the value, or the default when the key is absent or bad.
class KINCAL_API OptionsReader {
 public:
  OptionsReader(const nlohmann::json& options, std::string where);
  /// A number in [lo, hi] (`lo_open`: lo excluded).
  double number(const std::string& key, double fallback, double lo, double hi,
                bool lo_open = false);
  /// An integer in [lo, hi].
  int integer(const std::string& key, int fallback, int lo, int hi);
  /// One of `choices`.
  std::string choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& choices);
  /// True when the key is present.
  bool has(const std::string& key) const;
  /// Adds the unknown keys and returns every problem.
  std::vector<std::string> finish();

 private:
  const nlohmann::json* options_;
  std::string where_;
  std::vector<std::string> known_;
  std::vector<std::string> problems_;
};

}  // namespace kincal
