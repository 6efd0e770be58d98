/// @file
/// The plugin contract. A plugin is a shared library named `libkincal_<kind>_<name>.so` that
/// exports exactly two Boost.DLL aliases:
///   - `kincal_plugin_info`:   `const kincal::PluginInfo& ()` — who it is and what it was built against;
///   - `kincal_plugin_create`: `std::unique_ptr<kincal::Plugin> ()` — a new instance.
/// The registry reads the info first and checks `api_version` and `info_size` before it calls
/// anything else. Write a plugin with `KINCAL_PLUGIN(...)` at the end of one source file.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include <boost/config.hpp>

#define KINCAL_API BOOST_SYMBOL_VISIBLE

namespace kincal {

/// The version of this contract. Bump it whenever a type a plugin sees changes layout or meaning.
inline constexpr std::uint32_t kPluginApiVersion = 3;

/// The three kinds of plugin.
enum class PluginKind { kModel, kSolver, kSensor };

/// "model", "solver", "sensor".
const char* toString(PluginKind kind);
/// Parses "model", "solver", "sensor"; throws InputError on anything else.
PluginKind pluginKindFromString(const std::string& text);

/// What a plugin says about itself. Plain C layout: the first two fields stay where they are in
/// every future version, so any kincal can read them from any plugin and refuse a mismatch.
struct PluginInfo {
  std::uint32_t api_version;  ///< kPluginApiVersion the plugin was built against
  std::uint32_t info_size;    ///< sizeof(PluginInfo) the plugin was built with
  const char* kind;           ///< "model", "solver" or "sensor"
  const char* name;           ///< unique name within its kind, e.g. "dh6"
  const char* version;        ///< the plugin's own version, e.g. "1.0.0"
  const char* build_id;       ///< compiler and build date
  const char* summary;        ///< one line for `kincal plugins`
};

/// Base of every plugin object. Objects handed out by the registry keep their library loaded.
class KINCAL_API Plugin {
 public:
  virtual ~Plugin();
};

}  // namespace kincal

#ifndef KINCAL_PLUGIN_BUILD_ID
#define KINCAL_PLUGIN_BUILD_ID "g++ " __VERSION__ ", " __DATE__
#endif

/// Declares the plugin of this shared library. `CLASS` derives from the kind's plugin class
/// (`kincal::ModelPlugin`, …) and is default-constructible; `KIND` is a string literal.
#define KINCAL_PLUGIN(CLASS, KIND, NAME, VERSION, SUMMARY)                                           \
  namespace kincal_plugin_export {                                                                   \
  inline const ::kincal::PluginInfo kInfo = {::kincal::kPluginApiVersion,                            \
                                             static_cast<std::uint32_t>(sizeof(::kincal::PluginInfo)), \
                                             KIND, NAME, VERSION, KINCAL_PLUGIN_BUILD_ID, SUMMARY};   \
  const ::kincal::PluginInfo& info() { return kInfo; }                                               \
  std::unique_ptr<::kincal::Plugin> create() { return std::make_unique<CLASS>(); }                   \
  BOOST_DLL_ALIAS(kincal_plugin_export::info, kincal_plugin_info)                                    \
  BOOST_DLL_ALIAS(kincal_plugin_export::create, kincal_plugin_create)                                \
  }

#include <boost/dll/alias.hpp>
