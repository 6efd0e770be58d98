#include "kincal/pipeline.hpp"

#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <limits>

#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/integrator.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/solver_plugin.hpp"
#include "kincal/session.hpp"
#include "kincal/stages.hpp"
#include "kincal/provenance.hpp"
#include "kincal/saturation.hpp"
#include "kincal/status.hpp"
#include "kincal/validate.hpp"

using nlohmann::json;

namespace kincal {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string utcNow() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buffer;
}

/// An estimate of the model's defaults, to calibrate from when identification is left out.
Estimate defaultsEstimate(const ModelDescription& model) {
  Estimate e;
  e.stage = "defaults";
  e.model = model.name;
  const Eigen::VectorXd d = model.defaults();
  for (int i = 0; i < d.size(); ++i) e.lengths_mm[model.parameters[static_cast<std::size_t>(i)].name] = d[i];
  return e;
}

Chain chainOf(const ModelDescription& model, const Estimate* e) {
  Chain chain(model);
  if (!e) return chain;
  for (const auto& [name, value] : e->lengths_mm) {
    if (model.parameterIndex(name) >= 0) chain.setParameter(name, value);
  }
  if (e->joint_offsets_rad.size() == model.dof()) chain.setJointOffsets(e->joint_offsets_rad);
  if (e->joint_scales.size() == model.dof()) chain.setJointScales(e->joint_scales);
  return chain;
}

/// Leaves the touches whose reading is not trustworthy (flagged saturated, not_still or
/// ill_conditioned) out of the estimation: removes them from `recording` into `flags` and from the
/// stages' touch lists. A stage left with too few touches then refuses with its own message.
void leaveOutFlaggedTouches(Recording& recording, std::vector<std::string>& ids_a, std::vector<std::string>* ids_b,
                            std::vector<Touch>& left_out) {
  std::vector<Touch> kept;
  for (Touch& t : recording.touches) {
    std::string why;
    for (const auto& f : t.flags) {
      if (f == "saturated" || f == "not_still" || f == "ill_conditioned") why += (why.empty() ? "" : ", ") + f;
    }
    if (why.empty()) {
      kept.push_back(std::move(t));
      continue;
    }
    recording.flags.push_back("touch \"" + t.id + "\" left out of identify and calibrate: " + why);
    left_out.push_back(t);
    auto drop = [&](std::vector<std::string>& ids) { ids.erase(std::remove(ids.begin(), ids.end(), t.id), ids.end()); };
    drop(ids_a);
    if (ids_b) drop(*ids_b);
  }
  recording.touches = std::move(kept);
}


/// The saturation repair's part of the error at the ball, each through the whole trajectory again
/// (the impact instant may move): the amplitudes' covariance (along the columns of its Cholesky
/// factor); the edges' slopes (the sine shape's figures less the default's, as 1σ); and where
/// inside the stretches the excess lay (the place of its peak). For the place: the figures with the
/// peak at a third (d_e) and at two thirds (d_l) of each stretch, less the default's (the peak in
/// the middle); taking them as linear in the peak's place c and c uniform over the stretch, the
/// covariance is Var(c − ½)/(1/6)² · ½ (d_e d_eᵀ + d_l d_lᵀ) = 1.5 (d_e d_eᵀ + d_l d_lᵀ).
void addRepairToImpactError(RunResult& run, const Chain& chain, const Chain& home, const GyroStream& clipped,
                            const SensorParameters& p, const TrajectoryOptions& options) {
  const SaturationRepair& repair = *run.saturation_repair;
  const PostureIntegrator integrator(home, run.model.gyros, "trajectory (saturation repair)");
  IntegrationRequest request;
  request.sensitivities = false;
  Recording rec = run.recording;  // one copy; each case below sets its swings' angles
  auto figuresWith = [&](const Eigen::VectorXd& A, RepairShape shape) {
    const GyroStream g = repairedStream(clipped, repair.stretches, A, shape);
    const IntegrationResult res =
        integrator.integrate(g, p, request, IntegrationScope{.condition = false});
    for (Swing& sw : rec.swings) {
      if (sw.first_sample >= 0) sw.q = res.q.middleRows(sw.first_sample, sw.q.rows());
    }
    return reconstructTrajectory(chain, rec, options).figures;
  };
  const PathFigures& f0 = run.trajectory->figures;
  const Eigen::VectorXd A = repairAmplitudes(repair, RepairShape::kHermite);
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  double v = 0.0;
  const Eigen::LLT<Eigen::MatrixXd> llt(repair.amplitude_covariance);
  if (llt.info() == Eigen::Success) {
    const Eigen::MatrixXd L = llt.matrixL();
    for (Eigen::Index k = 0; k < L.cols(); ++k) {
      const PathFigures f = figuresWith(A + L.col(k), RepairShape::kHermite);
      const Eigen::Vector3d dx = f.impact_position_mm - f0.impact_position_mm;
      cov += dx * dx.transpose();
      v += (f.impact_speed_mps - f0.impact_speed_mps) * (f.impact_speed_mps - f0.impact_speed_mps);
    }
  }
  addImpactErrorSource(*run.impact_error, "saturation repair", cov, v);
  auto difference = [&](RepairShape shape, Eigen::Vector3d& dx, double& dv) {
    const PathFigures f = figuresWith(repairAmplitudes(repair, shape), shape);
    dx = f.impact_position_mm - f0.impact_position_mm;
    dv = f.impact_speed_mps - f0.impact_speed_mps;
  };
  Eigen::Vector3d ds, de, dl;
  double vs = 0.0, ve = 0.0, vl = 0.0;
  difference(RepairShape::kSine, ds, vs);
  difference(RepairShape::kEarly, de, ve);
  difference(RepairShape::kLate, dl, vl);
  addImpactErrorSource(*run.impact_error, "repair slopes", ds * ds.transpose(), vs * vs);
  addImpactErrorSource(*run.impact_error, "repair shape", 1.5 * (de * de.transpose() + dl * dl.transpose()),
                       1.5 * (ve * ve + vl * vl));
}

}  // namespace

bool RunResult::converged() const {
  return (!identified || identified->report.converged) && (!calibrated || calibrated->report.converged);
}

std::map<std::string, double> RunResult::finalLengths() const {
  if (calibrated) return calibrated->lengths_mm;
  if (identified) return identified->lengths_mm;
  return defaultsEstimate(model).lengths_mm;
}

RunResult runPipeline(const json& doc, const std::string& where, PluginRegistry& registry) {
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::string> problems;
  // plugin_dirs first: the plugin names are checked against what they hold.
  if (doc.is_object() && doc.contains("plugin_dirs") && doc["plugin_dirs"].is_array()) {
    for (std::size_t i = 0; i < doc["plugin_dirs"].size(); ++i) {
      const json& d = doc["plugin_dirs"][i];
      if (!d.is_string()) continue;  // parseRunConfig names it
      try {
        registry.scan(d.get<std::string>(), true);
      } catch (const PluginError& e) {
        problems.push_back(format("/plugin_dirs/%zu: %s", i, e.what()));
      }
    }
  }
  // The plugin names the config gives, so that a registry loading on demand loads those alone.
  auto named = [&doc](const char* key) {
    std::vector<std::string> out;
    if (doc.is_object() && doc.contains(key) && doc[key].is_object() && doc[key].contains("plugin") &&
        doc[key]["plugin"].is_string()) {
      out.push_back(doc[key]["plugin"].get<std::string>());
    }
    return out;
  };
  std::vector<std::string> models = named("model");
  if (!models.empty() && doc.contains("identify") && doc["identify"].is_object() &&
      doc["identify"].contains("stages") && doc["identify"]["stages"].is_array()) {
    for (const json& stage : doc["identify"]["stages"]) {
      if (stage.is_object() && stage.contains("model") && stage["model"].is_string())
        models.push_back(stage["model"].get<std::string>());
    }
  }
  KnownPlugins known{registry.namesChecking(PluginKind::kModel, models),
                     registry.namesChecking(PluginKind::kSolver, named("solver")),
                     registry.namesChecking(PluginKind::kSensor, named("sensor"))};
  RunResult run;
  run.config_where = where;
  run.config = parseRunConfig(doc, known, problems);
  const RunConfig& config = run.config;
  auto isKnown = [](const std::vector<std::string>& names, const std::string& name) {
    return !name.empty() && std::find(names.begin(), names.end(), name) != names.end();
  };
  std::shared_ptr<SolverPlugin> solver;
  if (isKnown(known.solvers, config.solver.plugin)) {
    solver = registry.createAs<SolverPlugin>(PluginKind::kSolver, config.solver.plugin);
    run.solver_version = registry.find(PluginKind::kSolver, config.solver.plugin).version;
    for (auto& p : solver->validateOptions(config.solver.options, "/solver/options")) problems.push_back(p);
  }
  bool model_ok = false;
  if (isKnown(known.models, config.model.plugin)) {
    try {
      run.model = registry.createModel(config.model.plugin)->describe(config.model.options, "/model/options");
      run.model_version = registry.find(PluginKind::kModel, config.model.plugin).version;
      model_ok = true;
      checkModelNames(config, run.model, problems);
    } catch (const ConfigError& e) {
      problems.push_back(e.what());
    }
  }
  // Staged identification: each stage's model, and its parameter names.
  std::vector<ModelDescription> stage_models;
  if (config.identify) {
    for (std::size_t k = 0; k < config.identify->stages.size(); ++k) {
      const auto& stage = config.identify->stages[k];
      if (!isKnown(known.models, stage.model.name)) continue;
      ModelDescription m = registry.createModel(stage.model.name)->describe(json::object(), "/identify/stages");
      for (std::size_t i = 0; i < stage.free.size(); ++i) {
        if (m.parameterIndex(stage.free[i]) < 0) {
          problems.push_back(format("/identify/stages/%zu/free/%zu: unknown parameter \"%s\"; known: %s", k, i,
                                    stage.free[i].c_str(), m.parameterList().c_str()));
        }
      }
      stage_models.push_back(std::move(m));
    }
  }
  std::vector<std::string> held_out;  // the validate stage's touches, out of identify and calibrate
  // The recording: only when what it depends on is good, so its errors are not noise.
  if (model_ok && isKnown(known.sensors, config.sensor.plugin)) {
    const auto sensor = registry.createAs<SensorPlugin>(PluginKind::kSensor, config.sensor.plugin);
    run.sensor_version = registry.find(PluginKind::kSensor, config.sensor.plugin).version;
    try {
      run.recording = sensor->read(run.model, config.sensor.options, "/sensor");
      checkRecordingNames(config, run.recording, problems);
      if (config.validate && problems.empty())
        held_out = heldOutTouches(*config.validate, run.recording, config.identify, config.calibrate, problems);
      // The prior's stature from the session when the config asks for it ("session", or none given).
      if (run.config.identify && run.config.identify->prior.enabled && run.config.identify->prior.stature_from_session) {
        run.config.identify->prior.stature_mm = sessionStature(run.recording, "/identify/prior/stature_mm");
      }
      if (run.config.calibrate && run.config.calibrate->prior.enabled && run.config.calibrate->prior.stature_from_session) {
        run.config.calibrate->prior.stature_mm = sessionStature(run.recording, "/calibrate/prior/stature_mm");
      }
    } catch (const ConfigError& e) {
      // Listed with the others; any other failure to read stands alone.
      problems.push_back(e.what());
    }
  }
  throwConfigProblems(where, problems);

  const Estimate* last = nullptr;
  std::vector<std::string> no_ids;
  IdentifyOptions identify_options = config.identify ? *config.identify : IdentifyOptions{};
  CalibrateOptions calibrate_options = config.calibrate ? *config.calibrate : CalibrateOptions{};
  {
    const bool listed_i = !identify_options.touches.empty(), listed_c = !calibrate_options.touches.empty();
    leaveOutFlaggedTouches(run.recording, config.identify ? identify_options.touches : no_ids,
                           config.calibrate ? &calibrate_options.touches : nullptr, run.left_out_touches);
    if ((config.identify && listed_i && identify_options.touches.empty()) ||
        (config.calibrate && listed_c && calibrate_options.touches.empty())) {
      // Say why, with the sensor's own sentences about those touches.
      std::string why;
      for (const Touch& t : run.left_out_touches) {
        const std::string prefix = "touch \"" + t.id + "\": ";
        for (const auto& f : run.recording.flags) {
          if (f.compare(0, prefix.size(), prefix) == 0) why += "; " + f;
        }
      }
      throw IdentifiabilityError(std::string(config.identify && listed_i && identify_options.touches.empty()
                                                 ? "identify"
                                                 : "calibrate") +
                                 ": every touch listed was left out as untrustworthy" +
                                 (why.empty() ? std::string(" (see the recording's flags)") : why));
    }
  }
  const std::vector<Touch> estimation_touches = withoutTouches(run.recording.touches, held_out);
  if (config.identify) {
    IdentifyOptions o = identify_options;
    for (std::size_t k = 0; k < o.stages.size(); ++k) o.stages[k].model = stage_models[k];
    run.identified = identify(run.model, estimation_touches, o, *solver);
    last = &*run.identified;
  }
  if (config.calibrate) {
    const Estimate from = last ? *last : defaultsEstimate(run.model);
    const GyroStream* gyro = run.recording.gyro ? &*run.recording.gyro : nullptr;
    // Zero returns behind saturated rows do not see the posture truly: left to the repair below.
    run.calibrated = calibrate(run.model, estimation_touches, from, calibrate_options, *solver, gyro,
                               gyro ? returnsClearOfSaturation(*gyro) : std::vector<std::pair<long, long>>{});
    last = &*run.calibrated;
  }
  if (config.validate && last) {
    run.validation = validateTouches(run.model, run.recording, held_out, *last,
                                     run.calibrated ? calibrate_options.noise : identify_options.noise,
                                     calibrate_options.sensor, run.recording.gyro ? &*run.recording.gyro : nullptr);
  }
  // The swing read again from the gyro stream: with the calibrated sensors (gains, zero posture,
  // biases, tilts) and with its saturated rates repaired (kincal/saturation.hpp).
  const int ng = static_cast<int>(run.model.gyros.size());
  const bool sensors_calibrated = run.calibrated && run.calibrated->sensor_parameters.size() > 0;
  const SensorParameters sensor_p =
      sensors_calibrated ? SensorParameters::unpack(run.calibrated->sensor_parameters, run.model.dof(), ng)
                         : SensorParameters::zero(run.model.dof(), ng);
  const Chain home = chainOf(run.model, nullptr);  // the integrator keeps a reference to it
  std::optional<GyroStream> clipped;               // the stream as read, when repaired
  if (config.trajectory && run.recording.gyro) {
    const Swing* swing = nullptr;
    for (const Swing& s : run.recording.swings) {
      if (config.trajectory->swing.empty() ? swing == nullptr : s.id == config.trajectory->swing) swing = &s;
    }
    if (swing && swing->first_sample >= 0) {
      GyroStream& gyro = *run.recording.gyro;
      SaturationRepair repair =
          repairSaturation(home, run.model.gyros, gyro, sensor_p, swing->first_sample,
                           swing->first_sample + static_cast<long>(swing->q.rows()), gyro.zero_returns,
                           calibrate_options.sensor.zero_return_sigma_rad, "trajectory (saturation repair)");
      if (repair.needed) {
        if (repair.repaired) {
          clipped = gyro;
          gyro = repairedStream(*clipped, repair.stretches, repairAmplitudes(repair, RepairShape::kHermite),
                                RepairShape::kHermite);
        }
        run.saturation_repair = std::move(repair);
      }
    }
  }
  if (run.recording.gyro && (sensors_calibrated || clipped)) {
    const PostureIntegrator integrator(home, run.model.gyros, "trajectory");
    IntegrationRequest request;
    request.sensitivities = false;
    const IntegrationResult res = integrator.integrate(*run.recording.gyro, sensor_p, request,
                                                       IntegrationScope{.condition = false});
    for (Swing& swing : run.recording.swings) {
      if (swing.first_sample < 0) continue;
      swing.q = res.q.middleRows(swing.first_sample, swing.q.rows());
    }
  }
  if (config.trajectory) {
    const Chain chain = chainOf(run.model, last);
    run.trajectory = reconstructTrajectory(chain, run.recording, *config.trajectory);
    if (clipped) {
      for (std::string& flag : run.trajectory->flags) {
        const std::size_t at = flag.find(" are saturated: the impact speed");
        if (at != std::string::npos) {
          flag = flag.substr(0, at) + " are saturated and repaired from the return to the zero posture after the swing "
                                      "(kincal/saturation.hpp): the angles there are reconstructed, not measured";
        }
      }
    }
    if (last) {
      long first_sample = -1;
      for (const Swing& swing : run.recording.swings) {
        if (swing.id == run.trajectory->swing) first_sample = swing.first_sample;
      }
      const GyroStream* gyro = run.recording.gyro ? &*run.recording.gyro : nullptr;
      run.impact_error = impactError(chain, run.model, *last, *run.trajectory, gyro, first_sample,
                                     "trajectory (error at the ball)");
      if (clipped && run.impact_error->known) {
        addRepairToImpactError(run, chain, home, *clipped, sensor_p, *config.trajectory);
      }
    }
  }
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return run;
}

Eigen::VectorXd estimateTruth(const Estimate& e, const std::optional<Truth>& truth, const ModelDescription& model) {
  if (!truth) return {};
  Eigen::VectorXd out = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(e.names.size()), kNaN);
  for (std::size_t i = 0; i < e.names.size(); ++i) {
    const std::string& name = e.names[i];
    const auto it = truth->lengths_mm.find(name);
    if (it != truth->lengths_mm.end()) {
      out[static_cast<Eigen::Index>(i)] = it->second;
      continue;
    }
    for (int k = 0; k < model.dof(); ++k) {
      const std::string& joint = model.joints[static_cast<std::size_t>(k)].name;
      if (name == "offset_" + joint && truth->joint_offsets_rad.size() == model.dof())
        out[static_cast<Eigen::Index>(i)] = truth->joint_offsets_rad[k];
      if (name == "scale_" + joint && truth->joint_scales.size() == model.dof())
        out[static_cast<Eigen::Index>(i)] = truth->joint_scales[k];
      if (name == "zero_" + joint && truth->joint_offsets_rad.size() == model.dof())
        out[static_cast<Eigen::Index>(i)] = truth->joint_offsets_rad[k];
    }
    for (const auto& [gyro, scale] : truth->gyro_scales) {
      if (name == "gyro_scale_" + gyro) out[static_cast<Eigen::Index>(i)] = scale;
    }
  }
  return out;
}

ResultGroup estimateTree(const Estimate& e, const std::optional<Truth>& truth, const ModelDescription& model,
                         const std::string& solver_version) {
  ResultGroup g;
  // Units per name: lengths mm, offsets rad, scales 1.
  std::string units = "mm";
  for (const auto& n : e.names) {
    if (n.rfind("offset_", 0) == 0 || n.rfind("scale_", 0) == 0) units = "mm, rad or 1 by name (see names)";
  }
  g.datasets["names"] = ResultValue::stringList(e.names);
  g.datasets["values"] = ResultValue::vector(e.values, units);
  g.datasets["sigma"] = ResultValue::vector(e.sigma, units);
  g.datasets["initial"] = ResultValue::vector(e.initial, units);
  if (truth) g.datasets["truth"] = ResultValue::vector(estimateTruth(e, truth, model), units);
  g.datasets["covariance"] = ResultValue::matrix(e.covariance, "product of the names' units");
  g.datasets["correlation"] = ResultValue::matrix(e.correlation, "1");
  g.datasets["singular_values"] = ResultValue::vector(e.singular_values, "1 (column-scaled Jacobian)");
  g.datasets["residuals"] = ResultValue::matrix(e.residuals_mm, "mm");
  g.datasets["touch_ids"] = ResultValue::stringList(e.touch_ids);
  {
    std::vector<long long> at_bound(e.names.size(), 0);
    for (std::size_t i = 0; i < e.at_bound.size() && i < at_bound.size(); ++i) at_bound[i] = e.at_bound[i];
    g.datasets["at_bound"] = ResultValue::integers(at_bound, "1 (-1 lower bound, +1 upper, 0 inside)");
  }
  std::vector<std::string> length_names;
  Eigen::VectorXd lengths(static_cast<Eigen::Index>(model.parameters.size()));
  for (std::size_t i = 0; i < model.parameters.size(); ++i) {
    length_names.push_back(model.parameters[i].name);
    const auto it = e.lengths_mm.find(model.parameters[i].name);
    lengths[static_cast<Eigen::Index>(i)] = it == e.lengths_mm.end() ? kNaN : it->second;
  }
  g.datasets["lengths"] = ResultValue::vector(lengths, "mm");
  if (e.joint_offsets_rad.size() > 0) g.datasets["joint_offsets"] = ResultValue::vector(e.joint_offsets_rad, "rad");
  if (e.joint_scales.size() > 0) g.datasets["joint_scales"] = ResultValue::vector(e.joint_scales, "1");
  auto& a = g.attributes;
  a["solver"] = ResultValue::text(e.report.solver);
  a["solver_version"] = ResultValue::text(solver_version);
  a["converged"] = ResultValue::integer(e.report.converged ? 1 : 0);
  a["termination"] = ResultValue::text(e.report.termination);
  a["iterations"] = ResultValue::integer(e.report.iterations);
  a["evaluations"] = ResultValue::integer(e.report.evaluations);
  a["initial_cost"] = ResultValue::number(e.report.initial_cost);
  a["final_cost"] = ResultValue::number(e.report.final_cost);
  a["seconds"] = ResultValue::number(e.report.seconds);
  a["condition"] = ResultValue::number(e.condition);
  a["o1"] = ResultValue::number(e.o1);
  a["o3"] = ResultValue::number(e.o3);
  a["sigma2"] = ResultValue::number(e.sigma2);
  a["equations"] = ResultValue::integer(e.equations);
  a["unknowns"] = ResultValue::integer(e.unknowns);
  a["noise_model_known"] = ResultValue::integer(e.noise_model_known ? 1 : 0);
  a["any_at_bound"] = ResultValue::integer(e.anyAtBound() ? 1 : 0);
  a["chi2"] = ResultValue::number(e.chi2);
  if (e.passes >= 0) a["passes"] = ResultValue::integer(e.passes);
  if (e.sensor_parameters.size() > 0) {
    g.datasets["sensor_parameters"] =
        ResultValue::vector(e.sensor_parameters, "rad (zero posture), 1 (gains), rad/s (biases), rad (axis tilts): the integrator's pack order");
    g.datasets["sensor_unobserved"] = ResultValue::stringList(e.sensor_unobserved);
  }
  return g;
}

namespace {

void figuresAttributes(const PathFigures& f, const std::string& prefix, ResultGroup& g) {
  auto& a = g.attributes;
  a[prefix + "impact_index"] = ResultValue::integer(f.impact_index);
  a[prefix + "impact_position"] = ResultValue::vector3(f.impact_position_mm, "mm");
  a[prefix + "impact_fraction"] = ResultValue::number(f.impact_fraction);
  a[prefix + "miss_mm"] = ResultValue::number(f.miss_mm);
  a[prefix + "miss_at_impact_mm"] = ResultValue::number(f.miss_at_impact_mm);
  a[prefix + "impact_speed_mps"] = ResultValue::number(f.impact_speed_mps);
  a[prefix + "impact_speed_mph"] = ResultValue::number(f.impact_speed_mph);
  a[prefix + "peak_speed_mps"] = ResultValue::number(f.peak_speed_mps);
  a[prefix + "top_index"] = ResultValue::integer(f.top_index);
  a[prefix + "swing_plane_deg"] = ResultValue::number(f.swing_plane_deg);
  a[prefix + "swing_plane_normal"] = ResultValue::vector3(f.plane_normal);
}

}  // namespace

ResultGroup resultTree(const RunResult& run, const std::string& result_file) {
  ResultGroup root;
  root.attributes["kincal_version"] = ResultValue::text(KINCAL_VERSION);
  root.attributes["schema_version"] = ResultValue::integer(kConfigSchemaVersion);
  root.attributes["created_utc"] = ResultValue::text(utcNow());
  root.attributes["config"] = ResultValue::text(run.config.document.dump(2));
  root.attributes["seconds"] = ResultValue::number(run.seconds);
  root.attributes["converged"] = ResultValue::integer(run.converged() ? 1 : 0);

  const Recording& rec = run.recording;
  ResultGroup& input = root.groups["input"];
  input.attributes["session"] = ResultValue::text(rec.session);
  input.attributes["subject"] = ResultValue::text(rec.subject);
  input.attributes["sensor_plugin"] = ResultValue::text(run.config.sensor.plugin);
  input.attributes["sensor_version"] = ResultValue::text(run.sensor_version);
  std::vector<std::string> files, digests;
  for (const auto& f : rec.files) {
    files.push_back(f.path);
    digests.push_back(f.sha256);
  }
  input.datasets["files"] = ResultValue::stringList(files);
  input.datasets["sha256"] = ResultValue::stringList(digests);
  input.datasets["joint_names"] = ResultValue::stringList(rec.joint_names);
  input.datasets["flags"] = ResultValue::stringList(rec.flags);
  if (rec.ball_mm) input.attributes["ball"] = ResultValue::vector3(*rec.ball_mm, "mm");
  if (rec.subject_info) {
    // The session's subject_info: scalar datasets with their units, the handedness as an attribute.
    ResultGroup& si = input.groups["subject_info"];
    auto scalar = [&si](const char* name, const std::optional<double>& v, const char* units) {
      if (!v) return;
      ResultValue value = ResultValue::number(*v);
      value.units = units;
      si.datasets[name] = value;
    };
    scalar("stature", rec.subject_info->stature_mm, "mm");
    scalar("body_mass", rec.subject_info->body_mass_kg, "kg");
    scalar("club_length", rec.subject_info->club_length_mm, "mm");
    if (!rec.subject_info->handedness.empty()) si.attributes["handedness"] = ResultValue::text(rec.subject_info->handedness);
  }
  {
    ResultGroup& t = input.groups["touches"];
    const auto n = static_cast<Eigen::Index>(rec.touches.size());
    const int dof = run.model.dof();
    std::vector<std::string> ids, points;
    Eigen::MatrixXd targets(n, 3), q(n, dof), spread = Eigen::MatrixXd::Constant(n, dof, kNaN);
    Eigen::VectorXd time(n), sigma(n);
    std::vector<long long> home;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Touch& touch = rec.touches[static_cast<std::size_t>(i)];
      ids.push_back(touch.id);
      points.push_back(touch.point);
      targets.row(i) = touch.target_mm.transpose();
      if (touch.q.size() == dof) {
        q.row(i) = touch.q.transpose();
      } else {
        q.row(i).setConstant(kNaN);
      }
      if (touch.q_spread.size() == dof) spread.row(i) = touch.q_spread.transpose();
      time[i] = touch.t_s;
      sigma[i] = touch.position_sigma_mm;
      home.push_back(touch.wrist_at_home ? 1 : 0);
    }
    t.datasets["ids"] = ResultValue::stringList(ids);
    t.datasets["points"] = ResultValue::stringList(points);
    t.datasets["targets"] = ResultValue::matrix(targets, "mm");
    t.datasets["q"] = ResultValue::matrix(q, "rad");
    t.datasets["q_spread"] = ResultValue::matrix(spread, "rad");
    t.datasets["t"] = ResultValue::vector(time, "s");
    t.datasets["position_sigma"] = ResultValue::vector(sigma, "mm");
    t.datasets["wrist_at_home"] = ResultValue::integers(home, "1");
  }

  ResultGroup& model = root.groups["model"];
  model.attributes["name"] = ResultValue::text(run.model.name);
  model.attributes["version"] = ResultValue::text(run.model_version);
  {
    // The DH table of the final model (calibrated lengths, offsets added to home).
    const Estimate* last = run.calibrated ? &*run.calibrated : run.identified ? &*run.identified : nullptr;
    Chain chain(run.model);
    for (const auto& [name, value] : run.finalLengths()) {
      if (run.model.parameterIndex(name) >= 0) chain.setParameter(name, value);
    }
    if (last && last->joint_offsets_rad.size() == run.model.dof()) chain.setJointOffsets(last->joint_offsets_rad);
    Eigen::MatrixXd dh(run.model.dof(), 5);
    std::vector<std::string> joints;
    for (int k = 0; k < run.model.dof(); ++k) {
      const DhJoint& j = run.model.joints[static_cast<std::size_t>(k)];
      dh.row(k) << chain.d(k), chain.a(k), j.alpha, j.home + chain.jointOffsets()[k], k + 1;
      joints.push_back(j.name);
    }
    model.datasets["dh"] = ResultValue::matrix(dh, "mm, mm, rad, rad, 1 (d, a, alpha, home, joint)");
    model.datasets["joint_names"] = ResultValue::stringList(joints);
    std::vector<std::string> names;
    Eigen::VectorXd values(static_cast<Eigen::Index>(run.model.parameters.size()));
    for (std::size_t i = 0; i < run.model.parameters.size(); ++i) {
      names.push_back(run.model.parameters[i].name);
      values[static_cast<Eigen::Index>(i)] = chain.parameters()[static_cast<Eigen::Index>(i)];
    }
    model.datasets["parameter_names"] = ResultValue::stringList(names);
    model.datasets["parameters"] = ResultValue::vector(values, "mm");
  }
  if (run.identified) root.groups["identify"] = estimateTree(*run.identified, rec.truth, run.model, run.solver_version);
  if (run.calibrated) root.groups["calibrate"] = estimateTree(*run.calibrated, rec.truth, run.model, run.solver_version);
  // The anthropometric prior's stature as used, and where it came from ("session" or "config").
  auto prior = [&root](const char* stage, const PriorOptions& p) {
    if (!p.enabled || !root.groups.count(stage)) return;
    ResultValue value = ResultValue::number(p.stature_mm);
    value.units = "mm";
    root.groups[stage].datasets["prior_stature"] = value;
    root.groups[stage].attributes["prior_stature_from"] = ResultValue::text(p.stature_from_session ? "session" : "config");
  };
  if (run.config.identify) prior("identify", run.config.identify->prior);
  if (run.config.calibrate) prior("calibrate", run.config.calibrate->prior);
  if (run.trajectory) {
    const Trajectory& tr = *run.trajectory;
    ResultGroup& g = root.groups["trajectory"];
    g.attributes["swing"] = ResultValue::text(tr.swing);
    g.datasets["t"] = ResultValue::vector(tr.t_s, "s");
    g.datasets["q"] = ResultValue::matrix(tr.q, "rad");
    g.datasets["club_head"] = ResultValue::matrix(tr.club_head_mm, "mm");
    g.datasets["speed"] = ResultValue::vector(tr.speed_mps, "m/s");
    g.attributes["ball"] = ResultValue::vector3(tr.ball_mm ? *tr.ball_mm : Eigen::Vector3d::Constant(kNaN), "mm");
    g.attributes["impact_rule"] = ResultValue::text(toString(run.config.trajectory->impact));
    figuresAttributes(tr.figures, "", g);
    g.datasets["flags"] = ResultValue::stringList(tr.flags);
    g.attributes["analysed_samples"] = ResultValue::integer(tr.analysed);
    if (tr.truth_known) {
      g.datasets["truth_club_head"] = ResultValue::matrix(tr.truth_club_head_mm, "mm");
      g.datasets["truth_speed"] = ResultValue::vector(tr.truth_speed_mps, "m/s");
      g.datasets["errors"] = ResultValue::vector(tr.errors_mm, "mm");
      figuresAttributes(tr.truth_figures, "truth_", g);
      g.attributes["rms_error_mm"] = ResultValue::number(tr.rms_error_mm);
      g.attributes["max_error_mm"] = ResultValue::number(tr.max_error_mm);
      g.attributes["impact_speed_error_mps"] =
          ResultValue::number(tr.figures.impact_speed_mps - tr.truth_figures.impact_speed_mps);
      g.attributes["miss_error_mm"] = ResultValue::number(tr.figures.miss_mm - tr.truth_figures.miss_mm);
      g.attributes["swing_plane_error_deg"] =
          ResultValue::number(tr.figures.swing_plane_deg - tr.truth_figures.swing_plane_deg);
    }
    if (run.impact_error && run.impact_error->known) {
      const ImpactError& ie = *run.impact_error;
      ResultGroup& u = g.groups["impact_error"];
      u.attributes["miss_sigma_mm"] = ResultValue::number(ie.miss_sigma_mm);
      u.attributes["position_sigma_mm"] = ResultValue::number(ie.position_sigma_mm);
      u.attributes["speed_sigma_mps"] = ResultValue::number(ie.speed_sigma_mps);
      u.attributes["path_direction"] = ResultValue::vector3(ie.path_direction, "1");
      u.datasets["position_covariance"] = ResultValue::matrix(ie.position_covariance_mm2, "mm^2");
      u.datasets["across_covariance"] = ResultValue::matrix(ie.across_covariance_mm2, "mm^2");
      std::vector<std::string> names;
      Eigen::VectorXd miss(static_cast<Eigen::Index>(ie.sources.size())), pos(miss.size()), speed(miss.size()),
          share(miss.size());
      for (std::size_t k = 0; k < ie.sources.size(); ++k) {
        const auto i = static_cast<Eigen::Index>(k);
        names.push_back(ie.sources[k].name);
        miss[i] = ie.sources[k].miss_sigma_mm;
        pos[i] = ie.sources[k].position_sigma_mm;
        speed[i] = ie.sources[k].speed_sigma_mps;
        share[i] = ie.sources[k].share;
      }
      u.datasets["source_names"] = ResultValue::stringList(names);
      u.datasets["source_miss_sigma"] = ResultValue::vector(miss, "mm");
      u.datasets["source_position_sigma"] = ResultValue::vector(pos, "mm");
      u.datasets["source_speed_sigma"] = ResultValue::vector(speed, "m/s");
      u.datasets["source_share"] = ResultValue::vector(share, "1 (part of the miss variance)");
      u.datasets["notes"] = ResultValue::stringList(ie.notes);
      if (tr.truth_known) {
        // How far the estimated miss is from the truth across the path, in its predicted σ.
        u.attributes["across_mahalanobis2"] = ResultValue::number(acrossPathMahalanobis2(
            tr.figures.impact_position_mm - tr.truth_figures.impact_position_mm, ie.position_covariance_mm2,
            ie.path_direction));
      }
    }
  }
  if (run.saturation_repair && root.groups.count("trajectory")) {
    const SaturationRepair& r = *run.saturation_repair;
    ResultGroup& u = root.groups["trajectory"].groups["saturation_repair"];
    u.attributes["repaired"] = ResultValue::integer(r.repaired ? 1 : 0);
    u.attributes["reason"] = ResultValue::text(r.reason);
    u.attributes["shape"] = ResultValue::text("hermite (the neighbours' values and slopes + A 16 u^2 (1-u)^2)");
    u.attributes["return_sigma_rad"] = ResultValue::number(r.return_sigma_rad);
    const Eigen::VectorXd& t = run.recording.gyro->t_s;
    if (r.return_rows.first >= 0) {
      u.attributes["return_window_s"] =
          ResultValue::vector((Eigen::VectorXd(2) << t[r.return_rows.first], t[r.return_rows.second - 1]).finished(), "s");
    }
    if (r.repaired) {
      u.attributes["chi2"] = ResultValue::number(r.chi2);
      u.attributes["chi2_dof"] = ResultValue::integer(r.chi2_dof);
      u.datasets["return_residual_before"] = ResultValue::vector(r.return_residual_before_rad, "rad");
      u.datasets["return_residual"] = ResultValue::vector(r.return_residual_rad, "rad");
      u.datasets["amplitude_covariance"] = ResultValue::matrix(r.amplitude_covariance, "(rad/s)^2");
    }
    const auto k = static_cast<Eigen::Index>(r.stretches.size());
    std::vector<std::string> gyros;
    Eigen::VectorXd start(k), end(k), amplitude(k), sigma(k), sine(k), early(k), late(k), peak(k), sign(k);
    for (Eigen::Index i = 0; i < k; ++i) {
      const SaturatedStretch& st = r.stretches[static_cast<std::size_t>(i)];
      gyros.push_back(run.model.gyros[static_cast<std::size_t>(st.gyro)].name);
      start[i] = t[st.first];
      end[i] = t[st.last - 1];
      amplitude[i] = st.amplitude_rad_s;
      sigma[i] = st.sigma_rad_s;
      sine[i] = st.sine_amplitude_rad_s;
      early[i] = st.early_amplitude_rad_s;
      late[i] = st.late_amplitude_rad_s;
      peak[i] = st.peak_rad_s;
      sign[i] = st.sign;
    }
    u.datasets["gyro"] = ResultValue::stringList(gyros);
    u.datasets["start_s"] = ResultValue::vector(start, "s (first saturated sample)");
    u.datasets["end_s"] = ResultValue::vector(end, "s (last saturated sample)");
    u.datasets["side"] = ResultValue::vector(sign, "1 (+1 upper limit, -1 lower)");
    u.datasets["amplitude"] = ResultValue::vector(amplitude, "rad/s");
    u.datasets["amplitude_sigma"] = ResultValue::vector(sigma, "rad/s");
    u.datasets["amplitude_alternative"] = ResultValue::vector(sine, "rad/s (first-order slopes + A sin(pi u))");
    u.datasets["amplitude_early"] = ResultValue::vector(early, "rad/s (the excess peaking at a third: A 27/4 u (1-u)^2)");
    u.datasets["amplitude_late"] = ResultValue::vector(late, "rad/s (the excess peaking at two thirds: A 27/4 u^2 (1-u))");
    u.datasets["peak"] = ResultValue::vector(peak, "rad/s (largest |repaired rate|)");
  }
  if (run.validation) root.groups["validate"] = validationTree(*run.validation);
  root.groups["status"] = statusTree(assessRun(run));
  addProvenance(run, root, result_file);
  return root;
}

namespace {

void estimateSummary(const Estimate& e, const std::optional<Truth>& truth, const ModelDescription& model,
                     std::string& out) {
  const Eigen::VectorXd t = estimateTruth(e, truth, model);
  double worst_z = 0.0, worst_length_z = 0.0;
  int compared = 0;
  out += format("%s (%s, %s): %s\n", e.stage.c_str(), e.report.solver.c_str(),
                e.report.converged ? "converged" : "NOT converged", e.report.termination.c_str());
  for (std::size_t i = 0; i < e.names.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    const bool length = model.parameterIndex(e.names[i]) >= 0;
    const char* unit = length ? "mm"
                       : (e.names[i].rfind("scale_", 0) == 0 || e.names[i].rfind("gyro_scale_", 0) == 0) ? ""
                       : e.names[i].rfind("gyro_bias_", 0) == 0 ? "rad/s"
                       : e.names[i].rfind("gyro_tilt", 0) == 0  ? "rad"
                                                                : "rad";
    std::string line = format("  %-24s %12.4f ± %-9.4f %s", e.names[i].c_str(), e.values[k], e.sigma[k], unit);
    if (t.size() > 0 && std::isfinite(t[k])) {
      line += format("   truth %12.4f   error %+.4f", t[k], e.values[k] - t[k]);
      if (e.sigma[k] > 0 && std::isfinite(e.sigma[k])) {
        const double z = std::abs(e.values[k] - t[k]) / e.sigma[k];
        worst_z = std::max(worst_z, z);
        if (length) worst_length_z = std::max(worst_length_z, z);
        ++compared;
      }
    }
    const int bound = i < e.at_bound.size() ? e.at_bound[i] : 0;
    if (bound != 0) line += bound < 0 ? "   AT BOUND (lower; σ not valid)" : "   AT BOUND (upper; σ not valid)";
    out += line + "\n";
  }
  if (e.sensor_parameters.size() > 0) {
    out += format("  sensors self-calibrated: the session integrated %d times with the estimated sensor parameters\n",
                  e.passes);
    if (!e.sensor_unobserved.empty()) {
      std::string list;
      for (const auto& n : e.sensor_unobserved) list += (list.empty() ? "" : ", ") + n;
      out += "  not observed by this protocol (left nominal): " + list + "\n";
    }
  }
  if (e.anyAtBound()) {
    out += "  AT BOUND: a value ended on its bound, so the solve is a constrained minimum and its σ and "
           "covariance are not valid (hint: more or better-spread touches, or fix that parameter)\n";
  }
  if (e.noise_model_known && e.chi2 >= 0 && e.equations > e.unknowns) {
    const int dof = e.equations - e.unknowns;
    // χ² with dof degrees of freedom: mean dof, sd √(2 dof); beyond 3 sd the noise model understates
    // the scatter and the σ are too small by about √(χ²/dof).
    const double limit = dof + 3.0 * std::sqrt(2.0 * dof);
    out += format("  chi2 %.2f for %d degrees of freedom: %s\n", e.chi2, dof,
                  e.chi2 <= limit ? "the residuals agree with the noise model"
                                  : format("the residuals are larger than the noise model says; σ understated by about %.1fx",
                                           std::sqrt(e.chi2 / dof)).c_str());
  }
  if (compared > 0) {
    out += format("  against the truth: largest error %.2f σ (lengths %.2f σ): %s\n", worst_z, worst_length_z,
                  worst_z <= 3.0 ? "consistent (every error within 3 σ)" : "NOT consistent (an error beyond 3 σ)");
  }
  out += format("  residual RMS %.4f mm over %zu touches; %d iterations, %.4f s\n",
                e.residuals_mm.size() > 0 ? std::sqrt(e.residuals_mm.squaredNorm() / static_cast<double>(e.residuals_mm.rows()))
                                          : 0.0,
                e.touch_ids.size(), e.report.iterations, e.report.seconds);
}

/// The saturation repair in words: what was clipped, how it was repaired, how well the return fits.
std::string repairSummary(const SaturationRepair& r, const ModelDescription& model, const Recording& rec) {
  const Eigen::VectorXd& t = rec.gyro->t_s;
  std::string out;
  long samples = 0;
  for (const auto& st : r.stretches) samples += st.last - st.first;
  if (!r.repaired) {
    return format("  saturation: %zu stretches (%ld gyro samples) at the limit, NOT repaired: %s\n", r.stretches.size(),
                  samples, r.reason.c_str());
  }
  out += format("  saturation repair  %zu stretches (%ld gyro samples) from the return to the zero posture at t = %.2f s "
                "(repeatability %.4f rad): return residual %.4f rad before, %.4f rad after (chi2 %.2f for %d dof)\n",
                r.stretches.size(), samples, t[r.return_rows.first], r.return_sigma_rad, r.return_residual_before_rad.norm(),
                r.return_residual_rad.norm(), r.chi2, r.chi2_dof);
  for (const auto& st : r.stretches) {
    out += format("    %-22s t = %.3f..%.3f s (%ld samples): peak %7.1f deg/s (limit %.0f), excess %+.2f ± %.2f rad/s\n",
                  model.gyros[static_cast<std::size_t>(st.gyro)].name.c_str(), t[st.first], t[st.last - 1],
                  st.last - st.first, st.peak_rad_s * 180.0 / 3.14159265358979323846,
                  rec.gyro->limit.size() > st.gyro ? rec.gyro->limit[st.gyro] * 180.0 / 3.14159265358979323846 : 0.0,
                  st.amplitude_rad_s, st.sigma_rad_s);
  }
  return out;
}

}  // namespace

std::string runSummary(const RunResult& run) {
  std::string out;
  out += format("session %s (subject %s), model %s, sensor %s, solver %s\n", run.recording.session.c_str(),
                run.recording.subject.c_str(), run.model.name.c_str(), run.config.sensor.plugin.c_str(),
                run.config.solver.plugin.empty() ? "-" : run.config.solver.plugin.c_str());
  auto prior = [&out](const PriorOptions& p) {
    if (p.enabled) {
      out += format("  anthropometric prior at stature %.1f mm (%s)\n", p.stature_mm,
                    p.stature_from_session ? "the session's subject_info" : "the config's");
    }
  };
  if (run.identified) {
    estimateSummary(*run.identified, run.recording.truth, run.model, out);
    if (run.config.identify) prior(run.config.identify->prior);
  }
  if (run.calibrated) {
    estimateSummary(*run.calibrated, run.recording.truth, run.model, out);
    if (run.config.calibrate) prior(run.config.calibrate->prior);
  }
  if (run.trajectory) {
    const Trajectory& t = *run.trajectory;
    const PathFigures& f = t.figures;
    out += format("trajectory (%s, %ld samples): impact at sample %d (t = %.3f s)\n", t.swing.c_str(),
                  static_cast<long>(t.t_s.size()), f.impact_index, t.t_s[f.impact_index]);
    const bool sigma = run.impact_error && run.impact_error->known;
    std::string miss = format("  miss at the ball   %9.2f mm", f.miss_mm);
    if (sigma) miss += format(" ± %.2f mm", run.impact_error->miss_sigma_mm);
    std::string speed = format("  impact speed       %9.2f m/s (%.1f mph)", f.impact_speed_mps, f.impact_speed_mph);
    if (sigma) speed += format(" ± %.3f m/s", run.impact_error->speed_sigma_mps);
    std::string miss_at_impact = format("  miss at impact     %9.2f mm", f.miss_at_impact_mm);
    std::string plane = format("  swing plane        %9.2f deg to the ground", f.swing_plane_deg);
    if (t.truth_known) {
      const PathFigures& g = t.truth_figures;
      miss += format("   truth %8.2f mm", g.miss_mm);
      miss_at_impact += format("   truth %8.2f mm", g.miss_at_impact_mm);
      speed += format("   truth %6.2f m/s, error %+.3f m/s", g.impact_speed_mps, f.impact_speed_mps - g.impact_speed_mps);
      plane += format("   truth %6.2f deg", g.swing_plane_deg);
    }
    out += miss + "\n" + miss_at_impact + "\n" + speed + "\n" + plane + "\n";
    if (run.impact_error && run.impact_error->known) {
      std::string parts;
      for (const auto& src : run.impact_error->sources) {
        parts += format("%s%s %.0f %%", parts.empty() ? "" : ", ", src.name.c_str(), 100.0 * src.share);
      }
      out += format("  error at the ball  ± %.2f mm (1σ of the miss), ± %.2f mm in position; shares: %s\n",
                    run.impact_error->miss_sigma_mm, run.impact_error->position_sigma_mm, parts.c_str());
    }
    if (t.truth_known) {
      out += format("  path error         %9.2f mm RMS, %.2f mm max\n", t.rms_error_mm, t.max_error_mm);
    }
    if (run.saturation_repair) out += repairSummary(*run.saturation_repair, run.model, run.recording);
    for (const auto& flag : t.flags) out += "  WARNING: " + flag + "\n";
  }
  if (run.validation) out += validationSummary(*run.validation);
  out += format("total %.3f s\n", run.seconds);
  return out;
}

}  // namespace kincal
