// The virtual subject's signals: the timeline sampled, the gyro rates from the mount model, the
// sensor error model (scales, misalignment, bias, walk, noise, quantisation, saturation) to ADC counts.
#include "simulation.hpp"

namespace kincal::sensors::virtual_subject {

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
  if (sim.subject_info.stature_mm || sim.subject_info.club_length_mm) s.subject_info = sim.subject_info;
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

}  // namespace kincal::sensors::virtual_subject
