#include "kincal/provenance.hpp"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "kincal/config.hpp"
#include "kincal/lvm.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/registry.hpp"
#include "kincal/resolved_config.hpp"
#include "kincal/sha256.hpp"
#include "kincal_git.h"

namespace fs = std::filesystem;

namespace kincal {

namespace {

std::string fileSha256(const fs::path& path) {
  static std::mutex mutex;
  static std::map<std::string, std::string> cache;
  std::lock_guard<std::mutex> lock(mutex);
  const auto it = cache.find(path.string());
  if (it != cache.end()) return it->second;
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return cache[path.string()] = sha256Hex(bytes.str());
}

/// The file-header fields of a LabVIEW recording (`Date`, `Time`, `Operator`, `Description`,
/// `Project`) as the reader keeps them (LvmTable::header); empty for other files or when the file
/// cannot be read now. The reader parses the text up to the first data row (the header alone is
/// not a table), else the whole file.
std::map<std::string, std::string> labviewHeader(const std::string& path) {
  std::map<std::string, std::string> out;
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".lvm") return out;
  LvmTable table;
  try {
    std::ifstream in(path, std::ios::binary);
    std::string text, line;
    bool columns = false, done = false;
    while (!done && text.size() < (1u << 20) && std::getline(in, line)) {
      text += line + "\n";
      if (columns) done = true;  // the first data row after the column row
      if (line.rfind("X_Value", 0) == 0) columns = true;
    }
    table = done ? parseLvm(text, path) : readLvm(path);
  } catch (const std::exception&) {
    try {
      table = readLvm(path);
    } catch (const std::exception&) {
      return out;
    }
  }
  for (const char* tag : {"Date", "Time", "Operator", "Description", "Project"}) {
    const auto it = table.header.find(tag);
    if (it != table.header.end()) out[tag] = it->second;
  }
  return out;
}

/// The plugins of `used` (kind, name) as the default plugin folders and `plugin_dirs` hold them:
/// `plugin_kinds`, `plugins` ("name version"), `plugin_files`, `plugin_sha256` and, when
/// `result_file` is given, `plugin_files_relative`. A name found nowhere is left out.
void addPlugins(const std::vector<std::pair<PluginKind, std::string>>& used, const std::vector<std::string>& plugin_dirs,
                const std::string& result_file, ResultGroup& p) {
  std::error_code ec;
  std::vector<std::string> kinds, names, files, digests;
  PluginRegistry registry;
  try {
    registry.scanDefault();
    for (const auto& d : plugin_dirs) registry.scan(d, false);
  } catch (const std::exception&) {
    // What could be scanned is listed.
  }
  for (const auto& [kind, name] : used) {
    if (name.empty()) continue;
    for (const auto& r : registry.plugins()) {
      if (r.kind != kind || r.name != name) continue;
      kinds.push_back(kind == PluginKind::kModel ? "model" : kind == PluginKind::kSensor ? "sensor" : "solver");
      names.push_back(name + " " + r.version);
      files.push_back(fs::absolute(r.file, ec).string());
      digests.push_back(fileSha256(r.file));
    }
  }
  p.datasets["plugin_kinds"] = ResultValue::stringList(kinds);
  p.datasets["plugins"] = ResultValue::stringList(names);
  p.datasets["plugin_files"] = ResultValue::stringList(files);
  p.datasets["plugin_sha256"] = ResultValue::stringList(digests);
  if (!result_file.empty()) {
    std::vector<std::string> relative;
    for (const auto& f : files) relative.push_back(relativeTo(f, result_file));
    p.datasets["plugin_files_relative"] = ResultValue::stringList(relative);
  }
}

/// Units of one estimated value by its name (lengths by the model).
std::string unitsOf(const std::string& name, const ModelDescription& model) {
  if (model.parameterIndex(name) >= 0) return "mm";
  if (name.rfind("scale_", 0) == 0 || name.rfind("gyro_scale_", 0) == 0) return "1";
  if (name.rfind("gyro_bias_", 0) == 0) return "rad/s";
  return "rad";
}

}  // namespace

std::string commandLine() {
  std::ifstream in("/proc/self/cmdline", std::ios::binary);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::string out, arg;
  auto flush = [&]() {
    const bool quote = arg.empty() || arg.find_first_of(" \t\"'\\$") != std::string::npos;
    std::string q;
    if (quote) {  // built by characters: GCC 12's -Wrestrict misreads the assignment of a literal here
      q.push_back('\'');
      for (char c : arg) {
        if (c == '\'') {
          q.append("'\\''");
        } else {
          q.push_back(c);
        }
      }
      q.push_back('\'');
    } else {
      q = arg;
    }
    out += (out.empty() ? "" : " ") + q;
    arg.clear();
  };
  for (char c : all) {
    if (c == '\0') {
      flush();
    } else {
      arg += c;
    }
  }
  if (!arg.empty()) flush();
  return out;
}

std::string libraryVersions() { return KINCAL_LIBRARY_VERSIONS; }

ResultGroup processProvenance() {
  ResultGroup p;
  p.attributes["command_line"] = ResultValue::text(commandLine());
  char host[256] = {0};
  gethostname(host, sizeof host - 1);
  p.attributes["host"] = ResultValue::text(host);
  p.attributes["git_commit"] = ResultValue::text(KINCAL_GIT_COMMIT);
  p.attributes["git_dirty"] = ResultValue::integer(KINCAL_GIT_DIRTY);
  p.attributes["library_versions"] = ResultValue::text(libraryVersions());
  std::error_code ec;
  p.attributes["working_directory"] = ResultValue::text(fs::current_path(ec).string());
  return p;
}

ResultGroup configProvenance(const nlohmann::json& config, const std::string& config_file,
                             const std::string& result_file, const std::vector<std::string>& solvers) {
  ResultGroup p = processProvenance();
  std::error_code ec;
  std::vector<std::string> dirs;
  if (config.is_object() && config.contains("plugin_dirs") && config["plugin_dirs"].is_array()) {
    for (const auto& d : config["plugin_dirs"]) {
      if (d.is_string()) dirs.push_back(d.get<std::string>());
    }
  }
  PluginRegistry registry;
  try {
    registry.scanDefault();
    for (const auto& d : dirs) registry.scan(d, false);
  } catch (const std::exception&) {
    // The names are then checked against what could be scanned.
  }
  // The config as `kincal config --defaults` resolves it.
  std::vector<std::string> problems;
  try {
    const KnownPlugins known{registry.names(PluginKind::kModel), registry.names(PluginKind::kSolver),
                             registry.names(PluginKind::kSensor)};
    const RunConfig c = parseRunConfig(config, known, problems);
    if (problems.empty()) p.attributes["config_resolved"] = ResultValue::text(resolvedConfig(c, config).dump(2));
  } catch (const std::exception& e) {
    problems.push_back(e.what());
  }
  if (!problems.empty()) {
    std::string joined;
    for (const auto& line : problems) joined += (joined.empty() ? "" : "\n") + line;
    p.attributes["config_resolved_problems"] = ResultValue::text(joined);
  }
  if (!config_file.empty() && fs::is_regular_file(config_file, ec)) {
    p.attributes["config_file"] = ResultValue::text(fs::absolute(config_file, ec).lexically_normal().string());
    if (!result_file.empty()) p.attributes["config_file_relative"] = ResultValue::text(relativeTo(config_file, result_file));
  }
  if (!result_file.empty()) {
    p.attributes["result_file"] = ResultValue::text(fs::absolute(result_file, ec).lexically_normal().string());
  }
  // The plugins the config names, then the other solvers, each once.
  std::vector<std::pair<PluginKind, std::string>> used;
  auto use = [&](PluginKind kind, const std::string& name) {
    if (!name.empty() && std::find(used.begin(), used.end(), std::make_pair(kind, name)) == used.end()) {
      used.emplace_back(kind, name);
    }
  };
  for (const auto& [kind, key] : std::vector<std::pair<PluginKind, const char*>>{
           {PluginKind::kModel, "model"}, {PluginKind::kSensor, "sensor"}, {PluginKind::kSolver, "solver"}}) {
    if (config.is_object() && config.contains(key) && config[key].is_object() && config[key].contains("plugin") &&
        config[key]["plugin"].is_string()) {
      use(kind, config[key]["plugin"].get<std::string>());
    }
  }
  for (const auto& s : solvers) use(PluginKind::kSolver, s);
  addPlugins(used, dirs, result_file, p);
  return p;
}

void stampResultRoot(ResultGroup& root) {
  auto& a = root.attributes;
  if (!a.count("kincal_version")) a["kincal_version"] = ResultValue::text(KINCAL_VERSION);
  if (!a.count("schema_version")) a["schema_version"] = ResultValue::integer(kConfigSchemaVersion);
  if (!a.count("created_utc")) {
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    gmtime_r(&now, &tm);
    char buffer[32];
    std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &tm);
    a["created_utc"] = ResultValue::text(buffer);
  }
}

std::string relativeTo(const std::string& path, const std::string& result_file) {
  std::error_code ec;
  const fs::path file = fs::absolute(path, ec).lexically_normal();
  const fs::path folder = fs::absolute(result_file, ec).lexically_normal().parent_path();
  const fs::path rel = file.lexically_relative(folder);
  return rel.empty() ? file.string() : rel.string();
}

void addProvenance(const RunResult& run, ResultGroup& root, const std::string& result_file) {
  ResultGroup& p = root.groups["provenance"] = processProvenance();
  std::error_code ec;
  // The config as the run resolved it: every key of each stage, defaults filled in (the document
  // `kincal config --defaults` prints; a config `kincal run` takes, to the same result).
  p.attributes["config_resolved"] = ResultValue::text(resolvedConfig(run.config, run.config.document).dump(2));
  if (!run.config_where.empty() && fs::is_regular_file(run.config_where, ec)) {
    p.attributes["config_file"] = ResultValue::text(fs::absolute(run.config_where, ec).lexically_normal().string());
    if (!result_file.empty()) p.attributes["config_file_relative"] = ResultValue::text(relativeTo(run.config_where, result_file));
  }
  if (!result_file.empty()) {
    p.attributes["result_file"] = ResultValue::text(fs::absolute(result_file, ec).lexically_normal().string());
  }
  // Each recording's LabVIEW file-header fields, one row per file the sensor read ("" where the
  // file has no such field: session.json, truth.json, CSV).
  {
    ResultGroup& r = p.groups["recordings"];
    std::vector<std::string> files;
    std::map<std::string, std::vector<std::string>> fields;
    const char* tags[] = {"Date", "Time", "Operator", "Description", "Project"};
    for (const auto& f : run.recording.files) {
      files.push_back(f.path);
      const std::map<std::string, std::string> header = labviewHeader(f.path);
      for (const char* tag : tags) {
        const auto it = header.find(tag);
        fields[tag].push_back(it == header.end() ? "" : it->second);
      }
    }
    r.datasets["files"] = ResultValue::stringList(files);
    for (const char* tag : tags) {
      std::string key = tag;
      for (char& c : key) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      r.datasets[key] = ResultValue::stringList(fields[tag]);
    }
    r.attributes["source"] = ResultValue::text("the LabVIEW file header (Date, Time, Operator, Description, Project) as written");
  }
  // The plugins the run used, their files and digests.
  addPlugins({{PluginKind::kModel, run.config.model.plugin},
              {PluginKind::kSensor, run.config.sensor.plugin},
              {PluginKind::kSolver, run.config.solver.plugin}},
             run.config.plugin_dirs, result_file, p);
  // Input files: absolute as well as as given.
  if (auto it = root.groups.find("input"); it != root.groups.end()) {
    std::vector<std::string> absolute;
    for (const auto& f : run.recording.files) absolute.push_back(fs::absolute(f.path, ec).lexically_normal().string());
    it->second.datasets["files_absolute"] = ResultValue::stringList(absolute);
    if (!result_file.empty()) {
      std::vector<std::string> relative;
      for (const auto& f : run.recording.files) relative.push_back(relativeTo(f.path, result_file));
      it->second.datasets["files_relative"] = ResultValue::stringList(relative);
    }
  }
  // The frame and the units of attributes that are quantities.
  root.attributes["frame"] = ResultValue::text("base frame: the foot/floor frame, z up, +y forward (towards the ball); lengths mm");
  {
    nlohmann::ordered_json u;
    u["/trajectory"] = {{"ball", "mm"}, {"impact_position", "mm"}, {"miss_mm", "mm"}, {"miss_at_impact_mm", "mm"},
                        {"impact_speed_mps", "m/s"}, {"impact_speed_mph", "mph"}, {"peak_speed_mps", "m/s"},
                        {"swing_plane_deg", "deg"}, {"rms_error_mm", "mm"}, {"max_error_mm", "mm"},
                        {"impact_speed_error_mps", "m/s"}, {"miss_error_mm", "mm"}, {"swing_plane_error_deg", "deg"},
                        {"impact_index", "sample, from 0"}, {"top_index", "sample, from 0"}};
    u["/input"] = {{"ball", "mm"}};
    for (const char* g : {"/identify", "/calibrate"}) {
      u[g] = {{"seconds", "s"}, {"initial_cost", "1"}, {"final_cost", "1"}, {"chi2", "1"}, {"condition", "1"},
              {"o1", "1"}, {"o3", "1"}, {"sigma2", "1"}};
    }
    u["/validate"] = {{"chi2", "1"}, {"dof", "1"}, {"rms_mm", "mm"}, {"warn_sigma", "1 (σ)"}};
    u["/trajectory/impact_error"] = {{"miss_sigma_mm", "mm"}, {"position_sigma_mm", "mm"}, {"speed_sigma_mps", "m/s"},
                                     {"path_direction", "1"}, {"across_mahalanobis2", "1"}};
    u["/trajectory/saturation_repair"] = {{"return_sigma_rad", "rad"}, {"return_window_s", "s"}, {"chi2", "1"},
                                          {"chi2_dof", "1"}};
    u["/"] = {{"seconds", "s"}};
    root.attributes["attribute_units"] = ResultValue::text(u.dump());
  }
  // Per-element units of the estimates and column labels of matrices.
  for (const char* stage : {"identify", "calibrate"}) {
    const std::optional<Estimate>& e = std::string(stage) == "identify" ? run.identified : run.calibrated;
    auto it = root.groups.find(stage);
    if (!e || it == root.groups.end()) continue;
    std::vector<std::string> units;
    for (const auto& n : e->names) units.push_back(unitsOf(n, run.model));
    it->second.datasets["units"] = ResultValue::stringList(units);
    it->second.datasets["residuals_columns"] = ResultValue::stringList({"x", "y", "z"});
  }
  if (auto it = root.groups.find("trajectory"); it != root.groups.end()) {
    ResultGroup& t = it->second;
    t.attributes["frame"] = root.attributes["frame"];
    t.datasets["club_head_columns"] = ResultValue::stringList({"x", "y", "z"});
    t.datasets["q_columns"] = ResultValue::stringList(run.recording.joint_names);
    // Which samples of the swing were saturated, for the report's shading.
    for (const auto& sw : run.recording.swings) {
      if (sw.id != run.trajectory->swing || sw.saturated.empty()) continue;
      std::vector<long long> sat(sw.saturated.begin(), sw.saturated.end());
      t.datasets["saturated"] = ResultValue::integers(sat, "1");
    }
  }
  if (auto it = root.groups.find("input"); it != root.groups.end()) {
    auto touches = it->second.groups.find("touches");
    if (touches != it->second.groups.end()) {
      touches->second.datasets["targets_columns"] = ResultValue::stringList({"x", "y", "z"});
      touches->second.datasets["q_columns"] = ResultValue::stringList(run.recording.joint_names);
      Eigen::VectorXd start(static_cast<Eigen::Index>(run.recording.touches.size())), end = start;
      for (std::size_t i = 0; i < run.recording.touches.size(); ++i) {
        start[static_cast<Eigen::Index>(i)] = run.recording.touches[i].t_start_s;
        end[static_cast<Eigen::Index>(i)] = run.recording.touches[i].t_end_s;
      }
      touches->second.datasets["t_start"] = ResultValue::vector(start, "s");
      touches->second.datasets["t_end"] = ResultValue::vector(end, "s");
    }
  }
  if (auto it = root.groups.find("model"); it != root.groups.end()) {
    it->second.attributes["description"] = ResultValue::text(modelDescriptionToJson(run.model).dump());
    it->second.datasets["dh_columns"] = ResultValue::stringList({"d", "a", "alpha", "home", "joint"});
  }
}

}  // namespace kincal
