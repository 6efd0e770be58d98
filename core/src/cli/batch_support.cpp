// What kincal batch, merge and slurm-script share (batch_support.hpp).
#include "batch_support.hpp"
#include "kincal/input_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <limits>
#include <map>

#include "commands.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/provenance.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The batch's own files and folders in DIR: a session's result may not be one of them.
bool reservedId(const std::string& id) {
  return id == "summary" || id.rfind("rows/", 0) == 0 || id == "rows" ||
         id.rfind("shards/", 0) == 0 || id == "shards";
}

/// The id of a session folder: relative to the dataset's folder when inside it, else its name.
std::string sessionId(const fs::path& session_file, const fs::path& root) {
  fs::path folder = session_file.parent_path().lexically_normal();
  if (!folder.has_filename()) folder = folder.parent_path();  // "a/s01/." is "a/s01"
  const fs::path base = root.empty() ? fs::path(".") : root.lexically_normal();
  const fs::path rel = folder.lexically_relative(base);
  const std::string text = rel.generic_string();
  if (!rel.empty() && text != "." && text.rfind("..", 0) != 0) return text;
  const std::string name = fs::absolute(folder).lexically_normal().filename().string();
  return name.empty() ? "session" : name;
}

json numberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

double numberOf(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || j[key].is_null()) return kNaN;
  if (!j[key].is_number()) throw InputError(where + ": /" + key + ": expected a number or null");
  return j[key].get<double>();
}

std::string textOf(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_string()) throw InputError(where + ": /" + key + ": expected a string");
  return j[key].get<std::string>();
}

std::size_t parseCount(const std::string& text, const std::string& what) {
  if (text.empty() || text.size() > 9 || text.find_first_not_of("0123456789") != std::string::npos) {
    throw UsageError{format("--shard: %s \"%s\": expected a whole number", what.c_str(), text.c_str())};
  }
  return static_cast<std::size_t>(std::stoul(text));
}

}  // namespace

std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"') out += '"';
    out += c == '\n' ? ' ' : c;
  }
  return out + "\"";
}

std::string csvNumber(double v, int digits) { return std::isfinite(v) ? format("%.*g", digits, v) : ""; }

std::vector<BatchSession> datasetSessions(const fs::path& dataset) {
  fs::path manifest = dataset;
  if (fs::is_directory(dataset)) manifest = dataset / "dataset.json";
  std::vector<BatchSession> out;
  std::vector<std::string> origin;  // where each session came from, for the messages
  if (fs::is_regular_file(manifest)) {
    json doc = readJsonFile(manifest);
    if (!doc.is_object() || !doc.contains("sessions") || !doc["sessions"].is_array()) {
      throw InputError(manifest.string() + ": /sessions: expected an array of session.json paths");
    }
    for (std::size_t i = 0; i < doc["sessions"].size(); ++i) {
      if (!doc["sessions"][i].is_string()) {
        throw InputError(format("%s: /sessions/%zu: expected a string", manifest.string().c_str(), i));
      }
      const fs::path file = manifest.parent_path() / doc["sessions"][i].get<std::string>();
      out.push_back({sessionId(file, manifest.parent_path()), file});
      origin.push_back(format("%s: /sessions/%zu (%s)", manifest.string().c_str(), i, file.string().c_str()));
    }
  } else {
    if (!fs::is_directory(dataset)) {
      throw InputError(dataset.string() + ": no such dataset (a folder or a dataset.json)");
    }
    // Every folder below the dataset that holds a session.json (not below a session's own folder).
    std::error_code ec;
    fs::recursive_directory_iterator it(dataset, fs::directory_options::skip_permission_denied, ec), end;
    if (ec) throw IoError(dataset.string() + ": cannot read the folder: " + ec.message());
    for (; it != end; it.increment(ec)) {
      if (ec) throw IoError(dataset.string() + ": cannot read the folder: " + ec.message());
      if (it.depth() > 16) {
        it.disable_recursion_pending();
        continue;
      }
      if (!it->is_directory()) continue;
      if (fs::is_regular_file(it->path() / "session.json")) {
        const fs::path file = it->path() / "session.json";
        out.push_back({sessionId(file, dataset), file});
        it.disable_recursion_pending();
      }
    }
    std::sort(out.begin(), out.end(), [](const BatchSession& a, const BatchSession& b) { return a.id < b.id; });
    for (const auto& s : out) origin.push_back(s.file.string());
    if (out.empty()) throw InputError(dataset.string() + ": no sessions (expected dataset.json or */session.json)");
  }
  std::map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const std::string& id = out[i].id;
    if (reservedId(id)) {
      throw InputError(origin[i] + ": the session's id \"" + id + "\" would name its result " + id +
                       ".h5 among the batch's own files (summary.csv, summary.h5, rows/, shards/); rename "
                       "the session's folder");
    }
    const auto [where, fresh] = seen.emplace(id, i);
    if (!fresh) {
      throw InputError(origin[where->second] + " and " + origin[i] + ": both are session \"" + id +
                       "\" and would write the same result " + id + ".h5; give the sessions distinct folders");
    }
  }
  return out;
}

std::string Shard::name() const { return format("%zu-of-%zu", index, count); }

Shard parseShard(const std::string& text) {
  Shard s;
  if (text == "slurm") {
    auto env = [](const char* name) -> std::string {
      const char* v = std::getenv(name);
      return v ? std::string(v) : std::string();
    };
    const std::string id = env("SLURM_ARRAY_TASK_ID");
    if (id.empty()) {
      throw UsageError{"--shard slurm: SLURM_ARRAY_TASK_ID is not set (not a task of a Slurm job array: submit "
                       "with sbatch --array=0-N, or give --shard I/N)"};
    }
    const std::size_t task = parseCount(id, "SLURM_ARRAY_TASK_ID");
    const std::string min = env("SLURM_ARRAY_TASK_MIN"), max = env("SLURM_ARRAY_TASK_MAX"),
                      count = env("SLURM_ARRAY_TASK_COUNT");
    const std::size_t lo = min.empty() ? 0 : parseCount(min, "SLURM_ARRAY_TASK_MIN");
    if (!count.empty()) {
      s.count = parseCount(count, "SLURM_ARRAY_TASK_COUNT");
    } else if (!max.empty()) {
      s.count = parseCount(max, "SLURM_ARRAY_TASK_MAX") + 1 - lo;
    } else {
      throw UsageError{"--shard slurm: neither SLURM_ARRAY_TASK_COUNT nor SLURM_ARRAY_TASK_MAX is set"};
    }
    if (task < lo || task - lo >= s.count || s.count == 0) {
      throw UsageError{format("--shard slurm: task %zu is outside the array (min %zu, %zu tasks)", task, lo, s.count)};
    }
    s.index = task - lo;
    return s;
  }
  const std::size_t slash = text.find('/');
  if (slash == std::string::npos) throw UsageError{"--shard \"" + text + "\": expected I/N (0 <= I < N) or slurm"};
  s.index = parseCount(text.substr(0, slash), "I");
  s.count = parseCount(text.substr(slash + 1), "N");
  if (s.count < 1 || s.index >= s.count) {
    throw UsageError{"--shard \"" + text + "\": expected I/N with 0 <= I < N and N >= 1"};
  }
  return s;
}

std::size_t shardOf(const std::string& id, std::size_t count) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const unsigned char c : id) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return static_cast<std::size_t>(h % count);
}

json BatchProvenance::toJson() const {
  return {{"config", config_text},
          {"config_sha256", config_sha256},
          {"kincal_version", kincal_version},
          {"plugins", plugins}};
}

std::string BatchProvenance::differenceFrom(const BatchProvenance& other) const {
  if (config_sha256 != other.config_sha256) {
    return "config sha256 " + config_sha256.substr(0, 12) + " vs " + other.config_sha256.substr(0, 12) +
           " (the shards ran different configs)";
  }
  if (kincal_version != other.kincal_version) {
    return "kincal " + kincal_version + " vs " + other.kincal_version;
  }
  if (plugins != other.plugins) return "plugins " + plugins.dump() + " vs " + other.plugins.dump();
  return "";
}

BatchProvenance BatchProvenance::fromJson(const json& j, const std::string& where) {
  BatchProvenance p;
  if (j.contains("config")) p.config_text = textOf(j, "config", where);
  p.config_sha256 = textOf(j, "config_sha256", where);
  p.kincal_version = textOf(j, "kincal_version", where);
  if (!j.contains("plugins") || !j["plugins"].is_object()) throw InputError(where + ": /plugins: expected an object");
  p.plugins = j["plugins"];
  return p;
}

BatchProvenance batchProvenance(const json& config, PluginRegistry& registry) {
  BatchProvenance p;
  p.config_text = config.dump(2);
  p.config_sha256 = sha256Hex(p.config_text);
  p.kincal_version = KINCAL_VERSION;
  for (const auto kind : {PluginKind::kModel, PluginKind::kSensor, PluginKind::kSolver}) {
    const char* key = toString(kind);
    if (!config.contains(key) || !config[key].is_object() || !config[key].contains("plugin") ||
        !config[key]["plugin"].is_string()) {
      continue;
    }
    const std::string name = config[key]["plugin"].get<std::string>();
    const PluginRecord& r = registry.find(kind, name);
    p.plugins[key] = r.name + " " + r.version;
  }
  return p;
}

BatchRow::BatchRow() : miss_mm(kNaN), impact_speed_mps(kNaN), seconds(kNaN) {}

json rowToJson(const BatchRow& row, const BatchProvenance& provenance) {
  json lengths = json::array(), errors = json::array();
  for (const double v : row.lengths) lengths.push_back(numberOrNull(v));
  for (const double v : row.errors) errors.push_back(numberOrNull(v));
  json j = provenance.toJson();
  j.erase("config");  // the manifest and the summaries keep the config's text; a row its sha256
  j.update({{"session", row.session},
            {"status", row.status},
            {"message", row.message},
            {"result", row.result},
            {"length_names", row.length_names},
            {"lengths_mm", lengths},
            {"errors_mm", errors},
            {"miss_mm", numberOrNull(row.miss_mm)},
            {"impact_speed_mps", numberOrNull(row.impact_speed_mps)},
            {"seconds", numberOrNull(row.seconds)}});
  return j;
}

BatchRow rowFromJson(const json& j, const std::string& where) {
  if (!j.is_object()) throw InputError(where + ": expected a JSON object (a batch row)");
  BatchRow row;
  row.session = textOf(j, "session", where);
  row.status = textOf(j, "status", where);
  row.message = textOf(j, "message", where);
  row.result = textOf(j, "result", where);
  for (const char* key : {"length_names", "lengths_mm", "errors_mm"}) {
    if (!j.contains(key) || !j[key].is_array()) throw InputError(where + ": /" + key + ": expected an array");
  }
  for (const auto& n : j["length_names"]) {
    if (!n.is_string()) throw InputError(where + ": /length_names: expected strings");
    row.length_names.push_back(n.get<std::string>());
  }
  for (const auto& v : j["lengths_mm"]) row.lengths.push_back(v.is_number() ? v.get<double>() : kNaN);
  for (const auto& v : j["errors_mm"]) row.errors.push_back(v.is_number() ? v.get<double>() : kNaN);
  if (row.lengths.size() != row.length_names.size() || row.errors.size() != row.length_names.size()) {
    throw InputError(where + ": /lengths_mm, /errors_mm: expected one value per length name");
  }
  row.miss_mm = numberOf(j, "miss_mm", where);
  row.impact_speed_mps = numberOf(j, "impact_speed_mps", where);
  row.seconds = numberOf(j, "seconds", where);
  return row;
}

fs::path rowPath(const fs::path& dir, const std::string& id) { return dir / "rows" / (id + ".json"); }

fs::path manifestPath(const fs::path& dir, const Shard& shard) {
  return dir / "shards" / (shard.name() + ".json");
}

json readJsonFile(const fs::path& path) {
  const std::string bytes = readFileBytes(path.string());
  try {
    return parseJsonText(bytes, path.string());
  } catch (const json::parse_error& e) {
    throw InputError(path.string() + ": not valid JSON: " + e.what());
  }
}

void writeFileAtomically(const fs::path& path, const std::string& bytes) {
  static std::atomic<unsigned> counter{0};
  const fs::path parent = path.parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  int fd = -1;
  std::string tmp;
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    tmp = format("%s.tmp.%ld.%u", path.string().c_str(), static_cast<long>(getpid()), counter++);
    fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd < 0 && errno != EEXIST) break;
  }
  if (fd < 0) throw IoError(tmp + ": cannot create: " + std::strerror(errno));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw IoError(path.string() + ": cannot write: " + why);
    }
    done += static_cast<std::size_t>(n);
  }
  if (::close(fd) != 0 || std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw IoError(path.string() + ": cannot write: " + why);
  }
}

void writeBatchSummary(const fs::path& dir, const std::string& stem, std::vector<BatchRow> rows,
                       const std::string& config_text, const std::string& config_file) {
  std::vector<std::string> length_names;
  for (const auto& row : rows) {
    if (!row.length_names.empty()) {
      length_names = row.length_names;
      break;
    }
  }
  const std::size_t p = length_names.size();
  for (auto& row : rows) {
    if (!row.length_names.empty() && row.length_names != length_names) {
      throw InputError("session " + row.session + ": its lengths are not the other sessions' (the config's model differs)");
    }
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
      csv += "," + csvNumber(row.miss_mm) + "," + csvNumber(row.impact_speed_mps) + "," + csvNumber(row.seconds) +
             "," + csvField(row.message) + "\n";
    }
    writeFileAtomically(dir / (stem + ".csv"), csv);
  }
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
  root.attributes["config"] = ResultValue::text(config_text);
  stampResultRoot(root);
  const std::string h5 = (dir / (stem + ".h5")).string();
  root.groups["provenance"] = configProvenance(json::parse(config_text, nullptr, false), config_file, h5);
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
  writeResultFile(h5, root, true);
}

int reportRows(const std::vector<BatchRow>& rows, const std::string& what, const std::string& wrote) {
  std::size_t failed = 0, unconverged = 0;
  for (const auto& row : rows) {
    if (row.status == "error") ++failed;
    if (row.status == "not converged" || row.status == "not identifiable") ++unconverged;
  }
  std::cout << format("%s: %zu sessions, %zu ok, %zu failed, %zu not converged or not identifiable; wrote %s\n",
                      what.c_str(), rows.size(), rows.size() - failed - unconverged, failed, unconverged,
                      wrote.c_str());
  for (const auto& row : rows) {
    if (row.status != "ok") std::cout << "  " << row.session << ": " << row.status << ": " << row.message << "\n";
  }
  if (failed > 0) return kExitBadInput;
  if (unconverged > 0) return kExitNotIdentifiable;
  return kExitOk;
}

}  // namespace kincal::cli
