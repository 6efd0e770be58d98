// The virtual subject's parts, shared by its files: the sensor profile and its error terms
// (profile.cpp), the planned motion (plan.cpp), the generated signals (generate.cpp) and the session's
// files as text (files.cpp). Internal header of the virtual_subject plugin.
#pragma once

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

namespace kincal::sensors::virtual_subject {

constexpr double kPi = 3.141592653589793238462643383279502884;
constexpr double kDeg = kPi / 180.0;

// ---- the sensor profile and its error terms (profile.cpp) ----

/// How a random error term with parameter `value` is drawn: uniform in ±value, or normal with
/// σ = value.
enum class Distribution { kUniform, kGaussian };

/// The distribution's name ("uniform", "gaussian").
const char* toString(Distribution d);

/// `parent[key]` as a Distribution (`fallback` when absent); anything else is a ConfigError naming
/// the pointer and the known names.
Distribution distribution(const json& parent, const std::string& ptr, const char* key, Distribution fallback,
                          const JsonChecker& c);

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
  /// A posture instruction ("elbow bent 60°") is followed within N(0, σ²) per held joint (rad).
  double instruction_sigma_rad = 0.0;
  double mount_offset_rad = 0.0;      ///< per-joint offset of the zero posture from home: σ or half-width
  /// Today's draws by default: scales uniform in ±scale_factor, offsets normal with σ = mount_offset_rad.
  Distribution scale_distribution = Distribution::kUniform;
  Distribution mount_offset_distribution = Distribution::kGaussian;
  // Explicit per-channel / per-joint values (override the random draw when not empty).
  Eigen::VectorXd scale_values, bias_values, misalignment_values, mount_offset_values;
};

/// The named profile ("ideal", ...); a ConfigError naming `ptr` for an unknown name.
Profile profileByName(const std::string& name, const JsonChecker& c, const std::string& ptr);

/// Applies `sensor` (ADC / gyro overrides) and `sensor_errors` (error-term overrides) to a profile.
void applyOverrides(Profile& p, const json& cfg, const JsonChecker& c);

// ---- the motion (plan.cpp) ----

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
  std::map<int, double> held;  // the joints held, at the angles the subject took (rad)
  std::map<int, double> told;  // the posture instruction: the angles it was told (rad)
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
  /// What session.json's subject_info says: the body's stature (when the body is given by one)
  /// and its true club length (when the model has a "club" parameter).
  SubjectInfo subject_info;
};

/// The simulation a config describes: body, touches, zero returns and swing on one timeline.
Simulation plan(const ModelDescription& model, const json& cfg, const std::string& where);

// ---- the signals (generate.cpp) ----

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

/// The planned motion sampled, through the mount model and the sensor error model to ADC counts.
Generated generate(const ModelDescription& model, const json& cfg, const std::string& where);

// ---- the session's files as text (files.cpp) ----

json vec(const Eigen::VectorXd& v);
/// recording.lvm, recording.csv, truth.json and joint_angles.csv.
std::string lvmText(const Generated& g);
std::string csvText(const Generated& g);
json truthJson(const ModelDescription& model, const Generated& g);
std::string replayCsv(const ModelDescription& model, const Generated& g);

}  // namespace kincal::sensors::virtual_subject
