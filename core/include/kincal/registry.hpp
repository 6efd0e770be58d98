/// @file
/// Finding, loading and owning plugins.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "kincal/plugin.hpp"

namespace kincal {

class ModelPlugin;

/// One loaded plugin, as `kincal plugins` lists it.
struct PluginRecord {
  PluginKind kind = PluginKind::kModel;
  std::string name;
  std::string version;
  std::string build_id;
  std::string summary;
  std::filesystem::path file;  ///< the shared library it came from
  std::uint32_t api_version = 0;
};

/// Loads plugin libraries and creates plugin objects. It owns every library for its whole life,
/// and every object it creates holds its library too, so no object outlives its code.
/// A file named like a plugin that cannot be loaded is an error, never skipped silently.
class PluginRegistry {
 public:
  PluginRegistry();
  ~PluginRegistry();
  PluginRegistry(const PluginRegistry&) = delete;
  PluginRegistry& operator=(const PluginRegistry&) = delete;

  /// The default search path: the build's plugin folder (or the installed one next to the
  /// executable), then each entry of `KINCAL_PLUGIN_PATH` (colon-separated).
  static std::vector<std::filesystem::path> defaultSearchPath();

  /// Scans the default search path.
  void scanDefault();
  /// Loads every file in `dir` named `libkincal_{model,solver,sensor}_*.so`. A missing folder is an
  /// error when `must_exist`. Throws PluginError naming the file.
  void scan(const std::filesystem::path& dir, bool must_exist = true);
  /// Loads one plugin library. Throws PluginError naming the file: not a shared library, missing
  /// alias, API version or info size mismatch, duplicate name.
  void load(const std::filesystem::path& file);

  /// Everything loaded, in load order.
  const std::vector<PluginRecord>& plugins() const { return records_; }
  /// The names of one kind, sorted.
  std::vector<std::string> names(PluginKind kind) const;
  /// The record of a plugin; throws PluginError listing the known ones of that kind.
  const PluginRecord& find(PluginKind kind, const std::string& name) const;

  /// A new instance of a plugin (keeps its library loaded). Throws PluginError when unknown.
  std::shared_ptr<Plugin> create(PluginKind kind, const std::string& name) const;
  /// A new model plugin instance.
  std::shared_ptr<ModelPlugin> createModel(const std::string& name) const;

  /// A new instance, cast to the kind's class `T` (e.g. `kincal::SolverPlugin`).
  template <class T>
  std::shared_ptr<T> createAs(PluginKind kind, const std::string& name) const {
    auto object = create(kind, name);
    auto typed = std::dynamic_pointer_cast<T>(object);
    if (!typed) throwWrongClass(kind, name);
    return typed;
  }

 private:
  [[noreturn]] void throwWrongClass(PluginKind kind, const std::string& name) const;
  struct Library;
  std::vector<PluginRecord> records_;
  std::vector<std::shared_ptr<Library>> libraries_;  // parallel to records_
  std::vector<std::filesystem::path> scanned_;
};

}  // namespace kincal
