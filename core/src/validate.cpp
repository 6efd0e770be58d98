#include "kincal/validate.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/normal.hpp>
#include <cmath>
#include <limits>

#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/integrator.hpp"
#include "kincal/problem.hpp"

namespace kincal {

namespace {

bool listed(const std::vector<std::string>& ids, const std::string& id) {
  return std::find(ids.begin(), ids.end(), id) != ids.end();
}

/// The 1-D σ with the tail probability of χ² for 3 degrees of freedom (two-sided).
double sigmaEquivalent(double chi2) {
  if (!(chi2 > 0)) return 0.0;
  const boost::math::chi_squared_distribution<double> d(3.0);
  const double tail = boost::math::cdf(boost::math::complement(d, chi2));
  if (!(tail > 0)) return std::sqrt(chi2);  // far beyond: the 1-D figure tends to √χ²
  const boost::math::normal_distribution<double> n;
  return boost::math::quantile(boost::math::complement(n, tail / 2.0));
}

/// χ²₃ at the tail probability of a 1-D residual beyond `sigma`.
double chi2Limit(double sigma) {
  const boost::math::normal_distribution<double> n;
  const double tail = 2.0 * boost::math::cdf(boost::math::complement(n, sigma));
  const boost::math::chi_squared_distribution<double> d(3.0);
  return boost::math::quantile(boost::math::complement(d, tail));
}

}  // namespace

std::vector<std::string> heldOutTouches(const ValidateOptions& options, const Recording& recording,
                                        const std::optional<IdentifyOptions>& identify,
                                        const std::optional<CalibrateOptions>& calibrate,
                                        std::vector<std::string>& problems) {
  std::vector<std::string> stage_ids;  // the touches a stage lists explicitly
  auto stageLists = [&](const std::vector<std::string>& ids, const char* stage, const std::string& id) {
    return listed(ids, id) ? stage : nullptr;
  };
  if (!options.touches.empty()) {
    for (std::size_t i = 0; i < options.touches.size(); ++i) {
      const std::string& id = options.touches[i];
      const char* stage = nullptr;
      if (identify) {
        stage = stageLists(identify->touches, "identify", id);
        for (const auto& s : identify->stages) stage = stage ? stage : stageLists(s.touches, "identify", id);
      }
      if (!stage && calibrate) stage = stageLists(calibrate->touches, "calibrate", id);
      if (stage) {
        problems.push_back(format("/validate/touches/%zu: touch \"%s\" is used by %s; expected a touch that neither "
                                  "identify nor calibrate uses (hint: take it out of /%s/touches)",
                                  i, id.c_str(), stage, stage));
      }
      for (std::size_t k = 0; k < i; ++k) {
        if (options.touches[k] == id) problems.push_back(format("/validate/touches/%zu: touch \"%s\" is listed twice", i, id.c_str()));
      }
    }
    return options.touches;
  }
  // Every touch neither stage takes: a stage with an empty list takes every touch it is given.
  const bool identify_all = identify && identify->touches.empty() &&
                            std::all_of(identify->stages.begin(), identify->stages.end(),
                                        [](const IdentifyStage& s) { return s.touches.empty(); });
  const bool calibrate_all = calibrate && calibrate->touches.empty();
  std::vector<std::string> out;
  if (!identify_all && !calibrate_all) {
    for (const Touch& t : recording.touches) {
      bool used = false;
      if (identify) {
        used = listed(identify->touches, t.id);
        for (const auto& s : identify->stages) used = used || listed(s.touches, t.id);
      }
      if (calibrate) used = used || listed(calibrate->touches, t.id);
      if (!used) out.push_back(t.id);
    }
  }
  if (out.empty()) {
    problems.push_back(std::string("/validate: no touch is left to validate with: ") +
                      (identify_all || calibrate_all
                           ? format("%s takes every touch it is given", identify_all ? "identify" : "calibrate")
                           : "identify and calibrate use every touch of the session") +
                      " (hint: list the held-out touches in /validate/touches, or the stages' touches in "
                      "/identify/touches and /calibrate/touches)");
  }
  return out;
}

std::vector<Touch> withoutTouches(const std::vector<Touch>& touches, const std::vector<std::string>& ids) {
  std::vector<Touch> out;
  for (const Touch& t : touches) {
    if (!listed(ids, t.id)) out.push_back(t);
  }
  return out;
}

Validation validateTouches(const ModelDescription& model, const Recording& recording,
                           const std::vector<std::string>& ids, const Estimate& estimate, const NoiseModel& noise,
                           const SensorCalibration& sensor, const GyroStream* gyro) {
  Validation v;
  v.estimate_stage = estimate.stage;
  std::vector<Touch> touches;
  for (const std::string& id : ids) {
    const Touch* t = recording.findTouch(id);
    if (t) {
      touches.push_back(*t);
    } else {
      v.left_out.push_back(id);
    }
  }
  if (touches.empty()) return v;
  const int dof = model.dof();
  const int ng = static_cast<int>(model.gyros.size());
  const auto n = static_cast<Eigen::Index>(estimate.names.size());
  if (estimate.covariance.rows() != n || estimate.covariance.cols() != n || estimate.values.size() != n) {
    throw InputError("validate: the estimate's covariance does not match its values");
  }

  // The final chain: lengths, joint offsets and scales of the estimate.
  Chain chain(model);
  for (const auto& [name, value] : estimate.lengths_mm) {
    if (model.parameterIndex(name) >= 0) chain.setParameter(name, value);
  }
  if (estimate.joint_offsets_rad.size() == dof) chain.setJointOffsets(estimate.joint_offsets_rad);
  if (estimate.joint_scales.size() == dof) chain.setJointScales(estimate.joint_scales);

  // The spec of the estimate's unknowns, weighed with the stage's noise model (the plain weighted
  // form: the predictive covariance of a held-out touch is its own noise plus the estimate's).
  ProblemSpec spec;
  spec.angle_sigma_rad = noise.angle_sigma_rad;
  spec.angle_sigma_floor_rad = noise.angle_sigma_floor_rad;
  spec.position_sigma_mm = noise.position_sigma_mm;
  spec.weight_touches = true;
  std::vector<std::string> sensor_names;
  for (const std::string& name : estimate.names) {
    if (model.parameterIndex(name) >= 0) {
      spec.free.push_back(name);
      continue;
    }
    bool joint = false;
    for (int k = 0; k < dof; ++k) {
      const std::string& j = model.joints[static_cast<std::size_t>(k)].name;
      if (name == "offset_" + j) spec.joint_offsets.push_back(k + 1), joint = true;
      if (name == "scale_" + j) spec.joint_scales.push_back(k + 1), joint = true;
    }
    if (!joint) sensor_names.push_back(name);
  }

  // With the gyros calibrated: the held-out touches integrated again with the calibrated sensor
  // parameters, their sensitivities for the sensor block, and their own rate noise.
  const bool sensors = gyro && estimate.sensor_parameters.size() > 0;
  if (!sensors && !sensor_names.empty()) {
    throw InputError("validate: the estimate has sensor parameters but the recording has no gyro stream");
  }
  if (sensors) {
    for (const Touch& t : touches) {
      if (t.first_sample < 0 || t.last_sample <= t.first_sample) {
        throw InputError(format("validate: touch %s has no rows in the gyro stream", t.id.c_str()));
      }
    }
    const PostureIntegrator integrator(chain, model.gyros, "validate");
    const std::vector<std::string> pack = integrator.parameterNames();
    if (estimate.sensor_parameters.size() != integrator.parameterCount()) {
      throw InputError("validate: the estimate's sensor parameters do not match the model's gyros");
    }
    IntegrationRequest request;
    for (const Touch& t : touches) request.windows.emplace_back(t.first_sample, t.last_sample);
    const IntegrationResult res =
        integrator.integrate(*gyro, SensorParameters::unpack(estimate.sensor_parameters, dof, ng),
                             request, IntegrationScope{.condition = false, .every_row = false});
    for (std::size_t i = 0; i < touches.size(); ++i) {
      touches[i].q = res.window_q[i];
      touches[i].q_spread = res.window_spread[i];
    }
    // calibrate's own term, the previous touch taken from the whole session (held-out touches
    // lie between the others).
    if (sensor.rate_noise && gyro->rate_noise.size() == ng) {
      addTouchRateNoise(touches, *gyro, res.window_dq_dp, dof, ng, &recording.touches);
    }
    std::vector<int> columns;
    for (const std::string& name : sensor_names) {
      const auto it = std::find(pack.begin(), pack.end(), name);
      if (it == pack.end()) throw InputError("validate: unknown sensor parameter " + name);
      columns.push_back(static_cast<int>(it - pack.begin()));
    }
    if (!columns.empty()) {
      SensorCalibration no_priors;  // the priors are the estimate's business, not the prediction's
      spec.sensor = sensorBlock(no_priors, pack, estimate.sensor_parameters, columns, dof, ng, res.window_dq_dp,
                                touches.size());
    }
    v.sensors_reintegrated = true;
  }

  const TouchProblem problem(chain, touches, spec, "validate");
  v.noise_model_known = problem.noiseModelKnown();
  // x and C in the problem's order of unknowns.
  const std::vector<std::string>& names = problem.parameterNames();
  const auto m = static_cast<Eigen::Index>(names.size());
  std::vector<Eigen::Index> at(static_cast<std::size_t>(m));
  Eigen::VectorXd x(m);
  for (Eigen::Index j = 0; j < m; ++j) {
    const int k = estimate.indexOf(names[static_cast<std::size_t>(j)]);
    if (k < 0) throw InputError("validate: the estimate has no value for " + names[static_cast<std::size_t>(j)]);
    at[static_cast<std::size_t>(j)] = k;
    x[j] = estimate.values[k];
  }
  Eigen::MatrixXd C(m, m);
  for (Eigen::Index r = 0; r < m; ++r) {
    for (Eigen::Index c = 0; c < m; ++c) C(r, c) = estimate.covariance(at[static_cast<std::size_t>(r)], at[static_cast<std::size_t>(c)]);
  }
  if (!C.allFinite()) throw InputError("validate: the estimate has no valid covariance");
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  problem.evaluate(x, r, &J);
  ChainData data(chain);
  Eigen::Matrix3Xd jq(3, dof);
  const Eigen::MatrixXd errors = problem.touchErrors(x);
  double sum2 = 0.0;
  for (std::size_t i = 0; i < touches.size(); ++i) {
    const auto row = static_cast<Eigen::Index>(3 * i);
    // The touch's position covariance as TouchProblem weighs a touch (its weight W = L⁻¹):
    // σ_p² I + J_q diag(σ_q²) J_qᵀ, σ_q the noise model's angle σ or the spread floored, with the
    // same 1e-3 mm floor; the identity when the noise model is not known.
    Eigen::Matrix3d L = Eigen::Matrix3d::Identity();
    if (v.noise_model_known) {
      const Touch& t = touches[i];
      const double sp = noise.position_sigma_mm > 0 ? noise.position_sigma_mm : t.position_sigma_mm;
      forwardKinematics(chain, data, t.q);
      jointJacobian(chain, data, jq);
      Eigen::Matrix3d tc = sp * sp * Eigen::Matrix3d::Identity();
      for (int k = 0; k < dof; ++k) {
        const double spread = t.q_spread.size() == dof ? t.q_spread[k] : 0.0;
        const double sq = noise.angle_sigma_rad > 0 ? noise.angle_sigma_rad : std::max(spread, noise.angle_sigma_floor_rad);
        tc += sq * sq * jq.col(k) * jq.col(k).transpose();
      }
      tc += 1e-6 * Eigen::Matrix3d::Identity();
      const Eigen::LLT<Eigen::Matrix3d> tl(tc);
      L = tl.matrixL();
    }
    const Eigen::Matrix3d Winv = L;
    const Eigen::MatrixXd G = Winv * J.middleRows(row, 3);  // ∂p/∂θ, mm per unit
    ValidatedTouch vt;
    vt.id = touches[i].id;
    vt.target_mm = touches[i].target_mm;
    vt.residual_mm = errors.row(static_cast<Eigen::Index>(i)).transpose();
    vt.predicted_mm = vt.target_mm + vt.residual_mm;
    vt.q = touches[i].q;
    vt.touch_covariance_mm2 = v.noise_model_known ? Eigen::Matrix3d(Winv * Winv.transpose()) : Eigen::Matrix3d(Eigen::Matrix3d::Zero());
    vt.estimate_covariance_mm2 = G * C * G.transpose();
    vt.covariance_mm2 = vt.touch_covariance_mm2 + vt.estimate_covariance_mm2;
    const Eigen::LLT<Eigen::Matrix3d> llt(vt.covariance_mm2);
    if (llt.info() == Eigen::Success) {
      vt.normalised = llt.matrixL().solve(vt.residual_mm);
      vt.chi2 = vt.normalised.squaredNorm();
      vt.sigma_equivalent = sigmaEquivalent(vt.chi2);
    } else {
      vt.normalised.setConstant(std::numeric_limits<double>::quiet_NaN());
      vt.chi2 = vt.sigma_equivalent = std::numeric_limits<double>::quiet_NaN();
    }
    sum2 += vt.residual_mm.squaredNorm();
    v.chi2 += vt.chi2;
    v.touches.push_back(std::move(vt));
  }
  v.dof = 3 * static_cast<int>(v.touches.size());
  v.rms_mm = std::sqrt(sum2 / static_cast<double>(v.touches.size()));
  return v;
}

ResultGroup validationTree(const Validation& v) {
  ResultGroup g;
  const auto n = static_cast<Eigen::Index>(v.touches.size());
  std::vector<std::string> ids;
  Eigen::MatrixXd target(n, 3), predicted(n, 3), residual(n, 3), sigma(n, 3), normalised(n, 3), cov(n, 9), touch_cov(n, 9),
      touch_sigma(n, 3), estimate_sigma(n, 3);
  Eigen::VectorXd norm(n), chi2(n), sig(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const ValidatedTouch& t = v.touches[static_cast<std::size_t>(i)];
    ids.push_back(t.id);
    target.row(i) = t.target_mm.transpose();
    predicted.row(i) = t.predicted_mm.transpose();
    residual.row(i) = t.residual_mm.transpose();
    sigma.row(i) = t.covariance_mm2.diagonal().cwiseMax(0.0).cwiseSqrt().transpose();
    touch_sigma.row(i) = t.touch_covariance_mm2.diagonal().cwiseMax(0.0).cwiseSqrt().transpose();
    estimate_sigma.row(i) = t.estimate_covariance_mm2.diagonal().cwiseMax(0.0).cwiseSqrt().transpose();
    normalised.row(i) = t.normalised.transpose();
    for (int k = 0; k < 9; ++k) cov(i, k) = t.covariance_mm2(k / 3, k % 3);
    for (int k = 0; k < 9; ++k) touch_cov(i, k) = t.touch_covariance_mm2(k / 3, k % 3);
    norm[i] = t.residual_mm.norm();
    chi2[i] = t.chi2;
    sig[i] = t.sigma_equivalent;
  }
  g.datasets["touch_ids"] = ResultValue::stringList(ids);
  g.datasets["targets"] = ResultValue::matrix(target, "mm");
  g.datasets["predicted"] = ResultValue::matrix(predicted, "mm");
  g.datasets["residuals"] = ResultValue::matrix(residual, "mm");
  g.datasets["residual_norm"] = ResultValue::vector(norm, "mm");
  g.datasets["sigma"] = ResultValue::matrix(sigma, "mm (1σ per axis of the predicted residual)");
  g.datasets["touch_sigma"] = ResultValue::matrix(touch_sigma, "mm (1σ per axis: the touch's own noise)");
  g.datasets["estimate_sigma"] = ResultValue::matrix(estimate_sigma, "mm (1σ per axis: the estimate's covariance)");
  g.datasets["covariance"] = ResultValue::matrix(cov, "mm^2 (row-major 3x3 per touch: xx xy xz yx yy yz zx zy zz)");
  g.datasets["touch_covariance"] = ResultValue::matrix(touch_cov, "mm^2 (row-major 3x3 per touch: the touch's own noise)");
  g.datasets["normalised"] = ResultValue::matrix(normalised, "1 (L^-1 r, Σ = L L^T: N(0, 1) when the σ are right)");
  g.datasets["chi2"] = ResultValue::vector(chi2, "1 (3 degrees of freedom)");
  g.datasets["sigma_equivalent"] = ResultValue::vector(sig, "1 (the 1-D σ of the same tail probability)");
  g.datasets["residuals_columns"] = ResultValue::stringList({"x", "y", "z"});
  g.datasets["left_out"] = ResultValue::stringList(v.left_out);
  g.attributes["estimate"] = ResultValue::text(v.estimate_stage);
  g.attributes["noise_model_known"] = ResultValue::integer(v.noise_model_known ? 1 : 0);
  g.attributes["sensors_reintegrated"] = ResultValue::integer(v.sensors_reintegrated ? 1 : 0);
  g.attributes["chi2"] = ResultValue::number(v.chi2);
  g.attributes["dof"] = ResultValue::integer(v.dof);
  g.attributes["rms_mm"] = ResultValue::number(v.rms_mm);
  g.attributes["warn_sigma"] = ResultValue::number(kValidateSigma);
  return g;
}

std::string validationSummary(const Validation& v) {
  std::string out = format("validate (%zu held-out touches, predicted with %s):\n", v.touches.size(),
                           v.estimate_stage.c_str());
  for (const ValidatedTouch& t : v.touches) {
    const Eigen::Vector3d s = t.covariance_mm2.diagonal().cwiseMax(0.0).cwiseSqrt();
    out += format("  %-6s residual %8.2f mm  (%+7.2f %+7.2f %+7.2f) ± (%.2f %.2f %.2f) mm   %5.2f σ%s\n", t.id.c_str(),
                  t.residual_mm.norm(), t.residual_mm.x(), t.residual_mm.y(), t.residual_mm.z(), s.x(), s.y(), s.z(),
                  t.sigma_equivalent, t.sigma_equivalent > kValidateSigma ? "   BEYOND 3 σ" : "");
  }
  for (const auto& id : v.left_out) out += "  " + id + ": left out (flagged untrustworthy), not predicted\n";
  if (!v.touches.empty()) {
    out += format("  residual RMS %.2f mm; chi2 %.2f for %d degrees of freedom%s\n", v.rms_mm, v.chi2, v.dof,
                  v.noise_model_known ? "" : " (no noise model: the σ are the estimate's alone)");
  }
  return out;
}

StageQuality assessValidation(const Validation& v, const QualityRules& rules) {
  StageQuality s;
  s.stage = "validate";
  const double limit = chi2Limit(kValidateSigma);
  for (const ValidatedTouch& t : v.touches) {
    if (!std::isfinite(t.chi2)) {
      s.add(Quality::kWarning, format("held-out touch \"%s\": its predicted covariance is not positive definite", t.id.c_str()));
    } else if (t.chi2 > limit) {
      s.add(Quality::kWarning,
            format("held-out touch \"%s\" is %.2f mm off, %.1f σ (chi2 %.2f for 3 degrees of freedom above %.2f): the "
                   "estimate does not predict it",
                   t.id.c_str(), t.residual_mm.norm(), t.sigma_equivalent, t.chi2, limit));
    }
  }
  for (const auto& id : v.left_out) {
    s.add(Quality::kWarning, format("held-out touch \"%s\" was left out as untrustworthy and not predicted", id.c_str()));
  }
  if (v.noise_model_known && v.dof > 0 && std::isfinite(v.chi2)) {
    const auto [lo, hi] = chi2Interval(v.dof, rules.chi2_interval);
    if (v.chi2 > hi || v.chi2 < lo) {
      s.add(Quality::kWarning,
            format("chi2 of the held-out touches %.2f %s its %.1f %% interval %.2f..%.2f for %d degrees of freedom: "
                   "the predicted σ are %s",
                   v.chi2, v.chi2 > hi ? "above" : "below", 100.0 * rules.chi2_interval, lo, hi, v.dof,
                   v.chi2 > hi ? "too small for the residuals" : "too large for the residuals"));
    }
  }
  return s;
}

}  // namespace kincal
