// The plugin loader, through real tiny plugins built with defects (tests/plugins/).
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "kincal/error.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/registry.hpp"

using namespace kincal;

namespace {
const std::string kCases = KINCAL_TEST_PLUGIN_DIR;
const std::string kBuildPlugins = std::string(KINCAL_BINARY_DIR) + "/plugins";
}  // namespace

TEST_CASE("a good plugin loads, lists and creates objects that keep their library alive") {
  std::shared_ptr<ModelPlugin> model;
  {
    PluginRegistry registry;
    registry.scan(kCases + "/good");
    REQUIRE(registry.plugins().size() == 1);
    const PluginRecord& record = registry.plugins().front();
    CHECK(record.name == "test_good");
    CHECK_UNARY(record.kind == PluginKind::kModel);
    CHECK(record.version == "0.0.1");
    CHECK(record.api_version == kPluginApiVersion);
    CHECK(record.file.string() == kCases + "/good/libkincal_model_test_good.so");
    model = registry.createModel("test_good");
  }
  // The registry is gone; the object still runs its library's code.
  CHECK(model->describe(nlohmann::json::object(), "here").name == "test_good");
}

TEST_CASE("the build's plugin folder comes first in the default search path, then KINCAL_PLUGIN_PATH") {
  ::setenv("KINCAL_PLUGIN_PATH", (kCases + "/good:" + kCases + "/good").c_str(), 1);
  const auto path = PluginRegistry::defaultSearchPath();
  REQUIRE(path.size() == 3);
  CHECK(path[0].string() == kBuildPlugins);
  CHECK(path[1].string() == kCases + "/good");
  PluginRegistry registry;
  registry.scanDefault();  // the same folder twice is scanned once
  CHECK(registry.find(PluginKind::kModel, "test_good").name == "test_good");
  CHECK(registry.find(PluginKind::kModel, "dh6").file.string() == kBuildPlugins + "/libkincal_model_dh6.so");
  ::unsetenv("KINCAL_PLUGIN_PATH");
}

TEST_CASE("unknown plugin names list the known ones of that kind") {
  PluginRegistry registry;
  registry.scanDefault();
  CHECK_THROWS_WITH_AS(registry.createModel("dh7"),
                       "unknown model plugin \"dh7\"; known: dh11, dh12, dh4, dh6, dh_table", PluginError);
  PluginRegistry empty;
  CHECK_THROWS_WITH_AS(empty.create(PluginKind::kSolver, "ceres_lm"),
                       "unknown solver plugin \"ceres_lm\"; known: (none found)", PluginError);
}

TEST_CASE("a file named like a plugin that is not a shared library") {
  PluginRegistry registry;
  CHECK_THROWS_WITH_AS(registry.scan(kCases + "/text"),
                       (kCases + "/text/libkincal_model_text.so: not a shared library (no ELF header) (hint: remove "
                                 "it from the plugin folder)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("a library without the factory alias") {
  PluginRegistry registry;
  CHECK_THROWS_WITH_AS(registry.scan(kCases + "/alias"),
                       (kCases + "/alias/libkincal_model_test_alias.so: not a kincal plugin: missing alias "
                                 "\"kincal_plugin_create\" (hint: end one source file with KINCAL_PLUGIN(...))")
                           .c_str(),
                       PluginError);
}

TEST_CASE("an API version mismatch names both versions") {
  PluginRegistry registry;
  CHECK_THROWS_WITH_AS(registry.scan(kCases + "/api"),
                       (kCases + "/api/libkincal_model_test_api.so: plugin API version mismatch; expected 3, got 999 "
                                 "(hint: rebuild the plugin against this kincal)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("an info size mismatch names both sizes") {
  PluginRegistry registry;
  CHECK_THROWS_WITH_AS(registry.scan(kCases + "/size"),
                       (kCases + "/size/libkincal_model_test_size.so: plugin info size mismatch; expected " +
                        std::to_string(sizeof(PluginInfo)) +
                        " bytes, got 8 (hint: rebuild the plugin against this kincal)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("a duplicate name names both files") {
  PluginRegistry registry;
  registry.scanDefault();
  CHECK_THROWS_WITH_AS(registry.scan(kCases + "/duplicate"),
                       ("duplicate model plugin \"dh6\": " + kBuildPlugins + "/libkincal_model_dh6.so and " + kCases +
                        "/duplicate/libkincal_model_test_dup_a.so (hint: remove one of them from the plugin path)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("a plugin whose file name and info disagree on its kind") {
  PluginRegistry registry;
  CHECK_THROWS_WITH_AS(registry.scan(kCases + "/kind"),
                       (kCases + "/kind/libkincal_model_test_kind.so: the file name says one kind and the plugin "
                                 "another; expected a file named libkincal_solver_*.so for a solver plugin")
                           .c_str(),
                       PluginError);
}

TEST_CASE("a plugin object of the wrong class") {
  PluginRegistry registry;
  registry.scan(kCases + "/class");
  CHECK_THROWS_WITH_AS(registry.createModel("test_class"),
                       (kCases + "/class/libkincal_model_test_class.so: model plugin \"test_class\" does not "
                                 "implement the model plugin interface (hint: derive from the kind's plugin class)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("a missing plugin folder") {
  PluginRegistry registry;
  CHECK_THROWS_WITH_AS(registry.scan("/nonexistent/plugins"),
                       "/nonexistent/plugins: plugin folder does not exist (hint: check KINCAL_PLUGIN_PATH and "
                       "plugin_dirs)",
                       PluginError);
  CHECK_NOTHROW(registry.scan("/nonexistent/plugins", false));
}

TEST_CASE("on demand: a plugin asked for by name loads its own file, not the broken one beside it") {
  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);
  registry.scan(kCases + "/good");
  registry.scan(kCases + "/text");  // listed, not loaded: no error yet
  CHECK(registry.createModel("test_good")->describe(nlohmann::json::object(), "here").name == "test_good");
  CHECK(registry.find(PluginKind::kModel, "test_good").file.string() ==
        kCases + "/good/libkincal_model_test_good.so");
  // Listing every model loads every model file, and the broken one is reported as with kAll.
  CHECK_THROWS_WITH_AS(registry.names(PluginKind::kModel),
                       (kCases + "/text/libkincal_model_text.so: not a shared library (no ELF header) (hint: remove "
                                 "it from the plugin folder)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("on demand: a plugin whose file is named otherwise is found through every file of its kind") {
  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);
  registry.scan(kCases + "/duplicate");  // libkincal_model_test_dup_a.so holds "dh6"
  CHECK(registry.find(PluginKind::kModel, "dh6").file.string() == kCases + "/duplicate/libkincal_model_test_dup_a.so");
  CHECK(registry.names(PluginKind::kModel) == std::vector<std::string>{"dh6"});
  CHECK(registry.names(PluginKind::kSolver).empty());
}

TEST_CASE("on demand: an unknown name loads every file of its kind and lists them; load errors name the file") {
  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);
  registry.scanDefault();
  CHECK_THROWS_WITH_AS(registry.createModel("dh7"),
                       "unknown model plugin \"dh7\"; known: dh11, dh12, dh4, dh6, dh_table", PluginError);
  CHECK(registry.namesChecking(PluginKind::kModel, {"dh6", "dh4"}) == std::vector<std::string>{"dh6", "dh4"});
  CHECK(registry.namesChecking(PluginKind::kModel, {"dh6", "dh7"}) ==
        std::vector<std::string>{"dh11", "dh12", "dh4", "dh6", "dh_table"});
  CHECK(registry.namesChecking(PluginKind::kSolver, {}) ==
        std::vector<std::string>{"ceres_lm", "linear_qr", "nlopt_simplex"});
  PluginRegistry api(PluginRegistry::Loading::kOnDemand);
  api.scan(kCases + "/api");
  CHECK_THROWS_WITH_AS(api.createModel("anything"),
                       (kCases + "/api/libkincal_model_test_api.so: plugin API version mismatch; expected 3, got 999 "
                                 "(hint: rebuild the plugin against this kincal)")
                           .c_str(),
                       PluginError);
}

TEST_CASE("on demand: plugins() loads and lists everything, in the order of the files") {
  PluginRegistry all;
  all.scanDefault();
  PluginRegistry lazy(PluginRegistry::Loading::kOnDemand);
  lazy.scanDefault();
  const PluginRecord& dh6 = lazy.find(PluginKind::kModel, "dh6");  // a reference that must stay valid
  REQUIRE(lazy.plugins().size() == all.plugins().size());
  CHECK(dh6.name == "dh6");
  std::vector<std::string> a, b;
  for (const auto& r : all.plugins()) a.push_back(r.file.string());
  for (const auto& r : lazy.plugins()) b.push_back(r.file.string());
  std::sort(a.begin(), a.end());
  std::sort(b.begin(), b.end());
  CHECK(a == b);
}
