// virtual_subject: a simulated golfer with known truth. It produces the files of a session
// (recording.lvm or recording.csv, session.json, truth.json, joint_angles.csv) in memory, and as
// a sensor it delivers the true Recording of the same simulation (a perfect sensor).
//
// The motion: still in the zero posture; minimum-jerk moves (Flash & Hogan 1985) to each touch
// posture, found by the core's inverse kinematics from the model's start posture inside the ranges
// of motion; a still hold at each touch; then a swing q(t) = q_address + D·phi(t): a minimum-jerk
// backswing to phi = 1, a pause at the top, a quintic downswing through phi = 0 (the address
// posture: the club's contact point at the ball) with the rate that gives the asked club-head
// speed, and a quintic follow-through to phi = -f (optionally plus a minimum-jerk displacement from
// rest at impact: "follow_through": "full" or {"scale", "extra_rad", "duration_s"}). Gyro signals
// come from the mount model, then the sensor error model of docs/sensors.md.
//
// Options for harder sessions (docs/sensors.md), all off by default so that the defaults keep
// their bytes: Gaussian scale errors / uniform zero-posture offsets, motion before the zero window
// (timing.pre_motion_s), padding to a session length (timing.session_s: longer touch holds and an
// idle hold after the swing), and returns to the zero posture after every touch
// (timing.zero_returns, listed in session.json's zero_returns, their true postures in truth.json).
#include <Eigen/Dense>
#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../common/sensor_common.hpp"
#include "kincal/anthropometry.hpp"
#include "kincal/chain.hpp"
#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"

using nlohmann::json;

namespace kincal::sensors {
namespace {

constexpr double kPi = 3.141592653589793238462643383279502884;
constexpr double kDeg = kPi / 180.0;

// ---------------------------------------------------------------------------------------------
// Profiles and the error model
// ---------------------------------------------------------------------------------------------

/// How a random error term with parameter `value` is drawn: uniform in ±value, or normal with
/// σ = value.
enum class Distribution { kUniform, kGaussian };

struct DistributionName {
  Distribution value;
  const char* name;
};
constexpr DistributionName kDistributionNames[] = {{Distribution::kUniform, "uniform"}, {Distribution::kGaussian, "gaussian"}};

const char* toString(Distribution d) {
  for (const auto& n : kDistributionNames) {
    if (n.value == d) return n.name;
  }
  return "?";
}

/// `parent[key]` as a Distribution (`fallback` when absent); anything else is a ConfigError naming
/// the pointer and the known names.
Distribution distribution(const json& parent, const std::string& ptr, const char* key, Distribution fallback,
                          const JsonChecker& c) {
  if (!parent.contains(key)) return fallback;
  const json& v = parent[key];
  if (v.is_string()) {
    for (const auto& n : kDistributionNames) {
      if (v.get<std::string>() == n.name) return n.value;
    }
  }
  c.fail(ptr + "/" + key, "expected \"uniform\" or \"gaussian\", got " + v.dump());
}

/// The sensor: ADC and gyro properties common to every channel, and the error terms.
struct Profile {
  std::string name;
  double sample_rate_hz = 1000.0;
  int adc_bits = 24;
  double vref_V = 3.3;
  double v_zero_V = 1.65;
  double range_dps = 5000.0;
  double sensitivity_mV_per_dps = 0.33;
  // Error terms (0 = off). Distributions are documented in docs/sensors.md.
  double scale_factor = 0.0;          ///< relative scale error: uniform half-width or Gaussian σ
  double misalignment_rad = 0.0;      ///< 1σ axis tilt
  double bias_dps = 0.0;              ///< 1σ constant bias
  double bias_walk_dps_per_sqrt_s = 0.0;
  double noise_dps_per_sqrt_hz = 0.0;
  bool quantization = true;
  bool saturation = true;
  double touch_radius_mm = 0.0;       ///< contact point uniformly within this ball around the rig point
  double mount_offset_rad = 0.0;      ///< per-joint offset of the zero posture from home: σ or half-width
  /// Today's draws by default: scales uniform in ±scale_factor, offsets normal with σ = mount_offset_rad.
  Distribution scale_distribution = Distribution::kUniform;
  Distribution mount_offset_distribution = Distribution::kGaussian;
  // Explicit per-channel / per-joint values (override the random draw when not empty).
  Eigen::VectorXd scale_values, bias_values, misalignment_values, mount_offset_values;
};

Profile profileByName(const std::string& name, const JsonChecker& c, const std::string& ptr) {
  Profile p;
  p.name = name;
  if (name == "ideal") {
    // No error terms; a 24-bit ADC so quantisation is far below every test tolerance.
  } else if (name == "analog_rate_gyro") {
    // The thesis era: Murata ENC-03-class gyros (±300 °/s, 0.67 mV/(°/s)) on a 10-bit ADC at
    // 100 Hz, the ADC input level-shifted so that its span 0..0.402 V is exactly ±300 °/s around
    // the zero rate: one LSB = 0.39 mV = 0.59 °/s. (Unshifted, 0..2.7 V around the gyro's 1.35 V,
    // an LSB would be 3.9 °/s, and the bias of a still window would be known to ±2 °/s only.)
    p.sample_rate_hz = 100.0;
    p.adc_bits = 10;
    p.vref_V = 0.402;
    p.v_zero_V = 0.201;
    p.range_dps = 300.0;
    p.sensitivity_mV_per_dps = 0.67;
    p.scale_factor = 0.01;
    p.misalignment_rad = 0.02;
    p.bias_dps = 2.0;
    p.bias_walk_dps_per_sqrt_s = 0.05;
    p.noise_dps_per_sqrt_hz = 0.05;
    p.touch_radius_mm = 3.0;
    p.mount_offset_rad = 0.02;
  } else if (name == "mems_consumer") {
    // MPU-6050 class: ±2000 °/s, 16-bit, 1 kHz, 0.005 °/s/√Hz, ±3 % scale, zero-rate offset of
    // a few °/s (re-estimated), ~1° cross-axis misalignment.
    p.sample_rate_hz = 1000.0;
    p.adc_bits = 16;
    p.vref_V = 3.3;
    p.v_zero_V = 1.65;
    p.range_dps = 2000.0;
    p.sensitivity_mV_per_dps = 1650.0 / 2000.0;
    p.scale_factor = 0.03;
    p.misalignment_rad = 0.02;
    p.bias_dps = 5.0;
    p.bias_walk_dps_per_sqrt_s = 0.01;
    p.noise_dps_per_sqrt_hz = 0.005;
    p.touch_radius_mm = 3.0;
    p.mount_offset_rad = 0.02;
  } else {
    c.fail(ptr, "unknown profile \"" + name + "\"; known: ideal, analog_rate_gyro, mems_consumer");
  }
  return p;
}

/// Applies `sensor` (ADC / gyro overrides) and `sensor_errors` (error-term overrides) to a profile.
void applyOverrides(Profile& p, const json& cfg, const JsonChecker& c) {
  if (cfg.contains("sensor")) {
    const json& s = cfg["sensor"];
    c.object(s, "/sensor", {"sample_rate_hz", "adc_bits", "vref_V", "v_zero_V", "range_dps", "sensitivity_mV_per_dps"});
    p.sample_rate_hz = c.positive(s, "/sensor", "sample_rate_hz", p.sample_rate_hz);
    if (p.sample_rate_hz > 1e6) c.fail("/sensor/sample_rate_hz", format("expected a rate in (0, 1e+06] Hz, got %.17g", p.sample_rate_hz));
    if (s.contains("adc_bits")) {
      long long bits = 0;
      const std::string problem = integerProblem(s["adc_bits"], 4, 30, bits);
      if (!problem.empty()) c.fail("/sensor/adc_bits", problem);
      p.adc_bits = static_cast<int>(bits);
    }
    p.vref_V = c.positive(s, "/sensor", "vref_V", p.vref_V);
    p.v_zero_V = c.positive(s, "/sensor", "v_zero_V", p.v_zero_V);
    p.range_dps = c.positive(s, "/sensor", "range_dps", p.range_dps);
    p.sensitivity_mV_per_dps = c.positive(s, "/sensor", "sensitivity_mV_per_dps", p.sensitivity_mV_per_dps);
    if (p.v_zero_V >= p.vref_V) {
      c.fail(s.contains("v_zero_V") ? "/sensor/v_zero_V" : "/sensor/vref_V",
             format("the zero-rate voltage must lie inside the ADC's span; expected v_zero_V < vref_V, got v_zero_V %g V, "
                    "vref_V %g V",
                    p.v_zero_V, p.vref_V));
    }
  }
  if (!cfg.contains("sensor_errors")) return;
  const json& e = cfg["sensor_errors"];
  const std::string ptr = "/sensor_errors";
  c.object(e, ptr, {"scale_factor", "misalignment_rad", "bias_dps", "bias_walk_dps_per_sqrt_s", "noise_dps_per_sqrt_hz",
                    "quantization", "saturation", "touch_radius_mm", "mount_offset_rad", "all", "scale_distribution",
                    "mount_offset_distribution"});
  if (e.contains("all")) {
    // "all": false switches every term off (then terms listed beside it switch back on).
    if (!c.boolean(e, ptr, "all", true)) {
      p.scale_factor = p.misalignment_rad = p.bias_dps = p.bias_walk_dps_per_sqrt_s = p.noise_dps_per_sqrt_hz = 0.0;
      p.touch_radius_mm = p.mount_offset_rad = 0.0;
      p.quantization = false;
      p.saturation = false;
    }
  }
  auto term = [&](const char* key, double& value, Eigen::VectorXd* explicit_values) {
    if (!e.contains(key)) return;
    if (e[key].is_array() && explicit_values) {
      *explicit_values = c.vector(e[key], ptr + "/" + key, -1);
      value = 0.0;
    } else {
      value = c.nonNegative(e, ptr, key, value);
      if (explicit_values) explicit_values->resize(0);
    }
  };
  term("scale_factor", p.scale_factor, &p.scale_values);
  term("misalignment_rad", p.misalignment_rad, &p.misalignment_values);
  term("bias_dps", p.bias_dps, &p.bias_values);
  term("bias_walk_dps_per_sqrt_s", p.bias_walk_dps_per_sqrt_s, nullptr);
  term("noise_dps_per_sqrt_hz", p.noise_dps_per_sqrt_hz, nullptr);
  term("touch_radius_mm", p.touch_radius_mm, nullptr);
  term("mount_offset_rad", p.mount_offset_rad, &p.mount_offset_values);
  p.quantization = c.boolean(e, ptr, "quantization", p.quantization);
  p.saturation = c.boolean(e, ptr, "saturation", p.saturation);
  p.scale_distribution = distribution(e, ptr, "scale_distribution", p.scale_distribution, c);
  p.mount_offset_distribution = distribution(e, ptr, "mount_offset_distribution", p.mount_offset_distribution, c);
}

// ---------------------------------------------------------------------------------------------
// The motion
// ---------------------------------------------------------------------------------------------

/// Quintic with position, velocity and acceleration given at both ends (acc 0 here), over [0, T].
struct Quintic {
  double c[6] = {0, 0, 0, 0, 0, 0};
  double T = 1.0;
  static Quintic make(double p0, double v0, double p1, double v1, double duration) {
    Quintic q;
    q.T = duration;
    const double d = p1 - p0, V0 = v0 * duration, V1 = v1 * duration;
    q.c[0] = p0;
    q.c[1] = V0;
    q.c[3] = 10 * d - 6 * V0 - 4 * V1;
    q.c[4] = -15 * d + 8 * V0 + 7 * V1;
    q.c[5] = 6 * d - 3 * V0 - 3 * V1;
    return q;
  }
  /// Value and time derivative at time t in [0, T].
  void eval(double t, double& p, double& v) const {
    const double s = std::clamp(t / T, 0.0, 1.0);
    p = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))));
    v = (c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))) / T;
  }
};

/// One piece of the timeline: q(t) = qa + (qb − qa)·phi(t − t0) [+ extra·psi(t − t0)], phi and psi
/// quintics (each stays at its end value once its own duration is over).
struct Piece {
  double t0 = 0, t1 = 0;
  Eigen::VectorXd qa, qb;
  Quintic phi;
  bool hold = false;
  Eigen::VectorXd extra;  ///< empty: none
  Quintic psi;
};

class Timeline {
 public:
  void hold(const Eigen::VectorXd& q, double duration) {
    Piece p;
    p.t0 = end();
    p.t1 = p.t0 + duration;
    p.qa = p.qb = q;
    p.hold = true;
    pieces_.push_back(p);
  }
  /// Minimum-jerk move from qa to qb.
  void move(const Eigen::VectorXd& qa, const Eigen::VectorXd& qb, double duration) {
    add(qa, qb, Quintic::make(0, 0, 1, 0, duration));
  }
  /// General quintic piece along qa + (qb − qa)·phi.
  void add(const Eigen::VectorXd& qa, const Eigen::VectorXd& qb, const Quintic& phi) {
    Piece p;
    p.t0 = end();
    p.t1 = p.t0 + phi.T;
    p.qa = qa;
    p.qb = qb;
    p.phi = phi;
    pieces_.push_back(p);
  }
  /// The same with a second displacement: qa + (qb − qa)·phi + extra·psi, over the longer of the two.
  void add(const Eigen::VectorXd& qa, const Eigen::VectorXd& qb, const Quintic& phi, const Eigen::VectorXd& extra,
           const Quintic& psi) {
    add(qa, qb, phi);
    Piece& p = pieces_.back();
    p.t1 = p.t0 + std::max(phi.T, psi.T);
    p.extra = extra;
    p.psi = psi;
  }
  double end() const { return pieces_.empty() ? 0.0 : pieces_.back().t1; }
  void eval(double t, Eigen::VectorXd& q, Eigen::VectorXd& dq) const {
    std::size_t k = 0;
    while (k + 1 < pieces_.size() && t >= pieces_[k].t1) ++k;
    const Piece& p = pieces_[k];
    if (p.hold) {
      q = p.qa;
      dq.setZero(p.qa.size());
      return;
    }
    double s = 0, ds = 0;
    p.phi.eval(t - p.t0, s, ds);
    q = p.qa + (p.qb - p.qa) * s;
    dq = (p.qb - p.qa) * ds;
    if (p.extra.size() > 0) {
      double e = 0, de = 0;
      p.psi.eval(t - p.t0, e, de);
      q += p.extra * e;
      dq += p.extra * de;
    }
  }

 private:
  std::vector<Piece> pieces_;
};

struct TouchPlan {
  TouchSpec spec;
  Eigen::Vector3d contact_mm;  // where the contact point really is
  Eigen::VectorXd q;
  TimeWindow hold;             // the whole still hold
  TimeWindow used;             // the window the session announces / the marker spans
};

struct Simulation {
  std::string id;
  Profile profile;
  std::string file_format = "lvm";
  std::map<std::string, double> lengths;
  std::string body_source;
  Eigen::VectorXd q_zero;
  std::vector<TouchPlan> touches;
  Timeline timeline;
  TimeWindow zero_window;
  /// The drift-control returns: the still window announced in the session and the true posture.
  struct ZeroReturn {
    TimeWindow window;
    Eigen::VectorXd q;
  };
  std::vector<ZeroReturn> zero_returns;
  bool has_swing = false;
  std::string swing_id = "swing1";
  TimeWindow swing_window;
  double impact_t = 0, impact_speed_mps = 0;
  Eigen::Vector3d ball = Eigen::Vector3d::Zero();
  bool replay_csv = true;
  double replay_rate_hz = 100.0;
  std::string sex;
};

json vec(const Eigen::VectorXd& v);

bool isWristJoint(const std::string& name) { return name.find("wrist") != std::string::npos || name == "club_roll"; }

Eigen::VectorXd startPosture(const ModelDescription& model) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.dof());
  if (static_cast<int>(model.start_posture.size()) == model.dof()) {
    for (int k = 0; k < model.dof(); ++k) q[k] = model.start_posture[static_cast<std::size_t>(k)];
  }
  return q;
}

/// Default backswing displacement D (rad) per shipped model; empty when there is none.
Eigen::VectorXd defaultBackswing(const ModelDescription& model) {
  Eigen::VectorXd d;
  if (model.name == "dh6") {
    d.resize(6);
    // Shoulder flexion stays below 60°: at ±90° the thesis' upper-arm gyros g2, g3 (along X1 and
    // Z1 at home) see joints 2 and 3 in one plane only and the mount model is singular.
    d << -1.4, 0.5, 0.6, 0.3, 1.3, 0.0;
  } else if (model.name == "dh4") {
    d.resize(4);
    d << -1.4, 0.5, 0.6, 0.3;
  }
  return d;
}

/// The extra follow-through displacement of `"follow_through": "full"` (rad) per shipped model, on
/// top of phi = -1: the waist turned on towards the target, the lead arm up and across, the club
/// ending high behind the head — farther from the ball than at the top of the backswing. Empty
/// when there is none.
Eigen::VectorXd defaultFullFollowThrough(const ModelDescription& model) {
  Eigen::VectorXd e;
  if (model.name == "dh6") {
    e.resize(6);
    e << 0.3, -0.8, 0.6, 0.5, 0.2, 0.0;
  } else if (model.name == "dh4") {
    e.resize(4);
    e << 0.3, -0.8, 0.6, 0.5;
  }
  return e;
}

Eigen::VectorXd defaultAddress(const ModelDescription& model) {
  Eigen::VectorXd q;
  if (model.name == "dh6") {
    q.resize(6);
    q << 0.0, 0.0, 25 * kDeg, 10 * kDeg, 10 * kDeg, 0.0;
  } else if (model.name == "dh4") {
    q.resize(4);
    q << 0.0, 0.0, 25 * kDeg, 10 * kDeg;
  }
  return q;
}

void checkInRange(const Chain& chain, const Eigen::VectorXd& q, const std::string& where, const std::string& what) {
  for (int k = 0; k < chain.dof(); ++k) {
    if (q[k] < chain.lowerLimits()[k] - 1e-12 || q[k] > chain.upperLimits()[k] + 1e-12) {
      throw InputError(format("%s: %s puts joint %d (%s) outside its range of motion; expected %.4f..%.4f rad, got "
                              "%.4f rad (hint: reduce swing/backswing_rad or swing/follow_through)",
                              where.c_str(), what.c_str(), k + 1, chain.row(k).name.c_str(), chain.lowerLimits()[k],
                              chain.upperLimits()[k], q[k]));
    }
  }
}

Simulation plan(const ModelDescription& model, const json& cfg, const std::string& where) {
  const JsonChecker c(where);
  c.object(cfg, "", {"id", "model", "seed", "profile", "format", "body", "sensor", "sensor_errors", "touches", "ball_mm",
                     "address_q", "swing", "timing", "replay_csv", "replay_rate_hz", "notes"});
  Simulation sim;
  if (!cfg.contains("id") || !cfg["id"].is_string() || cfg["id"].get<std::string>().empty()) {
    c.fail("/id", "missing or not a non-empty string (the session's folder name and subject id)");
  }
  sim.id = cfg["id"].get<std::string>();
  for (const char ch : sim.id) {
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-')) {
      c.fail("/id", "\"" + sim.id + "\" is not a plain folder name (letters, digits, _ and - only)");
    }
  }
  long long seed_value = 1;
  if (cfg.contains("seed")) {
    // Up to 2^53: the seed is read again as a double below, exactly.
    const std::string problem = integerProblem(cfg["seed"], 0, 9007199254740992LL, seed_value);
    if (!problem.empty()) c.fail("/seed", problem);
  }
  const auto seed = static_cast<std::uint64_t>(seed_value);
  sim.profile = profileByName(c.string(cfg, "", "profile", "ideal"), c, "/profile");
  applyOverrides(sim.profile, cfg, c);
  sim.file_format = c.string(cfg, "", "format", "lvm");
  if (sim.file_format != "lvm" && sim.file_format != "csv") c.fail("/format", "expected \"lvm\" or \"csv\", got \"" + sim.file_format + "\"");
  sim.replay_csv = c.boolean(cfg, "", "replay_csv", true);
  sim.replay_rate_hz = c.positive(cfg, "", "replay_rate_hz", std::min(100.0, sim.profile.sample_rate_hz));

  // Independent random streams, so switching one term does not change the draws of another.
  Random body_rng(seed * 1000003u + 1u), touch_rng(seed * 1000003u + 2u), offset_rng(seed * 1000003u + 3u);
  // Streams of the newer options (4..6 are generate()'s): unused by default, so old sessions keep their bytes.
  Random offset_uniform_rng(seed * 1000003u + 7u), pre_rng(seed * 1000003u + 8u), return_rng(seed * 1000003u + 9u);

  // --- the body
  Chain chain(model);
  Eigen::VectorXd params = model.defaults();
  const json body = cfg.contains("body") ? cfg["body"] : json::object();
  c.object(body, "/body", {"stature_mm", "sex", "club_mm", "variation", "lengths_mm"});
  sim.sex = c.string(body, "/body", "sex", "unspecified");
  if (sim.sex != "female" && sim.sex != "male" && sim.sex != "unspecified") {
    c.fail("/body/sex", "expected \"female\", \"male\" or \"unspecified\", got \"" + sim.sex + "\"");
  }
  if (body.contains("stature_mm")) {
    const double stature = c.positive(body, "/body", "stature_mm", 0);
    const double club = c.positive(body, "/body", "club_mm", 720.0);
    const bool variation = c.boolean(body, "/body", "variation", true);
    std::vector<PredictedLength> predicted;
    try {
      predicted = predictFromStature(stature, club);
    } catch (const InputError& e) {
      c.fail("/body", e.what());
    }
    for (const auto& p : predicted) {
      const int index = model.parameterIndex(p.parameter);
      const double z = body_rng.normal();  // drawn for every parameter, so the stream is stable
      if (index < 0) continue;
      params[index] = p.mean_mm + (variation ? z * p.sigma_mm : 0.0);
    }
    sim.body_source = format("stature %.0f mm (Drillis & Contini proportions%s)", stature, variation ? " with per-subject variation" : "");
  } else {
    sim.body_source = "the model's defaults";
  }
  if (body.contains("lengths_mm")) {
    const json& l = body["lengths_mm"];
    if (!l.is_object()) c.fail("/body/lengths_mm", "expected an object of parameter name: length (mm)");
    for (const auto& item : l.items()) {
      const int index = model.parameterIndex(item.key());
      if (index < 0) c.fail("/body/lengths_mm/" + item.key(), "unknown parameter; known: " + model.parameterList());
      params[index] = c.positive(l, "/body/lengths_mm", item.key().c_str(), 0);
    }
    sim.body_source = body.contains("stature_mm") ? sim.body_source + ", lengths given" : "lengths given";
  }
  chain.setParameters(params);
  for (int k = 0; k < chain.parameterCount(); ++k) sim.lengths[model.parameters[static_cast<std::size_t>(k)].name] = params[k];
  ChainData data(chain);

  // --- the zero posture: home plus the mounting offsets
  const int dof = model.dof();
  sim.q_zero = Eigen::VectorXd::Zero(dof);
  for (int k = 0; k < dof; ++k) {
    const double z = offset_rng.normal(), u = offset_uniform_rng.symmetric();
    if (sim.profile.mount_offset_values.size() > 0) {
      if (sim.profile.mount_offset_values.size() != dof) {
        c.fail("/sensor_errors/mount_offset_rad", format("expected %d values (one per joint), got %ld", dof,
                                                         static_cast<long>(sim.profile.mount_offset_values.size())));
      }
      sim.q_zero[k] = sim.profile.mount_offset_values[k];
    } else {
      sim.q_zero[k] = (sim.profile.mount_offset_distribution == Distribution::kGaussian ? z : u) * sim.profile.mount_offset_rad;
    }
  }

  // --- timing
  const json timing = cfg.contains("timing") ? cfg["timing"] : json::object();
  c.object(timing, "/timing", {"zero_s", "move_s", "hold_s", "address_s", "backswing_s", "top_s", "finish_s", "pre_motion_s",
                               "pre_motion_rad", "session_s", "zero_returns", "zero_return_hold_s", "zero_return_sigma_rad",
                               "return_after_swing"});
  const double zero_s = c.positive(timing, "/timing", "zero_s", 2.0);
  const double move_s = c.positive(timing, "/timing", "move_s", 1.5);
  const double hold_s = c.positive(timing, "/timing", "hold_s", 1.5);
  const double address_s = c.positive(timing, "/timing", "address_s", 1.0);
  const double backswing_s = c.positive(timing, "/timing", "backswing_s", 0.9);
  const double top_s = c.positive(timing, "/timing", "top_s", 0.1);
  const double finish_s = c.positive(timing, "/timing", "finish_s", 1.0);
  if (zero_s < 2.0) c.fail("/timing/zero_s", format("expected >= 2 s of stillness in the zero posture, got %g", zero_s));
  if (hold_s < 1.0) c.fail("/timing/hold_s", format("expected a still hold >= 1 s at each touch, got %g", hold_s));
  const double pre_motion_s = c.nonNegative(timing, "/timing", "pre_motion_s", 0.0);
  if (pre_motion_s > 600.0) c.fail("/timing/pre_motion_s", format("expected 0..600 s, got %g", pre_motion_s));
  const double pre_motion_rad = c.positive(timing, "/timing", "pre_motion_rad", 0.3);
  if (pre_motion_rad > 1.0) c.fail("/timing/pre_motion_rad", format("expected 0 < amplitude <= 1 rad, got %g", pre_motion_rad));
  if (timing.contains("pre_motion_rad") && pre_motion_s == 0.0) {
    c.fail("/timing/pre_motion_rad", "has no effect without /timing/pre_motion_s > 0");
  }
  const double session_s = c.nonNegative(timing, "/timing", "session_s", 0.0);
  if (session_s > 3600.0) c.fail("/timing/session_s", format("expected 0 (no padding) .. 3600 s, got %g", session_s));
  const bool zero_returns = c.boolean(timing, "/timing", "zero_returns", false);
  const double zero_return_hold_s = c.positive(timing, "/timing", "zero_return_hold_s", 1.0);
  if (zero_return_hold_s < 0.8) {
    c.fail("/timing/zero_return_hold_s", format("expected a still hold >= 0.8 s in the zero posture, got %g", zero_return_hold_s));
  }
  const double zero_return_sigma_rad = c.nonNegative(timing, "/timing", "zero_return_sigma_rad", 0.005);
  if (zero_return_sigma_rad > 0.1) {
    c.fail("/timing/zero_return_sigma_rad", format("expected a repeatability 0..0.1 rad, got %g", zero_return_sigma_rad));
  }
  // A return to the zero posture after the swing's finish: what saturation repair needs.
  const bool return_after_swing = c.boolean(timing, "/timing", "return_after_swing", false);
  for (const char* key : {"zero_return_hold_s", "zero_return_sigma_rad"}) {
    if (timing.contains(key) && !zero_returns && !return_after_swing) {
      c.fail(std::string("/timing/") + key, "has no effect without /timing/zero_returns or /timing/return_after_swing: true");
    }
  }

  // --- touches
  if (!cfg.contains("touches") || !cfg["touches"].is_array()) c.fail("/touches", "missing or not an array of touches");
  const Eigen::VectorXd q_start = startPosture(model);
  for (std::size_t k = 0; k < cfg["touches"].size(); ++k) {
    const std::string p = "/touches/" + std::to_string(k);
    const json& t = cfg["touches"][k];
    c.object(t, p, {"id", "point", "position_mm", "time", "wrist_at_home"});
    TouchPlan tp;
    tp.spec.id = c.string(t, p, "id", "");
    if (tp.spec.id.empty()) c.fail(p + "/id", "missing (a touch id such as \"I1\")");
    for (const auto& other : sim.touches) {
      if (other.spec.id == tp.spec.id) c.fail(p + "/id", "duplicate touch id \"" + tp.spec.id + "\"");
    }
    tp.spec.point = c.string(t, p, "point", tp.spec.id);
    if (!t.contains("position_mm")) c.fail(p + "/position_mm", "missing (the rig point in the base frame, mm)");
    const Eigen::VectorXd pos = c.vector(t["position_mm"], p + "/position_mm", 3);
    tp.spec.position_mm = pos;
    const std::string method = c.string(t, p, "time", "marker");
    try {
      tp.spec.timing = touchTimingFromString(method);
    } catch (const InputError&) {
      c.fail(p + "/time", "unknown method \"" + method + "\"; expected marker, window or stillness");
    }
    tp.spec.marker_value = static_cast<int>(k + 1);
    tp.spec.wrist_at_home = c.boolean(t, p, "wrist_at_home", false);
    // Touch imprecision: the contact point lands uniformly within a ball around the rig point.
    Eigen::Vector3d offset;
    do {
      offset = Eigen::Vector3d(touch_rng.symmetric(), touch_rng.symmetric(), touch_rng.symmetric());
    } while (offset.squaredNorm() > 1.0);
    tp.contact_mm = tp.spec.position_mm + sim.profile.touch_radius_mm * offset;
    tp.spec.position_sigma_mm = sim.profile.touch_radius_mm / std::sqrt(5.0);
    // The posture: IK with the club's roll at home (thesis 3.2.1), and the wrist too when asked.
    Chain ik_chain = chain;
    for (int j = 0; j < dof; ++j) {
      const std::string& name = model.joints[static_cast<std::size_t>(j)].name;
      if (name == "club_roll" || (tp.spec.wrist_at_home && isWristJoint(name))) ik_chain.freezeJoint(j, 0.0);
    }
    ChainData ik_data(ik_chain);
    Eigen::VectorXd q0 = q_start;
    for (int j = 0; j < dof; ++j) {
      if (ik_chain.isFrozen(j)) q0[j] = 0.0;
    }
    IkResult ik;
    try {
      ik = inverseKinematics(ik_chain, ik_data, tp.contact_mm, q0);
    } catch (const UnreachableError& e) {
      throw UnreachableError(where + p + ": touch \"" + tp.spec.id + "\" at rig point \"" + tp.spec.point +
                             "\" cannot be made by this subject: " + e.what() +
                             " (hint: move the point closer, or use a taller subject)");
    }
    tp.q = ik.q;
    for (int j = 0; j < dof; ++j) {
      if (ik_chain.isFrozen(j)) tp.q[j] = 0.0;
    }
    checkInRange(chain, tp.q, where + p, "the touch posture");
    sim.touches.push_back(tp);
  }

  // --- the swing: its postures and rates (the timeline below puts it in time)
  json swing = cfg.contains("swing") ? cfg["swing"] : json::object();
  Eigen::VectorXd q_address, q_top, D, follow_extra, q_finish;
  double rate = 0.0, follow = 0.6, follow_s = 0.0;
  bool plain_follow = true;  // today's follow-through: phi to -follow along D, nothing else
  bool full_follow = false;  // "full": the preset, over 0.6 s (longer when the deceleration needs it)
  if (swing.is_boolean() && !swing.get<bool>()) {
    sim.has_swing = false;
  } else {
    sim.has_swing = true;
    c.object(swing, "/swing", {"id", "impact_speed_mps", "backswing_rad", "follow_through"});
    sim.swing_id = c.string(swing, "/swing", "id", "swing1");
    const double speed = c.positive(swing, "/swing", "impact_speed_mps", 40.0);
    if (speed < 5.0 || speed > 80.0) c.fail("/swing/impact_speed_mps", format("expected 5..80 m/s, got %g", speed));
    json follow_cfg = swing.contains("follow_through") && swing["follow_through"].is_object() ? swing["follow_through"] : json();
    if (swing.contains("follow_through") && swing["follow_through"].is_string()) {
      if (swing["follow_through"].get<std::string>() != "full") {
        c.fail("/swing/follow_through", "expected a number (phi at the finish), \"full\" or an object {\"scale\", "
                                        "\"extra_rad\", \"duration_s\"}, got " + swing["follow_through"].dump());
      }
      const Eigen::VectorXd e = defaultFullFollowThrough(model);
      if (e.size() != dof) {
        c.fail("/swing/follow_through", "\"full\" is defined for dh6 and dh4 only; give {\"scale\", \"extra_rad\", "
                                        "\"duration_s\"} for model \"" + model.name + "\"");
      }
      follow_cfg = {{"scale", 1.0}, {"extra_rad", vec(e)}};
      full_follow = true;
    }
    if (follow_cfg.is_object()) {
      c.object(follow_cfg, "/swing/follow_through", {"scale", "extra_rad", "duration_s"});
      follow = c.positive(follow_cfg, "/swing/follow_through", "scale", 0.6);
    } else {
      follow = c.positive(swing, "/swing", "follow_through", 0.6);
    }
    D = swing.contains("backswing_rad") ? c.vector(swing["backswing_rad"], "/swing/backswing_rad", dof) : defaultBackswing(model);
    if (D.size() != dof) {
      c.fail("/swing/backswing_rad", "missing: model \"" + model.name + "\" has no default backswing (defaults exist for "
                                     "dh6 and dh4); give one displacement per joint (rad)");
    }
    follow_extra = Eigen::VectorXd::Zero(dof);
    if (follow_cfg.contains("extra_rad")) {
      follow_extra = c.vector(follow_cfg["extra_rad"], "/swing/follow_through/extra_rad", dof);
      plain_follow = plain_follow && follow_extra.isZero(0.0);
    }
    if (cfg.contains("ball_mm")) {
      sim.ball = c.vector(cfg["ball_mm"], "/ball_mm", 3);
      Chain ik_chain = chain;
      for (int j = 0; j < dof; ++j) {
        if (model.joints[static_cast<std::size_t>(j)].name == "club_roll") ik_chain.freezeJoint(j, 0.0);
      }
      ChainData ik_data(ik_chain);
      Eigen::VectorXd q0 = cfg.contains("address_q") ? c.vector(cfg["address_q"], "/address_q", dof) : q_start;
      try {
        q_address = inverseKinematics(ik_chain, ik_data, sim.ball, q0).q;
      } catch (const UnreachableError& e) {
        throw UnreachableError(where + "/ball_mm: the subject cannot address the ball: " + std::string(e.what()));
      }
    } else {
      q_address = cfg.contains("address_q") ? c.vector(cfg["address_q"], "/address_q", dof) : defaultAddress(model);
      if (q_address.size() != dof) c.fail("/address_q", "missing: give the address posture (rad) or ball_mm");
      forwardKinematics(chain, data, q_address);
      sim.ball = data.endPosition();
    }
    checkInRange(chain, q_address, where + "/swing", "the address posture");
    checkInRange(chain, q_address + D, where + "/swing", "the top of the backswing");
    // The club-head speed at impact is |J(q_address)·D|·|dphi/dt|.
    forwardKinematics(chain, data, q_address);
    Eigen::Matrix3Xd J(3, dof);
    jointJacobian(chain, data, J);
    const double lever_mm = (J * D).norm();
    if (!(lever_mm > 1.0)) c.fail("/swing/backswing_rad", "the backswing does not move the club head at impact");
    rate = speed * 1000.0 / lever_mm;  // dphi/dt at impact, 1/s
    q_top = q_address + D;
    // The follow-through: phi from 0 to -follow (rate·T = 2.2 keeps it monotonic), plus, when
    // asked, a minimum-jerk displacement extra_rad over duration_s (from rest at impact, so the
    // club's path through the ball and its speed there stay those of the plain swing).
    const double phi_s = 2.2 * follow / rate;
    follow_s = full_follow ? std::max(0.6, phi_s) : phi_s;
    if (follow_cfg.contains("duration_s")) {
      follow_s = c.positive(follow_cfg, "/swing/follow_through", "duration_s", phi_s);
      if (follow_s < phi_s || follow_s > 5.0) {
        c.fail("/swing/follow_through/duration_s",
               format("expected %.6g..5 s (the club decelerates along the backswing direction in %.6g s at this speed), "
                      "got %g",
                      phi_s, phi_s, follow_s));
      }
      plain_follow = plain_follow && follow_s == phi_s;
    }
    if (plain_follow) {
      q_finish = q_address - follow * D;
      checkInRange(chain, q_finish, where + "/swing", "the follow-through");
    } else {
      const Quintic phi = Quintic::make(0.0, -rate, -follow, 0.0, phi_s), psi = Quintic::make(0.0, 0.0, 1.0, 0.0, follow_s);
      for (int i = 0; i <= 100; ++i) {  // phi and psi are monotonic, their sum per joint need not be
        double a = 0, da = 0, b = 0, db = 0;
        phi.eval(follow_s * i / 100.0, a, da);
        psi.eval(follow_s * i / 100.0, b, db);
        checkInRange(chain, q_address + (q_top - q_address) * a + follow_extra * b, where + "/swing", "the follow-through");
      }
      q_finish = q_address + (q_top - q_address) * -follow + follow_extra;
    }
    sim.impact_speed_mps = speed;
  }

  // --- motion before the zero window: minimum-jerk moves through random postures around q0
  // (every joint displaced by 25..100 % of pre_motion_rad, kept inside its range), the last one
  // ending in q0 exactly where the zero window starts.
  std::vector<Eigen::VectorXd> pre_waypoints;
  if (pre_motion_s > 0.0) {
    const int moves = std::max(1, static_cast<int>(std::lround(pre_motion_s / 1.5)));
    for (int w = 0; w < moves; ++w) {
      Eigen::VectorXd q = sim.q_zero;
      for (int j = 0; j < dof; ++j) {
        const double sign = pre_rng.uniform() < 0.5 ? -1.0 : 1.0, magnitude = 0.25 + 0.75 * pre_rng.uniform();
        const double deviation = sign * magnitude * pre_motion_rad;
        const double lo = chain.lowerLimits()[j] + 0.02, hi = chain.upperLimits()[j] - 0.02;
        double v = sim.q_zero[j] + deviation;
        if (v < lo || v > hi) v = sim.q_zero[j] - deviation;  // the other way round (e.g. the elbow at -10°)
        q[j] = std::clamp(v, lo, hi);
      }
      pre_waypoints.push_back(q);
    }
  }

  // --- the zero returns: the same q0 up to the repeatability, one after each touch
  std::vector<Eigen::VectorXd> return_q;
  auto drawReturn = [&] {
    Eigen::VectorXd q = sim.q_zero;
    for (int j = 0; j < dof; ++j) q[j] += zero_return_sigma_rad * return_rng.normal();
    return q;
  };
  if (zero_returns) {
    for (std::size_t k = 0; k < sim.touches.size(); ++k) return_q.push_back(drawReturn());
  }
  const bool swing_return = return_after_swing && sim.has_swing;
  const Eigen::VectorXd after_swing_q = swing_return ? drawReturn() : Eigen::VectorXd();

  // --- the timeline; `extra` lengthens every touch hold and the idle stretch after the swing
  const double margin = 0.25, return_margin = 0.1;
  auto build = [&](double extra) {
    sim.timeline = Timeline();
    sim.zero_returns.clear();
    if (!pre_waypoints.empty()) {
      const double piece_s = pre_motion_s / static_cast<double>(pre_waypoints.size());
      for (std::size_t w = 0; w < pre_waypoints.size(); ++w) {
        sim.timeline.move(pre_waypoints[w], w + 1 < pre_waypoints.size() ? pre_waypoints[w + 1] : sim.q_zero, piece_s);
      }
    }
    const double zero_start = sim.timeline.end();
    sim.timeline.hold(sim.q_zero, zero_s);
    sim.zero_window = {zero_start, zero_start + zero_s - 0.1};
    Eigen::VectorXd q_prev = sim.q_zero;
    for (std::size_t k = 0; k < sim.touches.size(); ++k) {
      TouchPlan& tp = sim.touches[k];
      sim.timeline.move(q_prev, tp.q, move_s);
      const double t0 = sim.timeline.end();
      const double h = hold_s + extra;
      sim.timeline.hold(tp.q, h);
      tp.hold = {t0, t0 + h};
      tp.used = {t0 + margin, t0 + h - margin};
      tp.spec.window = tp.used;
      q_prev = tp.q;
      if (zero_returns) {
        sim.timeline.move(q_prev, return_q[k], move_s);
        const double r0 = sim.timeline.end();
        sim.timeline.hold(return_q[k], zero_return_hold_s);
        sim.zero_returns.push_back({{r0 + return_margin, r0 + zero_return_hold_s - return_margin}, return_q[k]});
        q_prev = return_q[k];
      }
    }
    if (sim.has_swing) {
      sim.timeline.move(q_prev, q_address, move_s);
      sim.timeline.hold(q_address, address_s);
      const double swing_start = sim.timeline.end();
      sim.timeline.move(q_address, q_top, backswing_s);
      sim.timeline.hold(q_top, top_s);
      // Downswing phi 1 → 0 arriving with dphi/dt = −rate; rate·T = 2.2 keeps phi monotonic.
      sim.timeline.add(q_address, q_top, Quintic::make(1.0, 0.0, 0.0, -rate, 2.2 / rate));
      sim.impact_t = sim.timeline.end();
      if (plain_follow) {
        sim.timeline.add(q_address, q_top, Quintic::make(0.0, -rate, -follow, 0.0, 2.2 * follow / rate));
      } else {
        sim.timeline.add(q_address, q_top, Quintic::make(0.0, -rate, -follow, 0.0, 2.2 * follow / rate), follow_extra,
                         Quintic::make(0.0, 0.0, 1.0, 0.0, follow_s));
      }
      sim.timeline.hold(q_finish, finish_s);
      sim.swing_window = {swing_start - 0.2, sim.timeline.end() - 0.5};
      Eigen::VectorXd q_last = q_finish;
      if (swing_return) {
        sim.timeline.move(q_finish, after_swing_q, move_s);
        const double r0 = sim.timeline.end();
        sim.timeline.hold(after_swing_q, zero_return_hold_s);
        sim.zero_returns.push_back({{r0 + return_margin, r0 + zero_return_hold_s - return_margin}, after_swing_q});
        q_last = after_swing_q;
      }
      if (extra > 0.0) sim.timeline.hold(q_last, extra);
    } else {
      sim.timeline.hold(q_prev, 1.0 + extra);
    }
  };
  build(0.0);
  if (!(sim.timeline.end() <= 3600.0)) {
    c.fail("/timing", format("the session as planned lasts %g s; expected at most 3600 s (hint: shorter holds and moves)",
                             sim.timeline.end()));
  }
  if (session_s > 0.0) {
    const double natural_s = sim.timeline.end();
    if (session_s < natural_s) {
      c.fail("/timing/session_s", format("the session needs %.3f s as planned; expected session_s >= %.3f s (or 0: no "
                                         "padding), got %g (hint: fewer touches or shorter holds)",
                                         natural_s, natural_s, session_s));
    }
    build((session_s - natural_s) / static_cast<double>(sim.touches.size() + 1));
  }
  if (sim.timeline.end() * sim.profile.sample_rate_hz > 1e8) {
    c.fail("/sensor/sample_rate_hz", format("%g s at %g Hz are %.3g samples; expected at most 1e+08 per session",
                                            sim.timeline.end(), sim.profile.sample_rate_hz,
                                            sim.timeline.end() * sim.profile.sample_rate_hz));
  }
  return sim;
}

// ---------------------------------------------------------------------------------------------
// Signals and files
// ---------------------------------------------------------------------------------------------

struct Channel {
  std::string name;     // column name, e.g. "ai0"
  GyroMount nominal;    // what the session says
  GyroMount actual;     // with misalignment
  double scale = 0;     // relative scale error
  double bias_dps = 0;
  double misalignment_rad = 0;
};

struct Generated {
  Session session;
  std::vector<Channel> channels;
  Eigen::VectorXd t;
  Eigen::MatrixXd q, counts;  // N × dof, N × channels
  Eigen::VectorXi marker;
  Simulation sim;
};

Eigen::Vector3d perpendicular(const Eigen::Vector3d& u) {
  const Eigen::Vector3d a = std::abs(u.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  return u.cross(a).normalized();
}

Generated generate(const ModelDescription& model, const json& cfg, const std::string& where) {
  Generated g;
  g.sim = plan(model, cfg, where);
  const Simulation& sim = g.sim;
  const Profile& pr = sim.profile;
  const JsonChecker c(where);
  const auto seed = static_cast<std::uint64_t>(c.number(cfg, "", "seed", 1.0));
  Random sensor_rng(seed * 1000003u + 4u), noise_rng(seed * 1000003u + 5u);
  // Gaussian scale errors draw from a stream of their own, so the uniform default keeps its bytes.
  Random scale_rng(seed * 1000003u + 6u);

  const std::size_t nch = model.gyros.size();
  if (nch == 0) throw InputError(where + ": model \"" + model.name + "\" has no gyro mounts");
  auto pick = [&](const Eigen::VectorXd& values, std::size_t k, const char* key) {
    if (static_cast<std::size_t>(values.size()) != nch) {
      c.fail(std::string("/sensor_errors/") + key, format("expected %zu values (one per gyro), got %ld", nch, static_cast<long>(values.size())));
    }
    return values[static_cast<Eigen::Index>(k)];
  };
  for (std::size_t k = 0; k < nch; ++k) {
    Channel ch;
    ch.name = format("ai%zu", k);
    ch.nominal = model.gyros[k];
    ch.actual = ch.nominal;
    const double u_scale = sensor_rng.symmetric(), z_bias = sensor_rng.normal(), z_tilt = sensor_rng.normal(),
                 tilt_dir = sensor_rng.uniform() * 2 * kPi;
    const double z_scale = scale_rng.normal();
    const double draw = pr.scale_distribution == Distribution::kGaussian ? z_scale : u_scale;
    ch.scale = pr.scale_values.size() ? pick(pr.scale_values, k, "scale_factor") : draw * pr.scale_factor;
    ch.bias_dps = pr.bias_values.size() ? pick(pr.bias_values, k, "bias_dps") : z_bias * pr.bias_dps;
    ch.misalignment_rad = pr.misalignment_values.size() ? pick(pr.misalignment_values, k, "misalignment_rad") : z_tilt * pr.misalignment_rad;
    if (ch.misalignment_rad != 0.0) {
      const Eigen::Vector3d u = ch.nominal.axis;
      const Eigen::Vector3d e1 = perpendicular(u), e2 = u.cross(e1);
      const Eigen::Vector3d dir = std::cos(tilt_dir) * e1 + std::sin(tilt_dir) * e2;
      ch.actual.axis = (std::cos(ch.misalignment_rad) * u + std::sin(ch.misalignment_rad) * dir).normalized();
    }
    g.channels.push_back(ch);
  }

  // Samples.
  const double fs = pr.sample_rate_hz, dt = 1.0 / fs;
  const auto n = static_cast<Eigen::Index>(std::floor(sim.timeline.end() * fs + 1e-9)) + 1;
  const int dof = model.dof();
  g.t.resize(n);
  g.q.resize(n, dof);
  g.counts.resize(n, static_cast<Eigen::Index>(nch));
  g.marker.setZero(n);
  Chain chain(model);
  {
    Eigen::VectorXd params(chain.parameterCount());
    for (int k = 0; k < chain.parameterCount(); ++k) params[k] = sim.lengths.at(model.parameters[static_cast<std::size_t>(k)].name);
    chain.setParameters(params);
  }
  std::vector<GyroMount> actual;
  for (const auto& ch : g.channels) actual.push_back(ch.actual);
  MountSolver forward_model(chain, actual, where);
  Eigen::VectorXd q(dof), dq(dof), walk = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(nch));
  const double full_scale = std::ldexp(1.0, pr.adc_bits);
  const double noise_sigma = pr.noise_dps_per_sqrt_hz * std::sqrt(fs);  // per sample, °/s (ARW convention)
  const double walk_sigma = pr.bias_walk_dps_per_sqrt_s * std::sqrt(dt);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    g.t[i] = t;
    sim.timeline.eval(t, q, dq);
    g.q.row(i) = q.transpose();
    const Eigen::VectorXd& omega = forward_model.forward(q, dq);
    for (std::size_t k = 0; k < nch; ++k) {
      const Channel& ch = g.channels[k];
      const auto kk = static_cast<Eigen::Index>(k);
      const double zn = noise_rng.normal(), zw = noise_rng.normal();  // always drawn: stable streams
      if (i > 0) walk[kk] += walk_sigma * zw;
      double rate = omega[kk] * kDegPerRad * (1.0 + ch.scale) + ch.bias_dps + walk[kk] + noise_sigma * zn;
      if (pr.saturation) rate = std::clamp(rate, -pr.range_dps, pr.range_dps);
      const double volts = pr.v_zero_V + rate * pr.sensitivity_mV_per_dps / 1000.0;
      double counts = volts / pr.vref_V * full_scale;
      if (pr.quantization) counts = std::round(counts);
      if (pr.saturation || pr.quantization) counts = std::clamp(counts, 0.0, full_scale - 1.0);
      g.counts(i, kk) = counts;
    }
    for (const auto& tp : sim.touches) {
      if (tp.spec.timing == TouchTiming::kMarker && tp.used.contains(t)) g.marker[i] = tp.spec.marker_value;
    }
  }

  // The session description.
  Session& s = g.session;
  s.subject = sim.id;
  s.model = model.name;
  s.profile = pr.name;
  s.sample_rate_hz = fs;
  for (const auto& ch : g.channels) {
    ChannelSpec spec;
    spec.name = ch.name;
    spec.gyro = ch.nominal.name;
    spec.values = "counts";
    spec.adc_bits = pr.adc_bits;
    spec.vref_V = pr.vref_V;
    spec.v_zero_V = pr.v_zero_V;
    spec.sensitivity_mV_per_dps = pr.sensitivity_mV_per_dps;
    spec.sign = 1;
    spec.range_dps = pr.range_dps;
    s.channels.push_back(spec);
  }
  s.marker_channel = "marker";
  s.zero_posture = sim.zero_window;
  for (const auto& tp : sim.touches) s.touches.push_back(tp.spec);
  if (sim.has_swing) s.swings.push_back({sim.swing_id, sim.swing_window});
  for (const auto& zr : sim.zero_returns) s.zero_returns.push_back(zr.window);
  s.ball_mm = sim.ball;
  s.stillness.threshold_dps = std::max(3.0, 1.5 * pr.vref_V / full_scale * 1000.0 / pr.sensitivity_mV_per_dps);
  if (s.stillness.threshold_dps > 3.0) {
    // A coarse ADC (1.5 LSB above 3 °/s) raises the threshold, and the slow ends of the moves into
    // and out of a hold then count as still for longer: a minimum-jerk move stays below a rate v
    // for a time ∝ √v. Without this a detected window reached 55 ms into the next move (10 bit
    // over 5 V, 0.67 mV/(°/s)).
    s.stillness.margin_s = 0.2 * std::sqrt(s.stillness.threshold_dps / 3.0);
  }
  if (sim.replay_csv) {
    ReplaySpec rp;
    rp.file = "joint_angles.csv";
    for (const auto& tp : sim.touches) rp.touch_windows[tp.spec.id] = tp.used;
    s.replay = rp;
  }
  s.truth = "truth.json";
  return g;
}

std::string countText(double v, bool integral) { return integral ? format("%.0f", v) : full(v); }

std::string lvmText(const Generated& g) {
  const auto n = g.t.size();
  const std::size_t nch = g.channels.size() + 1;  // + marker
  const double dt = 1.0 / g.sim.profile.sample_rate_hz;
  const bool integral = g.sim.profile.quantization;
  std::string out;
  out.reserve(static_cast<std::size_t>(n) * (8 + 8 * nch) + 2048);
  out += "LabVIEW Measurement\t\nWriter_Version\t2\nReader_Version\t2\nSeparator\tTab\nDecimal_Separator\t.\n"
         "Multi_Headings\tNo\nX_Columns\tOne\nTime_Pref\tRelative\nOperator\tkincal virtual_subject\n"
         "Description\tsimulated session " + g.sim.id + " (profile " + g.sim.profile.name + ")\n"
         "Date\t2011/06/01\nTime\t12:00:00.000000\n***End_of_Header***\t\n\t\n";
  auto row = [&](const std::string& tag, const std::string& cell) {
    out += tag;
    for (std::size_t k = 0; k < nch; ++k) out.append("\t").append(cell);
    out += "\n";
  };
  out += format("Channels\t%zu", nch);
  for (std::size_t k = 1; k < nch; ++k) out += "\t";
  out += "\n";
  row("Samples", format("%ld", static_cast<long>(n)));
  row("Date", "2011/06/01");
  row("Time", "12:00:00.000000");
  row("Y_Unit_Label", "counts");
  row("X_Dimension", "Time");
  row("X0", "0.0000000000000000E+0");
  row("Delta_X", format("%.6f", dt));
  out += "***End_of_Header***\t\nX_Value";
  for (const auto& ch : g.channels) out.append("\t").append(ch.name);
  out += "\tmarker\tComment\n";
  for (Eigen::Index i = 0; i < n; ++i) {
    out += format("%.6f", g.t[i]);
    for (Eigen::Index k = 0; k < g.counts.cols(); ++k) out.append("\t").append(countText(g.counts(i, k), integral));
    out += format("\t%d\n", g.marker[i]);
  }
  return out;
}

std::string csvText(const Generated& g) {
  std::string out = "time_s";
  for (const auto& ch : g.channels) out.append(",").append(ch.name);
  out += ",marker\n";
  const bool integral = g.sim.profile.quantization;
  for (Eigen::Index i = 0; i < g.t.size(); ++i) {
    out += format("%.6f", g.t[i]);
    for (Eigen::Index k = 0; k < g.counts.cols(); ++k) out.append(",").append(countText(g.counts(i, k), integral));
    out += format(",%d\n", g.marker[i]);
  }
  return out;
}

json vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index k = 0; k < v.size(); ++k) a.push_back(v[k]);
  return a;
}

/// Rounds to 12 significant digits for the trajectory tables (sub-nanoradian; keeps files small).
double r12(double v) { return std::stod(format("%.12g", v)); }

json truthJson(const ModelDescription& model, const Generated& g) {
  const Simulation& sim = g.sim;
  json j;
  j["schema_version"] = kSessionSchemaVersion;
  j["subject"] = sim.id;
  j["model"] = model.name;
  j["lengths_mm"] = sim.lengths;
  j["joint_offsets_rad"] = vec(sim.q_zero);
  j["notes"] = "body from " + sim.body_source + "; sex " + sim.sex +
               " (the proportions are the same for both sexes); joint_offsets_rad is the true zero posture "
               "(mounting offsets): q_true ~ q_read + offset";
  j["touches"] = json::array();
  for (const auto& tp : sim.touches) {
    j["touches"].push_back({{"id", tp.spec.id}, {"point", tp.spec.point}, {"target_mm", vec(tp.spec.position_mm)},
                            {"contact_mm", vec(tp.contact_mm)}, {"q", vec(tp.q)}, {"wrist_at_home", tp.spec.wrist_at_home},
                            {"hold_s", {tp.hold.start_s, tp.hold.end_s}}});
  }
  j["swings"] = json::array();
  if (sim.has_swing) {
    Chain chain(model);
    Eigen::VectorXd params(chain.parameterCount());
    for (int k = 0; k < chain.parameterCount(); ++k) params[k] = sim.lengths.at(model.parameters[static_cast<std::size_t>(k)].name);
    chain.setParameters(params);
    ChainData data(chain);
    json t = json::array(), q = json::array(), head = json::array();
    long impact_index = -1;
    for (Eigen::Index i = 0; i < g.t.size(); ++i) {
      if (!sim.swing_window.contains(g.t[i])) continue;
      t.push_back(g.t[i]);
      json row = json::array();
      for (Eigen::Index k = 0; k < g.q.cols(); ++k) row.push_back(r12(g.q(i, k)));
      q.push_back(row);
      forwardKinematics(chain, data, g.q.row(i).transpose());
      const Eigen::Vector3d p = data.endPosition();
      head.push_back({r12(p[0]), r12(p[1]), r12(p[2])});
      if (impact_index < 0 && g.t[i] >= sim.impact_t - 0.5 / g.sim.profile.sample_rate_hz) impact_index = static_cast<long>(t.size()) - 1;
    }
    j["swings"].push_back({{"id", sim.swing_id}, {"t_s", t}, {"q", q}, {"club_head_mm", head},
                           {"impact", {{"t_s", sim.impact_t}, {"index", impact_index}, {"speed_mps", sim.impact_speed_mps},
                                       {"ball_mm", vec(sim.ball)}}}});
  }
  json sensor = {{"profile", sim.profile.name}, {"sample_rate_hz", sim.profile.sample_rate_hz}, {"channels", json::array()}};
  for (const auto& ch : g.channels) {
    sensor["channels"].push_back({{"name", ch.name}, {"gyro", ch.nominal.name}, {"scale_error", ch.scale},
                                  {"bias_dps", ch.bias_dps}, {"misalignment_rad", ch.misalignment_rad},
                                  {"actual_axis", vec(ch.actual.axis)}});
  }
  sensor["touch_radius_mm"] = sim.profile.touch_radius_mm;
  sensor["noise_dps_per_sqrt_hz"] = sim.profile.noise_dps_per_sqrt_hz;
  sensor["bias_walk_dps_per_sqrt_s"] = sim.profile.bias_walk_dps_per_sqrt_s;
  sensor["quantization"] = sim.profile.quantization;
  sensor["saturation"] = sim.profile.saturation;
  // Only when not today's draws, so that default sessions keep their bytes.
  if (sim.profile.scale_distribution != Distribution::kUniform) sensor["scale_distribution"] = toString(sim.profile.scale_distribution);
  if (sim.profile.mount_offset_distribution != Distribution::kGaussian) {
    sensor["mount_offset_distribution"] = toString(sim.profile.mount_offset_distribution);
  }
  j["sensor"] = sensor;
  if (!sim.zero_returns.empty()) {
    j["zero_returns"] = json::array();
    for (const auto& zr : sim.zero_returns) {
      j["zero_returns"].push_back({{"start_s", zr.window.start_s}, {"end_s", zr.window.end_s}, {"q", vec(zr.q)}});
    }
  }
  return j;
}

std::string replayCsv(const ModelDescription& model, const Generated& g) {
  std::string out = "time_s";
  for (const auto& joint : model.joints) out.append(",").append(joint.name);
  out += "\n";
  const auto step = std::max<Eigen::Index>(1, static_cast<Eigen::Index>(std::llround(g.sim.profile.sample_rate_hz / g.sim.replay_rate_hz)));
  for (Eigen::Index i = 0; i < g.t.size(); i += step) {
    out += format("%.6f", g.t[i]);
    for (Eigen::Index k = 0; k < g.q.cols(); ++k) out.append(",").append(format("%.12g", g.q(i, k)));
    out += "\n";
  }
  return out;
}

class VirtualSubject final : public SensorPlugin {
 public:
  bool canSimulate() const override { return true; }

  SimulatedSession simulate(const ModelDescription& model, const json& subject, const std::string& where) const override {
    Generated g = generate(model, subject, where);
    SimulatedSession out;
    out.name = g.sim.id;
    const std::string data_name = g.sim.file_format == "lvm" ? "recording.lvm" : "recording.csv";
    const std::string data = g.sim.file_format == "lvm" ? lvmText(g) : csvText(g);
    g.session.files = {{data_name, g.sim.file_format, sha256Hex(data)}};
    std::vector<SessionFile> files;
    files.push_back({"session.json", sessionToJson(g.session).dump(2) + "\n"});
    files.push_back({data_name, data});
    files.push_back({"truth.json", truthJson(model, g).dump() + "\n"});
    if (g.sim.replay_csv) files.push_back({"joint_angles.csv", replayCsv(model, g)});
    out.files = files;
    out.summary = {{"subject", g.sim.id}, {"profile", g.sim.profile.name}, {"samples", g.t.size()},
                   {"duration_s", g.t.size() ? g.t[g.t.size() - 1] : 0.0}, {"touches", g.sim.touches.size()},
                   {"impact_speed_mps", g.sim.impact_speed_mps}, {"lengths_mm", g.sim.lengths}};
    return out;
  }

  /// The perfect sensor: the true joint angles of the simulation described by `options`.
  Recording read(const ModelDescription& model, const json& options, const std::string& where) const override {
    const Generated g = generate(model, options, where);
    Recording r;
    r.session = g.sim.id;
    r.subject = g.sim.id;
    r.model = model.name;
    for (const auto& joint : model.joints) r.joint_names.push_back(joint.name);
    for (const auto& tp : g.sim.touches) {
      Touch t;
      t.id = tp.spec.id;
      t.point = tp.spec.point;
      t.target_mm = tp.spec.position_mm;
      t.q = tp.q;
      t.q_spread = Eigen::VectorXd::Zero(model.dof());
      t.t_start_s = tp.used.start_s;
      t.t_end_s = tp.used.end_s;
      t.t_s = tp.used.centre();
      t.position_sigma_mm = tp.spec.position_sigma_mm;
      t.wrist_at_home = tp.spec.wrist_at_home;
      r.touches.push_back(t);
    }
    Truth truth;
    truth.lengths_mm = g.sim.lengths;
    truth.joint_offsets_rad = g.sim.q_zero;
    for (const auto& tp : g.sim.touches) truth.touch_q[tp.spec.id] = tp.q;
    if (g.sim.has_swing) {
      Swing s;
      s.id = g.sim.swing_id;
      std::vector<Eigen::Index> rows;
      for (Eigen::Index i = 0; i < g.t.size(); ++i) {
        if (g.sim.swing_window.contains(g.t[i])) rows.push_back(i);
      }
      s.t_s.resize(static_cast<Eigen::Index>(rows.size()));
      s.q.resize(static_cast<Eigen::Index>(rows.size()), model.dof());
      for (std::size_t k = 0; k < rows.size(); ++k) {
        s.t_s[static_cast<Eigen::Index>(k)] = g.t[rows[k]];
        s.q.row(static_cast<Eigen::Index>(k)) = g.q.row(rows[k]);
      }
      truth.swing_q[s.id] = s.q;
      truth.swing_impact_t_s[s.id] = g.sim.impact_t;
      truth.swing_impact_speed_mps[s.id] = g.sim.impact_speed_mps;
      r.swings.push_back(s);
    }
    for (const auto& ch : g.channels) truth.gyro_scales[ch.nominal.name] = ch.scale;
    r.ball_mm = g.sim.ball;
    r.truth = truth;
    return r;
  }
};

}  // namespace
}  // namespace kincal::sensors

KINCAL_PLUGIN(kincal::sensors::VirtualSubject, "sensor", "virtual_subject", "1.0.0",
              "simulated golfer with known truth: writes sessions (kincal simulate) or reads as a perfect sensor")
