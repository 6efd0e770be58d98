// kincal design: a calibration protocol designed for a population of bodies (kincal/design.hpp,
// docs/protocol_design.md), written as a protocol file in the study's protocol format.
#include <algorithm>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.hpp"
#include "kincal/design.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/output_file.hpp"
#include "kincal/registry.hpp"

namespace kincal::cli {

namespace po = boost::program_options;
using nlohmann::json;

namespace {

constexpr const char* kUsage =
    "kincal design --model NAME --touches K --baseline FILE -o PROTOCOL.json [--candidates N] [--bodies B] [--seed S] "
    "[--angle-sigma RAD] [--position-sigma MM] [--random-sets R] [--min-rcond R] [--points-only] [--force] [--json]";

/// The touches of a protocol, study or simulate config: /touches, else /defaults/touches.
json touchesOf(const json& doc, const std::string& file) {
  if (doc.is_object() && doc.contains("touches") && doc["touches"].is_array()) return doc["touches"];
  if (doc.is_object() && doc.contains("defaults") && doc["defaults"].is_object() && doc["defaults"].contains("touches") &&
      doc["defaults"]["touches"].is_array()) {
    return doc["defaults"]["touches"];
  }
  throw InputError(file + ": expected /touches or /defaults/touches: an array of touches {id, point, position_mm, time, "
                          "wrist_at_home}");
}

Eigen::Vector3d positionOf(const json& t, const std::string& where) {
  if (!t.is_object() || !t.contains("position_mm") || !t["position_mm"].is_array() || t["position_mm"].size() != 3) {
    throw InputError(where + "/position_mm: expected [x, y, z] in mm");
  }
  Eigen::Vector3d p;
  for (int k = 0; k < 3; ++k) {
    if (!t["position_mm"][k].is_number()) throw InputError(where + format("/position_mm/%d: expected a number (mm)", k));
    p[k] = t["position_mm"][k].get<double>();
  }
  return p;
}

json vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

double round3(double v) { return std::round(v * 1000.0) / 1000.0; }

}  // namespace

int designCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("model", po::value<std::string>(), "model plugin name (e.g. dh6)")(
      "touches", po::value<int>(), "K: calibration touches to choose")(
      "baseline", po::value<std::string>(),
      "a protocol to compare with and take the identify touches from (a protocol file, a study's protocol or a "
      "simulate config: /touches or /defaults/touches; wrist-at-home touches are identify's, the others calibrate's)")(
      "output,o", po::value<std::string>(), "the protocol file to write (JSON)")(
      "candidates", po::value<int>()->default_value(5000), "random candidate postures")(
      "bodies", po::value<int>()->default_value(60), "bodies in the population (the model's defaults x U(0.9, 1.1) x (1 + 0.03 z))")(
      "seed", po::value<unsigned long long>()->default_value(2026), "seed of the candidates, bodies and random sets")(
      "angle-sigma", po::value<double>()->default_value(0.002), "sigma_q per joint, rad")(
      "position-sigma", po::value<double>()->default_value(1.34), "sigma_p per axis, mm (a 3 mm touch ball: 3/sqrt 5)")(
      "random-sets", po::value<int>()->default_value(50), "random K-subsets of the candidates to compare with")(
      "min-rcond", po::value<double>()->default_value(0.25),
      "leave out postures and moves where the mount model's reciprocal condition is below this")(
      "points-only", "no posture instructions: every point reached with only the club's roll at home")(
      "force", "overwrite an existing protocol file")("json", "print one JSON object instead of the table");
  bool help = false;
  const auto vm = parseArgs(args, desc, {}, help);
  if (help) {
    printCommandHelp(
        std::cout, kUsage,
        "Chooses K rig points for the calibration touches that minimise the expected error of the lengths (A-optimal "
        "on the errors-in-variables Fisher information, with the zero posture and the gyro gains as nuisance "
        "parameters under calibrate's priors), averaged over a population of bodies so it does not depend on who "
        "stands there, together with a posture instruction per touch: none, the wrist at home, the elbow held at an "
        "angle (to 5 degrees), or both; each subject makes a touch as the simulator's subject does (the instructed "
        "joints held, the others by inverse kinematics from the model's start posture, the club's roll at home). "
        "Prints the predicted RMS sigma of the lengths for the "
        "design, the baseline and the random sets, and writes a protocol file: {touches, identify, calibrate, "
        "design} — its touches are the simulator's, and a study's protocols take the file as {\"file\": PATH}. "
        "docs/protocol_design.md.",
        "kincal design --model dh6 --touches 12 --baseline configs/simulate_demo.json -o configs/protocols/designed_k12.json",
        "0 written; 2 bad usage or input (unknown model, a baseline without touches, too few reachable candidates)", desc);
    return kExitOk;
  }
  if (!vm.count("model")) throw UsageError{"--model is required"};
  if (!vm.count("touches")) throw UsageError{"--touches is required"};
  if (!vm.count("baseline")) throw UsageError{"--baseline is required (the identify touches and the comparison)"};
  if (!vm.count("output")) throw UsageError{"-o is required"};
  DesignOptions o;
  o.touches = vm["touches"].as<int>();
  o.candidates = vm["candidates"].as<int>();
  o.bodies = vm["bodies"].as<int>();
  o.seed = vm["seed"].as<unsigned long long>();
  o.angle_sigma_rad = vm["angle-sigma"].as<double>();
  o.position_sigma_mm = vm["position-sigma"].as<double>();
  o.random_sets = vm["random-sets"].as<int>();
  o.min_rcond = vm["min-rcond"].as<double>();
  o.posture_instructions = vm.count("points-only") == 0;
  if (!(o.min_rcond >= 0 && o.min_rcond < 1)) throw InputError(format("--min-rcond: expected 0..1, got %g", o.min_rcond));
  if (o.touches < 1 || o.touches > 100) throw InputError(format("--touches: expected 1..100, got %d", o.touches));
  if (o.candidates < o.touches || o.candidates > 100000) {
    throw InputError(format("--candidates: expected --touches..100000, got %d", o.candidates));
  }
  if (o.bodies < 1 || o.bodies > 1000) throw InputError(format("--bodies: expected 1..1000, got %d", o.bodies));
  if (!(o.angle_sigma_rad > 0)) throw InputError(format("--angle-sigma: expected > 0 rad, got %g", o.angle_sigma_rad));
  if (!(o.position_sigma_mm > 0)) throw InputError(format("--position-sigma: expected > 0 mm, got %g", o.position_sigma_mm));
  if (o.random_sets < 0 || o.random_sets > 100000) throw InputError(format("--random-sets: expected 0..100000, got %d", o.random_sets));
  const std::string output = vm["output"].as<std::string>();

  const std::string baseline_file = vm["baseline"].as<std::string>();
  const json baseline_touches = touchesOf(readJsonFile(baseline_file, "the baseline protocol"), baseline_file);
  json identify_touches = json::array();
  std::vector<std::string> identify_ids;
  std::vector<Eigen::Vector3d> baseline_points, identify_points;
  for (std::size_t k = 0; k < baseline_touches.size(); ++k) {
    const json& t = baseline_touches[k];
    const std::string where = format("%s: touch %zu", baseline_file.c_str(), k);
    const Eigen::Vector3d p = positionOf(t, where);
    if (t.value("wrist_at_home", false)) {
      identify_touches.push_back(t);
      identify_points.push_back(p);
      identify_ids.push_back(t.value("id", format("I%zu", identify_ids.size() + 1)));
    } else {
      baseline_points.push_back(p);
    }
  }

  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);
  registry.scanDefault();
  const ModelDescription model = registry.createModel(vm["model"].as<std::string>())->describe(json::object(), "--model");
  const DesignResult r = designProtocol(model, o, baseline_points, identify_points);

  json touches = identify_touches;
  json calibrate = json::array();
  for (std::size_t k = 0; k < r.chosen.size(); ++k) {
    const std::string id = format("D%zu", k + 1);
    const Eigen::Vector3d& p = r.chosen[k].position_mm;
    json touch = {{"id", id}, {"point", "R" + std::to_string(k + 1)},
                  {"position_mm", {round3(p.x()), round3(p.y()), round3(p.z())}}, {"time", "window"}};
    // The posture instruction: the joints held at their angles (the simulator's subject holds
    // them; the club's roll is at home in every touch).
    if (!r.chosen[k].held.empty()) {
      json held = json::object();
      for (const auto& [j, v] : r.chosen[k].held) held[model.joints[static_cast<std::size_t>(j)].name] = v;
      touch["held_rad"] = held;
    }
    touches.push_back(touch);
    calibrate.push_back(id);
  }
  const double median = r.random_criteria_mm.empty() ? -1.0 : r.random_criteria_mm[r.random_criteria_mm.size() / 2];
  json design = {{"model", model.name},
                 {"touches", o.touches},
                 {"candidates", o.candidates},
                 {"candidates_reachable", r.candidates_reachable},
                 {"bodies", r.bodies},
                 {"seed", o.seed},
                 {"angle_sigma_rad", o.angle_sigma_rad},
                 {"position_sigma_mm", o.position_sigma_mm},
                 {"length_names", r.length_names},
                 {"criterion_mm", r.criterion_mm},
                 {"length_sigma_mm", vec(r.length_sigma_mm)},
                 {"baseline", baseline_file},
                 {"baseline_criterion_mm", r.baseline_criterion_mm},
                 {"baseline_length_sigma_mm", vec(r.baseline_length_sigma_mm)},
                 {"baseline_bodies", r.baseline_bodies},
                 {"random_sets", o.random_sets},
                 {"random_median_mm", median},
                 {"min_rcond", o.min_rcond},
                 {"unconditioned_moves", r.unconditioned_moves},
                 {"posture_instructions", o.posture_instructions},
                 {"instruction_step_rad", o.instruction_step_rad},
                 {"postures_nominal_rad", json::array()}};
  for (const auto& c : r.chosen) design["postures_nominal_rad"].push_back(vec(c.q_nominal));
  json protocol = {{"notes", format("kincal design --model %s --touches %d: %d rig points chosen A-optimally for %d bodies "
                                    "(docs/protocol_design.md); identify's touches from %s",
                                    model.name.c_str(), o.touches, o.touches, r.bodies, baseline_file.c_str())},
                   {"touches", touches},
                   {"identify", identify_ids},
                   {"calibrate", calibrate},
                   {"design", design}};
  writeOutputFile(output, protocol.dump(2) + "\n", vm.count("force") > 0);

  if (vm.count("json")) {
    std::cout << design.dump() << "\n";
    return kExitOk;
  }
  std::cout << format("design %s, %d touches, %d bodies, %d (point, instruction) pairs from %d candidate postures made the "
                      "same way by every body\n",
                      model.name.c_str(), o.touches, r.bodies, r.candidates_reachable, o.candidates);
  std::cout << "predicted RMS sigma of the lengths (mm), errors in variables, sigma_q " << format("%g", o.angle_sigma_rad)
            << " rad, sigma_p " << format("%g", o.position_sigma_mm) << " mm:\n";
  std::string head = "  protocol              all  ";
  for (const auto& n : r.length_names) head += format(" %9.9s", n.c_str());
  std::cout << head << "\n";
  auto row = [&](const std::string& name, double all, const Eigen::VectorXd& per) {
    std::string s = format("  %-20s %5.2f  ", name.c_str(), all);
    for (Eigen::Index i = 0; i < per.size(); ++i) s += format(" %9.2f", per[i]);
    std::cout << s << "\n";
  };
  row("designed", r.criterion_mm, r.length_sigma_mm);
  if (r.baseline_criterion_mm >= 0) {
    row(format("baseline (%zu pts)", baseline_points.size()), r.baseline_criterion_mm, r.baseline_length_sigma_mm);
    std::cout << format("  (the baseline over the %d of %d bodies that reach all its points)\n", r.baseline_bodies, r.bodies);
  }
  if (!r.random_criteria_mm.empty()) {
    std::cout << format("  random sets (%d):    median %.2f, best %.2f, worst %.2f\n", o.random_sets, median,
                        r.random_criteria_mm.front(), r.random_criteria_mm.back());
  }
  // The session as a subject is told it: the calibration touches in order, each with its instruction.
  std::cout << "calibration touches in session order (after the identify touches), the club's roll at home:\n";
  for (std::size_t k = 0; k < r.chosen.size(); ++k) {
    const Eigen::Vector3d& p = r.chosen[k].position_mm;
    std::string told;
    for (const auto& [j, v] : r.chosen[k].held) {
      told += format("%s%s %.0f deg", told.empty() ? "" : ", ", model.joints[static_cast<std::size_t>(j)].name.c_str(),
                     v * 180.0 / 3.14159265358979323846);
    }
    std::cout << format("  D%-3zu R%-3zu [%7.1f %7.1f %7.1f] mm  %s\n", k + 1, k + 1, p.x(), p.y(), p.z(),
                        told.empty() ? "reach it freely" : ("hold " + told).c_str());
  }
  if (r.unconditioned_moves > 0) {
    std::cout << format("  WARNING: %d moves of the session order pass a posture where the mount model's reciprocal "
                        "condition is below %g for some body\n",
                        r.unconditioned_moves, o.min_rcond);
  }
  std::cout << "wrote " << output << "\n";
  return kExitOk;
}

}  // namespace kincal::cli
