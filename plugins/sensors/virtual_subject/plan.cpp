// The virtual subject's motion: body lengths, the zero posture, touch postures by inverse
// kinematics, zero returns and the swing, laid out on one timeline.
#include "simulation.hpp"

namespace kincal::sensors::virtual_subject {

bool isWristJoint(const std::string& name) { return name.find("wrist") != std::string::npos || name == "club_roll"; }

Eigen::VectorXd startPosture(const ModelDescription& model) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.dof());
  if (static_cast<int>(model.start_posture.size()) == model.dof()) {
    for (int k = 0; k < model.dof(); ++k) q[k] = model.start_posture[static_cast<std::size_t>(k)];
  }
  return q;
}

/// The model's own simulation default (ModelDescription::simulation), empty when it gives none.
Eigen::VectorXd modelDefault(const std::vector<double>& values) {
  return Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

/// Default backswing displacement D (rad) per shipped model; empty when there is none.
Eigen::VectorXd defaultBackswing(const ModelDescription& model) {
  if (!model.simulation.backswing_rad.empty()) return modelDefault(model.simulation.backswing_rad);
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
  if (!model.simulation.follow_through_rad.empty()) return modelDefault(model.simulation.follow_through_rad);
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
  if (!model.simulation.address_rad.empty()) return modelDefault(model.simulation.address_rad);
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
  Random instruction_rng(seed * 1000003u + 10u);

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
  if (body.contains("stature_mm")) sim.subject_info.stature_mm = body["stature_mm"].get<double>();
  if (const int club = model.parameterIndex("club"); club >= 0) sim.subject_info.club_length_mm = params[club];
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
    c.object(t, p, {"id", "point", "position_mm", "time", "wrist_at_home", "held_rad"});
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
    // The posture instruction: joints the subject holds at given angles while touching (e.g. the
    // elbow bent 60°, the wrist at home); the others follow from the point.
    std::map<int, double> held;
    if (t.contains("held_rad")) {
      const json& h = t["held_rad"];
      if (!h.is_object() || h.empty()) c.fail(p + "/held_rad", "expected an object {joint name: angle in rad}, got " + h.dump());
      for (const auto& item : h.items()) {
        int j = -1;
        std::string names;
        for (int i = 0; i < dof; ++i) {
          const std::string& name = model.joints[static_cast<std::size_t>(i)].name;
          if (name == item.key()) j = i;
          names += (i ? ", " : "") + name;
        }
        if (j < 0) c.fail(p + "/held_rad/" + item.key(), "unknown joint of model \"" + model.name + "\"; known: " + names);
        const double v = c.number(h, p + "/held_rad", item.key().c_str(), 0.0);
        if (v < chain.lowerLimits()[j] || v > chain.upperLimits()[j]) {
          c.fail(p + "/held_rad/" + item.key(), format("expected an angle inside the joint's range of motion %.4f..%.4f rad, got %.17g",
                                                        chain.lowerLimits()[j], chain.upperLimits()[j], v));
        }
        if (tp.spec.wrist_at_home && isWristJoint(item.key())) {
          c.fail(p + "/held_rad/" + item.key(), "the touch has wrist_at_home: true, which holds this joint at 0 already");
        }
        // The subject follows the instruction within its own precision, inside the range.
        const double e = sim.profile.instruction_sigma_rad * instruction_rng.normal();
        held[j] = std::clamp(v + e, chain.lowerLimits()[j], chain.upperLimits()[j]);
        tp.told[j] = v;
      }
    }
    // The posture: IK with the club's roll at home (thesis 3.2.1), the wrist too when asked, and the
    // instructed joints at their angles.
    Chain ik_chain = chain;
    for (int j = 0; j < dof; ++j) {
      const std::string& name = model.joints[static_cast<std::size_t>(j)].name;
      if (held.count(j)) {
        ik_chain.freezeJoint(j, held[j]);
      } else if (name == "club_roll" || (tp.spec.wrist_at_home && isWristJoint(name))) {
        ik_chain.freezeJoint(j, 0.0);
      }
    }
    ChainData ik_data(ik_chain);
    Eigen::VectorXd q0 = q_start;
    for (int j = 0; j < dof; ++j) {
      if (ik_chain.isFrozen(j)) q0[j] = held.count(j) ? held[j] : 0.0;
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
      if (ik_chain.isFrozen(j)) tp.q[j] = held.count(j) ? held[j] : 0.0;
    }
    tp.held = held;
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
        c.fail("/swing/follow_through", "\"full\" is defined for dh6 and dh4 and for a model that supplies "
                                        "simulation.follow_through_rad; give {\"scale\", \"extra_rad\", "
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
                                     "dh6 and dh4, and for a model that supplies simulation.backswing_rad); give one "
                                     "displacement per joint (rad)");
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
      if (q_address.size() != dof) {
        c.fail("/address_q", "missing: model \"" + model.name + "\" has no default address posture (defaults exist "
                             "for dh6 and dh4, and for a model that supplies simulation.address_rad); give the "
                             "address posture (rad) or ball_mm");
      }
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

}  // namespace kincal::sensors::virtual_subject
