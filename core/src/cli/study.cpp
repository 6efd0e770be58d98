// kincal study: a Monte-Carlo accuracy study over virtual subjects. Cells are profiles × protocols
// × noise levels; each cell simulates N thesis-like subjects through the virtual_subject plugin,
// runs the pipeline on each session and compares the estimates with the truth and with the
// Cramér–Rao bound. docs/accuracy.md says what every figure means.
#include <stdlib.h>  // mkdtemp

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <boost/program_options.hpp>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "batch_support.hpp"
#include "commands.hpp"
#include "kincal/anthropometry.hpp"
#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/output_file.hpp"
#include "kincal/integrator.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/status.hpp"
#include "kincal/problem.hpp"
#include "kincal/provenance.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/saturation.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.141592653589793238462643383279502884;
/// |error| ≤ kCoverageZ · σ counts as covered (the two-sided 95 % interval of a Gaussian).
constexpr double kCoverageZ = 1.96;
/// The simulator that makes the sessions.
const char* const kSimulator = "virtual_subject";
const char* const kUsage =
    "kincal study STUDY.json -o OUT.h5 [--force] [--subjects N] [--seed S] [--only-cell NAME]... [-j "
    "N] [--json] [--shard I/N|slurm | --merge SHARD.h5...]";

// ---------------------------------------------------------------------------------------------
// Seeds
// ---------------------------------------------------------------------------------------------

/// SplitMix64 (Steele, Lea & Flood 2014): one step of the generator, a strong 64-bit mixer.
std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// The seed of one trial: a function of the base seed, the cell's index (in the full cell list)
/// and the trial's index only, so any trial can be rerun alone. 53 bits, so that it is exact as a
/// JSON number and as a double in the simulator.
std::uint64_t trialSeed(std::uint64_t base, std::size_t cell, std::size_t trial) {
  const std::uint64_t h = splitmix64(splitmix64(splitmix64(base) + cell) + trial);
  return h >> 11;
}

/// A small deterministic generator for the body draws (a SplitMix64 stream; the same numbers on
/// every platform, unlike <random>'s distributions).
class BodyRandom {
 public:
  explicit BodyRandom(std::uint64_t seed) : state_(seed ^ 0x5851F42D4C957F2Dull) {}
  /// U[0, 1).
  double uniform() {
    state_ += 0x9E3779B97F4A7C15ull;
    return static_cast<double>(splitmix64(state_) >> 11) * 0x1.0p-53;
  }
  /// N(0, 1), Box–Muller (one value per two uniforms).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
  }

 private:
  std::uint64_t state_;
};

// ---------------------------------------------------------------------------------------------
// The study config
// ---------------------------------------------------------------------------------------------

/// How the bodies are drawn around the model's defaults (the thesis subject).
struct BodyOptions {
  double scale_min = 0.9;  ///< f ~ U(scale_min, scale_max) per trial, common to every length
  double scale_max = 1.1;
  double length_sigma = 0.03;  ///< each length × (1 + length_sigma · z), z ~ N(0, 1)
  /// The thesis subject's stature (mm): the prior's stature is this × f. The project's assumption
  /// (anthropometry.hpp): shoulder height 1450 mm / 0.818 = 1772.6 mm.
  double stature_mm = kThesisSubjectStatureMm;
};

struct Protocol {
  std::string name;
  json touches;                        ///< the simulator's touch list
  std::vector<std::string> identify;   ///< touch ids for /identify/touches
  std::vector<std::string> calibrate;  ///< touch ids for /calibrate/touches
};

struct Named {
  std::string name;
  json fields;  ///< subject fields merged over the template
};

struct Study {
  std::string where;  ///< the file, for messages
  json document;      ///< the whole study config
  std::uint64_t seed = 1;
  std::size_t subjects = 0;
  json run;               ///< the run config (after `file`), without `output`
  std::string run_where;  ///< "/run" or "/run/file (path)"
  json subject = json::object();
  BodyOptions bodies;
  std::vector<Named> profiles, noise_levels;
  std::vector<Protocol> protocols;
  std::string output;
};

struct Cell {
  std::size_t index = 0;  ///< in the full list: part of every trial's seed
  std::string name;       ///< profile.protocol[.noise]
  const Named* profile = nullptr;
  const Protocol* protocol = nullptr;
  const Named* noise = nullptr;  ///< nullptr without noise levels
};

std::string shown(const json& j) {
  std::string text = j.dump();
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

bool plainName(const std::string& s) {
  if (s.empty()) return false;
  for (const char ch : s) {
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-')) return false;
  }
  return true;
}

/// The keys of an object in the order they are written (nlohmann::json sorts them).
std::vector<std::string> keysInOrder(const std::string& bytes, const std::string& key) {
  std::vector<std::string> out;
  const auto ordered = nlohmann::ordered_json::parse(bytes, nullptr, false);
  if (ordered.is_discarded() || !ordered.is_object() || !ordered.contains(key) ||
      !ordered[key].is_object())
    return out;
  for (const auto& item : ordered[key].items()) out.push_back(item.key());
  return out;
}

void checkKeys(const json& j, const std::string& ptr, const std::vector<std::string>& known,
               std::vector<std::string>& problems) {
  std::string list;
  for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
  for (const auto& item : j.items()) {
    if (std::find(known.begin(), known.end(), item.key()) == known.end()) {
      problems.push_back(ptr + "/" + item.key() + ": unknown key; known: " + list);
    }
  }
}

/// Subject fields the study generates per trial may not be given.
void checkSubjectFields(const json& j, const std::string& ptr, std::vector<std::string>& problems) {
  if (!j.is_object()) {
    problems.push_back(ptr + ": expected an object of subject fields, got " + shown(j));
    return;
  }
  for (const char* key : {"id", "seed", "model", "touches"}) {
    if (j.contains(key)) {
      problems.push_back(
          ptr + "/" + key + ": set per trial by the study; expected it left out (hint: " +
          (std::string(key) == "touches" ? "touches come from /protocols" : "remove it") + ")");
    }
  }
  if (j.contains("body") && j["body"].is_object()) {
    for (const char* key : {"lengths_mm", "stature_mm"}) {
      if (j["body"].contains(key)) {
        problems.push_back(
            ptr + "/body/" + key +
            ": the study draws each trial's body; expected it left out (hint: see /bodies)");
      }
    }
  }
}

std::vector<std::string> idList(const json& j, const std::string& ptr,
                                std::vector<std::string>& problems) {
  std::vector<std::string> out;
  if (!j.is_array()) {
    problems.push_back(ptr + ": expected an array of touch ids, got " + shown(j));
    return out;
  }
  for (std::size_t i = 0; i < j.size(); ++i) {
    if (!j[i].is_string() || j[i].get<std::string>().empty()) {
      problems.push_back(
          format("%s/%zu: expected a touch id, got %s", ptr.c_str(), i, shown(j[i]).c_str()));
    } else {
      out.push_back(j[i].get<std::string>());
    }
  }
  return out;
}

Protocol parseProtocol(const std::string& name, const json& given, const std::string& ptr,
                       std::vector<std::string>& problems) {
  Protocol p;
  p.name = name;
  json j = given;
  if (j.is_object() && j.contains("file")) {
    // A protocol file (kincal design): its touches, identify and calibrate; its design record aside.
    checkKeys(j, ptr, {"file", "notes"}, problems);
    if (!j["file"].is_string()) {
      problems.push_back(ptr + "/file: expected a path (string), got " + shown(j["file"]));
      return p;
    }
    const std::string file = j["file"].get<std::string>();
    try {
      j = kincal::readJsonFile(file, "a protocol file");
    } catch (const Error& e) {
      problems.push_back(ptr + "/file: " + e.what());
      return p;
    }
    if (j.is_object()) j.erase("design");
  }
  if (!j.is_object()) {
    problems.push_back(ptr + ": expected an object {touches, identify, calibrate} or {file}, got " +
                       shown(j));
    return p;
  }
  checkKeys(j, ptr, {"touches", "identify", "calibrate", "notes"}, problems);
  std::vector<std::string> ids;
  if (!j.contains("touches") || !j["touches"].is_array() || j["touches"].empty()) {
    problems.push_back(
        ptr +
        "/touches: expected a non-empty array of touches {id, point, position_mm, time, "
        "wrist_at_home}");
  } else {
    p.touches = j["touches"];
    for (std::size_t k = 0; k < p.touches.size(); ++k) {
      const std::string tp = format("%s/touches/%zu", ptr.c_str(), k);
      const json& t = p.touches[k];
      if (!t.is_object()) {
        problems.push_back(tp + ": expected an object, got " + shown(t));
        continue;
      }
      checkKeys(t, tp, {"id", "point", "position_mm", "time", "wrist_at_home", "held_rad"}, problems);
      if (!t.contains("id") || !t["id"].is_string() || t["id"].get<std::string>().empty()) {
        problems.push_back(tp + "/id: expected a touch id such as \"C1\"");
      } else {
        const std::string id = t["id"].get<std::string>();
        if (std::find(ids.begin(), ids.end(), id) != ids.end()) {
          problems.push_back(tp + "/id: duplicate touch id \"" + id + "\"");
        }
        ids.push_back(id);
      }
      bool position_ok =
          t.contains("position_mm") && t["position_mm"].is_array() && t["position_mm"].size() == 3;
      if (position_ok) {
        for (const auto& v : t["position_mm"]) position_ok = position_ok && v.is_number();
      }
      if (!position_ok) {
        problems.push_back(
            tp + "/position_mm: expected [x, y, z] (mm, base frame), got " +
            (t.contains("position_mm") ? shown(t["position_mm"]) : std::string("nothing")));
      }
      if (t.contains("point") && !t["point"].is_string()) {
        problems.push_back(tp + "/point: expected a string, got " + shown(t["point"]));
      }
      if (t.contains("time")) {
        const std::string m = t["time"].is_string() ? t["time"].get<std::string>() : std::string();
        if (m != "marker" && m != "window" && m != "stillness") {
          problems.push_back(tp + "/time: expected marker, window or stillness, got " +
                             shown(t["time"]));
        }
      }
      if (t.contains("wrist_at_home") && !t["wrist_at_home"].is_boolean()) {
        problems.push_back(tp + "/wrist_at_home: expected true or false, got " +
                           shown(t["wrist_at_home"]));
      }
      // The posture instruction's joints and angles are checked by the simulator (its model).
      if (t.contains("held_rad") && !t["held_rad"].is_object()) {
        problems.push_back(tp + "/held_rad: expected an object {joint name: angle in rad}, got " +
                           shown(t["held_rad"]));
      }
    }
  }
  for (const char* stage : {"identify", "calibrate"}) {
    if (!j.contains(stage)) continue;
    std::vector<std::string> list = idList(j[stage], ptr + "/" + stage, problems);
    for (std::size_t i = 0; i < list.size(); ++i) {
      if (!ids.empty() && std::find(ids.begin(), ids.end(), list[i]) == ids.end()) {
        problems.push_back(format("%s/%s/%zu: touch \"%s\" is not among this protocol's touches",
                                  ptr.c_str(), stage, i, list[i].c_str()));
      }
    }
    (std::string(stage) == "identify" ? p.identify : p.calibrate) = list;
  }
  for (std::size_t i = 0; i < p.calibrate.size(); ++i) {
    if (std::find(p.identify.begin(), p.identify.end(), p.calibrate[i]) != p.identify.end()) {
      problems.push_back(
          format("%s/calibrate/%zu: touch \"%s\" is an identification touch too; expected "
                 "calibration touches distinct from them",
                 ptr.c_str(), i, p.calibrate[i].c_str()));
    }
  }
  return p;
}

std::vector<Named> parseNamed(const json& doc, const std::string& bytes, const std::string& key,
                              bool required, std::vector<std::string>& problems) {
  std::vector<Named> out;
  if (!doc.contains(key)) {
    if (required)
      problems.push_back("/" + key + ": missing; expected an object of name: subject fields");
    return out;
  }
  const json& j = doc[key];
  if (!j.is_object() || j.empty()) {
    problems.push_back("/" + key + ": expected a non-empty object of name: subject fields, got " +
                       shown(j));
    return out;
  }
  for (const auto& name : keysInOrder(bytes, key)) {
    const std::string ptr = "/" + key + "/" + name;
    if (!plainName(name)) {
      problems.push_back(ptr +
                         ": expected a plain name (letters, digits, _ and -; cell names join them "
                         "with '.'), got \"" +
                         name + "\"");
    }
    checkSubjectFields(j[name], ptr, problems);
    Named n{name, j[name].is_object() ? j[name] : json::object()};
    out.push_back(std::move(n));
  }
  return out;
}

/// Reads and checks a study config; throws one ConfigError listing every problem.
Study parseStudy(const std::string& path, PluginRegistry& registry) {
  const std::string bytes = readFileBytes(path);
  Study st;
  st.where = path;
  try {
    st.document = parseJsonText(bytes, path);
  } catch (const json::parse_error& e) {
    throw ConfigError(path + ": not valid JSON: " + e.what());
  }
  const json& doc = st.document;
  std::vector<std::string> problems;
  if (!doc.is_object()) throwConfigProblems(path, {"/: expected an object, got " + shown(doc)});
  checkKeys(doc, "",
            {"schema_version", "notes", "seed", "subjects", "run", "subject", "bodies", "profiles",
             "protocols", "noise_levels", "output"},
            problems);
  if (doc.contains("schema_version") && doc["schema_version"] != kConfigSchemaVersion) {
    problems.push_back(format("/schema_version: expected %d, got %s", kConfigSchemaVersion,
                              shown(doc["schema_version"]).c_str()));
  }
  if (!doc.contains("seed")) {
    problems.push_back(
        "/seed: missing; expected an integer >= 0 (every trial's seed derives from it)");
  } else if (!doc["seed"].is_number_integer() || doc["seed"].get<double>() < 0 ||
             doc["seed"].get<double>() > 9.2e18) {
    problems.push_back("/seed: expected an integer 0..9200000000000000000, got " +
                       shown(doc["seed"]));
  } else {
    st.seed = doc["seed"].get<std::uint64_t>();
  }
  if (!doc.contains("subjects")) {
    problems.push_back("/subjects: missing; expected the number of subjects per cell (>= 1)");
  } else if (!doc["subjects"].is_number_integer() || doc["subjects"].get<double>() < 1 ||
             doc["subjects"].get<double>() > 100000) {
    problems.push_back("/subjects: expected an integer 1..100000, got " + shown(doc["subjects"]));
  } else {
    st.subjects = doc["subjects"].get<std::size_t>();
  }
  if (doc.contains("output")) {
    if (doc["output"].is_string()) {
      st.output = doc["output"].get<std::string>();
    } else {
      problems.push_back("/output: expected a file name, got " + shown(doc["output"]));
    }
  }
  // The run config, inline or from a file.
  bool run_ok = false;
  if (!doc.contains("run")) {
    problems.push_back(
        "/run: missing; expected a run config object or {\"file\": \"configs/demo.json\"}");
  } else if (!doc["run"].is_object()) {
    problems.push_back("/run: expected a run config object or {\"file\": ...}, got " +
                       shown(doc["run"]));
  } else if (doc["run"].contains("file")) {
    const json& r = doc["run"];
    checkKeys(r, "/run", {"file"}, problems);
    if (!r["file"].is_string()) {
      problems.push_back("/run/file: expected a run config file name, got " + shown(r["file"]));
    } else {
      const std::string file = r["file"].get<std::string>();
      st.run_where = "/run/file (" + file + ")";
      try {
        st.run = readConfigFile(file);
        run_ok = true;
      } catch (const Error& e) {
        problems.push_back(std::string("/run/file: ") + e.what());
      }
    }
  } else {
    st.run = doc["run"];
    st.run_where = "/run";
    run_ok = true;
  }
  if (doc.contains("subject")) {
    checkSubjectFields(doc["subject"], "/subject", problems);
    if (doc["subject"].is_object()) st.subject = doc["subject"];
  }
  if (doc.contains("bodies")) {
    const json& b = doc["bodies"];
    if (!b.is_object()) {
      problems.push_back(
          "/bodies: expected an object {scale_min, scale_max, length_sigma, stature_mm}, got " +
          shown(b));
    } else {
      checkKeys(b, "/bodies", {"scale_min", "scale_max", "length_sigma", "stature_mm", "notes"},
                problems);
      auto number = [&](const char* key, double& value, double lo, double hi) {
        if (!b.contains(key)) return;
        if (!b[key].is_number() || !(b[key].get<double>() >= lo && b[key].get<double>() <= hi)) {
          problems.push_back(format("/bodies/%s: expected a number in %g..%g, got %s", key, lo, hi,
                                    shown(b[key]).c_str()));
          return;
        }
        value = b[key].get<double>();
      };
      number("scale_min", st.bodies.scale_min, 0.5, 2.0);
      number("scale_max", st.bodies.scale_max, 0.5, 2.0);
      number("length_sigma", st.bodies.length_sigma, 0.0, 0.2);
      number("stature_mm", st.bodies.stature_mm, 1000.0, 2500.0);
      if (st.bodies.scale_min > st.bodies.scale_max) {
        problems.push_back(format("/bodies/scale_min: expected <= scale_max (%g), got %g",
                                  st.bodies.scale_max, st.bodies.scale_min));
      }
    }
  }
  st.profiles = parseNamed(doc, bytes, "profiles", true, problems);
  st.noise_levels = parseNamed(doc, bytes, "noise_levels", false, problems);
  for (const auto& p : st.profiles) {
    if (p.fields.contains("profile") && !p.fields["profile"].is_string()) {
      problems.push_back("/profiles/" + p.name +
                         "/profile: expected a simulator profile name, got " +
                         shown(p.fields["profile"]));
    }
  }
  if (!doc.contains("protocols") || !doc["protocols"].is_object() || doc["protocols"].empty()) {
    problems.push_back(
        "/protocols: expected a non-empty object of name: {touches, identify, calibrate}" +
        std::string(doc.contains("protocols") ? ", got " + shown(doc["protocols"]) : ""));
  } else {
    for (const auto& name : keysInOrder(bytes, "protocols")) {
      const std::string ptr = "/protocols/" + name;
      if (!plainName(name)) {
        problems.push_back(ptr +
                           ": expected a plain name (letters, digits, _ and -; cell names join "
                           "them with '.'), got \"" +
                           name + "\"");
      }
      st.protocols.push_back(parseProtocol(name, doc["protocols"][name], ptr, problems));
    }
  }
  // The run config: checked as `kincal run` checks it, with the first protocol's touches and a
  // placeholder session (the study replaces both per trial).
  if (run_ok) {
    std::vector<std::string> run_problems;
    if (!st.run.is_object()) {
      run_problems.push_back("/: expected an object, got " + shown(st.run));
    } else {
      st.run.erase("output");
      if (st.run.contains("sensor") && !st.run["sensor"].is_object()) {
        run_problems.push_back("/sensor: expected an object {plugin, session}");
      }
      if (st.run.contains("sensor") && st.run["sensor"].is_object() &&
          st.run["sensor"].value("plugin", std::string()) == kSimulator) {
        run_problems.push_back(
            std::string("/sensor/plugin: \"") + kSimulator +
            "\" reads no session files; expected a sensor that reads the simulated session, e.g. "
            "\"gyro_adc\"");
      }
      for (const auto& proto : st.protocols) {
        for (const char* stage : {"identify", "calibrate"}) {
          const bool has_stage = st.run.contains(stage);
          const auto& ids = std::string(stage) == "identify" ? proto.identify : proto.calibrate;
          if (has_stage && ids.empty() && doc["protocols"][proto.name].is_object()) {
            problems.push_back("/protocols/" + proto.name + "/" + stage +
                               ": expected the touch ids of the run's " + stage +
                               " stage, got none");
          }
        }
      }
      // The run's plugin folders first: its plugin names are checked against what they hold.
      if (st.run.contains("plugin_dirs") && st.run["plugin_dirs"].is_array()) {
        for (std::size_t i = 0; i < st.run["plugin_dirs"].size(); ++i) {
          const json& d = st.run["plugin_dirs"][i];
          if (!d.is_string()) continue;  // parseRunConfig names it
          try {
            registry.scan(d.get<std::string>(), true);
          } catch (const PluginError& e) {
            run_problems.push_back(format("/plugin_dirs/%zu: %s", i, e.what()));
          }
        }
      }
      KnownPlugins known{registry.names(PluginKind::kModel), registry.names(PluginKind::kSolver),
                         registry.names(PluginKind::kSensor)};
      json probe = st.run;
      if (probe.contains("sensor") && probe["sensor"].is_object())
        probe["sensor"]["session"] = "(per trial)";
      const RunConfig config = parseRunConfig(probe, known, run_problems);
      const auto& models = known.models;
      if (!config.model.plugin.empty() &&
          std::find(models.begin(), models.end(), config.model.plugin) != models.end()) {
        try {
          const ModelDescription model = registry.createModel(config.model.plugin)
                                             ->describe(config.model.options, "/model/options");
          checkModelNames(config, model, run_problems);
        } catch (const ConfigError& e) {
          run_problems.push_back(e.what());
        }
      }
    }
    for (const auto& p : run_problems)
      problems.push_back(st.run_where + (p.empty() || p[0] == '/' ? "" : ": ") + p);
  }
  throwConfigProblems(path, problems);
  return st;
}

std::vector<Cell> makeCells(const Study& st) {
  std::vector<Cell> cells;
  for (const auto& p : st.profiles) {
    for (const auto& proto : st.protocols) {
      const std::size_t levels = std::max<std::size_t>(1, st.noise_levels.size());
      for (std::size_t n = 0; n < levels; ++n) {
        Cell c;
        c.index = cells.size();
        c.profile = &p;
        c.protocol = &proto;
        c.name = p.name + "." + proto.name;
        if (!st.noise_levels.empty()) {
          c.noise = &st.noise_levels[n];
          c.name += "." + c.noise->name;
        }
        cells.push_back(c);
      }
    }
  }
  return cells;
}

// ---------------------------------------------------------------------------------------------
// One trial
// ---------------------------------------------------------------------------------------------

struct Body {
  double scale = 1.0;
  double stature_mm = 0.0;
  Eigen::VectorXd lengths;  ///< per model parameter, mm
};

/// f ~ U(scale_min, scale_max); each length = default · f · (1 + length_sigma · z), z ~ N(0, 1).
Body drawBody(const ModelDescription& model, const BodyOptions& o, std::uint64_t seed) {
  BodyRandom rng(seed);
  Body b;
  b.scale = o.scale_min + (o.scale_max - o.scale_min) * rng.uniform();
  b.stature_mm = o.stature_mm * b.scale;
  b.lengths = model.defaults();
  for (Eigen::Index k = 0; k < b.lengths.size(); ++k)
    b.lengths[k] *= b.scale * (1.0 + o.length_sigma * rng.normal());
  return b;
}

/// A private temporary folder (mkdtemp under $TMPDIR), removed with everything in it.
class TempDir {
 public:
  TempDir() {
    const char* base = std::getenv("TMPDIR");
    std::string tmpl = std::string(base && *base ? base : "/tmp") + "/kincal_study_XXXXXX";
    std::vector<char> buffer(tmpl.begin(), tmpl.end());
    buffer.push_back('\0');
    if (!mkdtemp(buffer.data()))
      throw IoError(tmpl + ": cannot create a temporary folder: " + std::strerror(errno));
    path_ = fs::absolute(buffer.data());
    // Removed on SIGINT/SIGTERM/SIGHUP too, as the temporaries of the outputs are.
    entry_ = noteTemporaryFolder(path_.string());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
    forgetTemporaryFolder(entry_);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  int entry_ = -1;
};

void writeFile(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw IoError(path.string() + ": cannot open for writing");
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  out.close();
  if (!out) throw IoError(path.string() + ": write failed");
}

/// χ² with 2 degrees of freedom at 95 %: the error at the ball across the path is covered when its
/// squared Mahalanobis distance is at most this.
constexpr double kChi2TwoDof95 = 5.991464547107979;

/// The number of a trial's scalars a shard stores (the `scalars` matrix of /trials).
constexpr std::size_t kTrialScalars = 14;

/// What one trial measured. Vectors are per body parameter (model order), NaN where unknown.
struct Trial {
  std::uint64_t seed = 0;
  double scale = kNaN, stature_mm = kNaN;
  Eigen::VectorXd truth, identify_error, identify_sigma, calibrate_error, calibrate_sigma, crlb;
  double miss_mm = kNaN, truth_miss_mm = kNaN, impact_speed_mps = kNaN,
         truth_impact_speed_mps = kNaN;
  double path_rms_mm = kNaN;
  /// The error at the ball: the predicted 1σ of the miss and of the impact speed, the club head's
  /// error at impact across the path (mm) and its squared Mahalanobis distance there under the
  /// predicted covariance (2 degrees of freedom).
  double miss_sigma_mm = kNaN, speed_sigma_mps = kNaN, across_error_mm = kNaN, across_m2 = kNaN;
  int at_bound = -1;   ///< values of the final estimate that ended on a bound (-1: no estimate)
  double chi2 = kNaN;  ///< χ² of the final estimate (NaN without a noise model)
  double residual_rms_mm = kNaN;  ///< RMS of the final estimate's touch residuals
  std::string status = "failed", message;
  std::string subject;  ///< the subject given to the simulator (JSON), to simulate it again alone
  double seconds = kNaN;
  bool ok() const { return status == "ok"; }
};

std::vector<LengthPrior> priorsOf(const ModelDescription& model,
                                  const std::vector<std::string>& free, const PriorOptions& prior) {
  std::vector<LengthPrior> out;
  if (!prior.enabled) return out;
  for (const auto& p : predictFromStature(prior.stature_mm, prior.club_mm)) {
    for (const auto& name : free) {
      const int index = model.parameterIndex(name);
      if (index >= 0 && model.parameters[static_cast<std::size_t>(index)].name == p.parameter) {
        out.push_back({p.parameter, p.mean_mm, p.sigma_mm * prior.sigma_scale});
      }
    }
  }
  return out;
}

/// The Cramér–Rao bound (1σ, mm) of each body parameter for the calibrate stage at the truth:
/// the calibrate stage's TouchProblem (its touches, free parameters, offsets, scales, noise model
/// and priors) built on the true lengths, the true zero offsets and scales, with each touch's
/// angles set to its true posture (read back through the true offsets and scales: θ = home +
/// q_true); σ = √diag((JᵀJ)⁻¹) of the σ-weighted residuals at that point (all unknowns, the
/// errors-in-variables angles included). NaN for parameters not estimated, without a noise model
/// (residuals in mm, no σ to weigh them) or when JᵀJ is singular.
Eigen::VectorXd calibrateCrlb(const RunResult& run, const Body& body) {
  const ModelDescription& model = run.model;
  Eigen::VectorXd out =
      Eigen::VectorXd::Constant(static_cast<Eigen::Index>(model.parameters.size()), kNaN);
  if (!run.config.calibrate || !run.calibrated || !run.recording.truth) return out;
  const CalibrateOptions& o = *run.config.calibrate;
  const Truth& truth = *run.recording.truth;
  const int dof = model.dof();
  Chain chain(model);
  chain.setParameters(body.lengths);
  Eigen::VectorXd offsets = Eigen::VectorXd::Zero(dof), scales = Eigen::VectorXd::Ones(dof);
  if (truth.joint_offsets_rad.size() == dof) offsets = truth.joint_offsets_rad;
  if (truth.joint_scales.size() == dof) scales = truth.joint_scales;
  chain.setJointOffsets(offsets);
  chain.setJointScales(scales);
  std::vector<Touch> touches;
  for (const auto& id : run.calibrated->touch_ids) {
    const Touch* t = run.recording.findTouch(id);
    const auto q = truth.touch_q.find(id);
    if (!t || q == truth.touch_q.end() || q->second.size() != dof) return out;
    Touch copy = *t;
    copy.q = (q->second - offsets).cwiseQuotient(scales);
    touches.push_back(copy);
  }
  ProblemSpec spec;
  if (o.free.empty()) {
    for (const auto& p : model.parameters) spec.free.push_back(p.name);
  } else {
    spec.free = o.free;
  }
  spec.joint_offsets = o.joint_offsets;
  spec.joint_scales = o.joint_scales;
  spec.errors_in_variables = o.noise.errors_in_variables;
  spec.angle_sigma_rad = o.noise.angle_sigma_rad;
  spec.position_sigma_mm = o.noise.position_sigma_mm;
  spec.weight_touches = o.noise.weight_touches;
  spec.angle_sigma_floor_rad = o.noise.angle_sigma_floor_rad;
  spec.priors = priorsOf(model, spec.free, o.prior);
  // With the gyros' self-calibration the bound includes the sensor parameters calibrate freed:
  // each touch's sensitivity dq/ds from the session's gyro stream integrated at the true sensor
  // parameters (true zero posture and gains, no residual bias), with the same priors.
  if (o.sensor.enabled && run.recording.gyro && run.calibrated->sensor_parameters.size() > 0) {
    const int ng = static_cast<int>(model.gyros.size());
    chain.setJointOffsets(Eigen::VectorXd::Zero(dof));
    chain.setJointScales(Eigen::VectorXd::Ones(dof));
    const PostureIntegrator integrator(chain, model.gyros, "study: Cramér–Rao bound");
    SensorParameters sp = SensorParameters::zero(dof, ng);
    if (truth.joint_offsets_rad.size() == dof) sp.zero_posture_rad = truth.joint_offsets_rad;
    for (int g = 0; g < ng; ++g) {
      const auto it = truth.gyro_scales.find(model.gyros[static_cast<std::size_t>(g)].name);
      if (it != truth.gyro_scales.end()) sp.gyro_scale[g] = it->second;
    }
    IntegrationRequest request;
    for (const auto& t : touches) request.windows.emplace_back(t.first_sample, t.last_sample);
    const GyroStream& gyro = *run.recording.gyro;
    if (o.sensor.zero_returns) {
      for (const auto& w : returnsClearOfSaturation(gyro)) request.windows.push_back(w);  // as the pipeline
    }
    const IntegrationResult res = integrator.integrate(gyro, sp, request);
    const std::vector<std::string> all = integrator.parameterNames();
    const Eigen::VectorXd packed = sp.pack();
    std::vector<int> columns;
    for (const auto& name : run.calibrated->names) {
      for (std::size_t c = 0; c < all.size(); ++c) {
        if (all[c] == name) columns.push_back(static_cast<int>(c));
      }
    }
    for (std::size_t i = 0; i < touches.size(); ++i) {
      touches[i].q = truth.touch_q.at(touches[i].id);
      touches[i].q_spread = res.window_spread[i];
    }
    // The same noise model and observations as calibrate: each touch's own rate noise, the
    // returns to the zero posture.
    if (o.sensor.rate_noise && gyro.rate_noise.size() == ng) addTouchRateNoise(touches, gyro, res.window_dq_dp, dof, ng);
    spec.sensor = sensorBlock(o.sensor, all, packed, columns, dof, ng, res.window_dq_dp, touches.size());
    spec.zero_returns = zeroReturnObservations(res, touches.size(), columns, packed.head(dof), o.sensor.zero_return_sigma_rad);
  }
  const TouchProblem problem(chain, std::move(touches), spec, "study: Cramér–Rao bound");
  if (!problem.noiseModelKnown()) return out;
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  problem.evaluate(problem.initial(), r, &J);
  // Column-scaled (mm and rad unknowns differ by orders of magnitude): F = D (D F D)⁻¹ D.
  Eigen::MatrixXd F = J.transpose() * J;
  const Eigen::VectorXd d = F.diagonal().cwiseMax(1e-300).cwiseSqrt().cwiseInverse();
  F = d.asDiagonal() * F * d.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(F);
  if (eig.info() != Eigen::Success) return out;
  const Eigen::VectorXd ev = eig.eigenvalues();
  if (!(ev.minCoeff() > 1e-12 * ev.maxCoeff())) return out;
  const Eigen::MatrixXd cov = d.asDiagonal() *
                              (eig.eigenvectors() * ev.cwiseInverse().asDiagonal() * eig.eigenvectors().transpose()) *
                              d.asDiagonal();
  const auto& free = problem.freeParameters();
  for (std::size_t i = 0; i < free.size(); ++i) {
    out[free[i]] = std::sqrt(cov(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(i)));
  }
  return out;
}

/// Replaces `obj[key]["stature_mm"]` when it is there.
void replaceStature(json& stage, const char* key, double stature_mm) {
  if (stage.is_object() && stage.contains(key) && stage[key].is_object() &&
      stage[key].contains("stature_mm")) {
    stage[key]["stature_mm"] = stature_mm;
  }
}

/// Thrown out of a trial when the study's own config is at fault (not counted as a failed trial).
struct StudyConfigFault {
  std::string message;
};

Trial runTrial(const Study& st, const Cell& cell, std::size_t index, const ModelDescription& model,
               const SensorPlugin& simulator, PluginRegistry& registry) {
  Trial t;
  const auto start = std::chrono::steady_clock::now();
  const std::size_t p = model.parameters.size();
  t.seed = trialSeed(st.seed, cell.index, index);
  t.truth = t.identify_error = t.identify_sigma = t.calibrate_error = t.calibrate_sigma = t.crlb =
      Eigen::VectorXd::Constant(static_cast<Eigen::Index>(p), kNaN);
  const Body body = drawBody(model, st.bodies, t.seed);
  t.scale = body.scale;
  t.stature_mm = body.stature_mm;
  t.truth = body.lengths;
  const std::string where =
      format("%s: cell %s trial %zu", st.where.c_str(), cell.name.c_str(), index);
  try {
    // The subject: template ← profile ← noise level ← what this trial generates.
    json subject = st.subject;
    json profile = cell.profile->fields;
    if (!profile.contains("profile")) profile["profile"] = cell.profile->name;
    subject.merge_patch(profile);
    if (cell.noise) subject.merge_patch(cell.noise->fields);
    json lengths = json::object();
    for (std::size_t k = 0; k < p; ++k)
      lengths[model.parameters[k].name] = body.lengths[static_cast<Eigen::Index>(k)];
    subject.merge_patch({{"id", format("c%zut%zu", cell.index, index)},
                         {"seed", t.seed},
                         {"model", model.name},
                         {"touches", cell.protocol->touches},
                         {"body", {{"lengths_mm", lengths}}}});
    t.subject = subject.dump();
    SimulatedSession session;
    try {
      session = simulator.simulate(model, subject, where + ": subject");
    } catch (const ConfigError& e) {
      throw StudyConfigFault{e.what()};
    }
    const TempDir dir;
    for (const auto& f : session.files) writeFile(dir.path() / f.name, f.bytes);
    json doc = st.run;
    doc["sensor"]["session"] = (dir.path() / "session.json").string();
    if (doc.contains("identify") && doc["identify"].is_object()) {
      doc["identify"]["touches"] = cell.protocol->identify;
      replaceStature(doc["identify"], "prior", body.stature_mm);
      replaceStature(doc["identify"], "initial", body.stature_mm);
    }
    if (doc.contains("calibrate") && doc["calibrate"].is_object()) {
      doc["calibrate"]["touches"] = cell.protocol->calibrate;
      replaceStature(doc["calibrate"], "prior", body.stature_mm);
    }
    const RunResult run = runPipeline(doc, where, registry);
    auto fill = [&](const std::optional<Estimate>& e, Eigen::VectorXd& error,
                    Eigen::VectorXd& sigma) {
      if (!e) return;
      for (std::size_t k = 0; k < p; ++k) {
        const std::string& name = model.parameters[k].name;
        const auto k_ = static_cast<Eigen::Index>(k);
        const auto it = e->lengths_mm.find(name);
        if (it != e->lengths_mm.end()) error[k_] = it->second - body.lengths[k_];
        const int i = e->indexOf(name);
        if (i >= 0) sigma[k_] = e->sigma[i];
      }
    };
    fill(run.identified, t.identify_error, t.identify_sigma);
    fill(run.calibrated, t.calibrate_error, t.calibrate_sigma);
    t.crlb = calibrateCrlb(run, body);
    const std::optional<Estimate>& last = run.calibrated ? run.calibrated : run.identified;
    if (last) {
      t.at_bound = 0;
      for (const int b : last->at_bound) t.at_bound += b != 0 ? 1 : 0;
      if (last->chi2 >= 0) t.chi2 = last->chi2;
      const Eigen::VectorXd norms = last->residualNorms();
      if (norms.size() > 0)
        t.residual_rms_mm = std::sqrt(norms.squaredNorm() / static_cast<double>(norms.size()));
    }
    if (run.trajectory) {
      t.miss_mm = run.trajectory->figures.miss_mm;
      t.impact_speed_mps = run.trajectory->figures.impact_speed_mps;
      if (run.trajectory->truth_known) {
        t.truth_miss_mm = run.trajectory->truth_figures.miss_mm;
        t.truth_impact_speed_mps = run.trajectory->truth_figures.impact_speed_mps;
        t.path_rms_mm = run.trajectory->rms_error_mm;
      }
      if (run.impact_error && run.impact_error->known) {
        const ImpactError& ie = *run.impact_error;
        t.miss_sigma_mm = ie.miss_sigma_mm;
        t.speed_sigma_mps = ie.speed_sigma_mps;
        if (run.trajectory->truth_known) {
          const Eigen::Vector3d e =
              run.trajectory->figures.impact_position_mm - run.trajectory->truth_figures.impact_position_mm;
          const Eigen::Vector3d d = ie.path_direction;
          t.across_error_mm = (e - d * d.dot(e)).norm();
          t.across_m2 = acrossPathMahalanobis2(e, ie.position_covariance_mm2, d);
        }
      }
    }
    t.status = run.converged() ? "ok" : "not converged";
    // Figures the run itself fails (clipped and not repaired, a downswing cut off by a near-singular
    // posture, ...) are not measured: they stay out of the ball's columns, and the trial says why.
    for (const StageQuality& sq : assessRun(run).stages) {
      if (sq.stage != "trajectory" || sq.status != Quality::kFailed) continue;
      for (const QualityReason& reason : sq.reasons) {
        if (reason.level != Quality::kFailed) continue;
        t.message = "trajectory failed: " + reason.text;
        break;
      }
      t.miss_mm = t.impact_speed_mps = t.path_rms_mm = kNaN;
      t.miss_sigma_mm = t.speed_sigma_mps = t.across_error_mm = t.across_m2 = kNaN;
    }
  } catch (const StudyConfigFault&) {
    throw;
  } catch (const std::exception& e) {
    t.status = "failed";
    t.message = e.what();
  }
  t.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return t;
}

// ---------------------------------------------------------------------------------------------
// Cell summaries
// ---------------------------------------------------------------------------------------------

struct Summary {
  std::size_t trials = 0, ok = 0, failed = 0, not_converged = 0;
  std::size_t trajectory_failed = 0;  ///< ok trials whose trajectory the run fails: not in the ball's figures
  std::size_t at_bound = 0;  ///< ok trials whose final estimate has a value on a bound
  double mean_link_error_mm = kNaN, median_link_error_mm = kNaN;
  Eigen::VectorXd rms_error_mm, crlb_rms_mm, rms_over_crlb, identify_rms_error_mm;
  double coverage = kNaN, identify_coverage = kNaN;
  double mean_miss_mm = kNaN, max_miss_mm = kNaN, mean_abs_speed_error_mps = kNaN;
  /// The error at the ball: mean predicted 1σ of the miss, mean error across the path at impact,
  /// and how often the predicted covariance covers it (χ²₂ ≤ 5.991) and the speed's σ covers the
  /// speed error (|error| ≤ 1.96σ).
  double mean_miss_sigma_mm = kNaN, mean_across_error_mm = kNaN, ball_coverage = kNaN, speed_coverage = kNaN,
         mean_speed_sigma_mps = kNaN;
};

/// The final estimate's errors and σ of a trial: calibrate when the run has it, else identify.
const Eigen::VectorXd& finalError(const Trial& t, bool calibrated) {
  return calibrated ? t.calibrate_error : t.identify_error;
}
const Eigen::VectorXd& finalSigma(const Trial& t, bool calibrated) {
  return calibrated ? t.calibrate_sigma : t.identify_sigma;
}

/// Over the trials that ran and converged ("ok"); see docs/accuracy.md.
Summary summarize(const std::vector<const Trial*>& trials, std::size_t p, bool calibrated) {
  Summary s;
  const auto n = static_cast<Eigen::Index>(p);
  s.trials = trials.size();
  Eigen::VectorXd sq = Eigen::VectorXd::Zero(n), crlb_sq = Eigen::VectorXd::Zero(n),
                  id_sq = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd count = Eigen::VectorXd::Zero(n), crlb_count = Eigen::VectorXd::Zero(n),
                  id_count = Eigen::VectorXd::Zero(n);
  double link_sum = 0, link_count = 0, covered = 0, coverable = 0, id_covered = 0, id_coverable = 0;
  double miss_sum = 0, miss_count = 0, miss_max = -1, speed_sum = 0, speed_count = 0;
  double sigma_sum = 0, sigma_count = 0, across_sum = 0, across_count = 0, ball_covered = 0, speed_covered = 0,
         speed_coverable = 0, speed_sigma_sum = 0;
  std::vector<double> links;
  for (const Trial* t : trials) {
    if (t->status == "failed") ++s.failed;
    if (t->status == "not converged") ++s.not_converged;
    if (!t->ok()) continue;
    ++s.ok;
    if (t->message.rfind("trajectory failed: ", 0) == 0) ++s.trajectory_failed;
    if (t->at_bound > 0) ++s.at_bound;
    const Eigen::VectorXd& err = finalError(*t, calibrated);
    const Eigen::VectorXd& sig = finalSigma(*t, calibrated);
    double abs_sum = 0, abs_count = 0;
    for (Eigen::Index k = 0; k < n; ++k) {
      if (std::isfinite(err[k])) {
        sq[k] += err[k] * err[k];
        count[k] += 1;
        abs_sum += std::abs(err[k]);
        abs_count += 1;
        if (std::isfinite(sig[k])) {
          coverable += 1;
          if (std::abs(err[k]) <= kCoverageZ * sig[k]) covered += 1;
        }
      }
      if (std::isfinite(t->crlb[k])) {
        crlb_sq[k] += t->crlb[k] * t->crlb[k];
        crlb_count[k] += 1;
      }
      if (std::isfinite(t->identify_error[k])) {
        id_sq[k] += t->identify_error[k] * t->identify_error[k];
        id_count[k] += 1;
        if (std::isfinite(t->identify_sigma[k])) {
          id_coverable += 1;
          if (std::abs(t->identify_error[k]) <= kCoverageZ * t->identify_sigma[k]) id_covered += 1;
        }
      }
    }
    if (abs_count > 0) {
      link_sum += abs_sum / abs_count;
      link_count += 1;
      links.push_back(abs_sum / abs_count);
    }
    if (std::isfinite(t->miss_mm)) {
      miss_sum += t->miss_mm;
      miss_count += 1;
      miss_max = std::max(miss_max, t->miss_mm);
    }
    if (std::isfinite(t->impact_speed_mps) && std::isfinite(t->truth_impact_speed_mps)) {
      speed_sum += std::abs(t->impact_speed_mps - t->truth_impact_speed_mps);
      speed_count += 1;
      if (std::isfinite(t->speed_sigma_mps)) {
        speed_coverable += 1;
        speed_sigma_sum += t->speed_sigma_mps;
        if (std::abs(t->impact_speed_mps - t->truth_impact_speed_mps) <= kCoverageZ * t->speed_sigma_mps)
          speed_covered += 1;
      }
    }
    if (std::isfinite(t->miss_sigma_mm)) {
      sigma_sum += t->miss_sigma_mm;
      sigma_count += 1;
    }
    if (std::isfinite(t->across_m2)) {
      across_sum += t->across_error_mm;
      across_count += 1;
      if (t->across_m2 <= kChi2TwoDof95) ball_covered += 1;
    }
  }
  if (sigma_count > 0) s.mean_miss_sigma_mm = sigma_sum / sigma_count;
  if (across_count > 0) {
    s.mean_across_error_mm = across_sum / across_count;
    s.ball_coverage = ball_covered / across_count;
  }
  if (speed_coverable > 0) {
    s.speed_coverage = speed_covered / speed_coverable;
    s.mean_speed_sigma_mps = speed_sigma_sum / speed_coverable;
  }
  s.rms_error_mm = s.crlb_rms_mm = s.rms_over_crlb = s.identify_rms_error_mm =
      Eigen::VectorXd::Constant(n, kNaN);
  for (Eigen::Index k = 0; k < n; ++k) {
    if (count[k] > 0) s.rms_error_mm[k] = std::sqrt(sq[k] / count[k]);
    if (crlb_count[k] > 0) s.crlb_rms_mm[k] = std::sqrt(crlb_sq[k] / crlb_count[k]);
    if (id_count[k] > 0) s.identify_rms_error_mm[k] = std::sqrt(id_sq[k] / id_count[k]);
    s.rms_over_crlb[k] = s.rms_error_mm[k] / s.crlb_rms_mm[k];
  }
  if (link_count > 0) s.mean_link_error_mm = link_sum / link_count;
  if (!links.empty()) {
    std::sort(links.begin(), links.end());
    const std::size_t m = links.size();
    s.median_link_error_mm = m % 2 ? links[m / 2] : 0.5 * (links[m / 2 - 1] + links[m / 2]);
  }
  if (coverable > 0) s.coverage = covered / coverable;
  if (id_coverable > 0) s.identify_coverage = id_covered / id_coverable;
  if (miss_count > 0) {
    s.mean_miss_mm = miss_sum / miss_count;
    s.max_miss_mm = miss_max;
  }
  if (speed_count > 0) s.mean_abs_speed_error_mps = speed_sum / speed_count;
  return s;
}

/// "shoulder_height" → "sh": the initials of the words, for the table's header.
std::string initials(const std::string& name) {
  std::string out;
  bool start = true;
  for (const char ch : name) {
    if (start && ch != '_') out += ch;
    start = ch == '_';
  }
  return out.substr(0, 5);
}

json numberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json perName(const Eigen::VectorXd& v, const std::vector<std::string>& names) {
  json out = json::object();
  for (std::size_t k = 0; k < names.size(); ++k)
    out[names[k]] = numberOrNull(v[static_cast<Eigen::Index>(k)]);
  return out;
}

std::string fixed(double v, const char* fmt) {
  return std::isfinite(v) ? format(fmt, v) : std::string("-");
}


// ---------------------------------------------------------------------------------------------
// Shards: a share of the trials in a file of their own, and the shards merged back
// ---------------------------------------------------------------------------------------------

const char* const kShardKind = "kincal study shard";

/// What a shard and the run it merges into must agree on: the study (its text), the base seed,
/// the subjects per cell, the cells chosen, kincal's version.
std::string studyIdentity(const Study& st, const std::vector<Cell>& cells) {
  json j = {{"study", st.document}, {"run", st.run}, {"seed", st.seed}, {"subjects", st.subjects},
            {"kincal_version", KINCAL_VERSION}, {"cells", json::array()}};
  for (const auto& c : cells) j["cells"].push_back(c.name);
  return sha256Hex(j.dump());
}

/// The trials `list` (indices into `trials`: cell position × subjects + trial) as a shard file.
void writeStudyShard(const std::string& path, bool force, const Study& st, const std::vector<Cell>& cells,
                     const Shard& shard, const std::vector<std::size_t>& list, const std::vector<Trial>& trials,
                     std::size_t p, double seconds) {
  ResultGroup root;
  root.attributes["kind"] = ResultValue::text(kShardKind);
  root.attributes["kincal_version"] = ResultValue::text(KINCAL_VERSION);
  root.attributes["identity"] = ResultValue::text(studyIdentity(st, cells));
  root.attributes["shard"] = ResultValue::integer(static_cast<long long>(shard.index));
  root.attributes["shards"] = ResultValue::integer(static_cast<long long>(shard.count));
  root.attributes["trials"] = ResultValue::integer(static_cast<long long>(list.size()));
  root.attributes["seconds"] = ResultValue::number(seconds);
  stampResultRoot(root);
  root.groups["provenance"] = configProvenance(st.run, st.where, path);
  const auto m = static_cast<Eigen::Index>(list.size());
  const auto np = static_cast<Eigen::Index>(p);
  if (m > 0) {
    std::vector<long long> index, seed, at_bound;
    std::vector<std::string> status, message, subject;
    Eigen::MatrixXd truth(m, np), id_err(m, np), id_sig(m, np), cal_err(m, np), cal_sig(m, np), crlb(m, np);
    Eigen::MatrixXd scalars(m, kTrialScalars);
    for (Eigen::Index r = 0; r < m; ++r) {
      const Trial& t = trials[list[static_cast<std::size_t>(r)]];
      index.push_back(static_cast<long long>(list[static_cast<std::size_t>(r)]));
      seed.push_back(static_cast<long long>(t.seed));
      at_bound.push_back(t.at_bound);
      status.push_back(t.status);
      message.push_back(t.message);
      subject.push_back(t.subject);
      truth.row(r) = t.truth.transpose();
      id_err.row(r) = t.identify_error.transpose();
      id_sig.row(r) = t.identify_sigma.transpose();
      cal_err.row(r) = t.calibrate_error.transpose();
      cal_sig.row(r) = t.calibrate_sigma.transpose();
      crlb.row(r) = t.crlb.transpose();
      scalars.row(r) << t.scale, t.stature_mm, t.miss_mm, t.truth_miss_mm, t.impact_speed_mps,
          t.truth_impact_speed_mps, t.path_rms_mm, t.chi2, t.residual_rms_mm, t.seconds, t.miss_sigma_mm,
          t.speed_sigma_mps, t.across_error_mm, t.across_m2;
    }
    ResultGroup& g = root.groups["trials"];
    g.datasets["index"] = ResultValue::integers(index, "1");
    g.datasets["seed"] = ResultValue::integers(seed, "1");
    g.datasets["at_bound"] = ResultValue::integers(at_bound, "1");
    g.datasets["status"] = ResultValue::stringList(status);
    g.datasets["message"] = ResultValue::stringList(message);
    g.datasets["subject"] = ResultValue::stringList(subject);
    g.datasets["truth"] = ResultValue::matrix(truth, "mm");
    g.datasets["identify_error"] = ResultValue::matrix(id_err, "mm");
    g.datasets["identify_sigma"] = ResultValue::matrix(id_sig, "mm");
    g.datasets["calibrate_error"] = ResultValue::matrix(cal_err, "mm");
    g.datasets["calibrate_sigma"] = ResultValue::matrix(cal_sig, "mm");
    g.datasets["crlb"] = ResultValue::matrix(crlb, "mm");
    g.datasets["scalars"] = ResultValue::matrix(
        scalars,
        "scale, stature_mm, miss_mm, truth_miss_mm, impact_speed_mps, truth_impact_speed_mps, path_rms_mm, chi2, "
        "residual_rms_mm, seconds, miss_sigma_mm, speed_sigma_mps, across_error_mm, across_mahalanobis2");
  }
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  writeResultFile(path, root, force);
}

/// Reads the shard files into `trials`; every trial of the run exactly once, every shard of the
/// same study (same seed, subjects and cells) and kincal. Returns the shards' seconds, summed.
double readStudyShards(const std::vector<std::string>& files, const Study& st, const std::vector<Cell>& cells,
                       std::size_t p, std::vector<Trial>& trials) {
  const std::string identity = studyIdentity(st, cells);
  std::vector<std::string> owner(trials.size());
  std::map<long long, std::string> shard_files;
  long long shards = -1;
  double seconds = 0;
  const auto np = static_cast<Eigen::Index>(p);
  for (const auto& file : files) {
    const ResultGroup root = readResultFile(file);
    auto attr = [&](const char* name) -> const ResultValue& {
      const ResultValue* v = root.attribute("/", name);
      if (!v) throw InputError(file + ": /@" + name + ": missing; expected a shard of kincal study --shard I/N");
      return *v;
    };
    if (attr("kind").strings.empty() || attr("kind").strings[0] != kShardKind) {
      throw InputError(file + ": not a shard of kincal study --shard I/N (attribute kind)");
    }
    if (attr("identity").strings.empty() || attr("identity").strings[0] != identity) {
      throw InputError(file + ": a shard of another study, seed, subject count, cell choice or kincal version "
                       "than this run's (" + st.where + ")");
    }
    const auto index = static_cast<long long>(attr("shard").numbers.at(0));
    const auto count = static_cast<long long>(attr("shards").numbers.at(0));
    if (shards >= 0 && count != shards) {
      throw InputError(format("%s: a shard of %lld, but %s is one of %lld", file.c_str(), count,
                              shard_files.begin()->second.c_str(), shards));
    }
    shards = count;
    const auto [it, fresh] = shard_files.emplace(index, file);
    if (!fresh) throw InputError(format("%s and %s: shard %lld of %lld twice", it->second.c_str(), file.c_str(), index, count));
    seconds += attr("seconds").numbers.at(0);
    const auto m = static_cast<std::size_t>(attr("trials").numbers.at(0));
    if (m == 0) continue;
    auto data = [&](const char* name, std::size_t width) -> const ResultValue& {
      const ResultValue* v = root.dataset(std::string("/trials/") + name);
      const std::size_t cells_wanted = m * width;
      if (!v || v->size() != cells_wanted) {
        throw InputError(format("%s: /trials/%s: missing or not %zu values", file.c_str(), name, cells_wanted));
      }
      return *v;
    };
    const ResultValue& index_v = data("index", 1);
    const ResultValue &seed = data("seed", 1), &at_bound = data("at_bound", 1), &status = data("status", 1),
                      &message = data("message", 1), &subject = data("subject", 1), &scalars = data("scalars", kTrialScalars);
    const ResultValue* matrices[6] = {&data("truth", p),           &data("identify_error", p), &data("identify_sigma", p),
                                      &data("calibrate_error", p), &data("calibrate_sigma", p), &data("crlb", p)};
    for (std::size_t r = 0; r < m; ++r) {
      const double at = index_v.numbers[r];
      if (!(at >= 0) || at >= static_cast<double>(trials.size())) {
        throw InputError(format("%s: /trials/index[%zu]: %g is not a trial of this run", file.c_str(), r, at));
      }
      const auto i = static_cast<std::size_t>(at);
      const Cell& cell = cells[i / st.subjects];
      if (!owner[i].empty()) {
        throw InputError(format("%s and %s: cell %s trial %zu twice", owner[i].c_str(), file.c_str(),
                                cell.name.c_str(), i % st.subjects));
      }
      owner[i] = file;
      Trial& t = trials[i];
      t.seed = static_cast<std::uint64_t>(seed.numbers[r]);
      t.at_bound = static_cast<int>(at_bound.numbers[r]);
      t.status = status.strings[r];
      t.message = message.strings[r];
      t.subject = subject.strings[r];
      Eigen::VectorXd* vectors[6] = {&t.truth,           &t.identify_error,  &t.identify_sigma,
                                     &t.calibrate_error, &t.calibrate_sigma, &t.crlb};
      for (int k = 0; k < 6; ++k) {
        vectors[k]->resize(np);
        for (Eigen::Index j = 0; j < np; ++j) (*vectors[k])[j] = matrices[k]->numbers[r * p + static_cast<std::size_t>(j)];
      }
      double* fields[kTrialScalars] = {&t.scale,          &t.stature_mm,   &t.miss_mm, &t.truth_miss_mm,
                                       &t.impact_speed_mps, &t.truth_impact_speed_mps, &t.path_rms_mm, &t.chi2,
                                       &t.residual_rms_mm, &t.seconds, &t.miss_sigma_mm, &t.speed_sigma_mps,
                                       &t.across_error_mm, &t.across_m2};
      for (std::size_t k = 0; k < kTrialScalars; ++k) *fields[k] = scalars.numbers[r * kTrialScalars + k];
    }
  }
  std::vector<std::string> missing;
  for (std::size_t i = 0; i < trials.size(); ++i) {
    if (owner[i].empty()) {
      missing.push_back(format("%s trial %zu", cells[i / st.subjects].name.c_str(), i % st.subjects));
    }
  }
  std::vector<std::string> absent_shards;
  for (long long k = 0; k < shards; ++k) {
    if (!shard_files.count(k)) absent_shards.push_back(format("%lld/%lld", k, shards));
  }
  if (!missing.empty()) {
    std::string shown;
    for (std::size_t k = 0; k < missing.size() && k < 10; ++k) shown += (k ? ", " : "") + missing[k];
    if (missing.size() > 10) shown += format(", ... (%zu more)", missing.size() - 10);
    std::string absent;
    for (const auto& a : absent_shards) absent += (absent.empty() ? "" : ", ") + a;
    throw InputError(format("%s: %zu of %zu trials missing from the shards given: %s%s", st.where.c_str(),
                            missing.size(), trials.size(), shown.c_str(),
                            absent.empty() ? "" : ("; shards not given: " + absent).c_str()));
  }
  return seconds;
}

}  // namespace

int studyCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("study", po::value<std::string>(), "study config (JSON)")(
      "output,o", po::value<std::string>(), "result file (HDF5); default: the study's output")(
      "force", "overwrite an existing result file")("subjects", po::value<long long>(),
                                                    "subjects per cell (overrides the config's)")(
      "seed", po::value<unsigned long long>(), "base seed (overrides the config's)")(
      "only-cell", po::value<std::vector<std::string>>(),
      "run only this cell (profile.protocol[.noise]; repeatable)")(
      "jobs,j", po::value<int>()->default_value(1),
      "trials at a time (threads, one plugin registry each)")(
      "json", "print one JSON object instead of the table")(
      "shard", po::value<std::string>(),
      "only shard I of N of the trials (I/N, or slurm: the job array's task); -o gets the shard file")(
      "merge", po::value<std::vector<std::string>>()->multitoken(),
      "the shard files of this study (--shard I/N) into the result, instead of running the trials");
  po::positional_options_description positional;
  positional.add("study", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, kUsage,
                     "A Monte-Carlo accuracy study: for each cell (sensor profile x touch protocol x optional noise level) it simulates N virtual subjects, runs the study's run config on each session and prints one row per cell (trials ok, failed and on a bound, the mean link error, the coverage of |error| <= 1.96σ, the RMS error per length and its ratio to the Cramér-Rao bound, the miss and the impact-speed error); every trial goes to the HDF5 file. Trial seeds depend only on the base seed, the cell and the trial, so any cell can be rerun alone (--only-cell).",
                     "kincal study configs/study_smoke.json -o results/smoke.h5 -j 2",
                     "0 done; 2 bad usage or input", desc);
    return kExitOk;
  }
  if (!vm.count("study")) throw UsageError{"STUDY is required"};
  const int jobs = vm["jobs"].as<int>();
  if (jobs < 1 || jobs > 256) throw UsageError{format("-j: expected 1..256, got %d", jobs)};
  const std::string study_path = vm["study"].as<std::string>();
  PluginRegistry registry;
  registry.scanDefault();
  Study st = parseStudy(study_path, registry);
  if (vm.count("subjects")) {
    const long long n = vm["subjects"].as<long long>();
    if (n < 1 || n > 100000)
      throw UsageError{format("--subjects: expected 1..100000, got %lld", n)};
    st.subjects = static_cast<std::size_t>(n);
  }
  if (vm.count("seed")) {
    const unsigned long long s = vm["seed"].as<unsigned long long>();
    if (s > 9200000000000000000ull)
      throw UsageError{format("--seed: expected 0..9200000000000000000, got %llu", s)};
    st.seed = s;
  }
  std::string output = vm.count("output") ? vm["output"].as<std::string>() : st.output;
  if (output.empty()) throw UsageError{"-o OUT.h5 is required (or the study's \"output\")"};
  const bool force = vm.count("force") > 0;
  if (fs::exists(output) && !force) {
    throw IoError(output + ": exists already; expected a new file (hint: --force to overwrite)");
  }
  const bool as_json = vm.count("json") > 0;
  const bool sharded = vm.count("shard") > 0, merging = vm.count("merge") > 0;
  if (sharded && merging) throw UsageError{"--shard and --merge exclude each other"};
  const Shard shard = sharded ? parseShard(vm["shard"].as<std::string>()) : Shard{};

  std::vector<Cell> cells = makeCells(st);
  if (vm.count("only-cell")) {
    std::vector<Cell> chosen;
    for (const auto& name : vm["only-cell"].as<std::vector<std::string>>()) {
      const auto it =
          std::find_if(cells.begin(), cells.end(), [&](const Cell& c) { return c.name == name; });
      if (it == cells.end()) {
        std::string known;
        for (const auto& c : cells) known += (known.empty() ? "" : ", ") + c.name;
        throw UsageError{"--only-cell: no cell \"" + name + "\"; known: " + known};
      }
      if (std::none_of(chosen.begin(), chosen.end(), [&](const Cell& c) { return c.name == name; }))
        chosen.push_back(*it);
    }
    cells = chosen;
  }

  // The model the subjects are simulated on: the run's.
  const RunConfig run_config = [&] {
    std::vector<std::string> ignored;
    json probe = st.run;
    probe["sensor"]["session"] = "(per trial)";
    return parseRunConfig(probe, {}, ignored);
  }();
  const ModelDescription model = registry.createModel(run_config.model.plugin)
                                     ->describe(run_config.model.options, "/model/options");
  std::vector<std::string> names;
  for (const auto& p : model.parameters) names.push_back(p.name);
  const std::size_t p = names.size();
  const bool calibrated = run_config.calibrate.has_value();

  // The trials, N at a time; each worker has its own registry and plugin objects.
  const std::size_t total = cells.size() * st.subjects;
  std::vector<Trial> trials(total);
  // The trials this run computes: all, or a shard's (trial k of the cell at position c of the
  // full cell list is trial c · subjects + k; shard I takes those equal to I modulo N).
  std::vector<std::size_t> todo;
  for (std::size_t i = 0; i < total && !merging; ++i) {
    const std::size_t global = cells[i / st.subjects].index * st.subjects + i % st.subjects;
    if (global % shard.count == shard.index) todo.push_back(i);
  }
  std::vector<std::size_t> cell_done(cells.size(), 0);
  std::vector<double> cell_seconds(cells.size(), 0.0);
  std::atomic<std::size_t> next{0};
  std::atomic<bool> abort{false};
  std::mutex mutex;
  std::exception_ptr fatal;
  const auto start = std::chrono::steady_clock::now();
  auto worker = [&]() {
    try {
      PluginRegistry own;
      own.scanDefault();
      if (st.run.contains("plugin_dirs")) {
        for (const auto& d : st.run["plugin_dirs"]) own.scan(d.get<std::string>(), true);
      }
      const auto simulator = own.createAs<SensorPlugin>(PluginKind::kSensor, kSimulator);
      while (!abort) {
        const std::size_t at = next++;
        if (at >= todo.size()) return;
        const std::size_t i = todo[at];
        const std::size_t c = i / st.subjects, k = i % st.subjects;
        trials[i] = runTrial(st, cells[c], k, model, *simulator, own);
        std::lock_guard<std::mutex> lock(mutex);
        const Trial& t = trials[i];
        cell_seconds[c] += t.seconds;
        if (!t.ok()) {
          std::cerr << format("kincal study: cell %s trial %zu (seed %llu): %s%s%s\n",
                              cells[c].name.c_str(), k, static_cast<unsigned long long>(t.seed),
                              t.status.c_str(), t.message.empty() ? "" : ": ",
                              t.message.substr(0, t.message.find('\n')).c_str());
        }
        if (++cell_done[c] == st.subjects) {
          std::size_t ok = 0;
          for (std::size_t j = c * st.subjects; j < (c + 1) * st.subjects; ++j)
            ok += trials[j].ok() ? 1 : 0;
          std::cerr << format("kincal study: cell %s: %zu trials, %zu ok (%.1f s)\n",
                              cells[c].name.c_str(), st.subjects, ok, cell_seconds[c]);
        }
      }
    } catch (const StudyConfigFault& e) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!fatal) fatal = std::make_exception_ptr(ConfigError(e.message));
      abort = true;
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!fatal) fatal = std::current_exception();
      abort = true;
    }
  };
  double merged_seconds = 0;
  if (merging) {
    merged_seconds = readStudyShards(vm["merge"].as<std::vector<std::string>>(), st, cells, p, trials);
  } else {
    std::vector<std::thread> threads;
    const std::size_t count = std::min<std::size_t>(static_cast<std::size_t>(jobs), todo.size());
    for (std::size_t t = 0; t < count; ++t) threads.emplace_back(worker);
    for (auto& t : threads) t.join();
  }
  if (fatal) std::rethrow_exception(fatal);
  const double seconds = merging ? merged_seconds
                                 : std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (sharded) {
    writeStudyShard(output, force, st, cells, shard, todo, trials, p, seconds);
    std::size_t ok = 0;
    for (const std::size_t i : todo) ok += trials[i].ok() ? 1 : 0;
    std::cout << format("study %s: shard %zu/%zu: %zu of %zu trials, %zu ok; wrote %s (%.1f s)\n",
                        study_path.c_str(), shard.index, shard.count, todo.size(), total, ok, output.c_str(), seconds);
    return kExitOk;
  }

  // Summaries, the HDF5 tree, the table and the JSON.
  ResultGroup root;
  root.attributes["kincal_version"] = ResultValue::text(KINCAL_VERSION);
  root.attributes["seed"] = ResultValue::integer(static_cast<long long>(st.seed));
  root.attributes["subjects"] = ResultValue::integer(static_cast<long long>(st.subjects));
  root.attributes["study"] = ResultValue::text(st.document.dump(2));
  root.attributes["run_config"] = ResultValue::text(st.run.dump(2));
  root.attributes["model"] = ResultValue::text(model.name);
  root.attributes["final_stage"] = ResultValue::text(calibrated ? "calibrate" : "identify");
  root.attributes["coverage_z"] = ResultValue::number(kCoverageZ);
  root.attributes["seconds"] = ResultValue::number(seconds);
  stampResultRoot(root);
  // The run config each trial starts from (its touches, stature and session set per trial), resolved.
  root.groups["provenance"] = configProvenance(st.run, study_path, output);
  root.datasets["length_names"] = ResultValue::stringList(names);
  std::vector<std::string> cell_names;
  for (const auto& c : cells) cell_names.push_back(c.name);
  root.datasets["cell_names"] = ResultValue::stringList(cell_names);

  json out_json = {{"study", study_path},   {"output", output},
                   {"seed", st.seed},       {"subjects", st.subjects},
                   {"model", model.name},   {"final_stage", calibrated ? "calibrate" : "identify"},
                   {"length_names", names}, {"seconds", seconds},
                   {"cells", json::array()}};
  std::size_t name_width = 4;
  for (const auto& c : cells) name_width = std::max(name_width, c.name.size());
  std::string table = format("%-*s %3s %4s %3s %6s %6s ", static_cast<int>(name_width), "cell",
                             "ok", "fail", "bnd", "link", "cover");
  for (const auto& n : names) table += format("%6s", initials(n).c_str());
  table += format(" %10s %7s %7s %6s\n", "RMS/CRLB", "miss", "max", "|dv|");
  std::string ball_table = format("%-*s %7s %7s %6s %7s %6s %5s\n", static_cast<int>(name_width), "at the ball",
                                  "sdmiss", "across", "bcov", "sdv", "vcov", "tfail");
  for (std::size_t c = 0; c < cells.size(); ++c) {
    std::vector<const Trial*> list;
    for (std::size_t k = 0; k < st.subjects; ++k) list.push_back(&trials[c * st.subjects + k]);
    const Summary s = summarize(list, p, calibrated);
    const auto n = static_cast<Eigen::Index>(st.subjects);
    const auto np = static_cast<Eigen::Index>(p);
    Eigen::MatrixXd truth(n, np), id_err(n, np), id_sig(n, np), cal_err(n, np), cal_sig(n, np),
        crlb(n, np), covered(n, np);
    Eigen::VectorXd scale(n), stature(n), miss(n), truth_miss(n), speed(n), truth_speed(n),
        speed_err(n), path_rms(n), secs(n), chi2(n), residual_rms(n), miss_sigma(n), speed_sigma(n),
        across(n), across_m2(n);
    std::vector<long long> seeds, converged, at_bound;
    std::vector<std::string> status, messages, subjects;
    for (Eigen::Index k = 0; k < n; ++k) {
      const Trial& t = *list[static_cast<std::size_t>(k)];
      truth.row(k) = t.truth.transpose();
      id_err.row(k) = t.identify_error.transpose();
      id_sig.row(k) = t.identify_sigma.transpose();
      cal_err.row(k) = t.calibrate_error.transpose();
      cal_sig.row(k) = t.calibrate_sigma.transpose();
      crlb.row(k) = t.crlb.transpose();
      const Eigen::VectorXd& e = finalError(t, calibrated);
      const Eigen::VectorXd& sg = finalSigma(t, calibrated);
      for (Eigen::Index j = 0; j < np; ++j) {
        covered(k, j) = std::isfinite(e[j]) && std::isfinite(sg[j])
                            ? (std::abs(e[j]) <= kCoverageZ * sg[j] ? 1.0 : 0.0)
                            : kNaN;
      }
      scale[k] = t.scale;
      stature[k] = t.stature_mm;
      miss[k] = t.miss_mm;
      truth_miss[k] = t.truth_miss_mm;
      speed[k] = t.impact_speed_mps;
      truth_speed[k] = t.truth_impact_speed_mps;
      speed_err[k] = t.impact_speed_mps - t.truth_impact_speed_mps;
      path_rms[k] = t.path_rms_mm;
      miss_sigma[k] = t.miss_sigma_mm;
      speed_sigma[k] = t.speed_sigma_mps;
      across[k] = t.across_error_mm;
      across_m2[k] = t.across_m2;
      secs[k] = t.seconds;
      chi2[k] = t.chi2;
      residual_rms[k] = t.residual_rms_mm;
      at_bound.push_back(t.at_bound);
      seeds.push_back(static_cast<long long>(t.seed));
      converged.push_back(t.ok() ? 1 : 0);
      status.push_back(t.status);
      messages.push_back(t.message);
      subjects.push_back(t.subject);
    }
    ResultGroup& g = root.groups["cells"].groups[cells[c].name];
    g.attributes["index"] = ResultValue::integer(static_cast<long long>(cells[c].index));
    g.attributes["profile"] = ResultValue::text(cells[c].profile->name);
    g.attributes["protocol"] = ResultValue::text(cells[c].protocol->name);
    g.attributes["noise_level"] = ResultValue::text(cells[c].noise ? cells[c].noise->name : "");
    g.attributes["trials"] = ResultValue::integer(static_cast<long long>(s.trials));
    g.attributes["ok"] = ResultValue::integer(static_cast<long long>(s.ok));
    g.attributes["failed"] = ResultValue::integer(static_cast<long long>(s.failed));
    g.attributes["not_converged"] = ResultValue::integer(static_cast<long long>(s.not_converged));
    g.attributes["trajectory_failed"] = ResultValue::integer(static_cast<long long>(s.trajectory_failed));
    g.attributes["at_bound"] = ResultValue::integer(static_cast<long long>(s.at_bound));
    g.attributes["mean_link_error_mm"] = ResultValue::number(s.mean_link_error_mm);
    g.attributes["median_link_error_mm"] = ResultValue::number(s.median_link_error_mm);
    g.attributes["rms_error_mm"] = ResultValue::vector(s.rms_error_mm, "");
    g.attributes["crlb_rms_mm"] = ResultValue::vector(s.crlb_rms_mm, "");
    g.attributes["rms_over_crlb"] = ResultValue::vector(s.rms_over_crlb, "");
    g.attributes["identify_rms_error_mm"] = ResultValue::vector(s.identify_rms_error_mm, "");
    g.attributes["coverage"] = ResultValue::number(s.coverage);
    g.attributes["identify_coverage"] = ResultValue::number(s.identify_coverage);
    g.attributes["mean_miss_mm"] = ResultValue::number(s.mean_miss_mm);
    g.attributes["max_miss_mm"] = ResultValue::number(s.max_miss_mm);
    g.attributes["mean_abs_speed_error_mps"] = ResultValue::number(s.mean_abs_speed_error_mps);
    g.datasets["seed"] = ResultValue::integers(seeds, "1");
    g.datasets["scale"] = ResultValue::vector(scale, "1");
    g.datasets["stature_mm"] = ResultValue::vector(stature, "mm");
    g.datasets["truth_lengths"] = ResultValue::matrix(truth, "mm");
    g.datasets["identify_error"] = ResultValue::matrix(id_err, "mm");
    g.datasets["identify_sigma"] = ResultValue::matrix(id_sig, "mm");
    g.datasets["calibrate_error"] = ResultValue::matrix(cal_err, "mm");
    g.datasets["calibrate_sigma"] = ResultValue::matrix(cal_sig, "mm");
    g.datasets["crlb_sigma"] = ResultValue::matrix(crlb, "mm");
    g.datasets["covered"] = ResultValue::matrix(covered, "1");
    g.datasets["miss_mm"] = ResultValue::vector(miss, "mm");
    g.datasets["truth_miss_mm"] = ResultValue::vector(truth_miss, "mm");
    g.datasets["impact_speed"] = ResultValue::vector(speed, "m/s");
    g.datasets["truth_impact_speed"] = ResultValue::vector(truth_speed, "m/s");
    g.datasets["speed_error"] = ResultValue::vector(speed_err, "m/s");
    g.datasets["path_rms_error_mm"] = ResultValue::vector(path_rms, "mm");
    g.datasets["miss_sigma_mm"] = ResultValue::vector(miss_sigma, "mm");
    g.datasets["impact_speed_sigma"] = ResultValue::vector(speed_sigma, "m/s");
    g.datasets["across_error_mm"] = ResultValue::vector(across, "mm");
    g.datasets["across_mahalanobis2"] = ResultValue::vector(across_m2, "1");
    g.attributes["mean_miss_sigma_mm"] = ResultValue::number(s.mean_miss_sigma_mm);
    g.attributes["mean_across_error_mm"] = ResultValue::number(s.mean_across_error_mm);
    g.attributes["ball_coverage"] = ResultValue::number(s.ball_coverage);
    g.attributes["speed_coverage"] = ResultValue::number(s.speed_coverage);
    g.attributes["mean_speed_sigma_mps"] = ResultValue::number(s.mean_speed_sigma_mps);
    g.datasets["converged"] = ResultValue::integers(converged, "1");
    g.datasets["at_bound"] = ResultValue::integers(at_bound, "1");
    g.datasets["chi2"] = ResultValue::vector(chi2, "1");
    g.datasets["residual_rms_mm"] = ResultValue::vector(residual_rms, "mm");
    g.datasets["status"] = ResultValue::stringList(status);
    g.datasets["messages"] = ResultValue::stringList(messages);
    g.datasets["subject"] = ResultValue::stringList(subjects);
    g.datasets["seconds"] = ResultValue::vector(secs, "s");

    double ratio_min = kNaN, ratio_max = kNaN;
    for (Eigen::Index k = 0; k < s.rms_over_crlb.size(); ++k) {
      const double r = s.rms_over_crlb[k];
      if (!std::isfinite(r)) continue;
      ratio_min = std::isfinite(ratio_min) ? std::min(ratio_min, r) : r;
      ratio_max = std::isfinite(ratio_max) ? std::max(ratio_max, r) : r;
    }
    table +=
        format("%-*s %3zu %4zu %3zu %6s %6s ", static_cast<int>(name_width), cells[c].name.c_str(),
               s.ok, s.trials - s.ok, s.at_bound, fixed(s.mean_link_error_mm, "%.2f").c_str(),
               fixed(100.0 * s.coverage, "%.0f%%").c_str());
    for (Eigen::Index k = 0; k < s.rms_error_mm.size(); ++k)
      table += format("%6s", fixed(s.rms_error_mm[k], "%.1f").c_str());
    const std::string ratio =
        std::isfinite(ratio_min) ? format("%.2f-%.2f", ratio_min, ratio_max) : std::string("-");
    table += format(" %10s %7s %7s %6s\n", ratio.c_str(), fixed(s.mean_miss_mm, "%.2f").c_str(),
                    fixed(s.max_miss_mm, "%.2f").c_str(), fixed(s.mean_abs_speed_error_mps, "%.3f").c_str());
    ball_table += format("%-*s %7s %7s %6s %7s %6s %5zu\n", static_cast<int>(name_width), cells[c].name.c_str(),
                         fixed(s.mean_miss_sigma_mm, "%.2f").c_str(), fixed(s.mean_across_error_mm, "%.2f").c_str(),
                         fixed(100.0 * s.ball_coverage, "%.0f%%").c_str(),
                         fixed(s.mean_speed_sigma_mps, "%.3f").c_str(),
                         fixed(100.0 * s.speed_coverage, "%.0f%%").c_str(), s.trajectory_failed);
    json failures = json::array();
    for (std::size_t k = 0; k < list.size(); ++k) {
      if (!list[k]->ok()) {
        failures.push_back({{"trial", k},
                            {"seed", list[k]->seed},
                            {"status", list[k]->status},
                            {"message", list[k]->message}});
      }
    }
    out_json["cells"].push_back(
        {{"name", cells[c].name},
         {"index", cells[c].index},
         {"profile", cells[c].profile->name},
         {"protocol", cells[c].protocol->name},
         {"noise_level", cells[c].noise ? cells[c].noise->name : ""},
         {"trials", s.trials},
         {"ok", s.ok},
         {"failed", s.failed},
         {"not_converged", s.not_converged},
         {"trajectory_failed", s.trajectory_failed},
         {"at_bound", s.at_bound},
         {"mean_link_error_mm", numberOrNull(s.mean_link_error_mm)},
         {"median_link_error_mm", numberOrNull(s.median_link_error_mm)},
         {"rms_error_mm", perName(s.rms_error_mm, names)},
         {"crlb_rms_mm", perName(s.crlb_rms_mm, names)},
         {"rms_over_crlb", perName(s.rms_over_crlb, names)},
         {"identify_rms_error_mm", perName(s.identify_rms_error_mm, names)},
         {"coverage", numberOrNull(s.coverage)},
         {"identify_coverage", numberOrNull(s.identify_coverage)},
         {"mean_miss_mm", numberOrNull(s.mean_miss_mm)},
         {"max_miss_mm", numberOrNull(s.max_miss_mm)},
         {"mean_abs_speed_error_mps", numberOrNull(s.mean_abs_speed_error_mps)},
         {"mean_miss_sigma_mm", numberOrNull(s.mean_miss_sigma_mm)},
         {"mean_across_error_mm", numberOrNull(s.mean_across_error_mm)},
         {"ball_coverage", numberOrNull(s.ball_coverage)},
         {"speed_coverage", numberOrNull(s.speed_coverage)},
         {"mean_speed_sigma_mps", numberOrNull(s.mean_speed_sigma_mps)},
         {"failures", failures}});
  }
  const fs::path parent = fs::path(output).parent_path();
  if (!parent.empty()) fs::create_directories(parent);
  writeResultFile(output, root, force);
  if (as_json) {
    std::cout << out_json.dump(2) << "\n";
  } else {
    std::cout << format(
        "study %s: %zu cells x %zu subjects, seed %llu, model %s, errors after %s\n",
        study_path.c_str(), cells.size(), st.subjects, static_cast<unsigned long long>(st.seed),
        model.name.c_str(), calibrated ? "calibrate" : "identify");
    std::cout << table << ball_table;
    std::string legend;
    for (const auto& n : names) legend += (legend.empty() ? "" : ", ") + initials(n) + " " + n;
    std::cout << "ok: converged; fail: threw or did not converge; bnd: ok, a value on its bound; "
                 "link: mean |error| (mm)\n"
                 "cover: |error| <= 1.96 sigma; RMS/CRLB: lowest-highest over the lengths; miss: "
                 "at the ball, mean, max (mm)\n"
                 "|dv|: mean |impact speed error| (m/s)\n"
                 "at the ball: sdmiss, sdv: mean predicted 1 sigma of the miss (mm) and of the impact speed (m/s);\n"
                 "across: mean error of the club head at impact across the path (mm); bcov: the predicted covariance\n"
                 "covers it (chi2, 2 dof, 95 %); vcov: |speed error| <= 1.96 predicted sigma; tfail: ok trials whose\n"
                 "trajectory the run fails (clipped and not repaired, cut off before impact): not in the ball's figures\n"
                 "RMS per length (mm): "
              << legend << "\n";
    std::cout << format("wrote %s (%.1f s)\n", output.c_str(), seconds);
  }
  return kExitOk;
}

}  // namespace kincal::cli
