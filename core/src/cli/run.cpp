// kincal run / inspect: one config through the pipeline into HDF5, and a result file read back.
#include <boost/program_options.hpp>
#include <cmath>
#include <algorithm>
#include <filesystem>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "commands.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/output_file.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/status.hpp"
#include "kincal/validate.hpp"
#include "quality_cli.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

json loadRunConfig(const std::string& path, const std::vector<std::string>& sets) {
  json doc = readConfigFile(path);
  for (const auto& s : sets) applyConfigOverride(doc, s);
  return doc;
}

/// `run`: the run completed and its result is written, but its quality status reached `--fail-on`
/// (by default: failed).
constexpr int kExitQuality = 4;

int runCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("config", po::value<std::string>(), "run config (JSON)")(
      "output,o", po::value<std::string>(), "result file (HDF5); default: the config's output")(
      "set", po::value<std::vector<std::string>>(), "override /json/pointer=VALUE (VALUE as JSON, else a string)")(
      "force", "overwrite an existing result file")("quiet,q", "print nothing on success")(
      "fail-on", po::value<std::string>()->default_value("failed"),
      "exit 4 when the run's quality status reaches this level: none, warning, failed (the result is written either way)");
  po::positional_options_description positional;
  positional.add("config", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal run CONFIG [-o OUT.h5] [--set /json/pointer=VALUE]... [--force] [-q] [--fail-on none|warning|failed]",
                     "Runs one config through the pipeline on one session: identify, calibrate, trajectory (each stage optional), and writes the result file (HDF5: to OUT.h5.tmp, renamed on success; an existing file only with --force; a failed run leaves no file). Prints the lengths ± 1σ (with truth and error when known), the miss at the ball, the impact speed, the swing plane and the solve times; -q prints nothing on success. --set changes one key of the config (VALUE as JSON, else a string).",
                     "kincal run configs/demo.json -o results/demo.h5 --set /solver/plugin=nlopt_simplex",
                     "0 done (status ok or warning); 2 bad usage or input (the message names the JSON pointer, file or line); 3 not identifiable or not converged; 4 done and written, but the quality status reached --fail-on (default failed; docs/quality.md)", desc);
    return kExitOk;
  }
  if (!vm.count("config")) throw UsageError{"CONFIG is required"};
  const std::string fail_on = vm["fail-on"].as<std::string>();
  checkFailOn(fail_on);
  const std::string config_path = vm["config"].as<std::string>();
  const json doc =
      loadRunConfig(config_path, vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{});
  std::string output = vm.count("output") ? vm["output"].as<std::string>() : "";
  if (output.empty() && doc.is_object() && doc.contains("output") && doc["output"].is_string())
    output = doc["output"].get<std::string>();
  const bool force = vm.count("force") > 0;
  // The output is checked before the work, not after it (the config has been read, so an output
  // that is the config is refused now; the session and its recording are checked again when the
  // result is moved into place).
  const json* session = doc.is_object() && doc.contains("sensor") && doc["sensor"].is_object() &&
                                doc["sensor"].contains("session") && doc["sensor"]["session"].is_string()
                            ? &doc["sensor"]["session"]
                            : nullptr;
  if (session) noteInput(session->get<std::string>());
  std::optional<OutputFile> out;
  if (!output.empty()) out.emplace(output, force);
  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);  // the config's plugins alone
  registry.scanDefault();
  const RunResult run = runPipeline(doc, config_path, registry);
  if (out) writeResultFile(*out, resultTree(run, output));
  if (!vm.count("quiet")) {
    std::cout << runSummary(run);
    if (!output.empty()) std::cout << "wrote " << output << "\n";
  }
  if (!vm.count("quiet")) printRunQuality(run, std::cout);
  if (!run.converged()) {
    std::cerr << "kincal run: a solve did not converge\n";
    return kExitNotIdentifiable;
  }
  const Quality status = assessRun(run).status;
  Quality limit = Quality::kFailed;
  if (fail_on != "none" && qualityFromString(fail_on, limit) && status >= limit) {
    std::cerr << "kincal run: the run's quality status is " << toString(status)
              << (output.empty() ? "" : " (the result is written)") << "; --fail-on " << fail_on << "\n";
    return kExitQuality;
  }
  return kExitOk;
}

int inspectCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("result", po::value<std::string>(), "result file (HDF5)")("tree", "list every object");
  po::positional_options_description positional;
  positional.add("result", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal inspect RESULT [--tree]",
                     "Prints a readable summary of a result file: its provenance, the input files with their SHA-256, the model, each stage's values ± 1σ (truth and error when known, values on a bound flagged) and the trajectory's figures; --tree lists every attribute and dataset.",
                     "kincal inspect results/demo.h5 --tree",
                     "0 printed; 2 bad usage, or not a readable result file", desc);
    return kExitOk;
  }
  if (!vm.count("result")) throw UsageError{"RESULT is required"};
  const std::string path = vm["result"].as<std::string>();
  const ResultGroup root = readResultFile(path);
  auto attr = [&](const std::string& g, const std::string& name) {
    const ResultValue* v = root.attribute(g, name);
    return v ? v->brief() : std::string("-");
  };
  std::cout << path << ": kincal " << attr("/", "kincal_version") << ", created " << attr("/", "created_utc") << "\n";
  if (root.group("/input")) {
    std::cout << "input: session " << attr("/input", "session") << ", sensor " << attr("/input", "sensor_plugin") << " "
              << attr("/input", "sensor_version") << "\n";
    if (const ResultValue* files = root.dataset("/input/files")) {
      const ResultValue* sha = root.dataset("/input/sha256");
      for (std::size_t i = 0; i < files->strings.size(); ++i) {
        std::cout << "  " << files->strings[i] << "  sha256 " << (sha && i < sha->strings.size() ? sha->strings[i].substr(0, 16) : "?")
                  << "...\n";
      }
    }
    if (const ResultValue* ids = root.dataset("/input/touches/ids")) {
      std::string list;
      for (const auto& s : ids->strings) list += (list.empty() ? "" : " ") + s;
      std::cout << "  touches: " << list << "\n";
    }
  }
  if (root.group("/model")) std::cout << "model: " << attr("/model", "name") << " " << attr("/model", "version") << "\n";
  for (const char* stage : {"identify", "calibrate"}) {
    const std::string g = std::string("/") + stage;
    if (!root.group(g)) continue;
    std::cout << stage << ": solver " << attr(g, "solver") << " " << attr(g, "solver_version") << ", converged "
              << attr(g, "converged") << " (" << attr(g, "termination") << "), " << attr(g, "iterations")
              << " iterations, final cost " << attr(g, "final_cost") << ", condition " << attr(g, "condition") << "\n";
    const ResultValue* names = root.dataset(g + "/names");
    const ResultValue* values = root.dataset(g + "/values");
    const ResultValue* sigma = root.dataset(g + "/sigma");
    const ResultValue* truth = root.dataset(g + "/truth");
    const ResultValue* at_bound = root.dataset(g + "/at_bound");
    const ResultValue* units = root.dataset(g + "/units");
    if (!names || !values || !sigma) continue;
    double worst_z = 0.0;
    int compared = 0;
    for (std::size_t i = 0; i < names->strings.size(); ++i) {
      const std::string unit = units && i < units->strings.size() && units->strings[i] != "1" ? units->strings[i] : "";
      std::string line = format("  %-24s %12.4f ± %-9.4f %-5s", names->strings[i].c_str(), values->numbers[i],
                                sigma->numbers[i], unit.c_str());
      if (truth && std::isfinite(truth->numbers[i])) {
        line += format("   truth %12.4f   error %+.4f", truth->numbers[i], values->numbers[i] - truth->numbers[i]);
        if (sigma->numbers[i] > 0 && std::isfinite(sigma->numbers[i])) {
          worst_z = std::max(worst_z, std::abs(values->numbers[i] - truth->numbers[i]) / sigma->numbers[i]);
          ++compared;
        }
      }
      if (at_bound && i < at_bound->numbers.size() && at_bound->numbers[i] != 0) {
        line += at_bound->numbers[i] < 0 ? "   AT BOUND (lower; σ not valid)" : "   AT BOUND (upper; σ not valid)";
      }
      std::cout << line << "\n";
    }
    if (compared > 0) {
      std::cout << format("  against the truth: largest error %.2f σ: %s\n", worst_z,
                          worst_z <= 3.0 ? "consistent (every error within 3 σ)" : "NOT consistent (an error beyond 3 σ)");
    }
  }
  if (const ResultValue* ids = root.dataset("/validate/touch_ids")) {
    const ResultValue* norm = root.dataset("/validate/residual_norm");
    const ResultValue* sig = root.dataset("/validate/sigma_equivalent");
    std::cout << "validate: " << ids->strings.size() << " held-out touches, predicted with " << attr("/validate", "estimate")
              << "; residual RMS " << attr("/validate", "rms_mm") << " mm, chi2 " << attr("/validate", "chi2") << " for "
              << attr("/validate", "dof") << " degrees of freedom\n";
    for (std::size_t i = 0; norm && sig && i < ids->strings.size() && i < norm->numbers.size() && i < sig->numbers.size(); ++i) {
      std::cout << format("  %-6s residual %8.2f mm   %5.2f σ%s\n", ids->strings[i].c_str(), norm->numbers[i], sig->numbers[i],
                          sig->numbers[i] > kValidateSigma ? "   BEYOND 3 σ" : "");
    }
  }
  if (root.group("/trajectory")) {
    const std::string g = "/trajectory";
    const ResultValue* t = root.dataset(g + "/t");
    std::cout << "trajectory: swing " << attr(g, "swing") << ", " << (t ? t->size() : 0) << " samples, impact at sample "
              << attr(g, "impact_index") << "\n";
    std::cout << "  miss " << attr(g, "miss_mm") << " mm (at impact " << attr(g, "miss_at_impact_mm")
              << " mm), impact speed " << attr(g, "impact_speed_mps") << " m/s ("
              << attr(g, "impact_speed_mph") << " mph), swing plane " << attr(g, "swing_plane_deg") << " deg\n";
    if (root.attribute(g, "truth_miss_mm")) {
      std::cout << "  truth: miss " << attr(g, "truth_miss_mm") << " mm (at impact "
                << attr(g, "truth_miss_at_impact_mm") << " mm), impact speed "
                << attr(g, "truth_impact_speed_mps") << " m/s; path error RMS " << attr(g, "rms_error_mm") << " mm\n";
    }
  }
  printResultQuality(root, std::cout);
  if (vm.count("tree")) {
    std::cout << "objects:\n";
    std::function<void(const ResultGroup&, const std::string&)> walk = [&](const ResultGroup& g, const std::string& p) {
      for (const auto& [name, v] : g.attributes) std::cout << "  " << (p.empty() ? "/" : p) << " @" << name << " = " << v.brief().substr(0, 60) << "\n";
      for (const auto& [name, v] : g.datasets) std::cout << "  " << p << "/" << name << " " << v.brief() << " " << v.units << "\n";
      for (const auto& [name, sub] : g.groups) walk(sub, p + "/" + name);
    };
    walk(root, "");
  }
  return kExitOk;
}

}  // namespace kincal::cli
