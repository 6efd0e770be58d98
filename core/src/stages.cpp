#include "kincal/stages.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <set>

#include "kincal/angle_noise.hpp"
#include "kincal/anthropometry.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/integrator.hpp"

namespace kincal {

namespace {

struct SourceName {
  InitialSource source;
  const char* name;
};
constexpr SourceName kSourceNames[] = {{InitialSource::kDefaults, "defaults"},
                                       {InitialSource::kConfig, "config"},
                                       {InitialSource::kStature, "stature"}};

std::string touchList(const std::vector<Touch>& touches) {
  std::string out;
  for (const auto& t : touches) out += (out.empty() ? "" : ", ") + t.id;
  return out.empty() ? "(none)" : out;
}

/// The touches with these ids, in the order given; all touches when `ids` is empty.
std::vector<Touch> selectTouches(const std::vector<Touch>& touches,
                                 const std::vector<std::string>& ids, const std::string& where) {
  if (ids.empty()) return touches;
  std::vector<Touch> out;
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const Touch* found = nullptr;
    for (const auto& t : touches) {
      if (t.id == ids[i]) found = &t;
    }
    if (!found) {
      throw InputError(format("%s: touch %zu: unknown touch \"%s\"; known: %s", where.c_str(),
                              i + 1, ids[i].c_str(), touchList(touches).c_str()));
    }
    for (const auto& t : out) {
      if (t.id == ids[i])
        throw InputError(format("%s: touch \"%s\" is listed twice", where.c_str(), ids[i].c_str()));
    }
    out.push_back(*found);
  }
  return out;
}

/// Touches truncated to the first dof joint angles.
std::vector<Touch> forModel(std::vector<Touch> touches, int dof) {
  for (auto& t : touches) {
    if (t.q.size() > dof) t.q = Eigen::VectorXd(t.q.head(dof));
    if (t.q_spread.size() > dof) t.q_spread = Eigen::VectorXd(t.q_spread.head(dof));
  }
  return touches;
}

void checkNoise(const NoiseModel& noise, const std::string& at,
                std::vector<std::string>& problems) {
  if (!(noise.position_sigma_mm >= 0) || !std::isfinite(noise.position_sigma_mm)) {
    problems.push_back(format("%s/position_sigma_mm: expected a number >= 0, got %g", at.c_str(),
                              noise.position_sigma_mm));
  }
  if (!(noise.angle_sigma_rad >= 0) || !std::isfinite(noise.angle_sigma_rad)) {
    problems.push_back(format("%s/angle_sigma_rad: expected a number >= 0, got %g", at.c_str(),
                              noise.angle_sigma_rad));
  }
}

void checkPrior(const PriorOptions& prior, const std::string& at,
                std::vector<std::string>& problems) {
  if (!prior.enabled) return;
  if (!(prior.stature_mm >= 1000 && prior.stature_mm <= 2500)) {
    problems.push_back(
        format("%s/stature_mm: expected 1000..2500 mm, got %g", at.c_str(), prior.stature_mm));
  }
  if (!(prior.club_mm >= 300 && prior.club_mm <= 1400)) {
    problems.push_back(
        format("%s/club_mm: expected 300..1400 mm, got %g", at.c_str(), prior.club_mm));
  }
  if (!(prior.sigma_scale > 0) || !std::isfinite(prior.sigma_scale)) {
    problems.push_back(
        format("%s/sigma_scale: expected a number > 0, got %g", at.c_str(), prior.sigma_scale));
  }
}

void checkLoss(const RobustLoss& loss, const std::string& at, std::vector<std::string>& problems) {
  if (loss.kind != LossKind::kNone && !(loss.scale > 0 && std::isfinite(loss.scale))) {
    problems.push_back(
        format("%s/loss_scale: expected a number > 0, got %g", at.c_str(), loss.scale));
  }
}

void throwProblems(const std::string& where, const std::vector<std::string>& problems) {
  if (problems.empty()) return;
  if (problems.size() == 1) throw ConfigError(problems.front());
  std::string out = format("%s: %zu problems with the options:", where.c_str(), problems.size());
  for (const auto& p : problems) out += "\n  " + p;
  throw ConfigError(out);
}

std::vector<LengthPrior> makePriors(const ModelDescription& model,
                                    const std::vector<std::string>& free,
                                    const PriorOptions& prior) {
  std::vector<LengthPrior> out;
  if (!prior.enabled) return out;
  const auto predicted = predictFromStature(prior.stature_mm, prior.club_mm);
  for (const auto& name : free) {
    const int index = model.parameterIndex(name);
    if (index < 0) continue;  // the problem names it
    const std::string& canonical = model.parameters[static_cast<std::size_t>(index)].name;
    for (const auto& p : predicted) {
      if (p.parameter == canonical)
        out.push_back({canonical, p.mean_mm, p.sigma_mm * prior.sigma_scale});
    }
  }
  return out;
}

ProblemSpec makeSpec(const std::vector<std::string>& free, const NoiseModel& noise,
                     const RobustLoss& loss) {
  ProblemSpec spec;
  spec.free = free;
  spec.errors_in_variables = noise.errors_in_variables;
  spec.angle_sigma_rad = noise.angle_sigma_rad;
  spec.angle_sigma_floor_rad = noise.angle_sigma_floor_rad;
  spec.position_sigma_mm = noise.position_sigma_mm;
  spec.weight_touches = noise.weight_touches;
  spec.loss = loss;
  return spec;
}

std::vector<std::string> allParameters(const ModelDescription& model) {
  std::vector<std::string> out;
  for (const auto& p : model.parameters) out.push_back(p.name);
  return out;
}

Chain chainWith(const ModelDescription& model, const std::map<std::string, double>& lengths) {
  Chain chain(model);
  for (const auto& [name, value] : lengths) {
    if (model.parameterIndex(name) >= 0) chain.setParameter(name, value);
  }
  return chain;
}

}  // namespace

const char* toString(InitialSource source) {
  for (const auto& s : kSourceNames) {
    if (s.source == source) return s.name;
  }
  return "?";
}

InitialSource initialSourceFromString(const std::string& text, const std::string& where) {
  for (const auto& s : kSourceNames) {
    if (text == s.name) return s.source;
  }
  throw ConfigError(
      format("%s: unknown initial guess source \"%s\"; expected defaults, config, stature",
             where.c_str(), text.c_str()));
}

std::vector<std::string> IdentifyOptions::validate() const {
  std::vector<std::string> problems;
  if (method != "direct" && method != "staged") {
    problems.push_back("identify/method: unknown method \"" + method +
                       "\"; expected direct, staged");
  }
  if (passes < 0)
    problems.push_back(
        format("identify/passes: expected 0 (until converged) or more, got %d", passes));
  if (max_passes < 1)
    problems.push_back(format("identify/max_passes: expected 1 or more, got %d", max_passes));
  if (!(pass_tolerance_mm > 0)) {
    problems.push_back(
        format("identify/pass_tolerance_mm: expected a number > 0, got %g", pass_tolerance_mm));
  }
  if (initial.source == InitialSource::kConfig && initial.values_mm.empty()) {
    problems.push_back(
        "identify/initial/values: the \"config\" source needs values (hint: give them or use "
        "defaults)");
  }
  if (initial.source == InitialSource::kStature &&
      !(initial.stature_mm >= 1000 && initial.stature_mm <= 2500)) {
    problems.push_back(
        format("identify/initial/stature_mm: expected 1000..2500 mm, got %g", initial.stature_mm));
  }
  for (const auto& [name, value] : initial.values_mm) {
    if (!std::isfinite(value))
      problems.push_back("identify/initial/values/" + name + ": not a finite number");
  }
  checkPrior(prior, "identify/prior", problems);
  checkNoise(noise, "identify/noise", problems);
  checkLoss(loss, "identify", problems);
  if (method == "direct" && !stages.empty()) {
    problems.push_back(
        "identify/stages: only the staged method takes stages (hint: set method to staged)");
  }
  for (std::size_t i = 0; i < stages.size(); ++i) {
    if (stages[i].free.empty())
      problems.push_back(format("identify/stages/%zu/free: frees nothing", i));
  }
  return problems;
}

std::vector<std::string> CalibrateOptions::validate() const {
  std::vector<std::string> problems;
  if (min_touches < 1)
    problems.push_back(format("calibrate/min_touches: expected 1 or more, got %d", min_touches));
  checkPrior(prior, "calibrate/prior", problems);
  checkNoise(noise, "calibrate/noise", problems);
  checkLoss(loss, "calibrate", problems);
  return problems;
}

// The stature source uses predictFromStature (kincal/anthropometry.hpp): the segment-length
// proportions of Drillis & Contini (1966), "Body Segment Parameters", NYU Report 1166-03, as
// tabulated in D. A. Winter, "Biomechanics and Motor Control of Human Movement", 4th ed. (2009),
// Fig. 4.1. The prior uses the same predictions with their spreads.
Eigen::VectorXd initialValues(const ModelDescription& model, const InitialGuess& guess) {
  Eigen::VectorXd values = model.defaults();
  if (guess.source == InitialSource::kStature) {
    for (const auto& p : predictFromStature(guess.stature_mm, guess.club_mm)) {
      const int index = model.parameterIndex(p.parameter);
      if (index >= 0) values[index] = p.mean_mm;
    }
  }
  for (const auto& [name, value] : guess.values_mm) {
    const int index = model.parameterIndex(name);
    if (index < 0) {
      throw ConfigError(format("identify/initial/values/%s: unknown parameter \"%s\"; known: %s",
                               name.c_str(), name.c_str(), model.parameterList().c_str()));
    }
    values[index] = value;
  }
  return values;
}

ModelDescription wristAtHomeModel(const ModelDescription& six) {
  if (six.dof() != 6) {
    throw InputError(format("wrist-at-home model: expected a six-DOF model, got %s with %d joints",
                            six.name.c_str(), six.dof()));
  }
  ModelDescription m = six;
  m.name = "dh4";
  m.summary = "four-DOF golfer: dh6 with the wrist held at home (last link = forearm + club)";
  LinearLength last = six.joints[3].a;
  last.constant_mm += six.joints[5].d.constant_mm;
  for (const auto& term : six.joints[5].d.terms) last.terms.push_back(term);
  m.joints.resize(4);
  m.joints[3].a = last;
  if (m.gyros.size() > 4) m.gyros.resize(4);
  if (m.start_posture.size() > 4) m.start_posture.resize(4);
  return m;
}

namespace {

Estimate identifyDirect(const ModelDescription& model, const std::vector<Touch>& touches,
                        const IdentifyOptions& options, const SolverPlugin& solver) {
  std::vector<Touch> used = selectTouches(touches, options.touches, "identify");
  Chain chain(model);
  chain.setParameters(initialValues(model, options.initial));
  const std::vector<std::string> free = options.free.empty() ? allParameters(model) : options.free;
  ProblemSpec spec = makeSpec(free, options.noise, options.loss);
  spec.priors = makePriors(model, free, options.prior);
  const TouchProblem problem(chain, std::move(used), spec, "identify");
  Estimate e = solveTouchProblem(problem, solver, "", options.solver_options, "identify");
  e.stage = "identify";
  return e;
}

Estimate identifyStaged(const ModelDescription& model, const std::vector<Touch>& touches,
                        const IdentifyOptions& options, const SolverPlugin& solver) {
  std::vector<IdentifyStage> stages = options.stages;
  const std::vector<Touch> pool = selectTouches(touches, options.touches, "identify");
  std::vector<std::string> home_ids, free_ids;
  for (const auto& t : pool) (t.wrist_at_home ? home_ids : free_ids).push_back(t.id);
  if (stages.empty()) {
    if (model.dof() != 6 || model.parameterIndex("forearm") < 0 ||
        model.parameterIndex("club") < 0) {
      throw ConfigError(format(
          "identify/stages: the default stages need the six-DOF model; got %s (hint: list the "
          "stages)",
          model.name.c_str()));
    }
    stages.push_back({wristAtHomeModel(model), {"shoulder_offset", "shoulder_height"}, {}});
    stages.push_back({model, {"upper_arm", "forearm", "club"}, {}});
  }
  for (std::size_t i = 0; i < stages.size(); ++i) {
    if (!stages[i].touches.empty()) continue;
    // Stages on a model with fewer joints than the touches take the wrist-at-home touches.
    const bool reduced = stages[i].model.dof() < model.dof();
    stages[i].touches = reduced ? home_ids : free_ids;
    if (stages[i].touches.empty()) {
      throw InputError(format(
          "identify/stages/%zu: no touches %s (hint: mark the touches made with the wrist at "
          "home, or list each stage's touches)",
          i, reduced ? "made with the wrist at home" : "made with the wrist free"));
    }
  }
  // The state: every body parameter by name.
  std::map<std::string, double> state;
  {
    const Eigen::VectorXd v0 = initialValues(model, options.initial);
    for (int i = 0; i < v0.size(); ++i)
      state[model.parameters[static_cast<std::size_t>(i)].name] = v0[i];
  }
  const std::map<std::string, double> start = state;
  std::vector<Estimate> last(stages.size());
  SolveReport total;
  total.iterations = 0;
  total.evaluations = 0;
  total.seconds = 0;
  total.converged = true;
  std::vector<std::vector<Touch>> stage_touches(stages.size());
  for (std::size_t i = 0; i < stages.size(); ++i) {
    stage_touches[i] =
        forModel(selectTouches(touches, stages[i].touches, format("identify/stages/%zu", i)),
                 stages[i].model.dof());
  }
  // The unknowns of the fixed point: every parameter some stage frees, in stage order.
  std::vector<std::string> fixed_point_names;
  for (const auto& stage : stages) {
    for (const auto& name : stage.free) {
      const int index = stage.model.parameterIndex(name);
      const std::string canonical =
          index >= 0 ? stage.model.parameters[static_cast<std::size_t>(index)].name : name;
      if (std::find(fixed_point_names.begin(), fixed_point_names.end(), canonical) ==
          fixed_point_names.end()) {
        fixed_point_names.push_back(canonical);
      }
    }
  }
  const auto nf = static_cast<Eigen::Index>(fixed_point_names.size());
  auto toVector = [&](const std::map<std::string, double>& values) {
    Eigen::VectorXd v(nf);
    for (Eigen::Index i = 0; i < nf; ++i)
      v[i] = values.at(fixed_point_names[static_cast<std::size_t>(i)]);
    return v;
  };
  auto toState = [&](const Eigen::VectorXd& v) {
    std::map<std::string, double> values = state;
    for (Eigen::Index i = 0; i < nf; ++i)
      values[fixed_point_names[static_cast<std::size_t>(i)]] = v[i];
    return values;
  };
  int pass = 0;
  double pass_initial_cost = 0, pass_final_cost = 0;
  // One pass over the stages from `values`; returns the values after it (the pass map G).
  auto runPass = [&](std::map<std::string, double> values, bool keep) {
    ++pass;
    double initial_cost = 0, final_cost = 0;
    for (std::size_t i = 0; i < stages.size(); ++i) {
      const std::string where =
          format("identify (stage %zu, %s)", i + 1, stages[i].model.name.c_str());
      const Chain chain = chainWith(stages[i].model, values);
      ProblemSpec spec = makeSpec(stages[i].free, options.noise, options.loss);
      spec.priors = makePriors(stages[i].model, stages[i].free, options.prior);
      spec.bound_lengths = false;
      const TouchProblem problem(chain, stage_touches[i], spec, where);
      Estimate e;
      if (pass == 1) {
        e = solveTouchProblem(problem, solver, "", options.solver_options, where);
      } else {
        Eigen::VectorXd x = problem.initial();
        e.report = solver.solve(problem, options.solver_options, where, x);
        diagnose(problem, x, e);
      }
      total.iterations += std::max(0, e.report.iterations);
      total.evaluations += std::max(0, e.report.evaluations);
      total.seconds += std::max(0.0, e.report.seconds);
      total.solver = e.report.solver;
      initial_cost += e.report.initial_cost;
      final_cost += e.report.final_cost;
      for (std::size_t k = 0; k < e.names.size(); ++k)
        values[e.names[k]] = e.values[static_cast<Eigen::Index>(k)];
      if (keep) last[i] = std::move(e);
    }
    if (pass == 1) pass_initial_cost = initial_cost;
    if (keep) pass_final_cost = final_cost;
    return values;
  };

  double change = 0;
  bool settled = false;
  if (options.passes > 0) {
    // A fixed number of plain passes (1: the thesis' single pass).
    for (int p = 0; p < options.passes; ++p) {
      const std::map<std::string, double> next = runPass(state, true);
      change = (toVector(next) - toVector(state)).cwiseAbs().maxCoeff();
      state = next;
    }
    settled = true;
  } else {
    // Until converged: the fixed point of the pass map G, where another pass changes nothing.
    // Plain repetition x ← G(x) need not contract (the stages fit different touches), so the
    // fixed point is found by Newton's method on x − G(x), with G's Jacobian by differences
    // (G is affine when the stages are linear, and one Newton step then lands on it).
    Eigen::VectorXd x = toVector(state);
    while (pass < options.max_passes) {
      const std::map<std::string, double> gx_state = runPass(toState(x), true);
      const Eigen::VectorXd gx = toVector(gx_state);
      change = (gx - x).cwiseAbs().maxCoeff();
      x = gx;
      state = gx_state;
      if (change <= options.pass_tolerance_mm) {
        settled = true;
        break;
      }
      if (pass + nf + 1 > options.max_passes) break;
      const Eigen::VectorXd gx2 = toVector(runPass(toState(x), false));
      Eigen::MatrixXd M(nf, nf);
      for (Eigen::Index j = 0; j < nf; ++j) {
        const double h = 1e-3 * std::max(1.0, std::abs(x[j]));
        Eigen::VectorXd xj = x;
        xj[j] += h;
        M.col(j) = (toVector(runPass(toState(xj), false)) - gx2) / h;
      }
      const Eigen::MatrixXd A = Eigen::MatrixXd::Identity(nf, nf) - M;
      const Eigen::VectorXd step = A.colPivHouseholderQr().solve(gx2 - x);
      if (!step.allFinite()) break;
      x += step;
    }
  }
  total.initial_cost = pass_initial_cost;
  total.final_cost = pass_final_cost;
  // Converged: the kept (last) pass's solves converged and the passes settled. The probe passes
  // that build the fixed-point Newton step do not count: one that stops on another criterion at a
  // point the next pass leaves unchanged is no failure of the estimate.
  for (const Estimate& e : last) total.converged = total.converged && e.report.converged;
  if (!settled) {
    total.converged = false;
    total.termination =
        format("staged: the estimates still moved by %.3g mm after %d passes", change, pass);
  } else {
    total.termination =
        format("staged: %d pass%s, last change %.3g mm; last stage: %s", pass,
               pass == 1 ? "" : "es", change, last.back().report.termination.c_str());
  }

  // Combine: names and values in stage order, block-diagonal covariance (each stage's
  // covariance given the others' values), singular values of every stage.
  Estimate out;
  out.stage = "identify";
  out.model = model.name;
  out.passes = pass;
  int n = 0, m = 0, unknowns = 0;
  std::vector<double> sv;
  for (const auto& e : last) {
    n += static_cast<int>(e.names.size());
    m += e.equations;
    unknowns += e.unknowns;
    for (Eigen::Index k = 0; k < e.singular_values.size(); ++k) sv.push_back(e.singular_values[k]);
  }
  out.values.resize(n);
  out.sigma.resize(n);
  out.initial.resize(n);
  out.covariance.setZero(n, n);
  out.correlation.setZero(n, n);
  int at = 0;
  std::vector<Eigen::RowVector3d> residual_rows;
  for (const auto& e : last) {
    const auto k = static_cast<Eigen::Index>(e.names.size());
    for (const auto& name : e.names) {
      out.names.push_back(name);
      out.initial[at++] = start.at(name);
    }
    const Eigen::Index first = at - k;
    out.values.segment(first, k) = e.values;
    out.sigma.segment(first, k) = e.sigma;
    out.at_bound.insert(out.at_bound.end(), e.at_bound.begin(), e.at_bound.end());
    out.covariance.block(first, first, k, k) = e.covariance;
    out.correlation.block(first, first, k, k) = e.correlation;
    for (std::size_t t = 0; t < e.touch_ids.size(); ++t) {
      out.touch_ids.push_back(e.touch_ids[t]);
      residual_rows.push_back(e.residuals_mm.row(static_cast<Eigen::Index>(t)));
    }
  }
  out.residuals_mm.resize(static_cast<Eigen::Index>(residual_rows.size()), 3);
  for (std::size_t t = 0; t < residual_rows.size(); ++t)
    out.residuals_mm.row(static_cast<Eigen::Index>(t)) = residual_rows[t];
  std::sort(sv.begin(), sv.end(), std::greater<double>());
  out.singular_values =
      Eigen::Map<Eigen::VectorXd>(sv.data(), static_cast<Eigen::Index>(sv.size()));
  const double smin = sv.empty() ? 0.0 : sv.back();
  out.condition = smin > 0 ? sv.front() / smin : std::numeric_limits<double>::infinity();
  out.o3 = smin;
  double log_sum = 0;
  for (double s : sv) log_sum += std::log(std::max(s, 1e-300));
  out.o1 = sv.empty() ? 0.0
                      : std::exp(log_sum / static_cast<double>(sv.size())) /
                            std::sqrt(static_cast<double>(m));
  out.equations = m;
  out.unknowns = unknowns;
  out.sigma2 = last.back().sigma2;
  out.noise_model_known = last.back().noise_model_known;
  if (out.noise_model_known) {
    out.chi2 = 0.0;
    for (const auto& e : last) out.chi2 += std::max(0.0, e.chi2);
  }
  out.lengths_mm = state;
  out.joint_offsets_rad = Eigen::VectorXd::Zero(model.dof());
  out.joint_scales = Eigen::VectorXd::Ones(model.dof());
  out.report = total;
  out.report.x = out.values;
  return out;
}

}  // namespace

Estimate identify(const ModelDescription& model, const std::vector<Touch>& touches,
                  const IdentifyOptions& options, const SolverPlugin& solver) {
  throwProblems("identify", options.validate());
  if (options.method == "staged") return identifyStaged(model, touches, options, solver);
  return identifyDirect(model, touches, options, solver);
}

SensorBlock sensorBlock(const SensorCalibration& c, const std::vector<std::string>& names, const Eigen::VectorXd& s,
                        const std::vector<int>& columns, int dof, int gyros,
                        const std::vector<Eigen::MatrixXd>& window_dq_dp, std::size_t touches) {
  SensorBlock sb;
  const auto n = static_cast<Eigen::Index>(columns.size());
  sb.reference.resize(n);
  sb.lower.resize(n);
  sb.upper.resize(n);
  sb.prior_mean = Eigen::VectorXd::Zero(n);
  sb.prior_sigma = Eigen::VectorXd::Zero(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const int p = columns[static_cast<std::size_t>(j)];
    sb.names.push_back(names[static_cast<std::size_t>(p)]);
    sb.reference[j] = s[p];
    const bool tilt = p >= dof + 2 * gyros;
    sb.lower[j] = tilt ? -0.3 : -0.5;
    sb.upper[j] = tilt ? 0.3 : 0.5;
    sb.prior_sigma[j] = p < dof                ? c.zero_prior_sigma_rad
                        : p < dof + gyros     ? c.scale_prior_sigma
                        : p < dof + 2 * gyros ? c.bias_prior_sigma
                                               : c.tilt_prior_sigma_rad;
  }
  for (std::size_t i = 0; i < touches; ++i) {
    Eigen::MatrixXd S(window_dq_dp[i].rows(), n);
    for (Eigen::Index j = 0; j < n; ++j) S.col(j) = window_dq_dp[i].col(columns[static_cast<std::size_t>(j)]);
    sb.touch_sensitivity.push_back(std::move(S));
  }
  return sb;
}

namespace {

/// Indices (pack order of kincal/integrator.hpp) of the sensor parameters `c` asks to estimate.
std::vector<int> sensorFree(const ModelDescription& model, const SensorCalibration& c) {
  const int dof = model.dof();
  const int ng = static_cast<int>(model.gyros.size());
  std::set<int> out;
  for (int k : c.zero_posture) out.insert(k - 1);
  auto gyros = [&](const std::vector<std::string>& names, int first) {
    for (const auto& name : names) {
      for (int g = 0; g < ng; ++g) {
        if (name == "all" || model.gyros[static_cast<std::size_t>(g)].name == name) out.insert(first + g);
      }
    }
  };
  gyros(c.gyro_scales, dof);
  gyros(c.gyro_biases, dof + ng);
  gyros(c.gyro_tilts, dof + 2 * ng);  // m1 of the gyro
  gyros(c.gyro_tilts, dof + 3 * ng);  // m2 of the gyro
  return {out.begin(), out.end()};
}

}  // namespace

std::vector<Eigen::VectorXd> touchRateNoise(const std::vector<Touch>& touches, const GyroStream& gyro, int gyros,
                                            const std::vector<Touch>* session) {
  std::vector<Eigen::VectorXd> out(touches.size());
  std::vector<std::size_t> order(touches.size());
  for (std::size_t i = 0; i < touches.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return touches[a].first_sample < touches[b].first_sample; });
  long previous = gyro.zero_end;
  for (std::size_t i : order) {
    if (session) {
      previous = gyro.zero_end;
      for (const Touch& other : *session) {
        if (other.last_sample >= 0 && other.last_sample <= touches[i].first_sample) previous = std::max(previous, other.last_sample);
      }
    }
    const long centre = (touches[i].first_sample + touches[i].last_sample) / 2;
    const double N = std::max(1.0, static_cast<double>(std::labs(centre - gyro.zero_index)));
    const double dN = std::max(1.0, static_cast<double>(std::labs(centre - previous)));
    const long rows = static_cast<long>(gyro.t_s.size());
    const long from = std::clamp(previous, 0L, rows - 1), to = std::clamp(centre, 0L, rows - 1);
    const double span = std::abs(gyro.t_s[to] - gyro.t_s[std::clamp(gyro.zero_index, 0L, rows - 1)]);
    out[i].resize(gyros);
    std::optional<AngleNoiseWeights> weights;  // the same for every gyro: one pass over the rows
    for (int g = 0; g < gyros; ++g) {
      double bias2 = gyro.rate_noise[g] * gyro.rate_noise[g] * dN / (N * N);
      if (g < gyro.bias_walk.size() && gyro.bias_walk[g] > 0 && span > 0) {
        if (!weights) weights = angleNoiseWeights(gyro, from, to);
        bias2 += angleVariance(gyro, g, *weights).walk / (span * span);
      }
      out[i][g] = bias2;
    }
    previous = touches[i].last_sample;
  }
  return out;
}

void addTouchRateNoise(std::vector<Touch>& touches, const std::vector<Eigen::VectorXd>& bias_variance,
                       const std::vector<Eigen::MatrixXd>& window_dq_dp, int dof, int gyros) {
  for (std::size_t i = 0; i < touches.size(); ++i) {
    Eigen::VectorXd var = Eigen::VectorXd::Zero(dof);
    for (int g = 0; g < gyros; ++g) var += bias_variance[i][g] * window_dq_dp[i].col(dof + gyros + g).cwiseAbs2();
    touches[i].q_spread = (touches[i].q_spread.cwiseAbs2() + var).cwiseSqrt();
  }
}

void addTouchRateNoise(std::vector<Touch>& touches, const GyroStream& gyro, const std::vector<Eigen::MatrixXd>& window_dq_dp,
                       int dof, int gyros, const std::vector<Touch>* session) {
  addTouchRateNoise(touches, touchRateNoise(touches, gyro, gyros, session), window_dq_dp, dof, gyros);
}

std::vector<PostureObservation> zeroReturnObservations(const IntegrationResult& res, std::size_t first_window,
                                                       const std::vector<int>& columns, const Eigen::VectorXd& target,
                                                       double sigma_rad) {
  std::vector<PostureObservation> out;
  const auto n = static_cast<Eigen::Index>(columns.size());
  for (std::size_t r = first_window; r < res.window_q.size(); ++r) {
    PostureObservation o;
    o.id = format("zero return %zu", r - first_window + 1);
    o.q = res.window_q[r];
    o.sensitivity.resize(o.q.size(), n);
    for (Eigen::Index j = 0; j < n; ++j) o.sensitivity.col(j) = res.window_dq_dp[r].col(columns[static_cast<std::size_t>(j)]);
    o.target = target;
    o.sigma_rad = sigma_rad;
    out.push_back(std::move(o));
  }
  return out;
}

namespace {

/// calibrate with the gyros' own parameters: integrate, solve the problem linearised in the sensor
/// parameters, re-integrate at the solution, until the sensor parameters stop moving.
Estimate calibrateSensors(const ModelDescription& model, Chain chain, std::vector<Touch> used, ProblemSpec spec,
                          const CalibrateOptions& options, const SolverPlugin& solver, const GyroStream* gyro,
                          const std::vector<std::pair<long, long>>& zero_returns) {
  const SensorCalibration& c = options.sensor;
  if (!gyro) {
    throw InputError(
        "calibrate/sensor: the recording has no gyro stream; expected a gyro sensor such as gyro_adc (hint: "
        "remove calibrate/sensor to calibrate on the joint angles as read)");
  }
  for (const auto& t : used) {
    if (t.first_sample < 0 || t.last_sample <= t.first_sample) {
      throw InputError(format("calibrate/sensor: touch %s has no rows in the gyro stream", t.id.c_str()));
    }
  }
  const int dof = model.dof();
  const int ng = static_cast<int>(model.gyros.size());
  PostureIntegrator integrator(chain, model.gyros, "calibrate/sensor");
  const std::vector<std::string> all_names = integrator.parameterNames();
  std::vector<int> free = sensorFree(model, c);
  if (free.empty()) {
    throw ConfigError("calibrate/sensor: no sensor parameter to estimate; expected zero_posture, gyro_scales, "
                      "gyro_biases or gyro_tilts");
  }
  IntegrationRequest request;
  for (const auto& t : used) request.windows.emplace_back(t.first_sample, t.last_sample);
  const std::size_t touch_count = used.size();
  if (c.zero_returns) {
    for (const auto& w : zero_returns) request.windows.push_back(w);
  }
  Eigen::VectorXd s = Eigen::VectorXd::Zero(integrator.parameterCount());
  std::vector<std::string> unobserved;
  Estimate e;
  bool settled = false;
  int iteration = 0;
  double seconds = 0.0;
  int iterations = 0, evaluations = 0;
  // The touches' own angle noise as bias variances: the stream's and the windows' alone, so the
  // same at every re-integration (only the sensitivities it goes through change).
  const std::optional<std::vector<Eigen::VectorXd>> rate_noise =
      c.rate_noise && gyro->rate_noise.size() == ng
          ? std::optional<std::vector<Eigen::VectorXd>>(touchRateNoise(used, *gyro, ng))
          : std::nullopt;
  for (iteration = 1; iteration <= c.max_iterations; ++iteration) {
    const IntegrationResult res =
        integrator.integrate(*gyro, SensorParameters::unpack(s, dof, ng), request,
                             IntegrationScope{.condition = false, .every_row = false});
    for (std::size_t i = 0; i < touch_count; ++i) {
      used[i].q = res.window_q[i];
      used[i].q_spread = res.window_spread[i];
    }
    if (rate_noise) addTouchRateNoise(used, *rate_noise, res.window_dq_dp, dof, ng);
    auto block = [&](const std::vector<int>& columns) {
      SensorBlock sb = sensorBlock(c, all_names, s, columns, dof, ng, res.window_dq_dp, touch_count);
      std::vector<PostureObservation> returns =
          zeroReturnObservations(res, touch_count, columns, s.head(dof), c.zero_return_sigma_rad);
      spec.sensor = std::move(sb);
      spec.zero_returns = std::move(returns);
    };
    block(free);
    if (iteration == 1) {
      // Observability: a sensor parameter whose (whitened) Jacobian column is ~0 in the touch and
      // zero-return rows is not seen by this protocol; it stays nominal and is named.
      const TouchProblem probe(chain, used, spec, "calibrate");
      Eigen::VectorXd r;
      Eigen::MatrixXd J;
      probe.evaluate(probe.initial(), r, &J);
      int prior_rows = static_cast<int>(spec.priors.size());
      for (Eigen::Index j = 0; j < spec.sensor.prior_sigma.size(); ++j) prior_rows += spec.sensor.prior_sigma[j] > 0;
      const Eigen::Index data_rows = J.rows() - prior_rows;
      std::vector<double> norms;
      double largest = 0.0;
      for (int j = 0; j < probe.sensorCount(); ++j) {
        norms.push_back(J.block(0, probe.sensorOffset() + j, data_rows, 1).norm());
        largest = std::max(largest, norms.back());
      }
      std::vector<int> kept;
      for (std::size_t j = 0; j < free.size(); ++j) {
        if (norms[j] > c.observability_threshold * largest) {
          kept.push_back(free[j]);
        } else {
          unobserved.push_back(all_names[static_cast<std::size_t>(free[j])]);
        }
      }
      if (kept.size() != free.size()) {
        free = kept;
        if (free.empty()) throw IdentifiabilityError("calibrate/sensor: the protocol observes none of the sensor parameters asked for");
        block(free);
      }
    }
    const TouchProblem problem(chain, used, spec, "calibrate");
    e = solveTouchProblem(problem, solver, "", options.solver_options, "calibrate");
    seconds += e.report.seconds;
    iterations += std::max(0, e.report.iterations);
    evaluations += std::max(0, e.report.evaluations);
    Eigen::VectorXd next = s;
    for (std::size_t j = 0; j < free.size(); ++j) next[free[j]] = e.values[problem.sensorOffset() + static_cast<int>(j)];
    for (const auto& [name, value] : e.lengths_mm) chain.setParameter(name, value);
    if (e.joint_offsets_rad.size() == dof) chain.setJointOffsets(e.joint_offsets_rad);
    if (e.joint_scales.size() == dof) chain.setJointScales(e.joint_scales);
    // Settled: every free parameter moved by at most `tolerance`, or by at most `tolerance_sigma`
    // of its σ in this pass's estimate.
    bool still = true;
    for (std::size_t j = 0; j < free.size(); ++j) {
      const double moved = std::abs(next[free[j]] - s[free[j]]);
      const Eigen::Index at = problem.sensorOffset() + static_cast<Eigen::Index>(j);
      const double sigma = at < e.sigma.size() ? e.sigma[at] : std::numeric_limits<double>::quiet_NaN();
      still = still && (moved <= c.tolerance || (std::isfinite(sigma) && moved <= c.tolerance_sigma * sigma));
    }
    s = next;
    if (!e.report.converged) break;
    if (still) {
      settled = true;
      break;
    }
  }
  e.sensor_parameters = s;
  e.sensor_unobserved = unobserved;
  e.passes = std::min(iteration, c.max_iterations);
  e.report.seconds = seconds;
  e.report.iterations = iterations;
  e.report.evaluations = evaluations;
  if (!settled && e.report.converged) {
    e.report.converged = false;
    e.report.termination += format(" (the sensor parameters still moved after %d re-integrations)", c.max_iterations);
  }
  return e;
}

}  // namespace

Estimate calibrate(const ModelDescription& model, const std::vector<Touch>& touches,
                   const Estimate& identified, const CalibrateOptions& options,
                   const SolverPlugin& solver, const GyroStream* gyro,
                   const std::vector<std::pair<long, long>>& zero_returns) {
  throwProblems("calibrate", options.validate());
  std::vector<Touch> used;
  if (options.touches.empty()) {
    for (const auto& t : touches) {
      if (std::find(identified.touch_ids.begin(), identified.touch_ids.end(), t.id) ==
          identified.touch_ids.end()) {
        used.push_back(t);
      }
    }
  } else {
    used = selectTouches(touches, options.touches, "calibrate");
  }
  for (const auto& t : used) {
    if (std::find(identified.touch_ids.begin(), identified.touch_ids.end(), t.id) !=
        identified.touch_ids.end()) {
      throw InputError(
          format("calibrate: touch %s was used by the identification; expected calibration touches "
                 "distinct from it (hint: use other touches)",
                 t.id.c_str()));
    }
  }
  if (static_cast<int>(used.size()) < options.min_touches) {
    throw IdentifiabilityError(
        format("calibrate: %zu calibration touches (%s); expected at least %d, distinct from "
               "the identification touches (hint: record more calibration touches)",
               used.size(), touchList(used).c_str(), options.min_touches));
  }
  if (options.include_identify_touches) {
    for (const auto& t : touches) {
      if (std::find(identified.touch_ids.begin(), identified.touch_ids.end(), t.id) != identified.touch_ids.end()) {
        used.push_back(t);
      }
    }
  }
  Chain chain = chainWith(model, identified.lengths_mm);
  if (identified.joint_offsets_rad.size() == model.dof())
    chain.setJointOffsets(identified.joint_offsets_rad);
  if (identified.joint_scales.size() == model.dof()) chain.setJointScales(identified.joint_scales);
  const std::vector<std::string> free = options.free.empty() ? allParameters(model) : options.free;
  ProblemSpec spec = makeSpec(free, options.noise, options.loss);
  spec.joint_offsets = options.joint_offsets;
  spec.joint_scales = options.joint_scales;
  spec.priors = makePriors(model, free, options.prior);
  if (options.sensor.enabled) {
    Estimate e = calibrateSensors(model, chain, std::move(used), spec, options, solver, gyro, zero_returns);
    e.stage = "calibrate";
    return e;
  }
  const TouchProblem problem(chain, std::move(used), spec, "calibrate");
  Estimate e = solveTouchProblem(problem, solver, "", options.solver_options, "calibrate");
  e.stage = "calibrate";
  return e;
}

}  // namespace kincal
