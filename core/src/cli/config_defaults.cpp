// kincal config --defaults: a run config with every default of its stages filled in.
#include <boost/program_options.hpp>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/registry.hpp"

namespace po = boost::program_options;
using ojson = nlohmann::ordered_json;

namespace kincal::cli {

namespace {

const char* lossName(LossKind k) { return k == LossKind::kHuber ? "huber" : k == LossKind::kCauchy ? "cauchy" : "none"; }

ojson priorJson(const PriorOptions& p) {
  return {{"enabled", p.enabled}, {"stature_mm", p.stature_mm}, {"club_mm", p.club_mm}, {"sigma_scale", p.sigma_scale}};
}

ojson noiseJson(const NoiseModel& n) {
  return {{"position_sigma_mm", n.position_sigma_mm}, {"angle_sigma_rad", n.angle_sigma_rad},
          {"angle_sigma_floor_rad", n.angle_sigma_floor_rad}, {"errors_in_variables", n.errors_in_variables},
          {"weight_touches", n.weight_touches}};
}

ojson identifyJson(const IdentifyOptions& o) {
  ojson j;
  j["method"] = o.method;
  j["touches"] = o.touches;
  // An empty list is refused as "frees nothing": the default (every length) is the key left out.
  if (!o.free.empty()) j["free"] = o.free;
  ojson stages = ojson::array();
  for (const auto& s : o.stages) stages.push_back({{"model", s.model.name}, {"free", s.free}, {"touches", s.touches}});
  if (o.method == "staged") j["stages"] = stages;
  j["passes"] = o.passes;
  j["max_passes"] = o.max_passes;
  j["pass_tolerance_mm"] = o.pass_tolerance_mm;
  j["initial"] = {{"source", toString(o.initial.source)}, {"values_mm", o.initial.values_mm},
                  {"stature_mm", o.initial.stature_mm}, {"club_mm", o.initial.club_mm}};
  j["prior"] = priorJson(o.prior);
  j["noise"] = noiseJson(o.noise);
  j["loss"] = lossName(o.loss.kind);
  j["loss_scale"] = o.loss.scale;
  return j;
}

ojson calibrateJson(const CalibrateOptions& o) {
  ojson j;
  j["touches"] = o.touches;
  j["free"] = o.free;
  j["joint_offsets"] = o.joint_offsets;
  j["joint_scales"] = o.joint_scales;
  j["min_touches"] = o.min_touches;
  j["include_identify_touches"] = o.include_identify_touches;
  j["prior"] = priorJson(o.prior);
  j["noise"] = noiseJson(o.noise);
  j["loss"] = lossName(o.loss.kind);
  j["loss_scale"] = o.loss.scale;
  if (o.sensor.enabled) {
    const SensorCalibration& c = o.sensor;
    j["sensor"] = {{"zero_posture", c.zero_posture}, {"gyro_scales", c.gyro_scales}, {"gyro_biases", c.gyro_biases},
                   {"gyro_tilts", c.gyro_tilts}, {"scale_prior_sigma", c.scale_prior_sigma},
                   {"zero_prior_sigma_rad", c.zero_prior_sigma_rad}, {"bias_prior_sigma", c.bias_prior_sigma},
                   {"tilt_prior_sigma_rad", c.tilt_prior_sigma_rad}, {"zero_returns", c.zero_returns},
                   {"zero_return_sigma_rad", c.zero_return_sigma_rad}, {"rate_noise", c.rate_noise},
                   {"max_iterations", c.max_iterations},
                   {"tolerance", c.tolerance}, {"observability_threshold", c.observability_threshold}};
  }
  return j;
}

}  // namespace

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
  ojson out;
  out["schema_version"] = c.schema_version;
  if (doc.contains("notes")) out["notes"] = doc["notes"];
  if (!c.plugin_dirs.empty()) out["plugin_dirs"] = c.plugin_dirs;
  out["model"] = {{"plugin", c.model.plugin}, {"options", c.model.options}};
  ojson sensor = {{"plugin", c.sensor.plugin}};
  for (const auto& [key, value] : c.sensor.options.items()) sensor[key] = ojson::parse(value.dump());
  out["sensor"] = sensor;
  if (!c.solver.plugin.empty()) out["solver"] = {{"plugin", c.solver.plugin}, {"options", c.solver.options}};
  if (c.identify) out["identify"] = identifyJson(*c.identify);
  if (c.calibrate) out["calibrate"] = calibrateJson(*c.calibrate);
  if (c.trajectory) out["trajectory"] = {{"swing", c.trajectory->swing}, {"impact", toString(c.trajectory->impact)}};
  if (!c.output.empty()) out["output"] = c.output;
  std::cout << out.dump(2) << "\n";
  return kExitOk;
}

}  // namespace kincal::cli
