#include "kincal/registry.hpp"

#include <algorithm>
#include <boost/dll/shared_library.hpp>
#include <boost/dll/runtime_symbol_info.hpp>
#include <cstdlib>
#include <cstring>
#ifdef KINCAL_PIN_PLUGINS
#include <dlfcn.h>
#endif
#include <fstream>
#include <optional>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/model_plugin.hpp"

#ifndef KINCAL_BUILD_PLUGIN_DIR
#define KINCAL_BUILD_PLUGIN_DIR ""
#endif
#ifndef KINCAL_BUILD_LIB_DIR
#define KINCAL_BUILD_LIB_DIR ""
#endif

namespace kincal {

Plugin::~Plugin() = default;

const char* toString(PluginKind kind) {
  switch (kind) {
    case PluginKind::kModel: return "model";
    case PluginKind::kSolver: return "solver";
    case PluginKind::kSensor: return "sensor";
  }
  return "?";
}

PluginKind pluginKindFromString(const std::string& text) {
  if (text == "model") return PluginKind::kModel;
  if (text == "solver") return PluginKind::kSolver;
  if (text == "sensor") return PluginKind::kSensor;
  throw InputError("unknown plugin kind \"" + text + "\"; expected model, solver or sensor");
}

struct PluginRegistry::Library {
  boost::dll::shared_library library;
  std::unique_ptr<Plugin> (*create)() = nullptr;
};

namespace {

// The holder of a created object: the object dies before the library that holds its code.
struct Holder {
  std::shared_ptr<void> library;
  std::unique_ptr<Plugin> object;
  ~Holder() { object.reset(); }
};

// The kind a file's name claims (libkincal_<kind>_<name>.so), or nothing when it is no plugin name.
std::optional<PluginKind> pluginFileKind(const std::filesystem::path& file) {
  const std::string name = file.filename().string();
  for (const PluginKind kind : {PluginKind::kModel, PluginKind::kSolver, PluginKind::kSensor}) {
    const std::string prefix = std::string("libkincal_") + toString(kind) + "_";
    if (name.rfind(prefix, 0) == 0 && name.size() > prefix.size() + 3 &&
        name.compare(name.size() - 3, 3, ".so") == 0) {
      return kind;
    }
  }
  return std::nullopt;
}

std::string sharedLibraryError(const std::filesystem::path& file, const std::string& reason) {
  // Say plainly when the file is no ELF shared object at all: the loader's text is cryptic.
  std::ifstream in(file, std::ios::binary);
  char magic[4] = {0, 0, 0, 0};
  in.read(magic, 4);
  if (!(magic[0] == 0x7f && magic[1] == 'E' && magic[2] == 'L' && magic[3] == 'F')) {
    return file.string() + ": not a shared library (no ELF header) (hint: remove it from the plugin folder)";
  }
  return file.string() + ": cannot load the shared library: " + reason;
}

}  // namespace

PluginRegistry::PluginRegistry(Loading loading) : loading_(loading) {}

PluginRegistry::~PluginRegistry() {
  // Records first, then the libraries (objects handed out hold their own reference).
  records_.clear();
  libraries_.clear();
}

std::vector<std::filesystem::path> PluginRegistry::defaultSearchPath() {
  std::vector<std::filesystem::path> path;
  std::error_code ec;
  // This code runs in libkincal.so: in the build tree its plugins are the build's plugin folder;
  // installed (<prefix>/lib/libkincal.so) they are <prefix>/lib/kincal/plugins.
  const std::filesystem::path library_dir =
      std::filesystem::weakly_canonical(boost::dll::this_line_location(), ec).parent_path();
  const std::filesystem::path build_lib = KINCAL_BUILD_LIB_DIR;
  if (std::filesystem::equivalent(library_dir, build_lib, ec)) {
    path.emplace_back(KINCAL_BUILD_PLUGIN_DIR);
  } else {
    const auto installed = library_dir / "kincal" / "plugins";
    if (std::filesystem::is_directory(installed, ec)) path.push_back(installed);
  }
  if (const char* env = std::getenv("KINCAL_PLUGIN_PATH")) {
    std::string entries = env;
    std::size_t start = 0;
    while (start <= entries.size()) {
      const std::size_t end = std::min(entries.find(':', start), entries.size());
      if (end > start) path.emplace_back(entries.substr(start, end - start));
      start = end + 1;
    }
  }
  return path;
}

void PluginRegistry::scanDefault() {
  for (const auto& dir : defaultSearchPath()) scan(dir, true);
}

void PluginRegistry::scan(const std::filesystem::path& dir, bool must_exist) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    if (!must_exist) return;
    throw PluginError(dir.string() + ": plugin folder does not exist (hint: check KINCAL_PLUGIN_PATH and plugin_dirs)");
  }
  const auto canonical = std::filesystem::weakly_canonical(dir, ec);
  if (std::find(scanned_.begin(), scanned_.end(), canonical) != scanned_.end()) return;
  scanned_.push_back(canonical);
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (pluginFileKind(entry.path())) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());  // load order independent of the file system
  if (loading_ == Loading::kAll) {
    for (const auto& file : files) load(file);
    return;
  }
  for (const auto& file : files) listed_.emplace_back(*pluginFileKind(file), file);
  records_.reserve(records_.size() + listed_.size());
}

void PluginRegistry::loadListed(PluginKind kind, const std::string& file_name) const {
  // Taken out of the list before loading: a file that fails to load is not tried again.
  std::vector<std::filesystem::path> files;
  for (auto it = listed_.begin(); it != listed_.end();) {
    if (it->first == kind && (file_name.empty() || it->second.filename() == file_name)) {
      files.push_back(it->second);
      it = listed_.erase(it);
    } else {
      ++it;
    }
  }
  for (const auto& file : files) loadFile(file);
}

void PluginRegistry::loadAllListed() const {
  for (const PluginKind kind : {PluginKind::kModel, PluginKind::kSolver, PluginKind::kSensor}) loadListed(kind, "");
}

void PluginRegistry::load(const std::filesystem::path& file) { loadFile(file); }

void PluginRegistry::loadFile(const std::filesystem::path& file) const {
  auto lib = std::make_shared<Library>();
  try {
    lib->library.load(file, boost::dll::load_mode::rtld_local | boost::dll::load_mode::rtld_lazy);
  } catch (const std::exception& e) {
    throw PluginError(sharedLibraryError(file, e.what()));
  }
#ifdef KINCAL_PIN_PLUGINS
  // Sanitizer builds keep every plugin mapped until exit: LeakSanitizer then names the libraries
  // of what it finds (Ceres' dependencies allocate in static initialisers and never free; see
  // tests/lsan.supp) instead of "<unknown module>" frames of an unloaded library.
  dlopen(file.c_str(), RTLD_LAZY | RTLD_NOLOAD | RTLD_NODELETE);
#endif
  for (const char* alias : {"kincal_plugin_info", "kincal_plugin_create"}) {
    if (!lib->library.has(alias)) {
      throw PluginError(format("%s: not a kincal plugin: missing alias \"%s\" (hint: end one source file "
                               "with KINCAL_PLUGIN(...))",
                               file.string().c_str(), alias));
    }
  }
  const PluginInfo& info = lib->library.get_alias<const PluginInfo&()>("kincal_plugin_info")();
  if (info.api_version != kPluginApiVersion) {
    throw PluginError(format("%s: plugin API version mismatch; expected %u, got %u (hint: rebuild the plugin "
                             "against this kincal)",
                             file.string().c_str(), kPluginApiVersion, info.api_version));
  }
  if (info.info_size != sizeof(PluginInfo)) {
    throw PluginError(format("%s: plugin info size mismatch; expected %zu bytes, got %u (hint: rebuild the "
                             "plugin against this kincal)",
                             file.string().c_str(), sizeof(PluginInfo), info.info_size));
  }
  PluginRecord record;
  try {
    record.kind = pluginKindFromString(info.kind ? info.kind : "");
  } catch (const InputError& e) {
    throw PluginError(file.string() + ": " + e.what());
  }
  record.name = info.name ? info.name : "";
  record.version = info.version ? info.version : "";
  record.build_id = info.build_id ? info.build_id : "";
  record.summary = info.summary ? info.summary : "";
  record.file = file;
  record.api_version = info.api_version;
  if (record.name.empty()) throw PluginError(file.string() + ": plugin has an empty name");
  const std::string expected_prefix = std::string("libkincal_") + toString(record.kind) + "_";
  if (file.filename().string().rfind(expected_prefix, 0) != 0) {
    throw PluginError(format("%s: the file name says one kind and the plugin another; expected a file named "
                             "%s*.so for a %s plugin",
                             file.string().c_str(), expected_prefix.c_str(), toString(record.kind)));
  }
  for (const auto& other : records_) {
    if (other.kind == record.kind && other.name == record.name) {
      throw PluginError(format("duplicate %s plugin \"%s\": %s and %s (hint: remove one of them from the plugin "
                               "path)",
                               toString(record.kind), record.name.c_str(), other.file.string().c_str(),
                               file.string().c_str()));
    }
  }
  lib->create = lib->library.get_alias<std::unique_ptr<Plugin>()>("kincal_plugin_create");
  records_.push_back(std::move(record));
  libraries_.push_back(std::move(lib));
}

const std::vector<PluginRecord>& PluginRegistry::plugins() const {
  loadAllListed();
  return records_;
}

std::vector<std::string> PluginRegistry::namesChecking(PluginKind kind, const std::vector<std::string>& wanted) const {
  if (wanted.empty()) return names(kind);
  for (const auto& name : wanted) {
    try {
      find(kind, name);
    } catch (const PluginError&) {
      return names(kind);
    }
  }
  return wanted;
}

std::vector<std::string> PluginRegistry::names(PluginKind kind) const {
  loadListed(kind, "");
  std::vector<std::string> out;
  for (const auto& r : records_) {
    if (r.kind == kind) out.push_back(r.name);
  }
  std::sort(out.begin(), out.end());
  return out;
}

const PluginRecord& PluginRegistry::find(PluginKind kind, const std::string& name) const {
  auto loaded = [&]() -> const PluginRecord* {
    for (const auto& r : records_) {
      if (r.kind == kind && r.name == name) return &r;
    }
    return nullptr;
  };
  if (const PluginRecord* r = loaded()) return *r;
  if (!listed_.empty()) {
    // The file named for the plugin first; every file of the kind only when it is not there.
    loadListed(kind, std::string("libkincal_") + toString(kind) + "_" + name + ".so");
    if (const PluginRecord* r = loaded()) return *r;
    loadListed(kind, "");
    if (const PluginRecord* r = loaded()) return *r;
  }
  std::string known;
  for (const auto& n : names(kind)) known += (known.empty() ? "" : ", ") + n;
  throw PluginError(format("unknown %s plugin \"%s\"; known: %s", toString(kind), name.c_str(),
                           known.empty() ? "(none found)" : known.c_str()));
}

std::shared_ptr<Plugin> PluginRegistry::create(PluginKind kind, const std::string& name) const {
  const PluginRecord& record = find(kind, name);
  const auto index = static_cast<std::size_t>(&record - records_.data());
  const std::shared_ptr<Library>& lib = libraries_[index];
  auto holder = std::make_shared<Holder>();
  holder->library = lib;
  holder->object = lib->create();
  if (!holder->object) throw PluginError(record.file.string() + ": the plugin's factory returned nothing");
  Plugin* raw = holder->object.get();
  return std::shared_ptr<Plugin>(holder, raw);
}

std::shared_ptr<ModelPlugin> PluginRegistry::createModel(const std::string& name) const {
  return createAs<ModelPlugin>(PluginKind::kModel, name);
}

void PluginRegistry::throwWrongClass(PluginKind kind, const std::string& name) const {
  const PluginRecord& record = find(kind, name);
  throw PluginError(format("%s: %s plugin \"%s\" does not implement the %s plugin interface (hint: derive from "
                           "the kind's plugin class)",
                           record.file.string().c_str(), toString(kind), name.c_str(), toString(kind)));
}

}  // namespace kincal
