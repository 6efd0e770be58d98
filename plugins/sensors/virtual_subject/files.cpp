// The virtual subject's session files as text: recording.lvm / .csv, truth.json, joint_angles.csv.
#include "simulation.hpp"

namespace kincal::sensors::virtual_subject {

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
    if (!tp.held.empty()) {
      json held = json::object();
      for (const auto& [k, v] : tp.told) held[model.joints[static_cast<std::size_t>(k)].name] = v;
      j["touches"].back()["held_rad"] = held;  // as told; "q" has the angles taken
    }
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

}  // namespace kincal::sensors::virtual_subject
