// The virtual subject's sensor profiles and the overrides of their ADC, gyro and error terms.
#include "simulation.hpp"

namespace kincal::sensors::virtual_subject {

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
    p.instruction_sigma_rad = 0.05;  // a told joint angle held within about 3° (our assumption)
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
    p.instruction_sigma_rad = 0.05;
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
                    "mount_offset_distribution", "instruction_sigma_rad"});
  if (e.contains("all")) {
    // "all": false switches every term off (then terms listed beside it switch back on).
    if (!c.boolean(e, ptr, "all", true)) {
      p.scale_factor = p.misalignment_rad = p.bias_dps = p.bias_walk_dps_per_sqrt_s = p.noise_dps_per_sqrt_hz = 0.0;
      p.touch_radius_mm = p.mount_offset_rad = p.instruction_sigma_rad = 0.0;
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
  term("instruction_sigma_rad", p.instruction_sigma_rad, nullptr);
  term("mount_offset_rad", p.mount_offset_rad, &p.mount_offset_values);
  p.quantization = c.boolean(e, ptr, "quantization", p.quantization);
  p.saturation = c.boolean(e, ptr, "saturation", p.saturation);
  p.scale_distribution = distribution(e, ptr, "scale_distribution", p.scale_distribution, c);
  p.mount_offset_distribution = distribution(e, ptr, "mount_offset_distribution", p.mount_offset_distribution, c);
}

}  // namespace kincal::sensors::virtual_subject
