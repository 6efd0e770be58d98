// A tiny model plugin, built several times with different defects for the loader's tests.
#include <boost/dll/alias.hpp>

#include "kincal/model_plugin.hpp"

#ifndef TINY_API_VERSION
#define TINY_API_VERSION ::kincal::kPluginApiVersion
#endif
#ifndef TINY_INFO_SIZE
#define TINY_INFO_SIZE sizeof(::kincal::PluginInfo)
#endif
#ifndef TINY_KIND
#define TINY_KIND "model"
#endif

namespace tiny {

class TinyModel final : public kincal::ModelPlugin {
 public:
  kincal::ModelDescription describe(const nlohmann::json&, const std::string&) const override {
    kincal::ModelDescription m;
    m.name = TINY_NAME;
    m.version = "0.0.1";
    m.joints.push_back({"only", {0.0, {}}, {100.0, {}}, 0.0, 0.0, -1.0, 1.0});
    return m;
  }
};

class NotAModel final : public kincal::Plugin {};

const kincal::PluginInfo kInfo = {TINY_API_VERSION, static_cast<std::uint32_t>(TINY_INFO_SIZE), TINY_KIND,
                                  TINY_NAME, "0.0.1", "test", "a tiny plugin for the loader's tests"};
const kincal::PluginInfo& info() { return kInfo; }
#ifdef TINY_NOT_A_MODEL
std::unique_ptr<kincal::Plugin> create() { return std::make_unique<NotAModel>(); }
#else
std::unique_ptr<kincal::Plugin> create() { return std::make_unique<TinyModel>(); }
#endif

BOOST_DLL_ALIAS(tiny::info, kincal_plugin_info)
#ifndef TINY_NO_CREATE
BOOST_DLL_ALIAS(tiny::create, kincal_plugin_create)
#endif

}  // namespace tiny
