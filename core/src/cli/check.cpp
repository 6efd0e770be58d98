// kincal check: result files (or folders of them) compared value by value with goldens.
#include <boost/program_options.hpp>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "kincal/error.hpp"
#include "kincal/input_file.hpp"
#include "kincal/format.hpp"
#include "kincal/results.hpp"
#include "kincal/session.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using nlohmann::json;

namespace kincal::cli {

namespace {

/// A tolerance given on the command line: a finite number >= 0.
double parseTolerance(const std::string& option, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v) || v < 0) {
    throw UsageError{format("%s: expected a number >= 0, got \"%s\"", option.c_str(), text.c_str())};
  }
  return v;
}

/// Reads a tolerance file: {"notes": "...", "only": [patterns], "ignore": [patterns],
/// "tolerances": [{"path": PATTERN, "unit": UNIT, "atol": A, "rtol": R}, ...]}. Every problem at
/// once, each with its JSON pointer.
void readToleranceFile(const std::string& path, CompareOptions& o) {
  json doc;
  try {
    doc = parseJsonText(readFileBytes(path), path);
  } catch (const json::parse_error& e) {
    throw InputError(path + ": not valid JSON: " + e.what());
  }
  std::vector<std::string> problems;
  if (!doc.is_object()) throw InputError(path + ": /: expected an object with \"tolerances\"");
  for (const auto& [key, value] : doc.items()) {
    if (key != "notes" && key != "only" && key != "ignore" && key != "tolerances") {
      problems.push_back("/" + key + ": unknown key; known: notes, only, ignore, tolerances");
    }
  }
  for (const char* list : {"only", "ignore"}) {
    if (!doc.contains(list)) continue;
    const json& v = doc[list];
    if (!v.is_array()) {
      problems.push_back(format("/%s: expected an array of path patterns", list));
      continue;
    }
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!v[i].is_string()) {
        problems.push_back(format("/%s/%zu: expected a path pattern (string), got %s", list, i, v[i].dump().c_str()));
      } else {
        (std::string(list) == "only" ? o.only : o.skip).push_back(v[i].get<std::string>());
      }
    }
  }
  if (!doc.contains("tolerances") || !doc["tolerances"].is_array()) {
    problems.push_back("/tolerances: expected an array of {\"path\", \"unit\", \"atol\", \"rtol\"}");
  } else {
    const json& list = doc["tolerances"];
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string ptr = format("/tolerances/%zu", i);
      const json& t = list[i];
      if (!t.is_object()) {
        problems.push_back(ptr + ": expected an object {\"path\", \"unit\", \"atol\", \"rtol\"}");
        continue;
      }
      Tolerance tol;
      tol.where = path + ": " + ptr;
      for (const auto& [key, value] : t.items()) {
        if (key == "path" || key == "unit") {
          if (!value.is_string() || value.get<std::string>().empty()) {
            problems.push_back(ptr + "/" + key + ": expected a non-empty string, got " + value.dump());
          } else {
            (key == "path" ? tol.pattern : tol.unit) = value.get<std::string>();
          }
        } else if (key == "atol" || key == "rtol") {
          if (!value.is_number() || !(value.get<double>() >= 0) || !std::isfinite(value.get<double>())) {
            problems.push_back(ptr + "/" + key + ": expected a number >= 0, got " + value.dump());
          } else {
            (key == "atol" ? tol.atol : tol.rtol) = value.get<double>();
          }
        } else {
          problems.push_back(ptr + "/" + key + ": unknown key; known: path, unit, atol, rtol");
        }
      }
      if (!t.contains("path")) problems.push_back(ptr + ": \"path\" is required (a pattern such as /calibrate/values[zero_*])");
      if (!t.contains("unit")) problems.push_back(ptr + ": \"unit\" is required (mm, rad, m/s, 1, ...)");
      if (!t.contains("atol") && !t.contains("rtol")) problems.push_back(ptr + ": give \"atol\", \"rtol\" or both");
      o.tolerances.push_back(tol);
    }
  }
  if (problems.size() == 1) throw InputError(path + ": " + problems.front());
  if (!problems.empty()) {
    std::string text = format("%s: %zu problems:", path.c_str(), problems.size());
    for (const auto& p : problems) text += "\n  " + p;
    throw InputError(text);
  }
}

const char* const kCheckHelp =
    "Compares a result file with a golden one (or every .h5 of a folder with the golden folder's), "
    "attribute by attribute and dataset by dataset. Elements are named as the file names them "
    "(/calibrate/values[forearm], /calibrate/residuals[touch C3, axis y]); the @config of a run is "
    "compared key by key, by JSON pointer. Numbers agree when |a - b| <= atol + rtol*|golden|, with "
    "per-quantity tolerances (and their units) from --tolerances. Differences in how a value was "
    "reached (iterations, evaluations, termination, versions) are listed apart as metadata and do not "
    "fail the check. created_utc, seconds and kincal_version are never compared. Patterns: * matches "
    "any characters, ? one; attributes are /group/@name.";

}  // namespace

int checkCommand(const Args& args) {
  po::options_description desc("options");
  desc.add_options()("result", po::value<std::string>(), "result file or folder")(
      "against", po::value<std::string>(), "golden file or folder")(
      "rtol", po::value<std::string>()->default_value("1e-6"), "relative tolerance")(
      "atol", po::value<std::string>()->default_value("1e-9"), "absolute tolerance")(
      "only", po::value<std::vector<std::string>>(), "compare only objects matching PATTERN (repeatable)")(
      "ignore", po::value<std::vector<std::string>>(), "leave out objects matching PATTERN (repeatable)")(
      "tolerances", po::value<std::string>(), "tolerance file (JSON): per-quantity tolerances with units");
  po::positional_options_description positional;
  positional.add("result", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout,
                     "kincal check RESULT --against GOLDEN [--rtol R] [--atol A] [--only PATTERN]... "
                     "[--ignore PATTERN]... [--tolerances FILE]",
                     kCheckHelp,
                     "kincal check results/batch --against tests/golden/gyro_adc_ceres_lm --tolerances "
                     "tests/golden/gyro_adc_ceres_lm/tolerances.json --ignore '/trajectory/truth_*'",
                     "0 every value agrees; 1 some value differs (or a file is missing); 2 bad usage or input "
                     "(also: a tolerance whose unit is not the value's)",
                     desc);
    return kExitOk;
  }
  if (!vm.count("result")) throw UsageError{"RESULT is required"};
  if (!vm.count("against")) throw UsageError{"--against GOLDEN is required"};
  CompareOptions o;
  const std::string rtol_text = vm["rtol"].as<std::string>(), atol_text = vm["atol"].as<std::string>();
  o.rtol = parseTolerance("--rtol", rtol_text);
  o.atol = parseTolerance("--atol", atol_text);
  if (vm.count("tolerances")) readToleranceFile(vm["tolerances"].as<std::string>(), o);
  if (vm.count("only")) {
    for (const auto& p : vm["only"].as<std::vector<std::string>>()) o.only.push_back(p);
  }
  if (vm.count("ignore")) {
    for (const auto& p : vm["ignore"].as<std::vector<std::string>>()) o.skip.push_back(p);
  }
  const fs::path result = vm["result"].as<std::string>();
  const fs::path golden = vm["against"].as<std::string>();
  std::vector<std::pair<fs::path, fs::path>> pairs;
  int differing = 0, metadata_only = 0;
  if (fs::is_directory(golden)) {
    if (!fs::is_directory(result)) throw InputError(result.string() + ": expected a folder (the golden is one)");
    std::vector<fs::path> names;
    for (const auto& entry : fs::directory_iterator(golden)) {
      if (entry.path().extension() == ".h5") names.push_back(entry.path().filename());
    }
    std::sort(names.begin(), names.end());
    if (names.empty()) throw InputError(golden.string() + ": no .h5 files in the golden folder");
    for (const auto& name : names) {
      if (!fs::exists(result / name)) {
        std::cout << (result / name).string() << ": missing (the golden has it)\n";
        ++differing;
        continue;
      }
      pairs.emplace_back(result / name, golden / name);
    }
    for (const auto& entry : fs::directory_iterator(result)) {
      if (entry.path().extension() == ".h5" && !fs::exists(golden / entry.path().filename())) {
        std::cout << entry.path().string() << ": not in the golden\n";
        ++differing;
      }
    }
  } else {
    pairs.emplace_back(result, golden);
  }
  for (const auto& [a, b] : pairs) {
    const CompareReport report = compareResultTrees(readResultFile(a.string()), readResultFile(b.string()), o);
    if (report.values.empty()) {
      std::cout << a.string() << ": agrees with " << b.string() << "\n";
    } else {
      ++differing;
      std::cout << a.string() << ": " << report.values.size() << " differences from " << b.string() << ":\n";
      for (const auto& d : report.values) std::cout << "  " << d << "\n";
    }
    if (!report.metadata.empty()) {
      if (report.values.empty()) ++metadata_only;
      std::cout << "  metadata (how the values were reached; not counted):\n";
      for (const auto& d : report.metadata) std::cout << "    " << d << "\n";
    }
  }
  std::string summary = format("%zu compared, %d differ (rtol %s, atol %s", pairs.size(), differing, rtol_text.c_str(),
                               atol_text.c_str());
  if (vm.count("tolerances")) summary += ", tolerances " + vm["tolerances"].as<std::string>();
  summary += ")";
  if (metadata_only > 0) summary += format("; %d differ in metadata alone", metadata_only);
  std::cout << summary << "\n";
  return differing == 0 ? kExitOk : 1;
}

}  // namespace kincal::cli
