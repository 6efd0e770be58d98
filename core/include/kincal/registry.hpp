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
///
/// Loading::kOnDemand (what a command uses that names its plugins): scan() only lists a folder's
/// plugin files, and a plugin is loaded when it is first asked for. For `find`/`create` of kind K
/// and name N that is every listed file named `libkincal_K_N.so` (in search-path order); when none
/// of them holds N, every listed file of kind K (a plugin whose file is named otherwise; the
/// "unknown" message then lists them all). `names(K)` loads every file of kind K, `plugins()`
/// every file. A file that is loaded is checked as with Loading::kAll (the same errors); a
/// duplicate name is found among the files loaded. So `kincal fk --model dh6` loads one library,
/// not the solvers and their Ceres and NLopt.
class PluginRegistry {
 public:
  /// kAll: scan() loads every plugin file at once. kOnDemand: see the class doc.
  enum class Loading { kAll, kOnDemand };
  explicit PluginRegistry(Loading loading = Loading::kAll);
  ~PluginRegistry();
  PluginRegistry(const PluginRegistry&) = delete;
  PluginRegistry& operator=(const PluginRegistry&) = delete;

  /// The default search path: the build's plugin folder (or the installed one next to the
  /// executable), then each entry of `KINCAL_PLUGIN_PATH` (colon-separated).
  static std::vector<std::filesystem::path> defaultSearchPath();

  /// Scans the default search path.
  void scanDefault();
  /// Loads (kOnDemand: lists) every file in `dir` named `libkincal_{model,solver,sensor}_*.so`. A
  /// missing folder is an error when `must_exist`. Throws PluginError naming the file.
  void scan(const std::filesystem::path& dir, bool must_exist = true);
  /// Loads one plugin library. Throws PluginError naming the file: not a shared library, missing
  /// alias, API version or info size mismatch, duplicate name.
  void load(const std::filesystem::path& file);

  /// Everything, in load order (kOnDemand: loads the files not loaded yet first).
  const std::vector<PluginRecord>& plugins() const;
  /// The names of one kind, sorted (kOnDemand: loads every file of that kind first).
  std::vector<std::string> names(PluginKind kind) const;
  /// The names to check a config's plugin names of `kind` against: `wanted` itself when it is not
  /// empty and every name in it resolves (kOnDemand: loading only those), else names(kind).
  std::vector<std::string> namesChecking(PluginKind kind, const std::vector<std::string>& wanted) const;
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
  /// kOnDemand: loads the listed files of `kind` (named `file_name` when not empty).
  void loadListed(PluginKind kind, const std::string& file_name) const;
  void loadAllListed() const;
  void loadFile(const std::filesystem::path& file) const;
  struct Library;
  Loading loading_;
  // Loading on demand happens in const lookups, hence mutable. records_ keeps the capacity of
  // every listed file, so a later load never moves the records a caller holds a reference to.
  mutable std::vector<PluginRecord> records_;
  mutable std::vector<std::shared_ptr<Library>> libraries_;  // parallel to records_
  mutable std::vector<std::pair<PluginKind, std::filesystem::path>> listed_;  // kOnDemand, not loaded yet
  std::vector<std::filesystem::path> scanned_;
};

}  // namespace kincal
