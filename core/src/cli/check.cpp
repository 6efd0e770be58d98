// kincal check: result files (or folders of them) compared value by value with goldens.
#include <boost/program_options.hpp>
#include <algorithm>
#include <filesystem>
#include <iostream>

#include "commands.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/results.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace kincal::cli {

int checkCommand(const Args& args) {
  po::options_description desc("kincal check");
  desc.add_options()("result", po::value<std::string>(), "result file or folder")(
      "against", po::value<std::string>(), "golden file or folder")(
      "rtol", po::value<double>()->default_value(1e-6), "relative tolerance")(
      "atol", po::value<double>()->default_value(1e-9), "absolute tolerance");
  po::positional_options_description positional;
  positional.add("result", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    std::cout << "usage: kincal check RESULT --against GOLDEN [--rtol R] [--atol A]\n\n" << desc;
    return kExitOk;
  }
  if (!vm.count("result")) throw UsageError{"RESULT is required"};
  if (!vm.count("against")) throw UsageError{"--against GOLDEN is required"};
  CompareOptions o;
  o.rtol = vm["rtol"].as<double>();
  o.atol = vm["atol"].as<double>();
  if (!(o.rtol >= 0) || !(o.atol >= 0)) throw UsageError{"--rtol and --atol must be >= 0"};
  const fs::path result = vm["result"].as<std::string>();
  const fs::path golden = vm["against"].as<std::string>();
  std::vector<std::pair<fs::path, fs::path>> pairs;
  int differing = 0;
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
    const auto diffs = compareResults(readResultFile(a.string()), readResultFile(b.string()), o);
    if (diffs.empty()) {
      std::cout << a.string() << ": agrees with " << b.string() << "\n";
    } else {
      ++differing;
      std::cout << a.string() << ": " << diffs.size() << " differences from " << b.string() << ":\n";
      for (const auto& d : diffs) std::cout << "  " << d << "\n";
    }
  }
  std::cout << format("%zu compared, %d differ (rtol %g, atol %g)\n", pairs.size(), differing, o.rtol, o.atol);
  return differing == 0 ? kExitOk : 1;
}

}  // namespace kincal::cli
