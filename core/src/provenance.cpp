#include "kincal/provenance.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>

#include "kincal/pipeline.hpp"
#include "kincal/registry.hpp"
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
    std::string q = arg;
    if (quote) {
      q = "'";
      for (char c : arg) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      q += "'";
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

void addProvenance(const RunResult& run, ResultGroup& root) {
  ResultGroup& p = root.groups["provenance"] = processProvenance();
  std::error_code ec;
  // The plugins the run used, their files and digests.
  {
    std::vector<std::string> kinds, names, files, digests;
    PluginRegistry registry;
    try {
      registry.scanDefault();
      for (const auto& d : run.config.plugin_dirs) registry.scan(d, false);
    } catch (const std::exception&) {
      // What could be scanned is listed; the run itself scanned successfully.
    }
    const std::pair<PluginKind, std::string> used[] = {{PluginKind::kModel, run.config.model.plugin},
                                                        {PluginKind::kSensor, run.config.sensor.plugin},
                                                        {PluginKind::kSolver, run.config.solver.plugin}};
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
  }
  // Input files: absolute as well as as given.
  if (auto it = root.groups.find("input"); it != root.groups.end()) {
    std::vector<std::string> absolute;
    for (const auto& f : run.recording.files) absolute.push_back(fs::absolute(f.path, ec).lexically_normal().string());
    it->second.datasets["files_absolute"] = ResultValue::stringList(absolute);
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
    for (const char* g : {"/identify", "/calibrate"}) u[g] = {{"seconds", "s"}, {"final_cost", "1"}, {"chi2", "1"}};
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
