// kincal config --defaults: a run config with every default of its stages filled in.
#include <boost/program_options.hpp>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/registry.hpp"
#include "kincal/resolved_config.hpp"

namespace po = boost::program_options;
using ojson = nlohmann::ordered_json;

namespace kincal::cli {

int configCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("config", po::value<std::string>(), "run config (JSON)")(
      "defaults", "print the config with every default of its stages filled in")(
      "set", po::value<std::vector<std::string>>(), "override /json/pointer=VALUE (repeatable)");
  po::positional_options_description positional;
  positional.add("config", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal config --defaults CONFIG [--set /ptr=VALUE]...",
                     "Checks a run config as kincal run does (every problem at once, with its JSON pointer; plugin "
                     "names against the plugins found) and prints it as one JSON object with every key of each "
                     "stage it has, defaults filled in: the effective settings of identify, calibrate (and its "
                     "sensor self-calibration when asked) and trajectory. An empty touches or free list means every "
                     "touch or parameter the stage can use. The solver's options are printed as given: each solver's "
                     "defaults are in docs/estimation.md. The output is itself a config kincal run takes.",
                     "kincal config --defaults configs/demo.json", "0 printed; 2 bad usage or a bad config", desc);
    return kExitOk;
  }
  if (!vm.count("defaults")) throw UsageError{"--defaults is required (the only thing config does)"};
  if (!vm.count("config")) throw UsageError{"CONFIG is required"};
  const std::string path = vm["config"].as<std::string>();
  const nlohmann::json doc =
      loadRunConfig(path, vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{});
  PluginRegistry registry;
  registry.scanDefault();
  std::vector<std::string> problems;
  if (doc.is_object() && doc.contains("plugin_dirs") && doc["plugin_dirs"].is_array()) {
    for (const auto& d : doc["plugin_dirs"]) {
      if (d.is_string()) registry.scan(d.get<std::string>(), true);
    }
  }
  const KnownPlugins known{registry.names(PluginKind::kModel), registry.names(PluginKind::kSolver),
                           registry.names(PluginKind::kSensor)};
  const RunConfig c = parseRunConfig(doc, known, problems);
  throwConfigProblems(path, problems);
  const ojson out = resolvedConfig(c, doc);
  std::cout << out.dump(2) << "\n";
  return kExitOk;
}

}  // namespace kincal::cli
