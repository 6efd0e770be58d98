// kincal compare: one config, several solvers side by side.
#include <boost/program_options.hpp>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/session.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

json loadRunConfig(const std::string& path, const std::vector<std::string>& sets);

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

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

/// The last estimate of a run (calibrated, else identified).
const Estimate* lastEstimate(const RunResult& run) {
  return run.calibrated ? &*run.calibrated : run.identified ? &*run.identified : nullptr;
}

}  // namespace

int compareCommand(const Args& args) {
  po::options_description desc("kincal compare");
  desc.add_options()("config", po::value<std::string>(), "run config (JSON)")(
      "solvers", po::value<std::string>(), "comma-separated solvers, each NAME or NAME@{json options}")(
      "output,o", po::value<std::string>(), "also write the comparison (HDF5)")(
      "set", po::value<std::vector<std::string>>(), "override /json/pointer=VALUE")("force", "overwrite the output");
  po::positional_options_description positional;
  positional.add("config", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    std::cout << "usage: kincal compare CONFIG --solvers a,b,name@{json},... [-o OUT.h5] [--force]\n\n" << desc;
    return kExitOk;
  }
  if (!vm.count("config")) throw UsageError{"CONFIG is required"};
  if (!vm.count("solvers")) throw UsageError{"--solvers is required"};
  const std::string config_path = vm["config"].as<std::string>();
  json base = loadRunConfig(config_path, vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{});
  const std::vector<SolverSpec> solvers = parseSolvers(vm["solvers"].as<std::string>());
  const std::string output = vm.count("output") ? vm["output"].as<std::string>() : "";
  if (!output.empty() && fs::exists(output) && !vm.count("force")) {
    throw IoError(output + ": exists already; expected a new file (hint: --force to overwrite)");
  }
  PluginRegistry registry;
  registry.scanDefault();
  std::vector<RunResult> runs;
  for (const auto& s : solvers) {
    json doc = base;
    doc["solver"] = {{"plugin", s.plugin}, {"options", s.options}};
    runs.push_back(runPipeline(doc, config_path + " (solver " + s.label + ")", registry));
  }
  const Estimate* first = lastEstimate(runs.front());
  if (!first) throw ConfigError(config_path + ": /: compare needs identify or calibrate");
  const std::vector<std::string>& names = first->names;
  const auto k = static_cast<Eigen::Index>(runs.size());
  const auto n = static_cast<Eigen::Index>(names.size());
  Eigen::MatrixXd values(k, n), sigma(k, n), errors = Eigen::MatrixXd::Constant(k, n, kNaN);
  Eigen::VectorXd cost(k), seconds(k), miss = Eigen::VectorXd::Constant(k, kNaN), speed = Eigen::VectorXd::Constant(k, kNaN);
  std::vector<long long> iterations, evaluations, converged;
  Eigen::VectorXd truth = estimateTruth(*first, runs.front().recording.truth, runs.front().model);
  for (Eigen::Index r = 0; r < k; ++r) {
    const RunResult& run = runs[static_cast<std::size_t>(r)];
    const Estimate* e = lastEstimate(run);
    for (Eigen::Index c = 0; c < n; ++c) {
      const int i = e->indexOf(names[static_cast<std::size_t>(c)]);
      values(r, c) = i >= 0 ? e->values[i] : kNaN;
      sigma(r, c) = i >= 0 ? e->sigma[i] : kNaN;
      if (truth.size() == n) errors(r, c) = values(r, c) - truth[c];
    }
    cost[r] = e->report.final_cost;
    // Staged + calibrate: the sum of every solve's counters.
    long long it = 0, ev = 0;
    double sec = 0;
    for (const Estimate* s : {run.identified ? &*run.identified : nullptr, run.calibrated ? &*run.calibrated : nullptr}) {
      if (!s) continue;
      it += std::max(0, s->report.iterations);
      ev += std::max(0, s->report.evaluations);
      sec += std::max(0.0, s->report.seconds);
    }
    iterations.push_back(it);
    evaluations.push_back(ev);
    seconds[r] = sec;
    converged.push_back(run.converged() ? 1 : 0);
    if (run.trajectory) {
      miss[r] = run.trajectory->figures.miss_mm;
      speed[r] = run.trajectory->figures.impact_speed_mps;
    }
  }
  // The table: one column per solver.
  std::size_t width = 12;
  for (const auto& s : solvers) width = std::max(width, s.label.size() + 2);
  auto row = [&](const std::string& label, const std::function<std::string(Eigen::Index)>& cell) {
    std::string line = format("%-28s", label.c_str());
    for (Eigen::Index r = 0; r < k; ++r) {
      std::string c = cell(r);
      line += std::string(width > c.size() ? width - c.size() : 1, ' ') + c;
    }
    std::cout << line << "\n";
  };
  std::cout << format("compare %s: %s, %ld solvers\n", config_path.c_str(), first->stage.c_str(), static_cast<long>(k));
  row("", [&](Eigen::Index r) { return solvers[static_cast<std::size_t>(r)].label; });
  for (Eigen::Index c = 0; c < n; ++c) {
    std::string label = names[static_cast<std::size_t>(c)];
    if (truth.size() == n && std::isfinite(truth[c])) label += format(" (%.2f)", truth[c]);
    row(label, [&](Eigen::Index r) { return format("%.4f", values(r, c)); });
  }
  if (truth.size() == n) {
    for (Eigen::Index c = 0; c < n; ++c) {
      if (!std::isfinite(truth[c])) continue;
      row("  error " + names[static_cast<std::size_t>(c)], [&](Eigen::Index r) { return format("%+.4f", errors(r, c)); });
    }
  }
  row("final cost", [&](Eigen::Index r) { return format("%.6g", cost[r]); });
  row("iterations", [&](Eigen::Index r) { return std::to_string(iterations[static_cast<std::size_t>(r)]); });
  row("evaluations", [&](Eigen::Index r) { return std::to_string(evaluations[static_cast<std::size_t>(r)]); });
  row("seconds", [&](Eigen::Index r) { return format("%.4f", seconds[r]); });
  row("converged", [&](Eigen::Index r) { return std::string(converged[static_cast<std::size_t>(r)] ? "yes" : "NO"); });
  if (runs.front().trajectory) {
    row("miss (mm)", [&](Eigen::Index r) { return format("%.2f", miss[r]); });
    row("impact speed (m/s)", [&](Eigen::Index r) { return format("%.3f", speed[r]); });
  }
  if (!output.empty()) {
    ResultGroup root;
    root.attributes["kincal_version"] = ResultValue::text(KINCAL_VERSION);
    root.attributes["schema_version"] = ResultValue::integer(kConfigSchemaVersion);
    root.attributes["config"] = ResultValue::text(base.dump(2));
    ResultGroup& g = root.groups["compare"];
    std::vector<std::string> labels, plugins;
    for (const auto& s : solvers) {
      labels.push_back(s.label);
      plugins.push_back(s.plugin);
    }
    g.attributes["stage"] = ResultValue::text(first->stage);
    g.datasets["solvers"] = ResultValue::stringList(labels);
    g.datasets["plugins"] = ResultValue::stringList(plugins);
    g.datasets["names"] = ResultValue::stringList(names);
    g.datasets["values"] = ResultValue::matrix(values, "mm (per name; offsets rad)");
    g.datasets["sigma"] = ResultValue::matrix(sigma, "mm (per name; offsets rad)");
    if (truth.size() == n) {
      g.datasets["truth"] = ResultValue::vector(truth, "mm (per name; offsets rad)");
      g.datasets["errors"] = ResultValue::matrix(errors, "mm (per name; offsets rad)");
    }
    g.datasets["final_cost"] = ResultValue::vector(cost, "1");
    g.datasets["iterations"] = ResultValue::integers(iterations, "1");
    g.datasets["evaluations"] = ResultValue::integers(evaluations, "1");
    g.datasets["seconds"] = ResultValue::vector(seconds, "s");
    g.datasets["converged"] = ResultValue::integers(converged, "1");
    g.datasets["miss_mm"] = ResultValue::vector(miss, "mm");
    g.datasets["impact_speed"] = ResultValue::vector(speed, "m/s");
    for (std::size_t r = 0; r < runs.size(); ++r) {
      root.groups["runs"].groups[format("%02zu_%s", r, solvers[r].plugin.c_str())] = resultTree(runs[r]);
    }
    const fs::path parent = fs::path(output).parent_path();
    if (!parent.empty()) fs::create_directories(parent);
    writeResultFile(output, root, vm.count("force") > 0);
    std::cout << "wrote " << output << "\n";
  }
  for (const auto c : converged) {
    if (!c) return kExitNotIdentifiable;
  }
  return kExitOk;
}

}  // namespace kincal::cli
