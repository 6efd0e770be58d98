// kincal merge: the shards of a batch (kincal batch --shard I/N) into the batch's summary.csv and
// summary.h5, after checking that every session of the dataset is there exactly once and that
// every shard ran the same config, kincal and plugins.
#include <algorithm>
#include <boost/program_options.hpp>
#include <filesystem>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>

#include "batch_support.hpp"
#include "quality_cli.hpp"
#include "commands.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

struct ShardManifest {
  fs::path dir, file;
  std::size_t index = 0, count = 0;
  std::vector<std::string> sessions;
  std::string dataset;
  BatchProvenance provenance;
};

ShardManifest readManifest(const fs::path& dir, const fs::path& file) {
  const json j = readJsonFile(file);
  const std::string where = file.string();
  if (!j.is_object() || j.value("kind", std::string()) != "kincal batch shard") {
    throw InputError(where + ": /kind: expected \"kincal batch shard\" (a manifest kincal batch --shard writes)");
  }
  ShardManifest m;
  m.dir = dir;
  m.file = file;
  for (const char* key : {"shard", "shards"}) {
    if (!j.contains(key) || !j[key].is_number_unsigned()) throw InputError(where + ": /" + key + ": expected a whole number");
  }
  m.index = j["shard"].get<std::size_t>();
  m.count = j["shards"].get<std::size_t>();
  if (m.count < 1 || m.index >= m.count) throw InputError(where + ": /shard: expected 0 <= shard < shards");
  if (!j.contains("sessions") || !j["sessions"].is_array()) throw InputError(where + ": /sessions: expected an array");
  for (const auto& s : j["sessions"]) {
    if (!s.is_string()) throw InputError(where + ": /sessions: expected strings");
    m.sessions.push_back(s.get<std::string>());
  }
  m.dataset = j.value("dataset", std::string());
  m.provenance = BatchProvenance::fromJson(j, where);
  return m;
}

std::string listed(const std::vector<std::string>& items, std::size_t max = 20) {
  std::string out;
  for (std::size_t i = 0; i < items.size() && i < max; ++i) out += (i ? ", " : "") + items[i];
  if (items.size() > max) out += format(", ... (%zu more)", items.size() - max);
  return out;
}

}  // namespace

int mergeCommand(const Args& args) {
  po::options_description desc("kincal merge");
  desc.add_options()("dir", po::value<std::vector<std::string>>(), "the -o folder(s) of the shards")(
      "output,o", po::value<std::string>(), "where summary.csv and summary.h5 go (default: the first DIR)")(
      "list-missing", "print the sessions to rerun, missing or failed (one per line), and stop")(
      "force", "overwrite an existing summary");
  po::positional_options_description positional;
  positional.add("dir", -1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal merge DIR [DIR...] [-o OUT] [--list-missing] [--force]",
                     "Joins the shards of a batch (kincal batch --shard I/N, each with -o DIR or one DIR per "
                     "shard) into summary.csv and summary.h5, with the quality columns a one-process batch adds. "
                     "It checks first that every session of the dataset is there exactly once and that all shards "
                     "ran one config with the same kincal and plugin versions; otherwise it names what is missing "
                     "or differs. --list-missing prints the sessions to rerun (missing or failed), one per line.",
                     "kincal merge results/batch",
                     "0 every session ok; 2 bad usage or input, a session missing, or a session failed; 3 a session "
                     "did not converge or is not identifiable",
                     desc);
    return kExitOk;
  }
  if (!vm.count("dir")) throw UsageError{"DIR is required (the -o folder of kincal batch --shard)"};
  std::vector<fs::path> dirs;
  for (const auto& d : vm["dir"].as<std::vector<std::string>>()) dirs.emplace_back(d);
  const bool list_missing = vm.count("list-missing") > 0, force = vm.count("force") > 0;

  // The manifests of every shard that started.
  const std::regex manifest_name(R"(([0-9]+)-of-([0-9]+)\.json)");
  std::vector<ShardManifest> manifests;
  for (const auto& dir : dirs) {
    if (!fs::is_directory(dir)) throw InputError(dir.string() + ": not a folder; expected the -o folder of kincal batch --shard");
    std::vector<fs::path> files;
    if (fs::is_directory(dir / "shards")) {
      for (const auto& e : fs::directory_iterator(dir / "shards")) {
        if (e.is_regular_file() && std::regex_match(e.path().filename().string(), manifest_name)) files.push_back(e.path());
      }
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) manifests.push_back(readManifest(dir, f));
  }
  if (manifests.empty()) {
    throw InputError(dirs.front().string() + ": no shard manifests (shards/I-of-N.json); expected the -o folder of kincal "
                     "batch --shard I/N");
  }
  const ShardManifest& ref = manifests.front();
  std::map<std::size_t, const ShardManifest*> by_index;
  for (const auto& m : manifests) {
    if (m.count != ref.count) {
      throw InputError(format("%s: shard %zu of %zu, but %s is a shard of %zu: the shards are of different batches",
                              m.file.string().c_str(), m.index, m.count, ref.file.string().c_str(), ref.count));
    }
    const std::string diff = m.provenance.differenceFrom(ref.provenance);
    if (!diff.empty()) throw InputError(m.file.string() + " and " + ref.file.string() + ": " + diff);
    if (m.sessions != ref.sessions) {
      throw InputError(m.file.string() + " and " + ref.file.string() + ": the shards ran on different datasets");
    }
    const auto [it, fresh] = by_index.emplace(m.index, &m);
    if (!fresh) {
      throw InputError(format("%s and %s: shard %zu of %zu twice", it->second->file.string().c_str(),
                              m.file.string().c_str(), m.index, m.count));
    }
  }

  // Every session of the dataset exactly once, with the same provenance.
  std::vector<BatchRow> rows;
  std::vector<std::string> missing, missing_shown, to_rerun;
  std::size_t failed = 0;
  std::map<std::size_t, std::size_t> missing_per_shard;
  for (const auto& id : ref.sessions) {
    const std::size_t shard = shardOf(id, ref.count);
    std::optional<fs::path> found, found_dir;
    for (const auto& dir : dirs) {
      const fs::path path = rowPath(dir, id);
      if (!fs::is_regular_file(path)) continue;
      if (found) {
        throw InputError(found->string() + " and " + path.string() + ": session " + id +
                         " is there twice; merge expects every session exactly once");
      }
      found = path;
      found_dir = dir;
    }
    std::string why;
    BatchRow row;
    if (!found) {
      why = by_index.count(shard) ? "no row" : "its shard never started";
    } else {
      const json j = readJsonFile(*found);
      const std::string diff = BatchProvenance::fromJson(j, found->string()).differenceFrom(ref.provenance);
      if (!diff.empty()) throw InputError(found->string() + " and " + ref.file.string() + ": " + diff);
      row = rowFromJson(j, found->string());
      if (row.session != id) throw InputError(found->string() + ": /session: \"" + row.session + "\", expected \"" + id + "\"");
      if (!row.result.empty() && !fs::is_regular_file(*found_dir / row.result)) {
        why = "its result " + (*found_dir / row.result).string() + " is missing";
      }
    }
    if (!why.empty()) {
      missing.push_back(id);
      missing_shown.push_back(format("%s (shard %zu/%zu: %s)", id.c_str(), shard, ref.count, why.c_str()));
      ++missing_per_shard[shard];
      to_rerun.push_back(id);
      continue;
    }
    if (row.status == "error") {
      to_rerun.push_back(id);
      ++failed;
    }
    rows.push_back(std::move(row));
  }
  if (list_missing) {
    for (const auto& id : to_rerun) std::cout << id << "\n";
    std::cerr << format("kincal merge: %zu of %zu sessions to rerun: %zu missing, %zu failed\n", to_rerun.size(),
                        ref.sessions.size(), missing.size(), failed);
    return kExitOk;
  }
  if (!missing.empty()) {
    std::string rerun;
    for (const auto& [shard, n] : missing_per_shard) {
      rerun += format("\n  kincal batch %s -o %s --shard %zu/%zu --resume (%zu sessions)", ref.dataset.c_str(),
                      dirs.front().string().c_str(), shard, ref.count, n);
    }
    throw InputError(format("%s: %zu of %zu sessions missing: %s\nrerun them with the same config:", dirs.front().string().c_str(),
                            missing.size(), ref.sessions.size(), listed(missing_shown).c_str()) + rerun);
  }
  const fs::path out = vm.count("output") ? fs::path(vm["output"].as<std::string>()) : dirs.front();
  for (const char* name : {"summary.csv", "summary.h5"}) {
    if (fs::exists(out / name) && !force) {
      throw IoError((out / name).string() + ": exists already; expected a new file (hint: --force to overwrite)");
    }
  }
  fs::create_directories(out);
  writeBatchSummary(out, "summary", rows, ref.provenance.config_text);
  const int code = reportRows(rows, format("merge of %zu shards", ref.count), (out / "summary.csv").string());
  // The quality columns, as a one-process batch adds them (from the results the rows name).
  const int quality = batchQuality(out, "none", std::cout, dirs);
  return code != kExitOk ? code : quality;
}

}  // namespace kincal::cli
