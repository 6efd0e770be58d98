#include "kincal/config.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/session.hpp"

using nlohmann::json;

namespace kincal {

namespace {

/// The largest count a config may ask for (passes, iterations, touches).
constexpr long long kMaxCount = 1000000;

std::string join(const std::vector<std::string>& items) {
  std::string out;
  for (const auto& s : items) out += (out.empty() ? "" : ", ") + s;
  return out.empty() ? "(none)" : out;
}

std::string shown(const json& j) {
  std::string text = j.dump();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

/// Collects problems while reading a JSON document; every getter returns a fallback when the
/// value is absent or bad.
class Reader {
 public:
  explicit Reader(std::vector<std::string>& problems) : problems_(problems) {}

  void fail(const std::string& ptr, const std::string& what) { problems_.push_back(ptr + ": " + what); }

  /// True when `j` is an object; reports unknown keys.
  bool object(const json& j, const std::string& ptr, const std::vector<std::string>& known) {
    if (!j.is_object()) {
      fail(ptr.empty() ? "/" : ptr, "expected an object, got " + shown(j));
      return false;
    }
    for (const auto& item : j.items()) {
      if (std::find(known.begin(), known.end(), item.key()) == known.end()) {
        fail(ptr + "/" + item.key(), "unknown key; known: " + join(known));
      }
    }
    return true;
  }
  std::string string(const json& j, const std::string& ptr, const std::string& key,
                     const std::string& fallback) {
    if (!j.contains(key)) return fallback;
    if (!j[key].is_string()) {
      fail(ptr + "/" + key, "expected a string, got " + shown(j[key]));
      return fallback;
    }
    return j[key].get<std::string>();
  }
  double number(const json& j, const std::string& ptr, const std::string& key, double fallback) {
    if (!j.contains(key)) return fallback;
    if (!j[key].is_number() || !std::isfinite(j[key].get<double>())) {
      fail(ptr + "/" + key, "expected a number, got " + shown(j[key]));
      return fallback;
    }
    return j[key].get<double>();
  }
  /// An integer in [min, max], checked before it is narrowed (kincal/checked.hpp).
  long long integer(const json& j, const std::string& ptr, const std::string& key, long long fallback,
                    long long min = std::numeric_limits<int>::min(), long long max = std::numeric_limits<int>::max()) {
    if (!j.contains(key)) return fallback;
    long long v = 0;
    const std::string problem = integerProblem(j[key], min, max, v);
    if (!problem.empty()) {
      fail(ptr + "/" + key, problem);
      return fallback;
    }
    return v;
  }
  /// A physical quantity in its documented range (kincal/checked.hpp).
  double quantity(const json& j, const std::string& ptr, const std::string& key, const Quantity& q, double fallback) {
    if (!j.contains(key)) return fallback;
    double v = 0;
    const std::string problem = numberProblem(j[key], q, v);
    if (!problem.empty()) {
      fail(ptr + "/" + key, problem);
      return fallback;
    }
    return v;
  }
  bool boolean(const json& j, const std::string& ptr, const std::string& key, bool fallback) {
    if (!j.contains(key)) return fallback;
    if (!j[key].is_boolean()) {
      fail(ptr + "/" + key, "expected true or false, got " + shown(j[key]));
      return fallback;
    }
    return j[key].get<bool>();
  }
  std::vector<std::string> strings(const json& j, const std::string& ptr, const std::string& key) {
    std::vector<std::string> out;
    if (!j.contains(key)) return out;
    if (!j[key].is_array()) {
      fail(ptr + "/" + key, "expected an array of strings, got " + shown(j[key]));
      return out;
    }
    for (std::size_t i = 0; i < j[key].size(); ++i) {
      if (!j[key][i].is_string()) {
        fail(format("%s/%s/%zu", ptr.c_str(), key.c_str(), i),
             "expected a string, got " + shown(j[key][i]));
      } else {
        out.push_back(j[key][i].get<std::string>());
      }
    }
    return out;
  }
  std::vector<int> integers(const json& j, const std::string& ptr, const std::string& key) {
    std::vector<int> out;
    if (!j.contains(key)) return out;
    if (!j[key].is_array()) {
      fail(ptr + "/" + key, "expected an array of integers, got " + shown(j[key]));
      return out;
    }
    for (std::size_t i = 0; i < j[key].size(); ++i) {
      long long v = 0;
      const std::string problem =
          integerProblem(j[key][i], std::numeric_limits<int>::min(), std::numeric_limits<int>::max(), v);
      if (!problem.empty()) {
        fail(format("%s/%s/%zu", ptr.c_str(), key.c_str(), i), problem);
      } else {
        out.push_back(static_cast<int>(v));
      }
    }
    return out;
  }
  /// The plugin name of `j[key]` checked against `known` (not checked when `known` is empty).
  std::string plugin(const json& j, const std::string& ptr, const char* kind,
                     const std::vector<std::string>& known) {
    if (!j.contains("plugin")) {
      fail(ptr + "/plugin", std::string("missing; expected the ") + kind +
                                " plugin's name (known: " + join(known) + ")");
      return "";
    }
    const std::string name = string(j, ptr, "plugin", "");
    if (!name.empty() && !known.empty() &&
        std::find(known.begin(), known.end(), name) == known.end()) {
      fail(ptr + "/plugin",
           std::string("unknown ") + kind + " plugin \"" + name + "\"; known: " + join(known));
    }
    return name;
  }

 private:
  std::vector<std::string>& problems_;
};

void readNoise(Reader& r, const json& j, const std::string& ptr, NoiseModel& noise) {
  if (!j.contains("noise")) return;
  const std::string at = ptr + "/noise";
  const json& n = j["noise"];
  if (!r.object(n, at,
                {"position_sigma_mm", "angle_sigma_rad", "angle_sigma_floor_rad", "errors_in_variables",
                 "weight_touches"}))
    return;
  noise.position_sigma_mm = r.quantity(n, at, "position_sigma_mm", kSigmaMm, noise.position_sigma_mm);
  noise.angle_sigma_rad = r.number(n, at, "angle_sigma_rad", noise.angle_sigma_rad);
  noise.angle_sigma_floor_rad = r.number(n, at, "angle_sigma_floor_rad", noise.angle_sigma_floor_rad);
  if (noise.angle_sigma_floor_rad < 0) r.fail(at + "/angle_sigma_floor_rad", "expected a number >= 0");
  noise.errors_in_variables = r.boolean(n, at, "errors_in_variables", noise.errors_in_variables);
  noise.weight_touches = r.boolean(n, at, "weight_touches", noise.weight_touches);
  if (noise.angle_sigma_rad < 0) r.fail(at + "/angle_sigma_rad", "expected a number >= 0");
}

void readPrior(Reader& r, const json& j, const std::string& ptr, PriorOptions& prior) {
  if (!j.contains("prior")) return;
  const std::string at = ptr + "/prior";
  const json& p = j["prior"];
  if (!r.object(p, at, {"enabled", "stature_mm", "club_mm", "sigma_scale"})) return;
  prior.enabled = r.boolean(p, at, "enabled", true);
  // A number is the stature (mm); "session" or no stature_mm: the session's subject_info.stature_mm.
  prior.stature_from_session = !p.contains("stature_mm") || (p["stature_mm"].is_string() && p["stature_mm"] == "session");
  if (p.contains("stature_mm") && p["stature_mm"].is_string() && !prior.stature_from_session) {
    r.fail(at + "/stature_mm", "expected a stature in mm (1000..2500) or \"session\" (the session's "
                               "subject_info.stature_mm), got " + p["stature_mm"].dump());
  }
  if (!prior.stature_from_session) prior.stature_mm = r.number(p, at, "stature_mm", prior.stature_mm);
  prior.club_mm = r.quantity(p, at, "club_mm", kPositionMm, prior.club_mm);
  prior.sigma_scale = r.number(p, at, "sigma_scale", prior.sigma_scale);
  if (prior.enabled && !prior.stature_from_session && !(prior.stature_mm >= 1000 && prior.stature_mm <= 2500)) {
    r.fail(at + "/stature_mm", format("expected 1000..2500 mm, got %g", prior.stature_mm));
  }
  if (!(prior.sigma_scale > 0)) r.fail(at + "/sigma_scale", "expected a number > 0");
}

void readLoss(Reader& r, const json& j, const std::string& ptr, RobustLoss& loss) {
  const std::string kind = r.string(j, ptr, "loss", "none");
  if (kind == "none") {
    loss.kind = LossKind::kNone;
  } else if (kind == "huber") {
    loss.kind = LossKind::kHuber;
  } else if (kind == "cauchy") {
    loss.kind = LossKind::kCauchy;
  } else {
    r.fail(ptr + "/loss", "unknown loss \"" + kind + "\"; expected none, huber, cauchy");
  }
  loss.scale = r.number(j, ptr, "loss_scale", loss.scale);
  if (!(loss.scale > 0)) r.fail(ptr + "/loss_scale", "expected a number > 0");
}

/// True when the stage is present and not switched off (`false` or null leave it out).
bool stageOn(Reader& r, const json& doc, const std::string& key) {
  if (!doc.contains(key)) return false;
  const json& j = doc[key];
  if (j.is_null() || (j.is_boolean() && !j.get<bool>())) return false;
  if (j.is_boolean()) {
    r.fail("/" + key, "expected an object, or false to leave the stage out, got true");
    return false;
  }
  return true;
}

IdentifyOptions readIdentify(Reader& r, const json& j, const KnownPlugins& known) {
  IdentifyOptions o;
  const std::string at = "/identify";
  if (!r.object(j, at,
                {"method", "touches", "free", "stages", "passes", "max_passes",
                 "pass_tolerance_mm", "initial", "prior", "noise", "loss", "loss_scale"}))
    return o;
  o.method = r.string(j, at, "method", o.method);
  if (o.method != "direct" && o.method != "staged") {
    r.fail(at + "/method", "unknown method \"" + o.method + "\"; expected direct, staged");
  }
  o.touches = r.strings(j, at, "touches");
  o.free = r.strings(j, at, "free");
  if (j.contains("free") && j["free"].is_array() && j["free"].empty()) {
    r.fail(at + "/free", "frees nothing; expected the names of the lengths to identify (hint: leave the key out to "
                         "identify every length of the model)");
  }
  o.passes = static_cast<int>(r.integer(j, at, "passes", o.passes, 0, kMaxCount));
  o.max_passes = static_cast<int>(r.integer(j, at, "max_passes", o.max_passes, 1, kMaxCount));
  o.pass_tolerance_mm = r.number(j, at, "pass_tolerance_mm", o.pass_tolerance_mm);
  if (!(o.pass_tolerance_mm > 0)) r.fail(at + "/pass_tolerance_mm", "expected a number > 0");
  if (j.contains("initial")) {
    const std::string ia = at + "/initial";
    const json& i = j["initial"];
    if (r.object(i, ia, {"source", "values_mm", "stature_mm", "club_mm"})) {
      const std::string source = r.string(i, ia, "source", "defaults");
      if (source == "defaults") {
        o.initial.source = InitialSource::kDefaults;
      } else if (source == "config") {
        o.initial.source = InitialSource::kConfig;
      } else if (source == "stature") {
        o.initial.source = InitialSource::kStature;
      } else {
        r.fail(ia + "/source",
               "unknown initial guess source \"" + source + "\"; expected defaults, config, stature");
      }
      o.initial.stature_mm = r.number(i, ia, "stature_mm", o.initial.stature_mm);
      o.initial.club_mm = r.quantity(i, ia, "club_mm", kPositionMm, o.initial.club_mm);
      if (i.contains("values_mm")) {
        if (!i["values_mm"].is_object()) {
          r.fail(ia + "/values_mm", "expected an object {name: mm}, got " + shown(i["values_mm"]));
        } else {
          for (const auto& item : i["values_mm"].items()) {
            double v = 0;
            const std::string problem = numberProblem(item.value(), kPositionMm, v);
            if (!problem.empty()) {
              r.fail(ia + "/values_mm/" + item.key(), problem);
            } else {
              o.initial.values_mm[item.key()] = v;
            }
          }
        }
      }
      if (o.initial.source == InitialSource::kStature &&
          !(o.initial.stature_mm >= 1000 && o.initial.stature_mm <= 2500)) {
        r.fail(ia + "/stature_mm", format("expected 1000..2500 mm, got %g", o.initial.stature_mm));
      }
      if (o.initial.source == InitialSource::kConfig && o.initial.values_mm.empty()) {
        r.fail(ia + "/values_mm", "the \"config\" source needs values (hint: give them or use defaults)");
      }
    }
  }
  readPrior(r, j, at, o.prior);
  readNoise(r, j, at, o.noise);
  readLoss(r, j, at, o.loss);
  if (j.contains("stages")) {
    if (o.method != "staged") {
      r.fail(at + "/stages", "only the staged method takes stages (hint: set method to staged)");
    }
    if (!j["stages"].is_array()) {
      r.fail(at + "/stages", "expected an array of {model, free, touches}, got " + shown(j["stages"]));
    } else {
      for (std::size_t k = 0; k < j["stages"].size(); ++k) {
        const std::string sa = format("%s/stages/%zu", at.c_str(), k);
        const json& s = j["stages"][k];
        if (!r.object(s, sa, {"model", "free", "touches"})) continue;
        IdentifyStage stage;
        stage.model.name = r.string(s, sa, "model", "");
        if (stage.model.name.empty()) r.fail(sa + "/model", "missing; expected a model plugin name");
        if (!stage.model.name.empty() && !known.models.empty() &&
            std::find(known.models.begin(), known.models.end(), stage.model.name) == known.models.end()) {
          r.fail(sa + "/model", "unknown model plugin \"" + stage.model.name + "\"; known: " + join(known.models));
        }
        stage.free = r.strings(s, sa, "free");
        if (stage.free.empty()) r.fail(sa + "/free", "frees nothing; expected parameter names");
        stage.touches = r.strings(s, sa, "touches");
        o.stages.push_back(std::move(stage));
      }
    }
  }
  return o;
}

CalibrateOptions readCalibrate(Reader& r, const json& j) {
  CalibrateOptions o;
  const std::string at = "/calibrate";
  if (!r.object(j, at,
                {"touches", "free", "joint_offsets", "joint_scales", "min_touches", "include_identify_touches",
                 "prior", "noise", "loss", "loss_scale", "sensor"}))
    return o;
  if (j.contains("sensor")) {
    const std::string sp = at + "/sensor";
    const json& sj = j["sensor"];
    if (r.object(sj, sp,
                 {"zero_posture", "gyro_scales", "gyro_biases", "gyro_tilts", "scale_prior_sigma",
                  "zero_prior_sigma_rad", "bias_prior_sigma", "tilt_prior_sigma_rad", "zero_returns",
                  "zero_return_sigma_rad", "rate_noise", "max_iterations", "tolerance", "tolerance_sigma", "observability_threshold"})) {
      SensorCalibration& c = o.sensor;
      c.enabled = true;
      c.zero_posture = r.integers(sj, sp, "zero_posture");
      c.gyro_scales = r.strings(sj, sp, "gyro_scales");
      c.gyro_biases = r.strings(sj, sp, "gyro_biases");
      c.gyro_tilts = r.strings(sj, sp, "gyro_tilts");
      c.scale_prior_sigma = r.number(sj, sp, "scale_prior_sigma", c.scale_prior_sigma);
      c.zero_prior_sigma_rad = r.number(sj, sp, "zero_prior_sigma_rad", c.zero_prior_sigma_rad);
      c.bias_prior_sigma = r.number(sj, sp, "bias_prior_sigma", c.bias_prior_sigma);
      c.tilt_prior_sigma_rad = r.number(sj, sp, "tilt_prior_sigma_rad", c.tilt_prior_sigma_rad);
      c.zero_returns = r.boolean(sj, sp, "zero_returns", c.zero_returns);
      c.zero_return_sigma_rad = r.number(sj, sp, "zero_return_sigma_rad", c.zero_return_sigma_rad);
      c.rate_noise = r.boolean(sj, sp, "rate_noise", c.rate_noise);
      c.max_iterations = static_cast<int>(r.integer(sj, sp, "max_iterations", c.max_iterations, 1, kMaxCount));
      c.tolerance = r.number(sj, sp, "tolerance", c.tolerance);
      c.tolerance_sigma = r.number(sj, sp, "tolerance_sigma", c.tolerance_sigma);
      c.observability_threshold = r.number(sj, sp, "observability_threshold", c.observability_threshold);
      auto nonNegative = [&](double v, const char* key) {
        if (v < 0) r.fail(sp + "/" + key, format("expected a number >= 0, got %g", v));
      };
      nonNegative(c.scale_prior_sigma, "scale_prior_sigma");
      nonNegative(c.zero_prior_sigma_rad, "zero_prior_sigma_rad");
      nonNegative(c.bias_prior_sigma, "bias_prior_sigma");
      nonNegative(c.tilt_prior_sigma_rad, "tilt_prior_sigma_rad");
      nonNegative(c.observability_threshold, "observability_threshold");
      nonNegative(c.tolerance_sigma, "tolerance_sigma");
      if (!(c.zero_return_sigma_rad > 0)) r.fail(sp + "/zero_return_sigma_rad", format("expected a number > 0, got %g", c.zero_return_sigma_rad));
      if (!(c.tolerance > 0)) r.fail(sp + "/tolerance", format("expected a number > 0, got %g", c.tolerance));
    }
  }
  o.touches = r.strings(j, at, "touches");
  o.free = r.strings(j, at, "free");
  o.joint_offsets = r.integers(j, at, "joint_offsets");
  o.joint_scales = r.integers(j, at, "joint_scales");
  o.min_touches = static_cast<int>(r.integer(j, at, "min_touches", o.min_touches, 1, kMaxCount));
  o.include_identify_touches = r.boolean(j, at, "include_identify_touches", o.include_identify_touches);
  readPrior(r, j, at, o.prior);
  readNoise(r, j, at, o.noise);
  readLoss(r, j, at, o.loss);
  return o;
}

TrajectoryOptions readTrajectory(Reader& r, const json& j) {
  TrajectoryOptions o;
  const std::string at = "/trajectory";
  if (!r.object(j, at, {"swing", "impact"})) return o;
  o.swing = r.string(j, at, "swing", "");
  const std::string rule = r.string(j, at, "impact", "auto");
  if (!impactRuleFromString(rule, o.impact)) {
    r.fail(at + "/impact", "unknown impact rule \"" + rule + "\"; expected auto, ball, marker");
  }
  return o;
}

ValidateOptions readValidate(Reader& r, const json& j) {
  ValidateOptions o;
  const std::string at = "/validate";
  if (!r.object(j, at, {"touches"})) return o;
  o.touches = r.strings(j, at, "touches");
  return o;
}

void checkParameters(const std::vector<std::string>& names, const std::string& ptr,
                     const ModelDescription& model, std::vector<std::string>& problems) {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (model.parameterIndex(names[i]) < 0) {
      problems.push_back(format("%s/%zu: unknown parameter \"%s\"; known: %s", ptr.c_str(), i,
                                names[i].c_str(), model.parameterList().c_str()));
    }
  }
}

void checkJoints(const std::vector<int>& joints, const std::string& ptr,
                 const ModelDescription& model, std::vector<std::string>& problems) {
  for (std::size_t i = 0; i < joints.size(); ++i) {
    if (joints[i] < 1 || joints[i] > model.dof()) {
      problems.push_back(format("%s/%zu: joint %d out of range; expected 1..%d (the joints of %s)",
                                ptr.c_str(), i, joints[i], model.dof(), model.name.c_str()));
    }
  }
}

void checkTouches(const std::vector<std::string>& ids, const std::string& ptr,
                  const Recording& recording, std::vector<std::string>& problems) {
  std::vector<std::string> known;
  for (const auto& t : recording.touches) known.push_back(t.id);
  for (std::size_t i = 0; i < ids.size(); ++i) {
    if (!recording.findTouch(ids[i])) {
      problems.push_back(format("%s/%zu: unknown touch \"%s\"; known: %s", ptr.c_str(), i,
                                ids[i].c_str(), join(known).c_str()));
    }
  }
}

}  // namespace

RunConfig parseRunConfig(const json& doc, const KnownPlugins& known,
                         std::vector<std::string>& problems) {
  Reader r(problems);
  RunConfig c;
  c.document = doc;
  if (!r.object(doc, "",
                {"schema_version", "notes", "plugin_dirs", "model", "sensor", "solver", "identify",
                 "calibrate", "trajectory", "validate", "output"}))
    return c;
  const long long version = r.integer(doc, "", "schema_version", kConfigSchemaVersion,
                                      std::numeric_limits<long long>::min(), std::numeric_limits<long long>::max());
  if (version != kConfigSchemaVersion) {
    r.fail("/schema_version", format("unsupported version %lld; expected %d", version, kConfigSchemaVersion));
  }
  c.schema_version = kConfigSchemaVersion;
  r.string(doc, "", "notes", "");
  c.plugin_dirs = r.strings(doc, "", "plugin_dirs");
  if (!doc.contains("model")) {
    r.fail("/model", "missing; expected {\"plugin\": NAME} (known: " + join(known.models) + ")");
  } else if (r.object(doc["model"], "/model", {"plugin", "options"})) {
    c.model.plugin = r.plugin(doc["model"], "/model", "model", known.models);
    if (doc["model"].contains("options")) c.model.options = doc["model"]["options"];
  }
  if (!doc.contains("sensor")) {
    r.fail("/sensor", "missing; expected {\"plugin\": NAME, ...} (known: " + join(known.sensors) + ")");
  } else if (doc["sensor"].is_object()) {
    c.sensor.plugin = r.plugin(doc["sensor"], "/sensor", "sensor", known.sensors);
    c.sensor.options = doc["sensor"];
    c.sensor.options.erase("plugin");
  } else {
    r.fail("/sensor", "expected an object, got " + shown(doc["sensor"]));
  }
  const bool identify = stageOn(r, doc, "identify");
  const bool calibrate = stageOn(r, doc, "calibrate");
  const bool trajectory = stageOn(r, doc, "trajectory");
  if (!doc.contains("solver")) {
    if (identify || calibrate) {
      r.fail("/solver", "missing; expected {\"plugin\": NAME} (known: " + join(known.solvers) + ")");
    }
  } else if (r.object(doc["solver"], "/solver", {"plugin", "options"})) {
    c.solver.plugin = r.plugin(doc["solver"], "/solver", "solver", known.solvers);
    if (doc["solver"].contains("options")) c.solver.options = doc["solver"]["options"];
    if (!c.solver.options.is_object()) {
      r.fail("/solver/options", "expected an object, got " + shown(c.solver.options));
      c.solver.options = json::object();
    }
  }
  if (identify) {
    c.identify = readIdentify(r, doc["identify"], known);
    c.identify->solver_options = c.solver.options;
  }
  if (calibrate) {
    c.calibrate = readCalibrate(r, doc["calibrate"]);
    c.calibrate->solver_options = c.solver.options;
  }
  if (trajectory) c.trajectory = readTrajectory(r, doc["trajectory"]);
  if (stageOn(r, doc, "validate")) {
    c.validate = readValidate(r, doc["validate"]);
    if (!identify && !calibrate) r.fail("/validate", "needs an estimate to predict with; expected identify or calibrate");
  }
  if (!identify && !calibrate && !trajectory) {
    r.fail("/", "no stage to run; expected at least one of identify, calibrate, trajectory");
  }
  c.output = r.string(doc, "", "output", "");
  return c;
}

void checkModelNames(const RunConfig& config, const ModelDescription& model,
                     std::vector<std::string>& problems) {
  if (config.identify) {
    checkParameters(config.identify->free, "/identify/free", model, problems);
    for (const auto& [name, value] : config.identify->initial.values_mm) {
      (void)value;
      if (model.parameterIndex(name) < 0) {
        problems.push_back(format("/identify/initial/values_mm/%s: unknown parameter \"%s\"; known: %s",
                                  name.c_str(), name.c_str(), model.parameterList().c_str()));
      }
    }
  }
  if (config.calibrate) {
    checkParameters(config.calibrate->free, "/calibrate/free", model, problems);
    checkJoints(config.calibrate->joint_offsets, "/calibrate/joint_offsets", model, problems);
    checkJoints(config.calibrate->joint_scales, "/calibrate/joint_scales", model, problems);
    const SensorCalibration& sc = config.calibrate->sensor;
    checkJoints(sc.zero_posture, "/calibrate/sensor/zero_posture", model, problems);
    auto checkGyros = [&](const std::vector<std::string>& names, const std::string& ptr) {
      for (std::size_t i = 0; i < names.size(); ++i) {
        if (names[i] == "all") continue;
        bool found = false;
        std::string known = "all";
        for (const auto& g : model.gyros) {
          found = found || g.name == names[i];
          known += ", " + g.name;
        }
        if (!found) {
          problems.push_back(format("%s/%zu: unknown gyro \"%s\" of %s; known: %s", ptr.c_str(), i, names[i].c_str(),
                                    model.name.c_str(), known.c_str()));
        }
      }
    };
    checkGyros(sc.gyro_scales, "/calibrate/sensor/gyro_scales");
    checkGyros(sc.gyro_biases, "/calibrate/sensor/gyro_biases");
    checkGyros(sc.gyro_tilts, "/calibrate/sensor/gyro_tilts");
  }
}

void checkRecordingNames(const RunConfig& config, const Recording& recording,
                         std::vector<std::string>& problems) {
  if (config.identify) {
    checkTouches(config.identify->touches, "/identify/touches", recording, problems);
    for (std::size_t k = 0; k < config.identify->stages.size(); ++k) {
      checkTouches(config.identify->stages[k].touches, format("/identify/stages/%zu/touches", k),
                   recording, problems);
    }
  }
  if (config.calibrate) {
    checkTouches(config.calibrate->touches, "/calibrate/touches", recording, problems);
  }
  if (config.validate) checkTouches(config.validate->touches, "/validate/touches", recording, problems);
  if (config.trajectory && !config.trajectory->swing.empty()) {
    std::vector<std::string> known;
    bool found = false;
    for (const auto& s : recording.swings) {
      known.push_back(s.id);
      found = found || s.id == config.trajectory->swing;
    }
    if (!found) {
      problems.push_back("/trajectory/swing: unknown swing \"" + config.trajectory->swing +
                         "\"; known: " + join(known));
    }
  }
}

void throwConfigProblems(const std::string& where, const std::vector<std::string>& problems) {
  if (problems.empty()) return;
  if (problems.size() == 1) throw ConfigError(where + ": " + problems.front());
  std::string out = format("%s: %zu problems:", where.c_str(), problems.size());
  for (const auto& p : problems) out += "\n  " + p;
  throw ConfigError(out);
}

json readConfigFile(const std::string& path) { return readJsonFile(path, "a run config"); }

void applyConfigOverride(json& doc, const std::string& assignment) {
  const std::size_t eq = assignment.find('=');
  if (assignment.empty() || assignment[0] != '/' || eq == std::string::npos || eq < 2) {
    throw ConfigError("--set: expected /json/pointer=VALUE, got \"" + assignment + "\"");
  }
  const std::string pointer = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  // Not JSON: taken as a string. JSON: read by the bounded parser (nesting limit, pointer in errors).
  const json value = json::accept(text) ? parseJsonText(text, "--set " + pointer) : json(text);
  try {
    doc[json::json_pointer(pointer)] = value;
  } catch (const json::exception& e) {
    throw ConfigError("--set " + pointer + ": cannot set this pointer: " + e.what());
  }
}

}  // namespace kincal
