#include "commands.hpp"

#include <boost/program_options.hpp>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>

#include "kincal/chain.hpp"
#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/registry.hpp"

namespace po = boost::program_options;
using nlohmann::json;

namespace kincal::cli {

namespace {

/// Parses the whole of `text` as a finite double; nullopt otherwise.
bool parseNumber(const std::string& text, double& out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  out = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size() && errno != ERANGE && std::isfinite(out);
}

constexpr double kPiValue = 3.14159265358979323846;

/// A joint value as the DH tables write angles: a number (rad), "90deg", "pi", "-pi/2", "3*pi/4".
bool parseAngleText(const std::string& text, double& out) {
  if (parseNumber(text, out)) return true;
  if (text.size() > 3 && text.compare(text.size() - 3, 3, "deg") == 0) {
    double deg = 0;
    if (!parseNumber(text.substr(0, text.size() - 3), deg)) return false;
    out = deg * kPiValue / 180.0;
    return true;
  }
  std::string t = text;
  double sign = 1.0;
  if (!t.empty() && (t[0] == '-' || t[0] == '+')) {
    sign = t[0] == '-' ? -1.0 : 1.0;
    t = t.substr(1);
  }
  const std::size_t pi = t.find("pi");
  if (pi == std::string::npos) return false;
  double factor = 1.0, divisor = 1.0;
  if (pi > 0 && (t[pi - 1] != '*' || !parseNumber(t.substr(0, pi - 1), factor))) return false;
  const std::string rest = t.substr(pi + 2);
  if (!rest.empty() && (rest[0] != '/' || !parseNumber(rest.substr(1), divisor) || divisor == 0.0)) return false;
  out = sign * factor * kPiValue / divisor;
  return true;
}

void loadPlugins(PluginRegistry& registry, const std::vector<std::string>& dirs) {
  registry.scanDefault();
  for (const auto& d : dirs) registry.scan(d, true);
}

}  // namespace

po::variables_map parseArgs(const Args& args, const po::options_description& desc,
                            const po::positional_options_description& positional, bool& help) {
  po::options_description all = desc;
  all.add_options()("help,h", "show this help");
  po::variables_map vm;
  po::store(po::command_line_parser(args).options(all).positional(positional).run(), vm);
  po::notify(vm);
  help = vm.count("help") > 0;
  return vm;
}

int pluginsCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("json", "print one JSON object")("plugin-dir", po::value<std::vector<std::string>>(),
                                                      "also scan this folder (repeatable)");
  bool help = false;
  const auto vm = parseArgs(args, desc, {}, help);
  if (help) {
    printCommandHelp(std::cout, "kincal plugins [--json] [--plugin-dir DIR]...",
                     "Lists every model, solver and sensor plugin kincal finds, with its version and a one-line summary. It searches the build's plugin folder (installed: <prefix>/lib/kincal/plugins), then each folder of KINCAL_PLUGIN_PATH (colon-separated), then every --plugin-dir. --json prints one object: the plugin API version, the search path and, per plugin, its kind, name, version, summary, file and build id.",
                     "kincal plugins --json --plugin-dir build-elbow",
                     "0 listed; 2 bad usage, or a plugin file that cannot be loaded (named)", desc);
    return 0;
  }
  PluginRegistry registry;
  loadPlugins(registry, vm.count("plugin-dir") ? vm["plugin-dir"].as<std::vector<std::string>>()
                                               : std::vector<std::string>{});
  if (vm.count("json")) {
    json out = {{"api_version", kPluginApiVersion}, {"search_path", json::array()}, {"plugins", json::array()}};
    for (const auto& p : PluginRegistry::defaultSearchPath()) out["search_path"].push_back(p.string());
    for (const PluginKind kind : {PluginKind::kModel, PluginKind::kSolver, PluginKind::kSensor}) {
      for (const auto& name : registry.names(kind)) {
        const PluginRecord& r = registry.find(kind, name);
        out["plugins"].push_back({{"kind", toString(kind)}, {"name", r.name}, {"version", r.version},
                                  {"summary", r.summary}, {"file", r.file.string()}, {"build_id", r.build_id}});
      }
    }
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  for (const PluginKind kind : {PluginKind::kModel, PluginKind::kSolver, PluginKind::kSensor}) {
    const auto names = registry.names(kind);
    std::cout << toString(kind) << " plugins (" << names.size() << "):\n";
    if (names.empty()) std::cout << "  (none)\n";
    for (const auto& name : names) {
      const PluginRecord& r = registry.find(kind, name);
      std::cout << format("  %-16s %-8s %s\n", r.name.c_str(), r.version.c_str(), r.summary.c_str());
    }
  }
  return 0;
}

int fkCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("model", po::value<std::string>(), "model plugin name (dh12, dh11, dh6, dh4, dh_table)")(
      "q", po::value<std::string>(), "joint values, comma-separated (one per DOF): rad, or 90deg, pi/2, -3*pi/4")(
      "param", po::value<std::vector<std::string>>(), "NAME=VALUE body parameter in mm (repeatable; aliases too)")(
      "table", po::value<std::string>(), "JSON model description for --model dh_table")(
      "plugin-dir", po::value<std::vector<std::string>>(), "also scan this plugin folder (repeatable)")(
      "json", "print exactly one JSON object");
  bool help = false;
  const auto vm = parseArgs(args, desc, {}, help);
  if (help) {
    printCommandHelp(std::cout, "kincal fk --model NAME --q Q1,Q2,... [--param NAME=VALUE]... [--table FILE] [--plugin-dir DIR]... [--json]",
                     "Forward kinematics of a model at one posture: the end transform base_T_end and the origin of every joint frame (mm). Body parameters are the model's defaults unless --param sets them (mm, by name or thesis alias). Joint values are rad, or written as the DH tables write angles: 90deg, pi/2, -3*pi/4. --json prints exactly one object (mm, rad).",
                     "kincal fk --model dh6 --q 0,0,0,90deg,0,0 --param forearm=300 --json",
                     "0 printed; 2 bad usage or input (unknown model or parameter, a value that is not a number, the wrong number of joint values)", desc);
    return 0;
  }
  if (!vm.count("model")) throw UsageError{"--model is required"};
  if (!vm.count("q")) throw UsageError{"--q is required (one joint value per DOF, rad)"};
  const std::string model_name = vm["model"].as<std::string>();

  PluginRegistry registry(PluginRegistry::Loading::kOnDemand);  // the model's library alone
  loadPlugins(registry, vm.count("plugin-dir") ? vm["plugin-dir"].as<std::vector<std::string>>()
                                               : std::vector<std::string>{});
  auto plugin = registry.createModel(model_name);
  json options = json::object();
  if (vm.count("table")) options["file"] = vm["table"].as<std::string>();
  ModelDescription model = plugin->describe(options, vm.count("table") ? "--table" : "--model " + model_name);
  Chain chain(model);

  // --q
  std::vector<double> q_values;
  {
    const std::string text = vm["q"].as<std::string>();
    std::size_t start = 0;
    int index = 1;
    while (true) {
      const std::size_t comma = text.find(',', start);
      const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      double v = 0;
      if (!parseAngleText(item, v)) {
        throw InputError(format("--q: value %d \"%s\" is not an angle; expected rad, or 90deg, pi/2, -3*pi/4", index,
                                item.c_str()));
      }
      q_values.push_back(v);
      if (comma == std::string::npos) break;
      start = comma + 1;
      ++index;
    }
  }
  if (static_cast<int>(q_values.size()) != chain.dof()) {
    throw InputError(format("--q: wrong number of joint values for %s; expected %d, got %zu", model.name.c_str(),
                            chain.dof(), q_values.size()));
  }
  // --param
  if (vm.count("param")) {
    for (const auto& item : vm["param"].as<std::vector<std::string>>()) {
      const std::size_t eq = item.find('=');
      if (eq == std::string::npos) {
        throw InputError(format("--param: expected NAME=VALUE (mm), got \"%s\"", item.c_str()));
      }
      const std::string name = item.substr(0, eq);
      double v = 0;
      if (!parseNumber(item.substr(eq + 1), v)) {
        throw InputError(format("--param %s: \"%s\" is not a number; expected a length in mm", name.c_str(),
                                item.substr(eq + 1).c_str()));
      }
      checkedNumber(item.substr(eq + 1), "--param " + name, kPositionMm);
      if (model.parameterIndex(name) < 0) {
        throw InputError(format("--param: unknown parameter \"%s\" for %s; known: %s", name.c_str(),
                                model.name.c_str(), model.parameterList().c_str()));
      }
      chain.setParameter(name, v);
    }
  }

  const Eigen::Map<const Eigen::VectorXd> q(q_values.data(), static_cast<Eigen::Index>(q_values.size()));
  ChainData data(chain);
  forwardKinematics(chain, data, q);
  const Eigen::Vector3d p = data.endPosition();
  const Eigen::Matrix3d R = data.endRotation();

  if (vm.count("json")) {
    // Keys in the documented order; +0.0 turns -0 into 0.
    nlohmann::ordered_json out;
    out["model"] = model.name;
    out["q"] = q_values;
    out["params"] = nlohmann::ordered_json::object();
    for (int i = 0; i < chain.parameterCount(); ++i) {
      out["params"][model.parameters[static_cast<std::size_t>(i)].name] = chain.parameters()[i] + 0.0;
    }
    auto vec = [](const Eigen::Vector3d& v) { return nlohmann::ordered_json{v.x() + 0.0, v.y() + 0.0, v.z() + 0.0}; };
    nlohmann::ordered_json rotation = nlohmann::ordered_json::array();
    for (int r = 0; r < 3; ++r) rotation.push_back(vec(R.row(r).transpose()));
    out["end"] = {{"position", vec(p)}, {"rotation", rotation}};
    out["frames"] = nlohmann::ordered_json::array();
    for (int k = 1; k <= chain.dof(); ++k) {
      out["frames"].push_back({{"joint", k}, {"position", vec(data.base_T[static_cast<std::size_t>(k)].col(3))}});
    }
    std::cout << out.dump() << "\n";
    return 0;
  }
  std::cout << format("model %s %s, %d DOF\n", model.name.c_str(), model.version.c_str(), chain.dof());
  std::cout << "q (rad):";
  for (double v : q_values) std::cout << format(" %g", v);
  std::cout << "\nparameters (mm):";
  for (int i = 0; i < chain.parameterCount(); ++i) {
    std::cout << format(" %s=%g", model.parameters[static_cast<std::size_t>(i)].name.c_str(), chain.parameters()[i]);
  }
  std::cout << "\nend transform base_T_end (rotation | position mm):\n";
  for (int r = 0; r < 3; ++r) {
    std::cout << format("  [% .6f % .6f % .6f | % 11.3f]\n", R(r, 0) + 0.0, R(r, 1) + 0.0, R(r, 2) + 0.0, p[r] + 0.0);
  }
  std::cout << "  [ 0.000000  0.000000  0.000000 |       1    ]\n";
  std::cout << "joint origins (origin of frame k, carried by link k, mm):\n";
  for (int k = 1; k <= chain.dof(); ++k) {
    const auto o = data.base_T[static_cast<std::size_t>(k)].col(3);
    std::cout << format("  %2d %-20s % 11.3f % 11.3f % 11.3f\n", k,
                        model.joints[static_cast<std::size_t>(k - 1)].name.c_str(), o.x() + 0.0, o.y() + 0.0,
                        o.z() + 0.0);
  }
  return 0;
}

}  // namespace kincal::cli
