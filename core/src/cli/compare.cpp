// kincal compare: one config, several solvers side by side.
#include <algorithm>
#include <boost/program_options.hpp>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>

#include "commands.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/output_file.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/provenance.hpp"
#include "kincal/registry.hpp"
#include "kincal/resolved_config.hpp"
#include "kincal/results.hpp"
#include "kincal/session.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kTableWidth = 120;

/// A solver spec: `name` or `name@{json options}`.
struct SolverSpec {
  std::string label, plugin;
  json options = json::object();
};

/// Splits `a,b@{"x": 1, "y": 2},c` at the commas outside braces.
std::vector<SolverSpec> parseSolvers(const std::string& text) {
  std::vector<std::string> items;
  std::string current;
  int depth = 0;
  for (const char ch : text) {
    if (ch == '{' || ch == '[') ++depth;
    if (ch == '}' || ch == ']') --depth;
    if (ch == ',' && depth == 0) {
      items.push_back(current);
      current.clear();
    } else {
      current += ch;
    }
  }
  items.push_back(current);
  std::vector<SolverSpec> out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    const std::string& item = items[i];
    if (item.empty()) throw UsageError{format("--solvers: item %zu is empty; expected NAME or NAME@{json}", i + 1)};
    SolverSpec s;
    s.label = item;
    const std::size_t at = item.find('@');
    s.plugin = item.substr(0, at);
    if (at != std::string::npos) {
      s.options = json::parse(item.substr(at + 1), nullptr, false);
      if (s.options.is_discarded() || !s.options.is_object()) {
        throw UsageError{"--solvers: \"" + item + "\": expected NAME@{json object of options}"};
      }
    } else {
      s.options = json::object();
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace

/// Display columns of a UTF-8 string: one per code point, two for East Asian wide and emoji code
/// points, none for combining marks. Invalid bytes count one each.
std::size_t displayWidth(const std::string& s) {
  std::size_t width = 0;
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    std::size_t len = 1;
    char32_t cp = c;
    if (c >= 0xF0 && c < 0xF8) {
      len = 4;
      cp = c & 0x07;
    } else if (c >= 0xE0) {
      len = 3;
      cp = c & 0x0F;
    } else if (c >= 0xC0) {
      len = 2;
      cp = c & 0x1F;
    }
    bool valid = i + len <= s.size() && c < 0xF8 && (c < 0x80 || c >= 0xC0);
    for (std::size_t k = 1; valid && k < len; ++k) {
      const auto cc = static_cast<unsigned char>(s[i + k]);
      if ((cc & 0xC0) != 0x80) valid = false;
      cp = (cp << 6) | (cc & 0x3F);
    }
    if (!valid) {
      ++width;
      ++i;
      continue;
    }
    i += len;
    if ((cp >= 0x0300 && cp <= 0x036F) || (cp >= 0x200B && cp <= 0x200F) || (cp >= 0xFE00 && cp <= 0xFE0F)) continue;
    const bool wide = (cp >= 0x1100 && cp <= 0x115F) || (cp >= 0x2E80 && cp <= 0xA4CF) ||
                      (cp >= 0xAC00 && cp <= 0xD7A3) || (cp >= 0xF900 && cp <= 0xFAFF) ||
                      (cp >= 0xFE30 && cp <= 0xFE4F) || (cp >= 0xFF00 && cp <= 0xFF60) ||
                      (cp >= 0xFFE0 && cp <= 0xFFE6) || (cp >= 0x1F300 && cp <= 0x1FAFF) ||
                      (cp >= 0x20000 && cp <= 0x3FFFD);
    width += wide ? 2 : 1;
  }
  return width;
}

namespace {

std::string padLeft(const std::string& s, std::size_t width) {
  const std::size_t w = displayWidth(s);
  return w >= width ? s : std::string(width - w, ' ') + s;
}

std::string padRight(const std::string& s, std::size_t width) {
  const std::size_t w = displayWidth(s);
  return w >= width ? s : s + std::string(width - w, ' ');
}

/// Words of `text` wrapped to `width` columns, every line after the first indented by `indent`.
std::string wrap(const std::string& text, std::size_t width, std::size_t indent) {
  std::string out, line;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    if (!line.empty() && displayWidth(line) + 1 + displayWidth(word) > width) {
      out += line + "\n";
      line = std::string(indent, ' ') + word;
    } else {
      line += (line.empty() ? "" : " ") + word;
    }
    start = end + 1;
  }
  return out + line + "\n";
}

/// The unit of an estimated name: body lengths mm, zero offsets and tilts rad, biases rad/s,
/// scale factors 1.
std::string unitOf(const std::string& name) {
  auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  if (starts("offset_") || starts("zero_") || starts("gyro_tilt")) return "rad";
  if (starts("gyro_bias_")) return "rad/s";
  if (starts("scale_") || starts("gyro_scale_")) return "1";
  return "mm";
}

/// A value in its unit's digits: mm to 0.01, everything else (rad, rad/s, 1) to 1e-5.
std::string number(double v, const std::string& unit, bool sign = false) {
  if (!std::isfinite(v)) return std::isnan(v) ? "-" : (v > 0 ? "inf" : "-inf");
  const int digits = unit == "mm" ? 2 : 5;
  const double rounded = std::abs(v) < 0.5 * std::pow(10.0, -digits) ? 0.0 : v;  // no "-0.00000"
  return format(sign ? "%+.*f" : "%.*f", digits, rounded);
}

double median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

/// What one stage did for one solver.
struct StageOutcome {
  enum class State { kNotConfigured, kRan, kNotApplicable, kNotRun } state = State::kNotConfigured;
  std::string reason;            ///< not applicable / not run: why
  const Estimate* estimate = nullptr;
  std::vector<double> seconds;   ///< per timed repetition
};

/// One solver's runs.
struct SolverRuns {
  SolverSpec spec;
  std::optional<RunResult> run;  ///< the last timed run (the full config, or identify alone)
  StageOutcome identify, calibrate, trajectory;
  int note = 0;  ///< the number of its note ([n]) when a stage was not applicable
};

/// The config of a run with `spec` as its solver.
json withSolver(const json& base, const SolverSpec& spec) {
  json doc = base;
  doc["solver"] = {{"plugin", spec.plugin}, {"options", spec.options}};
  return doc;
}

/// Runs `spec` on `base` `repeat` + 1 times (the first a warm-up, not timed). A stage the solver
/// refuses (an InputError from the solve, e.g. linear_qr on a nonlinear calibration) is "not
/// applicable" with the solver's message; the stages before it are still compared. ConfigError
/// (bad options) and every other error propagate.
SolverRuns runSolver(const json& base, const SolverSpec& spec, const std::string& config_path, int repeat,
                     PluginRegistry& registry) {
  SolverRuns out;
  out.spec = spec;
  const bool has_identify = base.contains("identify"), has_calibrate = base.contains("calibrate");
  const bool has_trajectory = base.contains("trajectory");
  json doc = withSolver(base, spec);
  const std::string where = config_path + " (solver " + spec.label + ")";
  // The warm-up decides what can run.
  try {
    out.run = runPipeline(doc, where, registry);
  } catch (const ConfigError&) {
    throw;
  } catch (const InputError& e) {
    const std::string refused = e.what();
    if (has_identify && has_calibrate) {
      json identify_only = doc;
      identify_only.erase("calibrate");
      identify_only.erase("trajectory");
      try {
        out.run = runPipeline(identify_only, where, registry);
        doc = identify_only;
        out.calibrate.state = StageOutcome::State::kNotApplicable;
        out.calibrate.reason = refused;
      } catch (const ConfigError&) {
        throw;
      } catch (const InputError& e2) {
        out.identify.state = StageOutcome::State::kNotApplicable;
        out.identify.reason = e2.what();
        out.calibrate.state = StageOutcome::State::kNotRun;
        out.calibrate.reason = "identify not applicable";
      }
    } else {
      StageOutcome& stage = has_identify ? out.identify : out.calibrate;
      stage.state = StageOutcome::State::kNotApplicable;
      stage.reason = refused;
    }
    if (has_trajectory) {
      out.trajectory.state = StageOutcome::State::kNotRun;
      out.trajectory.reason = "a stage before it was not applicable";
    }
  }
  if (!out.run) return out;
  for (int r = 0; r < repeat; ++r) {
    out.run = runPipeline(doc, where, registry);
    if (out.run->identified) out.identify.seconds.push_back(std::max(0.0, out.run->identified->report.seconds));
    if (out.run->calibrated) out.calibrate.seconds.push_back(std::max(0.0, out.run->calibrated->report.seconds));
  }
  if (out.run->identified) out.identify.state = StageOutcome::State::kRan;
  if (out.run->calibrated) out.calibrate.state = StageOutcome::State::kRan;
  if (out.run->trajectory) out.trajectory.state = StageOutcome::State::kRan;
  return out;
}

/// Points each stage at its estimate (once the runs have their final address).
void linkEstimates(SolverRuns& r) {
  if (!r.run) return;
  if (r.run->identified) r.identify.estimate = &*r.run->identified;
  if (r.run->calibrated) r.calibrate.estimate = &*r.run->calibrated;
}

/// A table of labelled rows, one column per solver, printed in blocks of solvers that fit
/// kTableWidth columns. Column headers are the solver labels, or [k] with a legend when a label
/// is too wide.
class Table {
 public:
  explicit Table(std::vector<std::string> solvers) : solvers_(std::move(solvers)) {}
  void row(const std::string& label, const std::string& unit, const std::string& truth, std::vector<std::string> cells) {
    rows_.push_back({label, unit, truth, std::move(cells), false});
  }
  void heading(const std::string& label, std::vector<std::string> cells) {
    rows_.push_back({label, "", "", std::move(cells), true});
  }
  std::string render() const {
    std::size_t label_w = 0, unit_w = 4, truth_w = 5;
    for (const auto& r : rows_) {
      label_w = std::max(label_w, displayWidth(r.label));
      unit_w = std::max(unit_w, displayWidth(r.unit));
      truth_w = std::max(truth_w, displayWidth(r.truth));
    }
    const std::size_t k = solvers_.size();
    std::vector<std::size_t> cell_w(k, 0);
    for (const auto& r : rows_) {
      for (std::size_t c = 0; c < k && c < r.cells.size(); ++c) cell_w[c] = std::max(cell_w[c], displayWidth(r.cells[c]));
    }
    const std::size_t fixed = label_w + 2 + unit_w + 2 + truth_w;
    std::vector<std::string> headers(k);
    bool legend = false;
    for (std::size_t c = 0; c < k; ++c) {
      headers[c] = solvers_[c];
      if (fixed + 2 + std::max(cell_w[c], displayWidth(headers[c])) > kTableWidth || displayWidth(headers[c]) > 24) {
        headers[c] = format("[%zu]", c + 1);
        legend = true;
      }
      cell_w[c] = std::max(cell_w[c], displayWidth(headers[c]));
    }
    std::string out;
    if (legend) {
      for (std::size_t c = 0; c < k; ++c) out += format("  [%zu] ", c + 1) + solvers_[c] + "\n";
    }
    // Blocks of columns that fit.
    std::size_t first = 0;
    while (first < k) {
      std::size_t last = first, width = fixed + 2 + cell_w[first];
      while (last + 1 < k && width + 2 + cell_w[last + 1] <= kTableWidth) width += 2 + cell_w[++last];
      if (first > 0) out += "\n";
      std::string head = padRight("", label_w) + "  " + padRight("unit", unit_w) + "  " + padLeft("truth", truth_w);
      for (std::size_t c = first; c <= last; ++c) head += "  " + padLeft(headers[c], cell_w[c]);
      out += trimmed(head) + "\n";
      for (const auto& r : rows_) {
        std::string line = padRight(r.label, label_w) + "  " + padRight(r.unit, unit_w) + "  " + padLeft(r.truth, truth_w);
        for (std::size_t c = first; c <= last; ++c) {
          line += "  " + padLeft(c < r.cells.size() ? r.cells[c] : "", cell_w[c]);
        }
        out += trimmed(line) + "\n";
      }
      first = last + 1;
    }
    return out;
  }

 private:
  struct Row {
    std::string label, unit, truth;
    std::vector<std::string> cells;
    bool heading;
  };
  static std::string trimmed(std::string s) {
    while (!s.empty() && s.back() == ' ') s.pop_back();
    return s;
  }
  std::vector<std::string> solvers_;
  std::vector<Row> rows_;
};

const char* const kCompareHelp =
    "Solves the same config with each solver of --solvers (a plugin name, or NAME@{json options} for an "
    "option set) and prints one table: per stage (identify, calibrate) each estimated value ± 1σ next to "
    "the truth when the session has one, the final cost, iterations, evaluations, the median solve time "
    "and whether it converged; then the miss at the ball and the impact speed. Each solver runs once as an "
    "uncounted warm-up, then --repeat times. A solver that cannot do a stage (linear_qr on a nonlinear "
    "calibration) has that stage marked \"not applicable\" with its reason, and the other solvers are "
    "still compared.";

}  // namespace

int compareCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("config", po::value<std::string>(), "run config (JSON)")(
      "solvers", po::value<std::string>(), "comma-separated solvers, each NAME or NAME@{json options}")(
      "repeat", po::value<int>()->default_value(1), "timed runs per solver after one warm-up (median seconds)")(
      "output,o", po::value<std::string>(), "also write the comparison (HDF5)")(
      "set", po::value<std::vector<std::string>>(), "override /json/pointer=VALUE (repeatable)")(
      "force", "overwrite the output");
  po::positional_options_description positional;
  positional.add("config", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout,
                     "kincal compare CONFIG --solvers a,b,name@{json},... [--repeat N] [-o OUT.h5] [--set /ptr=VALUE]... "
                     "[--force]",
                     kCompareHelp, "kincal compare configs/demo.json --solvers ceres_lm,nlopt_simplex,linear_qr --repeat 3",
                     "0 every solver that could run converged; 2 bad usage or input (also: no solver could run a "
                     "stage); 3 a solver that could run did not converge, or the problem is not identifiable",
                     desc);
    return kExitOk;
  }
  if (!vm.count("config")) throw UsageError{"CONFIG is required"};
  if (!vm.count("solvers")) throw UsageError{"--solvers is required"};
  const int repeat = vm["repeat"].as<int>();
  if (repeat < 1 || repeat > 1000) throw UsageError{format("--repeat: expected 1..1000, got %d", repeat)};
  const std::string config_path = vm["config"].as<std::string>();
  json base = loadRunConfig(config_path, vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{});
  const std::vector<SolverSpec> solvers = parseSolvers(vm["solvers"].as<std::string>());
  const std::string output = vm.count("output") ? vm["output"].as<std::string>() : "";
  std::optional<OutputFile> out;  // checked now, before the work
  if (!output.empty()) out.emplace(output, vm.count("force") > 0);
  if (!base.is_object() || (!base.contains("identify") && !base.contains("calibrate"))) {
    throw ConfigError(config_path + ": /: compare needs identify or calibrate");
  }
  PluginRegistry registry;
  registry.scanDefault();
  std::vector<SolverRuns> runs;
  for (const auto& s : solvers) runs.push_back(runSolver(base, s, config_path, repeat, registry));
  for (auto& r : runs) linkEstimates(r);
  const std::size_t k = runs.size();

  // A stage no solver can do is the config's problem, not the solvers'.
  for (const auto stage : {&SolverRuns::identify, &SolverRuns::calibrate}) {
    bool any_ran = false, any_refused = false;
    std::string first_reason;
    for (const auto& r : runs) {
      const StageOutcome& s = r.*stage;
      any_ran = any_ran || s.state == StageOutcome::State::kRan;
      if (s.state == StageOutcome::State::kNotApplicable) {
        if (!any_refused) first_reason = s.reason;
        any_refused = true;
      }
    }
    if (any_refused && !any_ran) throw InputError(first_reason + " (no solver of --solvers could run this stage)");
  }
  const RunResult* reference = nullptr;
  for (const auto& r : runs) {
    if (r.run) {
      reference = &*r.run;
      break;
    }
  }

  // Notes: one per refused or skipped stage.
  std::vector<std::string> notes;
  auto noteOf = [&](const SolverRuns& r, const char* name, const StageOutcome& s) -> std::string {
    if (s.state == StageOutcome::State::kNotApplicable) {
      notes.push_back(format("[%c] %s, %s: not applicable: %s", static_cast<char>('a' + notes.size()),
                             r.spec.label.c_str(), name, s.reason.c_str()));
      return format("not applicable [%c]", static_cast<char>('a' + notes.size() - 1));
    }
    if (s.state == StageOutcome::State::kNotRun) return "not run";
    return "";
  };

  std::vector<std::string> labels;
  for (const auto& s : solvers) labels.push_back(s.label);
  Table table(labels);
  bool failed = false;
  ResultGroup compare_group;
  for (const auto& [stage_name, member] :
       std::vector<std::pair<const char*, StageOutcome SolverRuns::*>>{{"identify", &SolverRuns::identify},
                                                                       {"calibrate", &SolverRuns::calibrate}}) {
    bool configured = false;
    for (const auto& r : runs) configured = configured || (r.*member).state != StageOutcome::State::kNotConfigured;
    if (!configured) continue;
    // The names: those of the first solver that ran the stage.
    std::vector<std::string> names;
    const Estimate* first = nullptr;
    for (const auto& r : runs) {
      if ((r.*member).estimate) {
        first = (r.*member).estimate;
        break;
      }
    }
    if (first) names = first->names;
    const Eigen::VectorXd truth =
        first && reference ? estimateTruth(*first, reference->recording.truth, reference->model) : Eigen::VectorXd{};
    std::vector<std::string> status;
    for (const auto& r : runs) {
      const StageOutcome& s = r.*member;
      std::string cell = noteOf(r, stage_name, s);
      if (s.estimate) {
        cell = s.estimate->report.converged ? "converged" : "NOT CONVERGED";
        if (!s.estimate->report.converged) failed = true;
      }
      status.push_back(cell);
    }
    table.heading(stage_name, status);
    const auto n = static_cast<Eigen::Index>(names.size());
    const auto kk = static_cast<Eigen::Index>(k);
    Eigen::MatrixXd values = Eigen::MatrixXd::Constant(kk, n, kNaN), sigma = values, errors = values;
    Eigen::VectorXd cost = Eigen::VectorXd::Constant(kk, kNaN), seconds = cost;
    std::vector<long long> iterations(k, -1), evaluations(k, -1), converged(k, 0);
    std::vector<std::string> states(k);
    for (std::size_t r = 0; r < k; ++r) {
      const StageOutcome& s = runs[r].*member;
      states[r] = s.state == StageOutcome::State::kRan             ? "ran"
                  : s.state == StageOutcome::State::kNotApplicable ? "not applicable: " + s.reason
                  : s.state == StageOutcome::State::kNotRun        ? "not run: " + s.reason
                                                                   : "not configured";
      if (!s.estimate) continue;
      const auto ri = static_cast<Eigen::Index>(r);
      for (Eigen::Index c = 0; c < n; ++c) {
        const int i = s.estimate->indexOf(names[static_cast<std::size_t>(c)]);
        if (i < 0) continue;
        values(ri, c) = s.estimate->values[i];
        sigma(ri, c) = s.estimate->sigma[i];
        if (truth.size() == n) errors(ri, c) = values(ri, c) - truth[c];
      }
      cost[ri] = s.estimate->report.final_cost;
      seconds[ri] = median(s.seconds);
      iterations[r] = s.estimate->report.iterations;
      evaluations[r] = s.estimate->report.evaluations;
      converged[r] = s.estimate->report.converged ? 1 : 0;
    }
    double length_errors = 0;
    for (Eigen::Index c = 0; c < n; ++c) {
      const std::string& name = names[static_cast<std::size_t>(c)];
      const std::string unit = unitOf(name);
      std::vector<std::string> cells;
      for (Eigen::Index r = 0; r < kk; ++r) {
        const StageOutcome& s = runs[static_cast<std::size_t>(r)].*member;
        if (!s.estimate) {
          cells.push_back("");
        } else if (std::isnan(values(r, c))) {
          cells.push_back("-");
        } else {
          cells.push_back(number(values(r, c), unit) + " ± " + number(sigma(r, c), unit));
        }
      }
      const bool has_truth = truth.size() == n && std::isfinite(truth[c]);
      if (has_truth && unit == "mm") ++length_errors;
      table.row("  " + name, unit, has_truth ? number(truth[c], unit) : "", cells);
    }
    if (length_errors > 0) {
      std::vector<std::string> cells;
      for (Eigen::Index r = 0; r < kk; ++r) {
        double sum = 0;
        int count = 0;
        for (Eigen::Index c = 0; c < n; ++c) {
          if (unitOf(names[static_cast<std::size_t>(c)]) == "mm" && std::isfinite(errors(r, c))) {
            sum += std::abs(errors(r, c));
            ++count;
          }
        }
        cells.push_back(count ? number(sum / count, "mm") : "");
      }
      table.row("  mean |error| of the lengths", "mm", "", cells);
    }
    auto counters = [&](const char* label, const std::string& unit, const std::function<std::string(std::size_t)>& f) {
      std::vector<std::string> cells;
      for (std::size_t r = 0; r < k; ++r) cells.push_back((runs[r].*member).estimate ? f(r) : "");
      table.row(std::string("  ") + label, unit, "", cells);
    };
    counters("final cost", "1", [&](std::size_t r) { return format("%.6g", cost[static_cast<Eigen::Index>(r)]); });
    counters("iterations", "", [&](std::size_t r) { return std::to_string(iterations[r]); });
    counters("evaluations", "", [&](std::size_t r) { return std::to_string(evaluations[r]); });
    counters(repeat > 1 ? "seconds (median)" : "seconds", "s",
             [&](std::size_t r) { return format("%.4f", seconds[static_cast<Eigen::Index>(r)]); });

    ResultGroup& g = compare_group.groups[stage_name];
    g.datasets["names"] = ResultValue::stringList(names);
    std::vector<std::string> units;  // per element of the mixed vectors (columns of values, sigma, errors)
    for (const auto& name : names) units.push_back(unitOf(name));
    g.datasets["units"] = ResultValue::stringList(units);
    g.datasets["status"] = ResultValue::stringList(states);
    g.datasets["values"] = ResultValue::matrix(values, "mm, rad or 1 by name (see names)");
    g.datasets["sigma"] = ResultValue::matrix(sigma, "mm, rad or 1 by name (see names)");
    if (truth.size() == n) {
      g.datasets["truth"] = ResultValue::vector(truth, "mm, rad or 1 by name (see names)");
      g.datasets["errors"] = ResultValue::matrix(errors, "mm, rad or 1 by name (see names)");
    }
    g.datasets["final_cost"] = ResultValue::vector(cost, "1");
    g.datasets["iterations"] = ResultValue::integers(iterations, "1 (-1: did not run)");
    g.datasets["evaluations"] = ResultValue::integers(evaluations, "1 (-1: did not run)");
    g.datasets["seconds"] = ResultValue::vector(seconds, "s (median of the timed runs)");
    g.datasets["converged"] = ResultValue::integers(converged, "1");
  }
  const bool has_trajectory = base.contains("trajectory");
  Eigen::VectorXd miss = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(k), kNaN), speed = miss;
  if (has_trajectory) {
    std::vector<std::string> status, miss_cells, speed_cells;
    for (std::size_t r = 0; r < k; ++r) {
      const SolverRuns& run = runs[r];
      const bool ran = run.run && run.run->trajectory;
      status.push_back(ran ? "" : "not run");
      if (ran) {
        miss[static_cast<Eigen::Index>(r)] = run.run->trajectory->figures.miss_mm;
        speed[static_cast<Eigen::Index>(r)] = run.run->trajectory->figures.impact_speed_mps;
      }
      miss_cells.push_back(ran ? format("%.2f", miss[static_cast<Eigen::Index>(r)]) : "");
      speed_cells.push_back(ran ? format("%.3f", speed[static_cast<Eigen::Index>(r)]) : "");
    }
    table.heading("trajectory", status);
    table.row("  miss at the ball", "mm", "", miss_cells);
    table.row("  impact speed", "m/s", "", speed_cells);
  }
  std::cout << format("compare %s: %zu solvers; seconds: %s\n", config_path.c_str(), k,
                      repeat > 1 ? format("median of %d timed runs after a warm-up", repeat).c_str()
                                 : "one timed run after a warm-up");
  std::cout << table.render();
  for (const auto& note : notes) std::cout << wrap(note, kTableWidth, 4);

  if (!output.empty()) {
    ResultGroup root;
    root.attributes["kincal_version"] = ResultValue::text(KINCAL_VERSION);
    root.attributes["schema_version"] = ResultValue::integer(kConfigSchemaVersion);
    root.attributes["config"] = ResultValue::text(base.dump(2));
    stampResultRoot(root);
    std::vector<std::string> solver_plugins, resolved;
    for (const auto& s : solvers) solver_plugins.push_back(s.plugin);
    ResultGroup& provenance = root.groups["provenance"] = configProvenance(base, config_path, output, solver_plugins);
    // What each solver ran: the config with its solver (less the stages it could not do), resolved.
    for (const auto& r : runs) resolved.push_back(r.run ? resolvedConfig(r.run->config, r.run->config.document).dump(2) : "");
    provenance.datasets["configs_resolved"] = ResultValue::stringList(resolved);
    ResultGroup& g = root.groups["compare"];
    g = compare_group;
    std::vector<std::string> plugins;
    for (const auto& s : solvers) plugins.push_back(s.plugin);
    g.attributes["repeat"] = ResultValue::integer(repeat);
    g.datasets["solvers"] = ResultValue::stringList(labels);
    g.datasets["plugins"] = ResultValue::stringList(plugins);
    // The last stage each config has, at the top (as /compare/<stage>/...).
    const char* last_stage = base.contains("calibrate") ? "calibrate" : "identify";
    for (const char* key : {"names", "units", "values", "sigma", "truth", "errors", "final_cost", "converged"}) {
      const auto& src = compare_group.groups[last_stage].datasets;
      if (src.count(key)) g.datasets[key] = src.at(key);
    }
    g.attributes["stage"] = ResultValue::text(last_stage);
    g.datasets["miss_mm"] = ResultValue::vector(miss, "mm");
    g.datasets["impact_speed"] = ResultValue::vector(speed, "m/s");
    for (std::size_t r = 0; r < runs.size(); ++r) {
      if (!runs[r].run) continue;
      root.groups["runs"].groups[format("%02zu_%s", r, solvers[r].plugin.c_str())] = resultTree(*runs[r].run, output);
    }
    writeResultFile(*out, root);
    std::cout << "wrote " << output << "\n";
  }
  return failed ? kExitNotIdentifiable : kExitOk;
}

}  // namespace kincal::cli
