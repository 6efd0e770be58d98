// kincal batch (every session of a dataset).
#include <atomic>
#include <boost/program_options.hpp>
#include <cmath>
#include <filesystem>
#include <chrono>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "batch_support.hpp"
#include "commands.hpp"
#include "quality_cli.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/output_file.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/session.hpp"
#include "kincal/status.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();


const char* const kDefaultBatchConfig = R"({
  "model": {"plugin": "dh6"},
  "sensor": {"plugin": "gyro_adc"},
  "solver": {"plugin": "ceres_lm"},
  "identify": {"method": "direct", "touches": ["I1", "I2"], "prior": {"stature_mm": 1750}},
  "calibrate": {},
  "trajectory": {}
})";

/// A row written by an earlier run that --resume may keep: same config and versions, not an
/// error, and its result file still there.
bool completeRow(const fs::path& out_dir, const std::string& id, const BatchProvenance& provenance, BatchRow& row) {
  const fs::path path = rowPath(out_dir, id);
  if (!fs::is_regular_file(path)) return false;
  try {
    const json j = readJsonFile(path);
    if (!BatchProvenance::fromJson(j, path.string()).differenceFrom(provenance).empty()) return false;
    BatchRow r = rowFromJson(j, path.string());
    if (r.session != id || r.status == "error") return false;
    if (!r.result.empty() && !fs::is_regular_file(out_dir / r.result)) return false;
    row = std::move(r);
    return true;
  } catch (const Error&) {
    return false;  // a damaged row: the session runs again
  }
}

}  // namespace

int batchCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("dataset", po::value<std::string>(), "dataset folder or dataset.json")(
      "output,o", po::value<std::string>(), "folder for the results")(
      "jobs,j", po::value<int>()->default_value(1), "sessions at a time")(
      "config", po::value<std::string>(), "run config applied to each session (its /sensor/session is replaced)")(
      "set", po::value<std::vector<std::string>>(), "override /json/pointer=VALUE")(
      "shard", po::value<std::string>(), "only shard I of N (I/N, 0 <= I < N), or slurm (the job array's task)")(
      "resume", "skip the sessions whose result is complete (same config and versions)")(
      "force", "overwrite existing results")(
      "fail-on", po::value<std::string>()->default_value("none")->notifier(checkFailOn), "quality that fails: none|warning|failed");
  po::positional_options_description positional;
  positional.add("dataset", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal batch DATASET -o DIR [-j N] [--config CONFIG] [--set /ptr=VALUE]... [--shard I/N|slurm] [--resume] [--force] [--fail-on none|warning|failed]",
                     "Runs a config on every session of a dataset (a folder with dataset.json, a dataset.json, or a folder of */session.json), N at a time: one NAME.h5 per session, summary.csv and summary.h5. A bad session fails alone; progress goes to stderr. Without --config: dh6, gyro_adc, ceres_lm, identify on I1 and I2 with a 1750 mm stature prior, calibrate, trajectory.",
                     "kincal batch data/samples --config configs/batch.json -o results/batch -j 2",
                     "0 every session ok; 1 a session's quality reached --fail-on (none of the below); 2 bad usage or input, or a session failed; 3 a session did not converge or is not identifiable", desc);
    return kExitOk;
  }
  if (!vm.count("dataset")) throw UsageError{"DATASET is required"};
  if (!vm.count("output")) throw UsageError{"-o DIR is required"};
  const int jobs = vm["jobs"].as<int>();
  if (jobs < 1 || jobs > 256) throw UsageError{format("-j: expected 1..256, got %d", jobs)};
  const bool force = vm.count("force") > 0, resume = vm.count("resume") > 0;
  if (force && resume) throw UsageError{"--force and --resume exclude each other"};
  const bool sharded = vm.count("shard") > 0;
  const Shard shard = sharded ? parseShard(vm["shard"].as<std::string>()) : Shard{};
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
  if (base.is_object()) base.erase("output");
  {
    // Its structure once, before any session runs or anything is written (names the model or a
    // session lacks are each session's to report).
    std::vector<std::string> problems;
    parseRunConfig(base, KnownPlugins{}, problems);
    throwConfigProblems(config_name, problems);
  }
  const fs::path out_dir = vm["output"].as<std::string>();
  const std::string dataset = vm["dataset"].as<std::string>();
  const std::vector<BatchSession> all = datasetSessions(dataset);
  std::vector<BatchSession> sessions;
  for (const auto& s : all) {
    if (shardOf(s.id, shard.count) == shard.index) sessions.push_back(s);
  }
  PluginRegistry main_registry;
  main_registry.scanDefault();
  const BatchProvenance provenance = batchProvenance(base, main_registry);

  // What an earlier run left: refused unless --force (start again) or --resume (go on).
  if (fs::exists(out_dir) && !fs::is_directory(out_dir)) {
    throw IoError(out_dir.string() + ": exists and is not a folder; expected the folder for the results");
  }
  const std::string stem = sharded ? "shards/" + shard.name() : "summary";
  const std::string hint = " (hint: --resume to skip the sessions done, --force to run them again)";
  if (!force && !resume) {
    for (const std::string& name : {stem + ".csv", stem + ".h5", sharded ? stem + ".json" : std::string()}) {
      if (!name.empty() && fs::exists(out_dir / name)) {
        throw IoError((out_dir / name).string() + ": exists already; expected a new file" + hint);
      }
    }
    for (const auto& s : sessions) {
      if (fs::exists(rowPath(out_dir, s.id))) {
        throw IoError(rowPath(out_dir, s.id).string() + ": exists already, from an earlier batch" + hint);
      }
    }
  }
  prepareOutputFolder(out_dir.string());
  if (sharded) {
    json ids = json::array();
    for (const auto& s : all) ids.push_back(s.id);
    json manifest = provenance.toJson();
    manifest.update({{"kind", "kincal batch shard"},
                     {"shard", shard.index},
                     {"shards", shard.count},
                     {"dataset", dataset},
                     {"sessions", ids}});
    const fs::path path = manifestPath(out_dir, shard);
    if (resume && fs::is_regular_file(path)) {
      const json old = readJsonFile(path);
      const std::string diff = BatchProvenance::fromJson(old, path.string()).differenceFrom(provenance);
      if (!diff.empty()) {
        throw InputError(path.string() + ": the shard ran with another config or version (" + diff +
                         "); --resume needs the same (hint: --force to run the shard again)");
      }
      if (old.value("sessions", json::array()) != ids) {
        throw InputError(path.string() + ": the shard ran on another set of sessions; --resume needs the same dataset");
      }
    }
    writeFileAtomically(path, manifest.dump(1) + "\n");
  }

  std::vector<BatchRow> rows(sessions.size());
  std::vector<char> skipped(sessions.size(), 0);
  std::size_t kept = 0;
  if (resume) {
    for (std::size_t i = 0; i < sessions.size(); ++i) {
      if (completeRow(out_dir, sessions[i].id, provenance, rows[i])) {
        skipped[i] = 1;
        ++kept;
      }
    }
  }
  std::mutex mutex;
  std::vector<std::optional<RunQuality>> written(sessions.size());  // each worker sets its sessions'
  std::atomic<std::size_t> next{0};
  std::size_t done = 0;
  const std::size_t to_run = sessions.size() - kept;
  const auto batch_start = std::chrono::steady_clock::now();
  auto worker = [&]() {
    PluginRegistry registry;
    bool scanned = false;
    while (true) {
      const std::size_t i = next++;
      if (i >= sessions.size()) return;
      if (skipped[i]) continue;
      BatchRow& row = rows[i];
      const BatchSession& session = sessions[i];
      row.session = session.id;
      const auto start = std::chrono::steady_clock::now();
      try {
        if (!scanned) {
          registry.scanDefault();
          scanned = true;
        }
        json doc = base;
        doc["sensor"]["session"] = session.file.string();
        const RunResult run = runPipeline(doc, config_name + " (" + row.session + ")", registry);
        const std::string result = session.id + ".h5";
        const fs::path result_path = out_dir / result;
        if (!result_path.parent_path().empty()) fs::create_directories(result_path.parent_path());
        // --resume: a result without a complete row is what a killed run left; it is replaced.
        const ResultGroup tree = resultTree(run, result_path.string());
        writeResultFile(result_path.string(), tree, force || resume);
        written[i] = readStatus(tree);  // what batchQuality would read back from the file
        row.result = result;
        row.status = run.converged() ? "ok" : "not converged";
        const auto lengths = run.finalLengths();
        for (const auto& p : run.model.parameters) {
          row.length_names.push_back(p.name);
          row.lengths.push_back(lengths.at(p.name));
          double err = std::numeric_limits<double>::quiet_NaN();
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
      } catch (const IdentifiabilityError& e) {
        row.status = "not identifiable";
        row.message = e.what();
      } catch (const std::exception& e) {
        row.status = "error";
        row.message = e.what();
      }
      row.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::string row_problem;
      try {
        writeFileAtomically(rowPath(out_dir, session.id), rowToJson(row, provenance).dump(1) + "\n");
      } catch (const std::exception& e) {
        row_problem = e.what();
      }
      std::lock_guard<std::mutex> lock(mutex);
      ++done;
      // Elapsed since the batch started, and what remains at the mean pace so far.
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - batch_start).count();
      std::cerr << format("[%zu/%zu] %s: %s (%.2f s; elapsed %.1f s, about %.1f s left)%s%s\n", done, to_run,
                          row.session.c_str(), row.status.c_str(), row.seconds, elapsed,
                          elapsed / static_cast<double>(done) * static_cast<double>(to_run - done),
                          row.message.empty() ? "" : ": ", row.message.substr(0, row.message.find('\n')).c_str());
      if (!row_problem.empty()) std::cerr << "kincal batch: " << row_problem << "\n";
    }
  };
  std::vector<std::thread> threads;
  const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(jobs), std::max<std::size_t>(1, to_run));
  for (std::size_t t = 0; t < count; ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();

  writeBatchSummary(out_dir, stem, rows, base.dump(2), vm.count("config") ? config_name : std::string());
  std::string what = "batch";
  if (sharded) what += format(" shard %zu/%zu (%zu of the dataset's %zu sessions)", shard.index, shard.count,
                              sessions.size(), all.size());
  if (resume) what += format(", %zu complete already (--resume), %zu run", kept, to_run);
  const int code = reportRows(rows, what, (out_dir / (stem + ".csv")).string());
  // A shard did its work when every one of its sessions has its row; how they went is the merge's
  // to report (and a job array's afterok then starts the merge).
  if (sharded) return kExitOk;
  std::map<std::string, RunQuality> statuses;  // the results written here: not read back
  for (std::size_t i = 0; i < sessions.size(); ++i) {
    if (written[i] && !rows[i].result.empty()) statuses.emplace(rows[i].result, *written[i]);
  }
  const int quality_exit = batchQuality(out_dir, vm["fail-on"].as<std::string>(), std::cout, {}, statuses);  // the status columns
  return code != kExitOk ? code : quality_exit;
}

}  // namespace kincal::cli
