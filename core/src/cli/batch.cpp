// kincal compare (one config, several solvers) and kincal batch (every session of a dataset).
#include <atomic>
#include <boost/program_options.hpp>
#include <cmath>
#include <filesystem>
#include <chrono>
#include <fstream>
#include <functional>
#include <limits>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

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

namespace {

/// The session files of a dataset: a dataset.json (its "sessions"), a folder with one, or a folder
/// of session folders.
std::vector<fs::path> datasetSessions(const fs::path& dataset) {
  fs::path manifest = dataset;
  if (fs::is_directory(dataset)) manifest = dataset / "dataset.json";
  std::vector<fs::path> out;
  if (fs::is_regular_file(manifest)) {
    json doc;
    try {
      doc = json::parse(readFileBytes(manifest.string()));
    } catch (const json::parse_error& e) {
      throw InputError(manifest.string() + ": not valid JSON: " + e.what());
    }
    if (!doc.is_object() || !doc.contains("sessions") || !doc["sessions"].is_array()) {
      throw InputError(manifest.string() + ": /sessions: expected an array of session.json paths");
    }
    for (std::size_t i = 0; i < doc["sessions"].size(); ++i) {
      if (!doc["sessions"][i].is_string()) {
        throw InputError(format("%s: /sessions/%zu: expected a string", manifest.string().c_str(), i));
      }
      out.push_back(manifest.parent_path() / doc["sessions"][i].get<std::string>());
    }
    return out;
  }
  if (!fs::is_directory(dataset)) throw InputError(dataset.string() + ": no such dataset (a folder or a dataset.json)");
  for (const auto& entry : fs::directory_iterator(dataset)) {
    if (entry.is_directory() && fs::exists(entry.path() / "session.json")) out.push_back(entry.path() / "session.json");
  }
  std::sort(out.begin(), out.end());
  if (out.empty()) throw InputError(dataset.string() + ": no sessions (expected dataset.json or */session.json)");
  return out;
}

struct BatchRow {
  std::string session, status = "error", message, result;
  std::vector<double> lengths, errors;
  double miss_mm = kNaN, impact_speed_mps = kNaN, seconds = kNaN;
};

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"') out += '"';
    out += c == '\n' ? ' ' : c;
  }
  return out + "\"";
}

std::string csvNumber(double v) { return std::isfinite(v) ? format("%.10g", v) : ""; }

const char* const kDefaultBatchConfig = R"({
  "model": {"plugin": "dh6"},
  "sensor": {"plugin": "gyro_adc"},
  "solver": {"plugin": "ceres_lm"},
  "identify": {"method": "direct", "touches": ["I1", "I2"], "prior": {"stature_mm": 1750}},
  "calibrate": {},
  "trajectory": {}
})";

}  // namespace

int batchCommand(const Args& args) {
  po::options_description desc("kincal batch");
  desc.add_options()("dataset", po::value<std::string>(), "dataset folder or dataset.json")(
      "output,o", po::value<std::string>(), "folder for the results")(
      "jobs,j", po::value<int>()->default_value(1), "sessions at a time")(
      "config", po::value<std::string>(), "run config applied to each session (its /sensor/session is replaced)")(
      "set", po::value<std::vector<std::string>>(), "override /json/pointer=VALUE")(
      "force", "overwrite existing results");
  po::positional_options_description positional;
  positional.add("dataset", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    std::cout << "usage: kincal batch DATASET -o DIR [-j N] [--config CONFIG] [--set /ptr=VALUE]... [--force]\n\n" << desc;
    return kExitOk;
  }
  if (!vm.count("dataset")) throw UsageError{"DATASET is required"};
  if (!vm.count("output")) throw UsageError{"-o DIR is required"};
  const int jobs = vm["jobs"].as<int>();
  if (jobs < 1 || jobs > 256) throw UsageError{format("-j: expected 1..256, got %d", jobs)};
  const std::vector<std::string> sets = vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{};
  json base;
  std::string config_name = "(default batch config)";
  if (vm.count("config")) {
    config_name = vm["config"].as<std::string>();
    base = loadRunConfig(config_name, sets);
  } else {
    base = json::parse(kDefaultBatchConfig);
    for (const auto& s : sets) applyConfigOverride(base, s);
  }
  base.erase("output");
  const fs::path out_dir = vm["output"].as<std::string>();
  const bool force = vm.count("force") > 0;
  const std::vector<fs::path> sessions = datasetSessions(vm["dataset"].as<std::string>());
  fs::create_directories(out_dir);
  for (const char* name : {"summary.csv", "summary.h5"}) {
    if (fs::exists(out_dir / name) && !force) {
      throw IoError((out_dir / name).string() + ": exists already; expected a new file (hint: --force to overwrite)");
    }
  }
  std::vector<BatchRow> rows(sessions.size());
  std::vector<std::string> length_names;
  std::mutex mutex;
  std::atomic<std::size_t> next{0};
  std::size_t done = 0;
  auto worker = [&]() {
    PluginRegistry registry;
    bool scanned = false;
    while (true) {
      const std::size_t i = next++;
      if (i >= sessions.size()) return;
      BatchRow& row = rows[i];
      const fs::path& session = sessions[i];
      row.session = session.parent_path().filename().string();
      const auto start = std::chrono::steady_clock::now();
      try {
        if (!scanned) {
          registry.scanDefault();
          scanned = true;
        }
        json doc = base;
        doc["sensor"]["session"] = session.string();
        const RunResult run = runPipeline(doc, config_name + " (" + row.session + ")", registry);
        const fs::path result = out_dir / (row.session + ".h5");
        writeResultFile(result.string(), resultTree(run), force);
        row.result = result.filename().string();
        row.status = run.converged() ? "ok" : "not converged";
        const auto lengths = run.finalLengths();
        std::vector<std::string> names;
        for (const auto& p : run.model.parameters) {
          names.push_back(p.name);
          row.lengths.push_back(lengths.at(p.name));
          double err = kNaN;
          if (run.recording.truth) {
            const auto it = run.recording.truth->lengths_mm.find(p.name);
            if (it != run.recording.truth->lengths_mm.end()) err = lengths.at(p.name) - it->second;
          }
          row.errors.push_back(err);
        }
        if (run.trajectory) {
          row.miss_mm = run.trajectory->figures.miss_mm;
          row.impact_speed_mps = run.trajectory->figures.impact_speed_mps;
        }
        std::lock_guard<std::mutex> lock(mutex);
        if (length_names.empty()) length_names = names;
      } catch (const IdentifiabilityError& e) {
        row.status = "not identifiable";
        row.message = e.what();
      } catch (const std::exception& e) {
        row.status = "error";
        row.message = e.what();
      }
      row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::lock_guard<std::mutex> lock(mutex);
      ++done;
      std::cerr << format("[%zu/%zu] %s: %s (%.2f s)%s%s\n", done, sessions.size(), row.session.c_str(),
                          row.status.c_str(), row.seconds, row.message.empty() ? "" : ": ",
                          row.message.substr(0, row.message.find('\n')).c_str());
    }
  };
  std::vector<std::thread> threads;
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(jobs), sessions.size());
  for (std::size_t t = 0; t < count; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();

  // summary.csv and summary.h5
  const std::size_t p = length_names.size();
  for (auto& row : rows) {
    row.lengths.resize(p, kNaN);
    row.errors.resize(p, kNaN);
  }
  {
    std::string csv = "session,status,result";
    for (const auto& n : length_names) csv += "," + n + "_mm";
    for (const auto& n : length_names) csv += ",error_" + n + "_mm";
    csv += ",miss_mm,impact_speed_mps,seconds,message\n";
    for (const auto& row : rows) {
      csv += csvField(row.session) + "," + csvField(row.status) + "," + csvField(row.result);
      for (const double v : row.lengths) csv.append(",").append(csvNumber(v));
      for (const double v : row.errors) csv.append(",").append(csvNumber(v));
      csv += "," + csvNumber(row.miss_mm) + "," + csvNumber(row.impact_speed_mps) + "," + csvNumber(row.seconds) + "," +
             csvField(row.message) + "\n";
    }
    const fs::path path = out_dir / "summary.csv";
    std::ofstream out(path.string() + ".tmp", std::ios::binary | std::ios::trunc);
    out << csv;
    out.close();
    if (!out) throw IoError(path.string() + ": cannot write");
    fs::rename(path.string() + ".tmp", path);
  }
  {
    const auto n = static_cast<Eigen::Index>(rows.size());
    Eigen::MatrixXd lengths(n, static_cast<Eigen::Index>(p)), errors(n, static_cast<Eigen::Index>(p));
    Eigen::VectorXd miss(n), speed(n), seconds(n);
    std::vector<std::string> names, status, messages, results;
    for (Eigen::Index i = 0; i < n; ++i) {
      const BatchRow& row = rows[static_cast<std::size_t>(i)];
      names.push_back(row.session);
      status.push_back(row.status);
      messages.push_back(row.message);
      results.push_back(row.result);
      for (std::size_t c = 0; c < p; ++c) {
        lengths(i, static_cast<Eigen::Index>(c)) = row.lengths[c];
        errors(i, static_cast<Eigen::Index>(c)) = row.errors[c];
      }
      miss[i] = row.miss_mm;
      speed[i] = row.impact_speed_mps;
      seconds[i] = row.seconds;
    }
    ResultGroup root;
    root.attributes["kincal_version"] = ResultValue::text(KINCAL_VERSION);
    root.attributes["config"] = ResultValue::text(base.dump(2));
    ResultGroup& g = root.groups["summary"];
    g.datasets["sessions"] = ResultValue::stringList(names);
    g.datasets["status"] = ResultValue::stringList(status);
    g.datasets["messages"] = ResultValue::stringList(messages);
    g.datasets["results"] = ResultValue::stringList(results);
    g.datasets["length_names"] = ResultValue::stringList(length_names);
    g.datasets["lengths"] = ResultValue::matrix(lengths, "mm");
    g.datasets["length_errors"] = ResultValue::matrix(errors, "mm");
    g.datasets["miss_mm"] = ResultValue::vector(miss, "mm");
    g.datasets["impact_speed"] = ResultValue::vector(speed, "m/s");
    g.datasets["seconds"] = ResultValue::vector(seconds, "s");
    writeResultFile((out_dir / "summary.h5").string(), root, true);
  }
  std::size_t failed = 0, unconverged = 0;
  for (const auto& row : rows) {
    if (row.status == "error") ++failed;
    if (row.status == "not converged" || row.status == "not identifiable") ++unconverged;
  }
  std::cout << format("batch: %zu sessions, %zu ok, %zu failed, %zu not converged or not identifiable; wrote %s\n",
                      rows.size(), rows.size() - failed - unconverged, failed, unconverged,
                      (out_dir / "summary.csv").string().c_str());
  for (const auto& row : rows) {
    if (row.status != "ok") std::cout << "  " << row.session << ": " << row.status << ": " << row.message << "\n";
  }
  if (failed > 0) return kExitBadInput;
  if (unconverged > 0) return kExitNotIdentifiable;
  return kExitOk;
}

}  // namespace kincal::cli
