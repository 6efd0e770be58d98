// The sensor subcommands: `kincal simulate CONFIG -o DIR` and `kincal read-sensor FILE`.
#include <atomic>
#include <boost/program_options.hpp>
#include <chrono>
#include <cstdio>
#include <exception>
#include <mutex>
#include <thread>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/lvm.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/output_file.hpp"
#include "kincal/registry.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/session.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

/// Whether `path` holds exactly `bytes` (read to compare, not as an input of the run).
bool holds(const fs::path& path, const std::string& bytes) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::string have((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return !in.bad() && have == bytes;
}

const char* const kSimulateUsage =
    "kincal simulate CONFIG -o DIR [-j N] [--force] [--only ID]... [--plugin-dir DIR]...";

/// One subject to simulate: its merged description, its model, where it sits in the config.
struct SimulationJob {
  json subject;
  ModelDescription model;
  std::string where;
};

/// Simulates every job, `jobs` at a time (one plugin registry and simulator per thread), with a
/// progress line on stderr per subject done. The sessions keep the jobs' order, so the bytes do
/// not depend on `jobs`; the first failing subject (in config order) is rethrown.
std::vector<SimulatedSession> simulateAll(const std::vector<SimulationJob>& work, int jobs,
                                          const std::string& plugin_name,
                                          const std::vector<std::string>& plugin_dirs) {
  std::vector<SimulatedSession> out(work.size());
  std::vector<std::exception_ptr> errors(work.size());
  std::atomic<std::size_t> next{0};
  std::mutex mutex;
  std::size_t done = 0;
  const auto start = std::chrono::steady_clock::now();
  auto worker = [&]() {
    std::shared_ptr<SensorPlugin> simulator;
    PluginRegistry registry;
    while (true) {
      const std::size_t i = next++;
      if (i >= work.size()) return;
      const auto t0 = std::chrono::steady_clock::now();
      std::string status = "ok";
      try {
        if (!simulator) {
          registry.scanDefault();
          for (const auto& d : plugin_dirs) registry.scan(d, true);
          simulator = registry.createAs<SensorPlugin>(PluginKind::kSensor, plugin_name);
        }
        out[i] = simulator->simulate(work[i].model, work[i].subject, work[i].where);
      } catch (...) {
        errors[i] = std::current_exception();
        status = "error";
      }
      const auto now = std::chrono::steady_clock::now();
      std::lock_guard<std::mutex> lock(mutex);
      ++done;
      const double elapsed = std::chrono::duration<double>(now - start).count();
      std::cerr << format("[%zu/%zu] %s: %s (%.2f s; elapsed %.1f s, about %.1f s left)\n", done, work.size(),
                          work[i].subject.value("id", std::string("?")).c_str(), status.c_str(),
                          std::chrono::duration<double>(now - t0).count(), elapsed,
                          elapsed / static_cast<double>(done) * static_cast<double>(work.size() - done));
    }
  };
  std::vector<std::thread> threads;
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(jobs), work.size());
  for (std::size_t t = 0; t < count; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  for (const auto& e : errors) {
    if (e) std::rethrow_exception(e);
  }
  return out;
}

}  // namespace

int simulateCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("config", po::value<std::string>(), "simulate config (JSON)")(
      "output,o", po::value<std::string>(), "dataset folder to write (one sub-folder per session)")(
      "jobs,j", po::value<int>()->default_value(1), "subjects at a time (the bytes do not depend on it)")(
      "force", "overwrite sessions that exist already")(
      "only", po::value<std::vector<std::string>>(), "simulate only this subject id (repeatable)")(
      "plugin-dir", po::value<std::vector<std::string>>(), "also scan this plugin folder (repeatable)");
  po::positional_options_description positional;
  positional.add("config", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, kSimulateUsage,
                     "Writes one session folder per virtual subject of a simulate config (session.json, the recording as raw ADC counts or joint angles, and truth.json with the subject's true lengths, offsets and sensor errors), and a dataset.json listing them. The same config and seed give the same bytes; the shipped data/samples/ is made this way.",
                     "kincal simulate configs/simulate_demo.json -o data/samples/ --force",
                     "0 written; 2 bad usage or input (a bad config writes nothing; an existing session needs --force)", desc);
    return kExitOk;
  }
  if (!vm.count("config")) throw UsageError{"CONFIG is required"};
  if (!vm.count("output")) throw UsageError{"-o DIR is required"};
  const int jobs = vm["jobs"].as<int>();
  if (jobs < 1 || jobs > 256) throw UsageError{format("-j: expected 1..256, got %d", jobs)};
  const std::string config_path = vm["config"].as<std::string>();
  const fs::path out_dir = vm["output"].as<std::string>();

  json config;
  try {
    config = readJsonFile(config_path, "a simulate config");
  } catch (const json::parse_error& e) {
    throw ConfigError(config_path + ": not valid JSON: " + e.what());
  }
  const std::string where = config_path + ": ";
  if (!config.is_object()) throw ConfigError(where + "/: expected an object");
  for (const auto& item : config.items()) {
    if (item.key() != "sensor" && item.key() != "defaults" && item.key() != "subjects" && item.key() != "plugin_dirs" &&
        item.key() != "notes") {
      throw ConfigError(where + "/" + item.key() + ": unknown key; known: sensor, defaults, subjects, plugin_dirs, notes");
    }
  }
  std::string plugin_name = "virtual_subject";
  if (config.contains("sensor")) {
    const json& s = config["sensor"];
    if (!s.is_object() || !s.contains("plugin") || !s["plugin"].is_string()) {
      throw ConfigError(where + "/sensor/plugin: expected the simulator's plugin name, e.g. \"virtual_subject\"");
    }
    for (const auto& item : s.items()) {
      if (item.key() != "plugin") throw ConfigError(where + "/sensor/" + item.key() + ": unknown key; known: plugin");
    }
    plugin_name = s["plugin"].get<std::string>();
  }
  const json defaults = config.contains("defaults") ? config["defaults"] : json::object();
  if (!defaults.is_object()) throw ConfigError(where + "/defaults: expected an object");
  if (!config.contains("subjects") || !config["subjects"].is_array() || config["subjects"].empty()) {
    throw ConfigError(where + "/subjects: expected a non-empty array of subjects");
  }

  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);  // the simulator and the subjects' models
  registry.scanDefault();
  std::vector<std::string> plugin_dirs;
  if (vm.count("plugin-dir")) plugin_dirs = vm["plugin-dir"].as<std::vector<std::string>>();
  if (config.contains("plugin_dirs")) {
    const json& dirs = config["plugin_dirs"];
    if (!dirs.is_array()) throw ConfigError(where + "/plugin_dirs: expected an array of folders");
    for (std::size_t k = 0; k < dirs.size(); ++k) {
      if (!dirs[k].is_string()) throw ConfigError(where + format("/plugin_dirs/%zu: expected a folder name", k));
      plugin_dirs.push_back(dirs[k].get<std::string>());
    }
  }
  for (const auto& d : plugin_dirs) registry.scan(d, true);
  auto simulator = registry.createAs<SensorPlugin>(PluginKind::kSensor, plugin_name);
  if (!simulator->canSimulate()) {
    throw ConfigError(where + "/sensor/plugin: \"" + plugin_name + "\" cannot simulate (hint: use \"virtual_subject\")");
  }
  std::vector<std::string> only;
  if (vm.count("only")) only = vm["only"].as<std::vector<std::string>>();

  // Simulate everything first, so a bad subject writes nothing.
  std::vector<SimulationJob> work;
  std::vector<std::string> ids;
  for (std::size_t k = 0; k < config["subjects"].size(); ++k) {
    const std::string pointer = format("/subjects/%zu", k);
    json subject = defaults;
    if (!config["subjects"][k].is_object()) throw ConfigError(where + pointer + ": expected an object");
    subject.merge_patch(config["subjects"][k]);
    const std::string id = subject.value("id", std::string());
    for (const auto& other : ids) {
      if (other == id) throw ConfigError(where + pointer + "/id: duplicate subject id \"" + id + "\"");
    }
    ids.push_back(id);
    if (!only.empty() && std::find(only.begin(), only.end(), id) == only.end()) continue;
    if (!subject.contains("model") || !subject["model"].is_string()) {
      throw ConfigError(where + pointer + "/model: expected a model plugin name (here or in /defaults), e.g. \"dh6\"");
    }
    auto model_plugin = registry.createModel(subject["model"].get<std::string>());
    work.push_back({subject, model_plugin->describe(json::object(), where + pointer + "/model"), where + pointer});
  }
  if (work.empty()) throw UsageError{"--only matched no subject id of the config"};
  const std::vector<SimulatedSession> sessions = simulateAll(work, jobs, plugin_name, plugin_dirs);

  // An existing session is overwritten only when asked, or when it holds exactly these bytes
  // (then rerunning the same config is a no-op, as the same seed gives the same bytes).
  for (const auto& s : sessions) {
    const fs::path dir = out_dir / s.name;
    if (!fs::exists(dir / "session.json") || vm.count("force")) continue;
    for (const auto& f : s.files) {
      const fs::path path = dir / f.name;
      if (!holds(path, f.bytes)) {
        throw IoError((dir / "session.json").string() + ": exists already with other content (" + f.name +
                      " differs; hint: --force overwrites it)");
      }
    }
  }
  // Every target is checked before anything is written (a folder, FIFO or input in the way
  // refuses the whole simulation).
  std::vector<std::vector<std::unique_ptr<OutputFile>>> outputs;
  for (const auto& s : sessions) {
    outputs.emplace_back();
    for (const auto& f : s.files) outputs.back().push_back(std::make_unique<OutputFile>((out_dir / s.name / f.name).string(), true));
  }
  std::unique_ptr<OutputFile> manifest_output;
  if (only.empty()) manifest_output = std::make_unique<OutputFile>((out_dir / "dataset.json").string(), true);
  prepareOutputFolder(out_dir.string());
  json manifest = {{"schema_version", kSessionSchemaVersion}, {"generated_by", "kincal simulate"},
                   {"config", fs::path(config_path).filename().string()}, {"sessions", json::array()}};
  for (std::size_t k = 0; k < sessions.size(); ++k) {
    const SimulatedSession& s = sessions[k];
    const fs::path dir = out_dir / s.name;
    prepareOutputFolder(dir.string());
    std::size_t bytes = 0;
    for (std::size_t j = 0; j < s.files.size(); ++j) {
      outputs[k][j]->write(s.files[j].bytes.data(), s.files[j].bytes.size());
      outputs[k][j]->commit();
      bytes += s.files[j].bytes.size();
    }
    manifest["sessions"].push_back(s.name + "/session.json");
    std::cout << format("%s: profile %s, %s samples over %.2f s, %s touches, impact %.1f m/s, %zu files, %.1f kB -> %s\n",
                        s.name.c_str(), s.summary.value("profile", std::string("?")).c_str(),
                        s.summary.contains("samples") ? s.summary["samples"].dump().c_str() : "?",
                        s.summary.value("duration_s", 0.0), s.summary.contains("touches") ? s.summary["touches"].dump().c_str() : "?",
                        s.summary.value("impact_speed_mps", 0.0), s.files.size(), static_cast<double>(bytes) / 1000.0,
                        dir.string().c_str());
  }
  if (manifest_output) {
    const std::string text = manifest.dump(2) + "\n";
    manifest_output->write(text.data(), text.size());
    manifest_output->commit();
  }
  return kExitOk;
}

int readSensorCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("file", po::value<std::string>(), "a .lvm or .csv sensor file")(
      "json", "print one JSON object: format, segments, decimal separator, X columns, channels")(
      "csv", "print the data table as CSV (%.17g, '.' decimal separator, Comment column left out)")(
      "decimal-separator", po::value<std::string>(), "for .lvm files without a Decimal_Separator line: . or ,")(
      "allow-non-finite", "accept nan / inf cells");
  po::positional_options_description positional;
  positional.add("file", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal read-sensor FILE [--json | --csv] [--decimal-separator . | ,] [--allow-non-finite]",
                     "Shows what kincal reads from a LabVIEW .lvm or a CSV sensor file: the format, segments, decimal separator, X columns and, per channel, its name, unit, number of samples and sampling step; --json the same as one object, --csv the data table itself (%.17g, '.' decimals, empty cells empty).",
                     "kincal read-sensor data/samples/s01/recording.lvm --json",
                     "0 read; 2 bad usage, or a file kincal refuses (the message names file:line)", desc);
    return kExitOk;
  }
  if (!vm.count("file")) throw UsageError{"FILE is required"};
  if (vm.count("json") && vm.count("csv")) throw UsageError{"--json and --csv exclude each other"};
  const std::string path = vm["file"].as<std::string>();
  LvmOptions options;
  options.allow_non_finite = vm.count("allow-non-finite") > 0;
  if (vm.count("decimal-separator")) {
    const std::string sep = vm["decimal-separator"].as<std::string>();
    if (sep != "." && sep != ",") throw UsageError{"--decimal-separator: expected . or ,, got \"" + sep + "\""};
    options.default_decimal_separator = sep[0];
  }
  std::string ext = fs::path(path).extension().string();
  for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  const LvmTable table = ext == ".csv" ? readCsv(path, options) : readLvm(path, options);
  if (vm.count("json")) {
    std::cout << lvmToJson(table);
  } else if (vm.count("csv")) {
    std::cout << lvmToCsv(table);
  } else {
    std::cout << format("%s: %s, %zu segment(s), %zu rows, decimal separator '%c', X_Columns %s\n", path.c_str(),
                        table.format.c_str(), table.segments, table.rows, table.decimal_separator, table.x_columns.c_str());
    for (const auto& c : table.channels) {
      std::cout << format("  %-24s unit %-10s samples %zu  delta_x %g\n", c.name.c_str(), c.unit.empty() ? "-" : c.unit.c_str(),
                          c.samples, c.delta_x);
    }
  }
  return kExitOk;
}

}  // namespace kincal::cli
