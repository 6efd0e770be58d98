// kincal report: one self-contained HTML page of a result file or a batch folder. The page is
// made by the Python package shipped in python/kincal (report.py: h5py reads the file, matplotlib
// draws every figure as inline SVG); this command finds that package and runs it with Debian's
// /usr/bin/python3 (or $KINCAL_PYTHON), passing the exit code through.
#include <sys/wait.h>
#include <unistd.h>

#include <boost/program_options.hpp>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/results.hpp"
#include "quality_cli.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace kincal::cli {

namespace {

/// The folder that holds the `kincal` Python package: beside the build's source tree, or installed
/// under <prefix>/share/kincal/python.
fs::path pythonPackageDir() {
  std::vector<fs::path> candidates;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path().parent_path() / "share" / "kincal" / "python");
#ifdef KINCAL_PYTHON_SOURCE_DIR
  candidates.emplace_back(KINCAL_PYTHON_SOURCE_DIR);
#endif
  for (const auto& c : candidates) {
    if (fs::exists(c / "kincal" / "report.py")) return c;
  }
  std::string list;
  for (const auto& c : candidates) list += (list.empty() ? "" : ", ") + c.string();
  throw IoError("kincal report: the Python package kincal (report.py) was not found; looked in " + list);
}

/// h5py reads through the same libhdf5 that crashes on some damaged files: every file the report
/// will open (the result; a batch's summary.h5 and the results it names that exist) is read first
/// by kincal's reader, in its child process (kincal/isolated.hpp), so such a file is an error
/// naming it (exit 2) before Python starts.
void preReadForReport(const std::string& input) {
  if (!fs::is_directory(input)) {
    (void)readResultFile(input);
    return;
  }
  const fs::path summary = fs::path(input) / "summary.h5";
  if (!fs::exists(summary)) return;  // report.py names what is missing
  const ResultGroup root = readResultFile(summary.string());
  const ResultValue* results = root.dataset("/summary/results");
  if (!results) return;
  for (const std::string& name : results->strings) {
    if (!name.empty() && fs::is_regular_file(fs::path(input) / name)) (void)readResultFile((fs::path(input) / name).string());
  }
}

}  // namespace

int reportCommand(const Args& args) {
  po::options_description desc("kincal report");
  desc.add_options()("input", po::value<std::string>(), "result file (HDF5) or batch folder (summary.h5)")(
      "output,o", po::value<std::string>(), "HTML file; default: RESULT_report.html beside the result, BATCH_DIR/report.html for a batch")(
      "force", "overwrite an existing report");
  po::positional_options_description positional;
  positional.add("input", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, "kincal report RESULT.h5|BATCH_DIR [-o report.html] [--force]",
                     "Writes one self-contained HTML page (opens offline) of a result file: the status and its "
                     "reasons, the club-head path in 3-D with the ball and the impact, speed and joint angles over "
                     "time, residuals per touch, the estimates with 1 sigma, the correlation matrix and the "
                     "provenance; or of a batch folder (its summary.h5): the sortable table of sessions and the "
                     "distributions of length errors and miss. The figures are drawn by matplotlib "
                     "(/usr/bin/python3, or $KINCAL_PYTHON).",
                     "kincal report results/demo.h5",
                     "0 written; 2 bad usage or input (no such file, an output there already, Python or "
                     "matplotlib missing)", desc);
    return kExitOk;
  }
  if (!vm.count("input")) throw UsageError{"RESULT.h5 or BATCH_DIR is required"};
  const std::string input = vm["input"].as<std::string>();
  if (!fs::exists(input)) throw InputError(input + ": no such file or folder");
  preReadForReport(input);
  const fs::path dir = pythonPackageDir();
  const char* env_python = std::getenv("KINCAL_PYTHON");
  const std::string python = env_python && *env_python ? env_python : "/usr/bin/python3";
  std::vector<std::string> argv = {python, "-m", "kincal.report", input};
  if (vm.count("output")) {
    argv.push_back("-o");
    argv.push_back(vm["output"].as<std::string>());
  }
  if (vm.count("force")) argv.push_back("--force");
  std::cout.flush();
  const pid_t pid = fork();
  if (pid < 0) throw IoError("kincal report: cannot start " + python);
  if (pid == 0) {
    const char* old = std::getenv("PYTHONPATH");
    const std::string path = dir.string() + (old && *old ? ":" + std::string(old) : "");
    setenv("PYTHONPATH", path.c_str(), 1);
    std::vector<char*> c;
    for (auto& a : argv) c.push_back(a.data());
    c.push_back(nullptr);
    execv(python.c_str(), c.data());
    std::cerr << "kincal report: cannot run " << python << " (hint: apt-get install python3-matplotlib python3-h5py)\n";
    _exit(kExitBadInput);
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0) throw IoError("kincal report: lost the report process");
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  std::cerr << "kincal report: the report process was killed\n";
  return 1;
}

}  // namespace kincal::cli
