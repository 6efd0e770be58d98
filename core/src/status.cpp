#include "kincal/status.hpp"

#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "kincal/format.hpp"
#include "kincal/pipeline.hpp"

namespace kincal {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Quality worse(Quality a, Quality b) { return static_cast<int>(a) >= static_cast<int>(b) ? a : b; }

/// Saturated rows of the gyro stream in [first, last).
long saturatedIn(const GyroStream& gyro, long first, long last) {
  long n = 0;
  for (long i = std::max(0L, first); i < last && i < static_cast<long>(gyro.saturated.size()); ++i) n += gyro.saturated[static_cast<std::size_t>(i)];
  return n;
}

bool hasFlag(const Touch& t, const char* flag) {
  return std::find(t.flags.begin(), t.flags.end(), flag) != t.flags.end();
}

std::string joinFlags(const Touch& t) {
  std::string out;
  for (const auto& f : t.flags) out += (out.empty() ? "" : ", ") + f;
  return out;
}

}  // namespace

const char* toString(Quality q) {
  switch (q) {
    case Quality::kOk: return "ok";
    case Quality::kWarning: return "warning";
    case Quality::kFailed: return "failed";
  }
  return "?";
}

bool qualityFromString(const std::string& text, Quality& q) {
  if (text == "ok") q = Quality::kOk;
  else if (text == "warning") q = Quality::kWarning;
  else if (text == "failed") q = Quality::kFailed;
  else return false;
  return true;
}

void StageQuality::add(Quality level, const std::string& text) {
  reasons.push_back({level, text});
  status = worse(status, level);
}

std::vector<std::string> RunQuality::reasonLines() const {
  std::vector<std::string> out;
  for (const auto& s : stages) {
    for (const auto& r : s.reasons) out.push_back(s.stage + ": " + toString(r.level) + ": " + r.text);
  }
  return out;
}

std::pair<double, double> chi2Interval(int dof, double probability) {
  if (dof <= 0) return {kNaN, kNaN};
  const boost::math::chi_squared_distribution<double> d(static_cast<double>(dof));
  const double tail = (1.0 - probability) / 2.0;
  return {boost::math::quantile(d, tail), boost::math::quantile(d, 1.0 - tail)};
}

StageQuality assessEstimate(const Estimate& e, const ModelDescription& model, const QualityRules& rules) {
  StageQuality s;
  s.stage = e.stage.empty() ? "estimate" : e.stage;
  if (!e.report.converged) s.add(Quality::kFailed, "the solve did not converge: " + e.report.termination);
  const auto n = static_cast<Eigen::Index>(e.names.size());
  for (Eigen::Index i = 0; i < n && i < e.values.size(); ++i) {
    const std::string& name = e.names[static_cast<std::size_t>(i)];
    if (!std::isfinite(e.values[i])) s.add(Quality::kFailed, format("%s is not a finite number", name.c_str()));
  }
  // Values on a bound: a constrained minimum, σ and covariance not valid.
  for (std::size_t i = 0; i < e.at_bound.size() && i < e.names.size(); ++i) {
    if (e.at_bound[i] == 0) continue;
    const int p = model.parameterIndex(e.names[i]);
    const char* side = e.at_bound[i] < 0 ? "lower" : "upper";
    if (p >= 0) {
      const BodyParameter& bp = model.parameters[static_cast<std::size_t>(p)];
      s.add(Quality::kWarning, format("%s ended on its %s bound (%.6g mm): the data do not determine it and its σ is not valid",
                                      e.names[i].c_str(), side, e.at_bound[i] < 0 ? bp.lower_mm : bp.upper_mm));
    } else {
      s.add(Quality::kWarning, format("%s ended on its %s bound: the data do not determine it and its σ is not valid",
                                      e.names[i].c_str(), side));
    }
  }
  // σ of the lengths, relative to the value.
  bool sigma_unknown = false;
  for (Eigen::Index i = 0; i < n && i < e.sigma.size(); ++i) {
    const std::string& name = e.names[static_cast<std::size_t>(i)];
    if (!std::isfinite(e.sigma[i])) {
      sigma_unknown = true;
      continue;
    }
    if (model.parameterIndex(name) < 0 || !(std::abs(e.values[i]) > 0)) continue;
    const double rel = e.sigma[i] / std::abs(e.values[i]);
    if (rel > rules.max_relative_sigma) {
      s.add(Quality::kWarning, format("%s = %.4g ± %.4g mm: its 1σ is %.0f %% of the value (threshold %.0f %%)",
                                      name.c_str(), e.values[i], e.sigma[i], 100.0 * rel,
                                      100.0 * rules.max_relative_sigma));
    }
  }
  if (sigma_unknown) {
    s.add(Quality::kWarning, "σ not determined (as many equations as unknowns and no noise model)");
  }
  // Strong correlations, strongest first.
  if (e.correlation.rows() == n && e.correlation.cols() == n) {
    struct Pair { double rho; Eigen::Index i, j; };
    std::vector<Pair> strong;
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = i + 1; j < n; ++j) {
        const double rho = e.correlation(i, j);
        if (std::isfinite(rho) && std::abs(rho) > rules.max_abs_correlation) strong.push_back({rho, i, j});
      }
    }
    std::sort(strong.begin(), strong.end(), [](const Pair& a, const Pair& b) { return std::abs(a.rho) > std::abs(b.rho); });
    const std::size_t shown = std::min<std::size_t>(strong.size(), 3);
    for (std::size_t k = 0; k < shown; ++k) {
      s.add(Quality::kWarning,
            format("%s and %s are correlated at ρ = %+.3f (|ρ| threshold %.2f): the data hardly tell them apart",
                   e.names[static_cast<std::size_t>(strong[k].i)].c_str(),
                   e.names[static_cast<std::size_t>(strong[k].j)].c_str(), strong[k].rho, rules.max_abs_correlation));
    }
    if (strong.size() > shown) {
      s.add(Quality::kWarning, format("%zu more pairs are correlated beyond |ρ| %.2f", strong.size() - shown,
                                      rules.max_abs_correlation));
    }
  }
  // χ² against its interval.
  const int dof = e.equations - e.unknowns;
  if (e.noise_model_known && e.chi2 >= 0 && dof > 0) {
    const auto [lo, hi] = chi2Interval(dof, rules.chi2_interval);
    if (e.chi2 > hi) {
      s.add(Quality::kWarning,
            format("chi2 %.2f above its %.1f %% interval %.2f..%.2f for %d degrees of freedom: the residuals are "
                   "larger than the noise model says (σ understated by about %.1fx)",
                   e.chi2, 100.0 * rules.chi2_interval, lo, hi, dof, std::sqrt(e.chi2 / dof)));
    } else if (e.chi2 < lo) {
      s.add(Quality::kWarning,
            format("chi2 %.2f below its %.1f %% interval %.2f..%.2f for %d degrees of freedom: the residuals are "
                   "smaller than the noise model says (σ overstated by about %.1fx)",
                   e.chi2, 100.0 * rules.chi2_interval, lo, hi, dof, std::sqrt(dof / std::max(e.chi2, 1e-300))));
    }
  }
  return s;
}

RunQuality assessRun(const RunResult& run, const QualityRules& rules) {
  RunQuality q;
  q.rules = rules;
  QualityCounts& c = q.counts;
  const Recording& rec = run.recording;
  // The sensor: touches left out, saturated samples in touch windows.
  {
    StageQuality s;
    s.stage = "sensor";
    auto touchSaturation = [&](const Touch& t, bool left_out) {
      long sat = -1;
      if (rec.gyro && t.first_sample >= 0 && t.last_sample > t.first_sample) {
        sat = saturatedIn(*rec.gyro, t.first_sample, t.last_sample);
      }
      if (sat > 0) c.saturated_touch_samples += sat;
      if (left_out) {
        s.add(Quality::kWarning,
              sat > 0 ? format("touch \"%s\": %ld saturated samples in its still window; left out of identify and "
                               "calibrate (%s)",
                               t.id.c_str(), sat, joinFlags(t).c_str())
                      : format("touch \"%s\" left out of identify and calibrate: %s", t.id.c_str(), joinFlags(t).c_str()));
      } else if (sat > 0 || hasFlag(t, "saturated")) {
        s.add(Quality::kWarning, sat > 0 ? format("touch \"%s\": %ld saturated samples in its still window", t.id.c_str(), sat)
                                         : format("touch \"%s\" is flagged saturated", t.id.c_str()));
      }
    };
    for (const Touch& t : run.left_out_touches) touchSaturation(t, true);
    for (const Touch& t : rec.touches) touchSaturation(t, false);
    c.touches_left_out = static_cast<int>(run.left_out_touches.size());
    q.stages.push_back(std::move(s));
  }
  auto estimate = [&](const std::optional<Estimate>& e, double& chi2_dof) {
    if (!e) return;
    StageQuality s = assessEstimate(*e, run.model, rules);
    for (int b : e->at_bound) c.at_bound += b != 0 ? 1 : 0;
    const int dof = e->equations - e->unknowns;
    if (e->noise_model_known && e->chi2 >= 0 && dof > 0) chi2_dof = e->chi2 / dof;
    const auto n = e->correlation.rows();
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = i + 1; j < e->correlation.cols(); ++j) {
        if (std::isfinite(e->correlation(i, j))) c.max_abs_correlation = std::max(c.max_abs_correlation, std::abs(e->correlation(i, j)));
      }
    }
    q.stages.push_back(std::move(s));
  };
  estimate(run.identified, c.chi2_dof_identify);
  estimate(run.calibrated, c.chi2_dof_calibrate);
  if (run.trajectory) {
    const Trajectory& t = *run.trajectory;
    StageQuality s;
    s.stage = "trajectory";
    const Swing* swing = nullptr;
    for (const auto& sw : rec.swings) {
      if (sw.id == t.swing) swing = &sw;
    }
    const long impact = t.figures.impact_index;
    if (swing) {
      for (std::size_t i = 0; i < swing->saturated.size(); ++i) {
        if (!swing->saturated[i]) continue;
        ++c.saturated_swing_samples;
        if (static_cast<long>(i) <= impact) ++c.saturated_before_impact;
      }
    }
    const long n = static_cast<long>(t.t_s.size());
    const SaturationRepair* repair = run.saturation_repair ? &*run.saturation_repair : nullptr;
    if (c.saturated_before_impact > 0 && repair && repair->repaired) {
      const bool sigma = run.impact_error && run.impact_error->known;
      s.add(Quality::kWarning,
            format("%ld of the %ld samples up to impact are saturated and repaired from the return to the zero posture "
                   "after the swing: the angles there are reconstructed, not measured%s",
                   c.saturated_before_impact, impact + 1,
                   sigma ? format(", and the figures carry the repair's uncertainty (miss ± %.1f mm, impact speed ± %.2f m/s)",
                                  run.impact_error->miss_sigma_mm, run.impact_error->speed_sigma_mps)
                               .c_str()
                         : ""));
    } else if (c.saturated_before_impact > 0) {
      s.add(Quality::kFailed,
            format("%ld of the %ld samples up to impact are saturated: the gyro rates were clipped, so the angles, the "
                   "path, the miss and the impact speed are computed from saturated data and cannot be trusted%s",
                   c.saturated_before_impact, impact + 1,
                   repair && !repair->reason.empty() ? (" (not repaired: " + repair->reason + ")").c_str() : ""));
    }
    // A swing is fastest at impact. When the gyros turn fastest only after the samples that could be
    // integrated (the mount model near-singular from there on), and the impact found among those is
    // well before it, the downswing was cut off: that "impact" is another moment of the swing.
    long fastest = -1;
    if (t.analysed >= 0 && t.analysed < n && rec.gyro && swing && swing->first_sample >= 0 &&
        swing->first_sample + n <= rec.gyro->omega.rows()) {
      double peak = -1.0;
      for (long i = 0; i < n; ++i) {
        const double v = rec.gyro->omega.row(swing->first_sample + i).cwiseAbs().sum();
        if (v > peak) peak = v, fastest = i;
      }
    }
    const double margin_s = 0.1;
    const bool cut_off = fastest >= 0 && fastest >= t.analysed && impact >= 0 && impact < n &&
                         t.t_s[fastest] - t.t_s[impact] > margin_s;
    if (c.saturated_swing_samples > c.saturated_before_impact && !cut_off) {
      s.add(Quality::kWarning, format("%ld samples after impact are saturated: the follow-through is not reliable",
                                      c.saturated_swing_samples - c.saturated_before_impact));
    }
    if (t.analysed >= 0 && t.analysed < n) {
      if (cut_off) {
        s.add(Quality::kFailed,
              format("the mount model is near-singular from t = %.3f s, before the swing's fastest moment (t = %.3f s, "
                     "where the impact is): the impact found at t = %.3f s is another moment of the swing, so the miss "
                     "and the impact speed are not measured",
                     t.t_s[t.analysed], t.t_s[fastest], t.t_s[impact]));
      } else {
        s.add(Quality::kWarning, format("the figures come from the first %ld of %ld samples: the mount model is "
                                        "near-singular from there on",
                                        t.analysed, n));
      }
    }
    if (!std::isfinite(t.figures.impact_speed_mps) || (t.ball_mm && !std::isfinite(t.figures.miss_mm))) {
      s.add(Quality::kFailed, "the impact speed or the miss is not a finite number");
    }
    q.stages.push_back(std::move(s));
  }
  if (run.validation) q.stages.push_back(assessValidation(*run.validation, rules));
  for (const auto& s : q.stages) q.status = worse(q.status, s.status);
  return q;
}

ResultGroup statusTree(const RunQuality& q) {
  ResultGroup g;
  g.attributes["status"] = ResultValue::text(toString(q.status));
  const QualityCounts& c = q.counts;
  g.attributes["saturated_touch_samples"] = ResultValue::integer(c.saturated_touch_samples);
  g.attributes["saturated_swing_samples"] = ResultValue::integer(c.saturated_swing_samples);
  g.attributes["saturated_before_impact"] = ResultValue::integer(c.saturated_before_impact);
  g.attributes["touches_left_out"] = ResultValue::integer(c.touches_left_out);
  g.attributes["at_bound"] = ResultValue::integer(c.at_bound);
  g.attributes["chi2_dof_identify"] = ResultValue::number(c.chi2_dof_identify);
  g.attributes["chi2_dof_calibrate"] = ResultValue::number(c.chi2_dof_calibrate);
  g.attributes["max_abs_correlation"] = ResultValue::number(c.max_abs_correlation);
  nlohmann::ordered_json rules;
  rules["max_abs_correlation"] = q.rules.max_abs_correlation;
  rules["max_relative_sigma"] = q.rules.max_relative_sigma;
  rules["chi2_interval"] = q.rules.chi2_interval;
  g.attributes["rules"] = ResultValue::text(rules.dump());
  std::vector<std::string> stages, stage_status, reasons, reason_stage, reason_level;
  for (const auto& s : q.stages) {
    stages.push_back(s.stage);
    stage_status.push_back(toString(s.status));
    for (const auto& r : s.reasons) {
      reasons.push_back(r.text);
      reason_stage.push_back(s.stage);
      reason_level.push_back(toString(r.level));
    }
  }
  g.datasets["stages"] = ResultValue::stringList(stages);
  g.datasets["stage_status"] = ResultValue::stringList(stage_status);
  g.datasets["reasons"] = ResultValue::stringList(reasons);
  g.datasets["reason_stage"] = ResultValue::stringList(reason_stage);
  g.datasets["reason_level"] = ResultValue::stringList(reason_level);
  return g;
}

std::optional<RunQuality> readStatus(const ResultGroup& root) {
  const ResultGroup* g = root.group("/status");
  if (!g) return std::nullopt;
  RunQuality q;
  auto text = [&](const char* name) -> std::string {
    const auto it = g->attributes.find(name);
    return it != g->attributes.end() && !it->second.strings.empty() ? it->second.strings[0] : std::string();
  };
  auto number = [&](const char* name, double fallback) {
    const auto it = g->attributes.find(name);
    return it != g->attributes.end() && !it->second.numbers.empty() ? it->second.numbers[0] : fallback;
  };
  auto strings = [&](const char* name) {
    const auto it = g->datasets.find(name);
    return it != g->datasets.end() ? it->second.strings : std::vector<std::string>{};
  };
  if (!qualityFromString(text("status"), q.status)) return std::nullopt;
  QualityCounts& c = q.counts;
  c.saturated_touch_samples = static_cast<long>(number("saturated_touch_samples", 0));
  c.saturated_swing_samples = static_cast<long>(number("saturated_swing_samples", 0));
  c.saturated_before_impact = static_cast<long>(number("saturated_before_impact", 0));
  c.touches_left_out = static_cast<int>(number("touches_left_out", 0));
  c.at_bound = static_cast<int>(number("at_bound", 0));
  c.chi2_dof_identify = number("chi2_dof_identify", -1);
  c.chi2_dof_calibrate = number("chi2_dof_calibrate", -1);
  c.max_abs_correlation = number("max_abs_correlation", 0);
  const auto stages = strings("stages"), stage_status = strings("stage_status");
  const auto reasons = strings("reasons"), reason_stage = strings("reason_stage"), reason_level = strings("reason_level");
  for (std::size_t i = 0; i < stages.size(); ++i) {
    StageQuality s;
    s.stage = stages[i];
    if (i < stage_status.size()) qualityFromString(stage_status[i], s.status);
    for (std::size_t k = 0; k < reasons.size(); ++k) {
      if (k < reason_stage.size() && reason_stage[k] == s.stage) {
        QualityReason r;
        r.text = reasons[k];
        if (k < reason_level.size()) qualityFromString(reason_level[k], r.level);
        s.reasons.push_back(r);
      }
    }
    q.stages.push_back(std::move(s));
  }
  return q;
}

std::string statusSummary(const RunQuality& q) {
  std::string out = format("status: %s", toString(q.status));
  std::string stages;
  for (const auto& s : q.stages) stages += (stages.empty() ? "" : ", ") + s.stage + " " + toString(s.status);
  if (!stages.empty()) out += " (" + stages + ")";
  out += "\n";
  for (const auto& s : q.stages) {
    for (const auto& r : s.reasons) out += format("  %s %s: %s\n", r.level == Quality::kFailed ? "FAILED" : "WARNING", s.stage.c_str(), r.text.c_str());
  }
  return out;
}

}  // namespace kincal
