/// @file
/// The run config (docs/pipeline.md): one JSON document with `schema_version`, `plugin_dirs`,
/// `model`, `sensor`, `solver`, `identify`, `calibrate`, `trajectory`, `validate`, `output`. Parsing collects
/// every problem (each starting with its JSON pointer) instead of stopping at the first; the
/// caller throws them together as one ConfigError.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "kincal/model.hpp"
#include "kincal/recording.hpp"
#include "kincal/stages.hpp"
#include "kincal/trajectory.hpp"
#include "kincal/validate.hpp"

namespace kincal {

/// The config schema_version this kincal reads.
inline constexpr int kConfigSchemaVersion = 1;

/// A plugin and its options, as the config names them.
struct PluginChoice {
  std::string plugin;                                  ///< plugin name, e.g. "dh6"
  nlohmann::json options = nlohmann::json::object();  ///< passed to the plugin as is
};

/// A parsed run config. Absent stages are left out of the run.
struct RunConfig {
  int schema_version = kConfigSchemaVersion;
  std::vector<std::string> plugin_dirs;  ///< extra plugin folders, scanned after the default ones
  PluginChoice model;                    ///< `model`: {"plugin", "options"}
  PluginChoice sensor;                   ///< `sensor`: {"plugin", ...} (the rest is the options)
  PluginChoice solver;                   ///< `solver`: {"plugin", "options"}
  std::optional<IdentifyOptions> identify;
  std::optional<CalibrateOptions> calibrate;
  std::optional<TrajectoryOptions> trajectory;
  std::optional<ValidateOptions> validate;  ///< held-out touches (kincal/validate.hpp)
  std::string output;                    ///< result file; "" when not given
  nlohmann::json document;               ///< the whole document (after overrides)
};

/// The known plugin names by kind (for messages and checks); a kind left out is not checked.
struct KnownPlugins {
  std::vector<std::string> models, solvers, sensors;
};

/// Parses a run config, appending every structural problem to `problems` (wrong types, unknown
/// keys, unknown plugin names when `known` lists them, bad values); each problem starts with the
/// JSON pointer, e.g. `/identify/method: unknown method "drect"; expected direct, staged`.
RunConfig parseRunConfig(const nlohmann::json& doc, const KnownPlugins& known,
                         std::vector<std::string>& problems);

/// Appends the problems of names the model does not have (`/identify/free/1: unknown parameter
/// "forarm"; known: shoulder_height, ...`) and joints out of range.
void checkModelNames(const RunConfig& config, const ModelDescription& model,
                     std::vector<std::string>& problems);

/// Appends the problems of touch and swing names the recording does not have.
void checkRecordingNames(const RunConfig& config, const Recording& recording,
                         std::vector<std::string>& problems);

/// Throws one ConfigError listing every problem: `<where>: <problem>` for one, else
/// `<where>: N problems:` and one indented problem per line. Does nothing when empty.
void throwConfigProblems(const std::string& where, const std::vector<std::string>& problems);

/// Reads a config file as JSON. Throws IoError when unreadable, ConfigError when not JSON.
nlohmann::json readConfigFile(const std::string& path);

/// Applies one `--set /json/pointer=VALUE` override to `doc`: VALUE is parsed as JSON, else taken
/// as a string; missing parent objects are created. Throws ConfigError on a malformed assignment.
void applyConfigOverride(nlohmann::json& doc, const std::string& assignment);

}  // namespace kincal
