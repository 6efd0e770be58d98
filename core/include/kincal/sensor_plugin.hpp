/// @file
/// The sensor plugin kind: a plugin that turns a recorded (or simulated) session into a Recording.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kincal/model.hpp"
#include "kincal/plugin.hpp"
#include "kincal/recording.hpp"

namespace kincal {

/// One file of a session, in memory: the name inside the session folder and its bytes.
struct SessionFile {
  std::string name;   ///< e.g. "session.json", "recording.lvm" (no folders)
  std::string bytes;  ///< exact content
};

/// A session as a simulator produces it: the folder name and its files. The caller writes them.
struct SimulatedSession {
  std::string name;                ///< folder name, e.g. "s01"
  std::vector<SessionFile> files;  ///< session.json first
  nlohmann::json summary;          ///< a few figures for the caller to show (impact speed, sizes)
};

/// A sensor plugin. Plugins never print and never write files: they return data.
class KINCAL_API SensorPlugin : public Plugin {
 public:
  /// Reads one session into a Recording in the joints of `model`. `options` is the config's
  /// `sensor` object without `plugin` (e.g. `{"session": "data/samples/s01/session.json"}`);
  /// `where` is the JSON pointer or file to name in errors. Throws ConfigError on bad options,
  /// IoError when a file cannot be read, InputError (naming file and line or time) on bad data.
  virtual Recording read(const ModelDescription& model, const nlohmann::json& options,
                         const std::string& where) const = 0;

  /// True when the plugin can simulate sessions (`simulate` does not throw PluginError).
  virtual bool canSimulate() const { return false; }

  /// Simulates one session of one subject on `model`: `subject` is one subject object of a
  /// simulate config with the defaults already merged in; `where` its JSON pointer. Returns the
  /// session's files in memory. The default throws PluginError (not a simulator).
  virtual SimulatedSession simulate(const ModelDescription& model, const nlohmann::json& subject,
                                    const std::string& where) const;
};

}  // namespace kincal
