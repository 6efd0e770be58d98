// The resolved run config: every key of each stage, defaults filled in (what `kincal config
// --defaults` prints and what /provenance keeps).
#include "kincal/resolved_config.hpp"

namespace kincal {

using ojson = nlohmann::ordered_json;

namespace {

const char* lossName(LossKind k) { return k == LossKind::kHuber ? "huber" : k == LossKind::kCauchy ? "cauchy" : "none"; }

ojson priorJson(const PriorOptions& p) {
  const ojson stature = p.stature_from_session ? ojson("session") : ojson(p.stature_mm);
  return {{"enabled", p.enabled}, {"stature_mm", stature}, {"club_mm", p.club_mm}, {"sigma_scale", p.sigma_scale}};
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
                   {"tolerance", c.tolerance}, {"tolerance_sigma", c.tolerance_sigma}, {"observability_threshold", c.observability_threshold}};
  }
  return j;
}

}  // namespace

ojson resolvedConfig(const RunConfig& c, const nlohmann::json& doc) {
  ojson out;
  out["schema_version"] = c.schema_version;
  if (doc.is_object() && doc.contains("notes")) out["notes"] = ojson::parse(doc["notes"].dump());
  if (!c.plugin_dirs.empty()) out["plugin_dirs"] = c.plugin_dirs;
  out["model"] = {{"plugin", c.model.plugin}, {"options", ojson::parse(c.model.options.dump())}};
  ojson sensor = {{"plugin", c.sensor.plugin}};
  for (const auto& [key, value] : c.sensor.options.items()) sensor[key] = ojson::parse(value.dump());
  out["sensor"] = sensor;
  if (!c.solver.plugin.empty()) {
    out["solver"] = {{"plugin", c.solver.plugin}, {"options", ojson::parse(c.solver.options.dump())}};
  }
  if (c.identify) out["identify"] = identifyJson(*c.identify);
  if (c.calibrate) out["calibrate"] = calibrateJson(*c.calibrate);
  if (c.trajectory) out["trajectory"] = {{"swing", c.trajectory->swing}, {"impact", toString(c.trajectory->impact)}};
  if (c.validate) out["validate"] = {{"touches", c.validate->touches}};
  if (!c.output.empty()) out["output"] = c.output;
  return out;
}

}  // namespace kincal
