#include "kincal/model.hpp"

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

namespace {
constexpr double kPi = 3.141592653589793238462643383279502884;

std::string joinProblems(const std::string& where, const std::vector<std::string>& problems) {
  std::string out = where + ": invalid model description";
  if (problems.size() == 1) return out + ": " + problems.front();
  out += " (" + std::to_string(problems.size()) + " problems):";
  for (const auto& p : problems) out += "\n  " + p;
  return out;
}
}  // namespace

double LinearLength::evaluate(const double* parameters) const {
  double value = constant_mm;
  for (const auto& [index, coefficient] : terms) value += coefficient * parameters[index];
  return value;
}

Eigen::VectorXd ModelDescription::defaults() const {
  Eigen::VectorXd values(static_cast<Eigen::Index>(parameters.size()));
  for (std::size_t i = 0; i < parameters.size(); ++i) values[static_cast<Eigen::Index>(i)] = parameters[i].default_mm;
  return values;
}

int ModelDescription::parameterIndex(const std::string& name_or_alias) const {
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    if (parameters[i].name == name_or_alias) return static_cast<int>(i);
  }
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    for (const auto& alias : parameters[i].aliases) {
      if (alias == name_or_alias) return static_cast<int>(i);
    }
  }
  return -1;
}

LinearLength ModelDescription::length(const std::string& parameter) const { return length({{parameter, 1.0}}); }

LinearLength ModelDescription::length(std::initializer_list<std::pair<std::string, double>> terms,
                                      double constant_mm) const {
  LinearLength out;
  out.constant_mm = constant_mm;
  for (const auto& [parameter, coefficient] : terms) {
    const int index = parameterIndex(parameter);
    if (index < 0) {
      throw ConfigError("model \"" + name + "\": a length names the unknown parameter \"" + parameter +
                        "\"; known: " + parameterList());
    }
    out.terms.emplace_back(index, coefficient);
  }
  return out;
}

std::string ModelDescription::parameterList() const {
  std::string out;
  for (const auto& p : parameters) {
    if (!out.empty()) out += ", ";
    out += p.name;
    if (!p.aliases.empty()) {
      out += " (";
      for (std::size_t i = 0; i < p.aliases.size(); ++i) out += (i ? ", " : "") + p.aliases[i];
      out += ")";
    }
  }
  return out;
}

void ModelDescription::validate(const std::string& where) const {
  const std::vector<std::string> found = problems();
  if (!found.empty()) throw InputError(joinProblems(where, found));
}

std::vector<std::string> ModelDescription::problems() const {
  std::vector<std::string> problems;
  if (name.empty()) problems.push_back("/name: must not be empty");
  if (joints.empty()) problems.push_back("/joints: missing or empty (expected an array of DH rows)");
  // Names seen so far (a few dozen at most: a linear search allocates nothing, unlike a set).
  std::vector<const std::string*> seen;
  seen.reserve(parameters.size() * 2);
  auto firstTime = [&seen](const std::string& candidate) {
    for (const std::string* other : seen) {
      if (*other == candidate) return false;
    }
    seen.push_back(&candidate);
    return true;
  };
  for (std::size_t i = 0; i < parameters.size(); ++i) {
    const BodyParameter& p = parameters[i];
    // The JSON pointer is formatted only when there is a problem to report (this runs per Chain).
    auto at = [&] { return format("/parameters/%zu", i); };
    if (p.name.empty()) problems.push_back(at() + "/name: must not be empty");
    if (!firstTime(p.name)) problems.push_back(at() + "/name: duplicate name \"" + p.name + "\"");
    for (const auto& alias : p.aliases) {
      if (!firstTime(alias)) problems.push_back(at() + "/aliases: duplicate name \"" + alias + "\"");
    }
    if (!(std::isfinite(p.lower_mm) && std::isfinite(p.upper_mm) && std::isfinite(p.default_mm)) ||
        !(p.lower_mm <= p.default_mm && p.default_mm <= p.upper_mm)) {
      problems.push_back(format("%s: expected min <= default <= max, got %g, %g, %g", at().c_str(), p.lower_mm,
                                p.default_mm, p.upper_mm));
    }
  }
  const int n_params = static_cast<int>(parameters.size());
  for (std::size_t k = 0; k <= joints.size(); ++k) {
    if (k == joints.size() && !tool) break;
    const DhJoint& j = k < joints.size() ? joints[k] : *tool;
    auto at = [&] { return k < joints.size() ? format("/joints/%zu", k) : std::string("/tool"); };
    for (const auto* length : {&j.d, &j.a}) {
      for (const auto& [index, coefficient] : length->terms) {
        if (index < 0 || index >= n_params) {
          problems.push_back(format("%s/%s: parameter index %d out of range 0..%d", at().c_str(),
                                    length == &j.d ? "d" : "a", index, n_params - 1));
        }
        if (!std::isfinite(coefficient)) problems.push_back(at() + ": coefficient is not finite");
      }
      if (!std::isfinite(length->constant_mm)) problems.push_back(at() + ": constant length is not finite");
    }
    if (!std::isfinite(j.alpha) || !std::isfinite(j.home)) problems.push_back(at() + ": alpha and home must be finite");
    if (!(j.q_min <= j.q_max)) {
      problems.push_back(format("%s: expected min <= max, got %g > %g", at().c_str(), j.q_min, j.q_max));
    }
  }
  for (std::size_t g = 0; g < gyros.size(); ++g) {
    const GyroMount& m = gyros[g];
    auto at = [&] { return format("/gyros/%zu", g); };
    if (m.link < 1 || m.link > dof()) {
      problems.push_back(format("%s/link: expected 1..%d, got %d", at().c_str(), dof(), m.link));
    }
    if (!(std::abs(m.axis.norm() - 1.0) < 1e-9)) {
      problems.push_back(format("%s/axis: expected a unit vector, got norm %g", at().c_str(), m.axis.norm()));
    }
  }
  if (!start_posture.empty() && static_cast<int>(start_posture.size()) != dof()) {
    problems.push_back(format("/start_posture: expected %d values, got %zu", dof(), start_posture.size()));
  }
  const std::pair<const char*, const std::vector<double>*> simulated[] = {
      {"backswing_rad", &simulation.backswing_rad},
      {"address_rad", &simulation.address_rad},
      {"follow_through_rad", &simulation.follow_through_rad}};
  for (const auto& [key, values] : simulated) {
    if (!values->empty() && static_cast<int>(values->size()) != dof()) {
      problems.push_back(format("/simulation/%s: expected %d values (one per joint, rad), got %zu", key, dof(),
                                values->size()));
    }
    for (std::size_t k = 0; k < values->size(); ++k) {
      if (!std::isfinite((*values)[k])) problems.push_back(format("/simulation/%s/%zu: not finite", key, k));
    }
  }
  return problems;
}

Eigen::Vector3d jointAxisInLink(const ModelDescription& model, int joint) {
  const double alpha = model.joints.at(static_cast<std::size_t>(joint - 1)).alpha;
  double s = std::sin(alpha), c = std::cos(alpha);
  if (std::abs(s) < 1e-15) s = 0.0;
  if (std::abs(c) < 1e-15) c = 0.0;
  return Eigen::Vector3d(0.0, s, c);
}

// ---------------------------------------------------------------------------------------------
// JSON
// ---------------------------------------------------------------------------------------------

namespace {

using nlohmann::json;

/// Parses an angle: a number (rad) or a string "pi", "-pi/2", "3*pi/4", "90deg".
bool parseAngle(const json& j, double& out) {
  if (j.is_number()) {
    out = j.get<double>();
    return std::isfinite(out);
  }
  if (!j.is_string()) return false;
  std::string s = j.get<std::string>();
  std::string t;
  for (char ch : s) {
    if (ch != ' ') t += ch;
  }
  if (t.empty()) return false;
  try {
    if (t.size() > 3 && t.substr(t.size() - 3) == "deg") {
      std::size_t used = 0;
      const double deg = std::stod(t.substr(0, t.size() - 3), &used);
      if (used != t.size() - 3) return false;
      out = deg * kPi / 180.0;
      return true;
    }
    double sign = 1.0;
    std::size_t pos = 0;
    if (t[0] == '-' || t[0] == '+') {
      sign = t[0] == '-' ? -1.0 : 1.0;
      pos = 1;
    }
    double factor = 1.0;
    const std::size_t pi_at = t.find("pi", pos);
    if (pi_at == std::string::npos) {
      std::size_t used = 0;
      out = std::stod(t, &used);
      return used == t.size() && std::isfinite(out);
    }
    if (pi_at > pos) {
      if (t[pi_at - 1] != '*') return false;
      std::size_t used = 0;
      const std::string num = t.substr(pos, pi_at - 1 - pos);
      factor = std::stod(num, &used);
      if (used != num.size()) return false;
    }
    double divisor = 1.0;
    const std::size_t rest = pi_at + 2;
    if (rest < t.size()) {
      if (t[rest] != '/') return false;
      std::size_t used = 0;
      const std::string num = t.substr(rest + 1);
      divisor = std::stod(num, &used);
      if (used != num.size() || divisor == 0.0) return false;
    }
    out = sign * factor * kPi / divisor;
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

class Reader {
 public:
  explicit Reader(std::string where) : where_(std::move(where)) {}
  std::vector<std::string> problems;

  void unknownKeys(const json& obj, const std::string& at, std::initializer_list<const char*> allowed) {
    for (const auto& item : obj.items()) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || item.key() == a;
      if (!ok) {
        std::string list;
        for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
        problems.push_back(at + "/" + item.key() + ": unknown key; allowed: " + list);
      }
    }
  }
  std::string string(const json& obj, const std::string& at, const char* key, bool required) {
    if (!obj.contains(key)) {
      if (required) problems.push_back(at + "/" + key + ": missing (expected a string)");
      return {};
    }
    if (!obj[key].is_string()) {
      problems.push_back(at + "/" + key + ": expected a string, got " + obj[key].dump());
      return {};
    }
    return obj[key].get<std::string>();
  }
  double number(const json& obj, const std::string& at, const char* key, bool required, double fallback) {
    if (!obj.contains(key)) {
      if (required) problems.push_back(at + "/" + key + ": missing (expected a number)");
      return fallback;
    }
    if (!obj[key].is_number() || !std::isfinite(obj[key].get<double>())) {
      problems.push_back(at + "/" + key + ": expected a number, got " + obj[key].dump());
      return fallback;
    }
    return obj[key].get<double>();
  }
  double angle(const json& obj, const std::string& at, const char* key, bool required, double fallback) {
    if (!obj.contains(key)) {
      if (required) problems.push_back(at + "/" + key + ": missing (expected an angle in rad, or \"pi/2\", \"90deg\")");
      return fallback;
    }
    double value = 0;
    if (!parseAngle(obj[key], value)) {
      problems.push_back(at + "/" + key + ": expected an angle in rad, or a string like \"pi/2\" or \"90deg\", got " +
                         obj[key].dump());
      return fallback;
    }
    return value;
  }
  LinearLength length(const json& obj, const std::string& at, const char* key, const ModelDescription& model) {
    LinearLength out;
    if (!obj.contains(key)) return out;
    const json& v = obj[key];
    const std::string here = at + "/" + key;
    auto term = [&](const std::string& name, double coefficient, const std::string& where) {
      const int index = model.parameterIndex(name);
      if (index < 0) {
        problems.push_back(where + ": unknown parameter \"" + name + "\"; known: " + model.parameterList());
        return;
      }
      out.terms.emplace_back(index, coefficient);
    };
    if (v.is_number()) {
      out.constant_mm = v.get<double>();
    } else if (v.is_string()) {
      term(v.get<std::string>(), 1.0, here);
    } else if (v.is_object()) {
      for (const auto& item : v.items()) {
        if (!item.value().is_number()) {
          problems.push_back(here + "/" + item.key() + ": expected a number (coefficient or constant in mm), got " +
                             item.value().dump());
          continue;
        }
        if (item.key() == "constant") {
          out.constant_mm = item.value().get<double>();
        } else {
          term(item.key(), item.value().get<double>(), here + "/" + item.key());
        }
      }
    } else {
      problems.push_back(here +
                         ": expected a length: a number (mm), a parameter name, or {\"name\": coefficient, "
                         "\"constant\": mm}, got " + v.dump());
    }
    return out;
  }

 private:
  std::string where_;
};

}  // namespace

ModelDescription modelDescriptionFromJson(const json& j, const std::string& where) {
  ModelDescription model;
  Reader r(where);
  if (!j.is_object()) throw ConfigError(where + ": expected a model description object, got " + j.dump());
  r.unknownKeys(j, "", {"name", "version", "summary", "parameters", "joints", "tool", "gyros", "start_posture", "simulation"});
  model.name = r.string(j, "", "name", true);
  model.version = j.contains("version") ? r.string(j, "", "version", false) : "1.0.0";
  model.summary = r.string(j, "", "summary", false);
  if (j.contains("parameters")) {
    if (!j["parameters"].is_array()) {
      r.problems.push_back("/parameters: expected an array");
    } else {
      for (std::size_t i = 0; i < j["parameters"].size(); ++i) {
        const json& p = j["parameters"][i];
        const std::string at = format("/parameters/%zu", i);
        if (!p.is_object()) {
          r.problems.push_back(at + ": expected an object");
          continue;
        }
        r.unknownKeys(p, at, {"name", "aliases", "default", "min", "max", "summary", "sigma"});
        if (p.contains("sigma")) r.number(p, at, "sigma", false, 0.0);  // informative: the default's 1σ (an export)
        BodyParameter bp;
        bp.name = r.string(p, at, "name", true);
        if (p.contains("aliases")) {
          if (!p["aliases"].is_array()) {
            r.problems.push_back(at + "/aliases: expected an array of strings");
          } else {
            for (const auto& a : p["aliases"]) {
              if (a.is_string()) bp.aliases.push_back(a.get<std::string>());
              else r.problems.push_back(at + "/aliases: expected strings, got " + a.dump());
            }
          }
        }
        bp.default_mm = r.number(p, at, "default", true, 0.0);
        bp.lower_mm = r.number(p, at, "min", false, 0.0);
        bp.upper_mm = r.number(p, at, "max", false, std::max(bp.default_mm, 0.0) * 2.0 + 1000.0);
        bp.summary = r.string(p, at, "summary", false);
        model.parameters.push_back(std::move(bp));
      }
    }
  }
  if (j.contains("joints") && !j["joints"].is_array()) {
    r.problems.push_back("/joints: expected an array of DH rows, got " + j["joints"].dump());
  } else if (j.contains("joints")) {
    for (std::size_t k = 0; k < j["joints"].size(); ++k) {
      const json& row = j["joints"][k];
      const std::string at = format("/joints/%zu", k);
      if (!row.is_object()) {
        r.problems.push_back(at + ": expected an object");
        continue;
      }
      r.unknownKeys(row, at, {"name", "d", "a", "alpha", "home", "min", "max"});
      DhJoint joint;
      joint.name = row.contains("name") ? r.string(row, at, "name", false) : format("joint%zu", k + 1);
      joint.d = r.length(row, at, "d", model);
      joint.a = r.length(row, at, "a", model);
      joint.alpha = r.angle(row, at, "alpha", true, 0.0);
      joint.home = r.angle(row, at, "home", false, 0.0);
      joint.q_min = r.angle(row, at, "min", false, -kPi);
      joint.q_max = r.angle(row, at, "max", false, kPi);
      model.joints.push_back(std::move(joint));
    }
  }
  if (j.contains("tool")) {
    const json& row = j["tool"];
    if (!row.is_object()) {
      r.problems.push_back("/tool: expected an object {d, a, alpha, theta}");
    } else {
      r.unknownKeys(row, "/tool", {"name", "d", "a", "alpha", "theta"});
      DhJoint tool;
      tool.name = row.contains("name") ? r.string(row, "/tool", "name", false) : "tool";
      tool.d = r.length(row, "/tool", "d", model);
      tool.a = r.length(row, "/tool", "a", model);
      tool.alpha = r.angle(row, "/tool", "alpha", false, 0.0);
      tool.home = r.angle(row, "/tool", "theta", false, 0.0);
      model.tool = tool;
    }
  }
  if (j.contains("gyros")) {
    if (!j["gyros"].is_array()) {
      r.problems.push_back("/gyros: expected an array");
    } else {
      for (std::size_t g = 0; g < j["gyros"].size(); ++g) {
        const json& m = j["gyros"][g];
        const std::string at = format("/gyros/%zu", g);
        if (!m.is_object()) {
          r.problems.push_back(at + ": expected an object");
          continue;
        }
        r.unknownKeys(m, at, {"name", "link", "axis"});
        GyroMount mount;
        mount.name = m.contains("name") ? r.string(m, at, "name", false) : format("g%zu", g + 1);
        if (!m.contains("link") || !m["link"].is_number_integer()) {
          r.problems.push_back(at + "/link: expected an integer link index (1-based)");
        } else {
          mount.link = m["link"].get<int>();
        }
        if (!m.contains("axis") || !m["axis"].is_array() || m["axis"].size() != 3 ||
            !(m["axis"][0].is_number() && m["axis"][1].is_number() && m["axis"][2].is_number())) {
          r.problems.push_back(at + "/axis: expected [x, y, z] in the link's frame");
        } else {
          mount.axis = Eigen::Vector3d(m["axis"][0].get<double>(), m["axis"][1].get<double>(), m["axis"][2].get<double>());
          if (mount.axis.norm() > 0) mount.axis.normalize();
        }
        model.gyros.push_back(mount);
      }
    }
  } else {
    // Default: one gyro per joint, on the link the joint moves, measuring about the joint's axis.
    for (int k = 1; k <= model.dof(); ++k) model.gyros.push_back({format("g%d", k), k, jointAxisInLink(model, k)});
  }
  if (j.contains("start_posture")) {
    if (!j["start_posture"].is_array()) {
      r.problems.push_back("/start_posture: expected an array of angles");
    } else {
      for (std::size_t k = 0; k < j["start_posture"].size(); ++k) {
        double v = 0;
        if (!parseAngle(j["start_posture"][k], v)) r.problems.push_back(format("/start_posture/%zu: expected an angle", k));
        model.start_posture.push_back(v);
      }
    }
  }
  if (j.contains("simulation")) {
    // Defaults for simulating a subject on this model: lists of angles, one per joint.
    const json& sim = j["simulation"];
    if (!sim.is_object()) {
      r.problems.push_back("/simulation: expected an object {backswing_rad, address_rad, follow_through_rad}");
    } else {
      r.unknownKeys(sim, "/simulation", {"backswing_rad", "address_rad", "follow_through_rad"});
      const std::pair<const char*, std::vector<double>*> lists[] = {
          {"backswing_rad", &model.simulation.backswing_rad},
          {"address_rad", &model.simulation.address_rad},
          {"follow_through_rad", &model.simulation.follow_through_rad}};
      for (const auto& [key, out] : lists) {
        if (!sim.contains(key)) continue;
        const std::string at = std::string("/simulation/") + key;
        if (!sim[key].is_array()) {
          r.problems.push_back(at + ": expected an array of angles, one per joint");
          continue;
        }
        for (std::size_t k = 0; k < sim[key].size(); ++k) {
          double v = 0;
          if (!parseAngle(sim[key][k], v)) r.problems.push_back(format("%s/%zu: expected an angle", at.c_str(), k));
          out->push_back(v);
        }
      }
    }
  }
  // Consistency problems too, in one list. Fields that failed to parse hold valid fallbacks, so
  // they add no spurious follow-ups.
  for (auto& p : model.problems()) r.problems.push_back(std::move(p));
  if (!r.problems.empty()) throw ConfigError(joinProblems(where, r.problems));
  return model;
}

nlohmann::json modelDescriptionToJson(const ModelDescription& model) {
  json j;
  j["name"] = model.name;
  j["version"] = model.version;
  j["summary"] = model.summary;
  j["parameters"] = json::array();
  for (const auto& p : model.parameters) {
    j["parameters"].push_back({{"name", p.name}, {"aliases", p.aliases}, {"default", p.default_mm},
                               {"min", p.lower_mm}, {"max", p.upper_mm}, {"summary", p.summary}});
  }
  auto length = [&](const LinearLength& l) -> json {
    if (l.terms.empty()) return l.constant_mm;
    json o = json::object();
    for (const auto& [index, coefficient] : l.terms) o[model.parameters[static_cast<std::size_t>(index)].name] = coefficient;
    if (l.constant_mm != 0.0) o["constant"] = l.constant_mm;
    return o;
  };
  j["joints"] = json::array();
  for (const auto& row : model.joints) {
    j["joints"].push_back({{"name", row.name}, {"d", length(row.d)}, {"a", length(row.a)}, {"alpha", row.alpha},
                           {"home", row.home}, {"min", row.q_min}, {"max", row.q_max}});
  }
  if (model.tool) {
    j["tool"] = {{"name", model.tool->name}, {"d", length(model.tool->d)}, {"a", length(model.tool->a)},
                 {"alpha", model.tool->alpha}, {"theta", model.tool->home}};
  }
  j["gyros"] = json::array();
  for (const auto& g : model.gyros) {
    j["gyros"].push_back({{"name", g.name}, {"link", g.link}, {"axis", {g.axis.x(), g.axis.y(), g.axis.z()}}});
  }
  if (!model.start_posture.empty()) j["start_posture"] = model.start_posture;
  if (!model.simulation.empty()) {
    json sim = json::object();
    if (!model.simulation.backswing_rad.empty()) sim["backswing_rad"] = model.simulation.backswing_rad;
    if (!model.simulation.address_rad.empty()) sim["address_rad"] = model.simulation.address_rad;
    if (!model.simulation.follow_through_rad.empty()) sim["follow_through_rad"] = model.simulation.follow_through_rad;
    j["simulation"] = sim;
  }
  return j;
}

}  // namespace kincal
