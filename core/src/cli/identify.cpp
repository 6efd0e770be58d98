// kincal identify: a thin command over the identify stage.
#include <boost/program_options.hpp>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "kincal/status.hpp"

#include "commands.hpp"
#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/registry.hpp"
#include "kincal/solver_plugin.hpp"
#include "kincal/stages.hpp"

namespace po = boost::program_options;
using nlohmann::json;

namespace kincal::cli {

namespace {

constexpr const char* kUsage =
    "kincal identify --model NAME --touches FILE.json [--free a,b,...] [--solver NAME] [--option "
    "KEY=VALUE]... [--angle-sigma RAD] [--position-sigma MM] [--errors-in-variables] "
    "[--prior-stature MM] [--initial FILE.json] [--plugin-dir DIR]... [--json]";

std::vector<std::string> splitList(const std::string& text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = text.find(',', start);
    std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    if (!item.empty()) out.push_back(item);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

/// An array of numbers, each inside `q` (kincal/checked.hpp).
Eigen::VectorXd numbers(const json& j, const std::string& at, const Quantity& q) {
  if (!j.is_array())
    throw InputError(at + ": expected an array of numbers (" + q.unit + "), got " + j.dump().substr(0, 60));
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) {
    v[static_cast<Eigen::Index>(i)] = checkedNumber(j[i], format("%s/%zu", at.c_str(), i), q);
  }
  return v;
}

/// Reads `{"touches": [{"id", "target", "q", optional "q_spread", "position_sigma_mm",
/// "wrist_at_home"}]}` with the checks a session's touches get: targets within the rig's bound
/// (kPositionMm), position σ in kSigmaMm, every angle inside its joint's range of motion.
std::vector<Touch> readTouches(const std::string& path, const ModelDescription& model) {
  const int dof = model.dof();
  const std::string& model_name = model.name;
  const json doc = readJsonFile(path, "a touch file");
  if (!doc.is_object() || !doc.contains("touches") || !doc["touches"].is_array()) {
    throw InputError(path + ": expected {\"touches\": [...]}");
  }
  for (const auto& item : doc.items()) {
    if (item.key() != "touches")
      throw InputError(path + ": /" + item.key() + ": unknown key; known: touches");
  }
  std::vector<Touch> out;
  const json& list = doc["touches"];
  for (std::size_t i = 0; i < list.size(); ++i) {
    const json& t = list[i];
    const std::string at = format("%s: /touches/%zu", path.c_str(), i);
    if (!t.is_object()) throw InputError(at + ": expected an object, got " + t.dump());
    for (const auto& item : t.items()) {
      static const char* kKnown[] = {
          "id", "target", "q", "q_spread", "position_sigma_mm", "wrist_at_home", "point"};
      bool known = false;
      for (const char* k : kKnown) known = known || item.key() == k;
      if (!known) {
        throw InputError(at + "/" + item.key() +
                         ": unknown key; known: id, target, q, q_spread, position_sigma_mm, "
                         "wrist_at_home, point");
      }
    }
    Touch touch;
    if (!t.contains("id") || !t["id"].is_string()) throw InputError(at + "/id: expected a string");
    touch.id = t["id"].get<std::string>();
    if (touch.id.empty()) throw InputError(at + "/id: expected a non-empty string");
    if (t.contains("point")) {
      if (!t["point"].is_string()) throw InputError(at + "/point: expected a string");
      touch.point = t["point"].get<std::string>();
    }
    if (!t.contains("target")) throw InputError(at + "/target: missing (the touched point, mm)");
    const Eigen::VectorXd target = numbers(t["target"], at + "/target", kPositionMm);
    if (target.size() != 3) {
      throw InputError(format("%s/target: expected 3 numbers (mm), got %d", at.c_str(),
                              static_cast<int>(target.size())));
    }
    touch.target_mm = target;
    if (!t.contains("q")) throw InputError(at + "/q: missing (the joint angles, rad)");
    touch.q = numbers(t["q"], at + "/q", kAngleRad);
    if (touch.q.size() != dof) {
      throw InputError(format("%s/q: expected %d joint angles for %s, got %d", at.c_str(), dof,
                              model_name.c_str(), static_cast<int>(touch.q.size())));
    }
    for (int k = 0; k < dof; ++k) {
      const DhJoint& joint = model.joints[static_cast<std::size_t>(k)];
      const double v = touch.q[k];
      if (!(v >= joint.q_min && v <= joint.q_max)) {
        throw InputError(format("%s/q/%d: joint %d (%s) outside its range of motion; expected %.17g..%.17g rad, "
                                "got %.17g",
                                at.c_str(), k, k + 1, joint.name.c_str(), joint.q_min, joint.q_max, v));
      }
    }
    if (t.contains("q_spread")) {
      touch.q_spread = numbers(t["q_spread"], at + "/q_spread", Quantity{0.0, kAngleRad.max, "rad"});
      if (touch.q_spread.size() != dof) {
        throw InputError(format("%s/q_spread: expected %d values, got %d", at.c_str(), dof,
                                static_cast<int>(touch.q_spread.size())));
      }
    }
    if (t.contains("position_sigma_mm")) {
      touch.position_sigma_mm = checkedNumber(t["position_sigma_mm"], at + "/position_sigma_mm", kSigmaMm);
    }
    if (t.contains("wrist_at_home")) {
      if (!t["wrist_at_home"].is_boolean())
        throw InputError(at + "/wrist_at_home: expected true or false");
      touch.wrist_at_home = t["wrist_at_home"].get<bool>();
    }
    for (const auto& other : out) {
      if (other.id == touch.id)
        throw InputError(at + "/id: duplicate touch id \"" + touch.id + "\"");
    }
    out.push_back(std::move(touch));
  }
  return out;
}

/// JSON number, or null when not finite.
nlohmann::ordered_json number(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v + 0.0) : nlohmann::ordered_json(nullptr);
}

}  // namespace

int identifyCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("model", po::value<std::string>(),
                     "model plugin name (dh6, dh4, dh11, dh12, ...)")(
      "touches", po::value<std::string>(),
      "touch file: {\"touches\": [{\"id\", \"target\" (mm), \"q\" (rad)}, ...]}")(
      "free", po::value<std::string>(),
      "body parameters to identify, comma-separated (default: all)")(
      "solver", po::value<std::string>()->default_value("auto"),
      "solver plugin (ceres_lm, nlopt_simplex, linear_qr), or auto: linear_qr (the exact "
      "one-step solution of this linear problem), ceres_lm when that leaves the parameter bounds")(
      "option", po::value<std::vector<std::string>>(),
      "solver option KEY=VALUE (VALUE as JSON, else a string; repeatable)")(
      "angle-sigma", po::value<double>(),
      "joint-angle noise 1σ of every touch (rad); default: each touch's q_spread")(
      "position-sigma", po::value<double>(),
      "touch imprecision 1σ per axis (mm); default: each touch's position_sigma_mm")(
      "errors-in-variables", "estimate the true joint angles of every touch too (needs both σ)")(
      "prior-stature", po::value<double>(),
      "add the anthropometric prior for this stature (mm); needs the touches' noise model")(
      "initial", po::value<std::string>(),
      "start values: a JSON file {\"lengths_mm\": {name: mm, ...}}")(
      "plugin-dir", po::value<std::vector<std::string>>(),
      "also scan this plugin folder (repeatable)")("json", "print exactly one JSON object")(
      "help,h", "show this help");
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(desc).run(), vm);
  po::notify(vm);
  if (vm.count("help")) {
    printCommandHelp(std::cout, kUsage,
                     "Identifies body lengths from a touch file (per touch: the known position of the point touched, mm, and the joint angles, rad) by least squares on the model, and prints the estimate ± 1σ, the diagnostics (singular values, condition, O1, O3, residuals per touch) and the solver's report. With --angle-sigma and --position-sigma (or each touch's q_spread and position_sigma_mm) the noise model is known and σ absolute; --prior-stature adds the anthropometric prior (a MAP estimate); --errors-in-variables estimates the true angles too. What the touches cannot identify is refused, by name.",
                     "kincal identify --model dh6 --touches touches.json --angle-sigma 0.01 --position-sigma 1 --prior-stature 1750 --json",
                     "0 identified; 2 bad usage or input; 3 not identifiable (named) or the solver did not converge", desc);
    return kExitOk;
  }
  if (!vm.count("model")) throw UsageError{"--model is required"};
  if (!vm.count("touches")) throw UsageError{"--touches is required"};
  const std::string model_name = vm["model"].as<std::string>();
  std::string solver_name = vm["solver"].as<std::string>();
  const bool automatic = solver_name == "auto";

  json options = json::object();
  if (vm.count("option")) {
    for (const auto& item : vm["option"].as<std::vector<std::string>>()) {
      const std::size_t eq = item.find('=');
      if (eq == std::string::npos || eq == 0) {
        throw UsageError{"--option: expected KEY=VALUE, got \"" + item + "\""};
      }
      const std::string key = item.substr(0, eq);
      const std::string value = item.substr(eq + 1);
      json parsed = json::parse(value, nullptr, false);
      options[key] = parsed.is_discarded() ? json(value) : parsed;
    }
  }

  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);  // the model and the solver alone
  registry.scanDefault();
  if (vm.count("plugin-dir")) {
    for (const auto& d : vm["plugin-dir"].as<std::vector<std::string>>()) registry.scan(d, true);
  }
  const ModelDescription model =
      registry.createModel(model_name)->describe(json::object(), "--model " + model_name);
  if (automatic && !options.empty()) {
    throw UsageError{"--option needs an explicit --solver (auto picks linear_qr, which takes no "
                     "options)"};
  }
  if (automatic) solver_name = "linear_qr";
  auto solver = registry.createAs<SolverPlugin>(PluginKind::kSolver, solver_name);
  solver->checkOptions(options, "--option");

  const std::vector<Touch> touches =
      readTouches(vm["touches"].as<std::string>(), model);
  IdentifyOptions o;
  if (vm.count("free")) {
    o.free = splitList(vm["free"].as<std::string>());
    if (o.free.empty())
      throw UsageError{"--free: expected a comma-separated list of body parameters"};
    for (const auto& name : o.free) {
      if (model.parameterIndex(name) < 0) {
        throw InputError(format("--free: unknown parameter \"%s\" for %s; known: %s", name.c_str(),
                                model.name.c_str(), model.parameterList().c_str()));
      }
    }
  }
  if (vm.count("angle-sigma")) {
    const double v = vm["angle-sigma"].as<double>();
    if (!(v > 0) || !std::isfinite(v)) throw UsageError{format("--angle-sigma: expected a number > 0 (rad), got %g", v)};
    o.noise.angle_sigma_rad = v;
  }
  if (vm.count("position-sigma")) {
    const double v = vm["position-sigma"].as<double>();
    if (!(v > 0) || !std::isfinite(v)) throw UsageError{format("--position-sigma: expected a number > 0 (mm), got %g", v)};
    o.noise.position_sigma_mm = v;
  }
  o.noise.errors_in_variables = vm.count("errors-in-variables") > 0;
  if (vm.count("prior-stature")) {
    const double v = vm["prior-stature"].as<double>();
    if (!(v >= 1000 && v <= 2500)) throw UsageError{format("--prior-stature: expected 1000..2500 (mm), got %g", v)};
    o.prior.enabled = true;
    o.prior.stature_mm = v;
  }
  if (vm.count("initial")) {
    const std::string path = vm["initial"].as<std::string>();
    const json doc = readJsonFile(path, "an initial-values file");
    if (!doc.is_object() || doc.size() != 1 || !doc.contains("lengths_mm") || !doc["lengths_mm"].is_object()) {
      throw InputError(path + ": expected {\"lengths_mm\": {name: mm, ...}}");
    }
    o.initial.source = InitialSource::kConfig;
    for (const auto& item : doc["lengths_mm"].items()) {
      if (model.parameterIndex(item.key()) < 0) {
        throw InputError(format("%s: /lengths_mm/%s: unknown parameter \"%s\" for %s; known: %s", path.c_str(),
                                item.key().c_str(), item.key().c_str(), model.name.c_str(), model.parameterList().c_str()));
      }
      if (!item.value().is_number() || !std::isfinite(item.value().get<double>()) || !(item.value().get<double>() > 0) ||
          item.value().get<double>() > kPositionMm.max) {
        throw InputError(format("%s: /lengths_mm/%s: expected a length in (0, %.17g] mm, got %s", path.c_str(),
                                item.key().c_str(), kPositionMm.max, item.value().dump().c_str()));
      }
      o.initial.values_mm[item.key()] = item.value().get<double>();
    }
  }
  if (automatic && (o.noise.errors_in_variables || o.prior.enabled)) {
    // Not the exact one-step problem any more (angles estimated, or a prior on bounded values).
    solver_name = o.noise.errors_in_variables ? "ceres_lm" : "linear_qr";
    solver = registry.createAs<SolverPlugin>(PluginKind::kSolver, solver_name);
  }
  o.solver_options = options;
  Estimate e = identify(model, touches, o, *solver);
  if (automatic && !e.report.converged) {
    // The exact solution left the parameter bounds: the bounded minimiser instead.
    solver_name = "ceres_lm";
    solver = registry.createAs<SolverPlugin>(PluginKind::kSolver, solver_name);
    e = identify(model, touches, o, *solver);
  }

  if (vm.count("json")) {
    nlohmann::ordered_json out;
    out["model"] = model.name;
    out["solver"] = solver_name;
    out["params"] = nlohmann::ordered_json::object();
    for (std::size_t i = 0; i < e.names.size(); ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      out["params"][e.names[i]] = {{"value", number(e.values[k])}, {"sigma", number(e.sigma[k])}};
    }
    out["singular_values"] = nlohmann::ordered_json::array();
    for (Eigen::Index i = 0; i < e.singular_values.size(); ++i)
      out["singular_values"].push_back(number(e.singular_values[i]));
    out["at_bound"] = nlohmann::ordered_json::object();
    for (std::size_t i = 0; i < e.names.size(); ++i) {
      const int b = i < e.at_bound.size() ? e.at_bound[i] : 0;
      out["at_bound"][e.names[i]] = b < 0 ? "lower" : b > 0 ? "upper" : "no";
    }
    out["noise_model_known"] = e.noise_model_known;
    out["chi2"] = e.chi2 >= 0 ? number(e.chi2) : nlohmann::ordered_json(nullptr);
    out["dof"] = e.equations - e.unknowns;
    out["covariance"] = nlohmann::ordered_json::array();
    for (Eigen::Index r = 0; r < e.covariance.rows(); ++r) {
      nlohmann::ordered_json row = nlohmann::ordered_json::array();
      for (Eigen::Index c = 0; c < e.covariance.cols(); ++c) row.push_back(number(e.covariance(r, c)));
      out["covariance"].push_back(row);
    }
    {
      // The status by the rules of docs/quality.md, with its reasons and χ²'s interval.
      const StageQuality quality = assessEstimate(e, model);
      out["status"] = toString(quality.status);
      out["reasons"] = nlohmann::ordered_json::array();
      for (const auto& r : quality.reasons) out["reasons"].push_back(std::string(toString(r.level)) + ": " + r.text);
      const auto [lo, hi] = chi2Interval(e.equations - e.unknowns, QualityRules{}.chi2_interval);
      out["chi2_interval"] = e.chi2 >= 0 && std::isfinite(lo) ? nlohmann::ordered_json::array({lo, hi})
                                                               : nlohmann::ordered_json(nullptr);
    }
    out["condition"] = number(e.condition);
    out["o1"] = number(e.o1);
    out["o3"] = number(e.o3);
    out["residuals_mm"] = nlohmann::ordered_json::array();
    const Eigen::VectorXd norms = e.residualNorms();
    for (Eigen::Index i = 0; i < norms.size(); ++i) out["residuals_mm"].push_back(number(norms[i]));
    nlohmann::ordered_json report;
    report["converged"] = e.report.converged;
    report["termination"] = e.report.termination;
    report["iterations"] = e.report.iterations;
    report["evaluations"] = e.report.evaluations;
    report["initial_cost"] = number(e.report.initial_cost);
    report["final_cost"] = number(e.report.final_cost);
    report["seconds"] = number(e.report.seconds);
    out["report"] = report;
    std::cout << out.dump() << "\n";
  } else {
    std::cout << format("identify: model %s, solver %s, %zu touches (%d equations, %d unknowns)\n",
                        model.name.c_str(), solver_name.c_str(), touches.size(), e.equations,
                        e.unknowns);
    std::cout << "estimate (mm, ± 1σ):\n";
    for (std::size_t i = 0; i < e.names.size(); ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      std::cout << format("  %-18s %12.4f ± %.4f   (start %.4f)\n", e.names[i].c_str(), e.values[k],
                          e.sigma[k], e.initial[k]);
    }
    std::cout << format(
        "sigma from %s (sigma^2 = %.6g)\n",
        e.noise_model_known ? "the touches' noise model" : "the residuals, SSR/(m-n)", e.sigma2);
    std::cout << "correlation:\n";
    for (Eigen::Index r = 0; r < e.correlation.rows(); ++r) {
      std::cout << " ";
      for (Eigen::Index c = 0; c < e.correlation.cols(); ++c)
        std::cout << format(" % .3f", e.correlation(r, c));
      std::cout << "\n";
    }
    std::cout << "singular values (column-scaled Jacobian):";
    for (Eigen::Index i = 0; i < e.singular_values.size(); ++i)
      std::cout << format(" %.6g", e.singular_values[i]);
    std::cout << format("\ncondition %.6g, O1 %.6g, O3 %.6g\n", e.condition, e.o1, e.o3);
    std::cout << "residuals (mm):\n";
    for (std::size_t i = 0; i < e.touch_ids.size(); ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      std::cout << format("  %-8s % 10.4f % 10.4f % 10.4f   |%.4f|\n", e.touch_ids[i].c_str(),
                          e.residuals_mm(k, 0), e.residuals_mm(k, 1), e.residuals_mm(k, 2),
                          e.residuals_mm.row(k).norm());
    }
    std::cout << "solver: " << e.report.briefReport() << "\n";
  }
  if (!e.report.converged) {
    std::cerr << "kincal identify: the solve did not converge: " << e.report.termination << "\n";
    return kExitNotIdentifiable;
  }
  return kExitOk;
}

}  // namespace kincal::cli
