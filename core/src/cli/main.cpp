// kincal: the command-line front end.
#include <boost/program_options/errors.hpp>
#include <cstdio>
#include <filesystem>
#include <ios>
#include <new>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.hpp"
#include "quality_cli.hpp"
#include "kincal/error.hpp"
#include "kincal/heap.hpp"
#include "kincal/output_file.hpp"

namespace kincal::cli {
int schemaCommand(const Args& args);  // schema.cpp
int configCommand(const Args& args);  // config_defaults.cpp
}  // namespace kincal::cli

namespace {

struct Command {
  const char* name;
  const char* usage;
  const char* summary;
  int (*run)(const kincal::cli::Args&);
};

const Command kCommands[] = {
    {"plugins", "kincal plugins [--json] [--plugin-dir DIR]...", "list the model, solver and sensor plugins found",
     kincal::cli::pluginsCommand},
    {"fk", "kincal fk --model NAME --q Q1,Q2,... [--param NAME=VALUE]... [--table FILE] [--plugin-dir DIR]... [--json]",
     "forward kinematics: the end transform and every joint origin (mm, rad)", kincal::cli::fkCommand},
    {"identify",
     "kincal identify --model NAME --touches FILE.json [--free a,b,...] [--solver NAME] [--option KEY=VALUE]... [--json]",
     "identify body lengths from touches (estimate ± 1σ, diagnostics, solver report)", kincal::cli::identifyCommand},
    {"simulate", "kincal simulate CONFIG -o DIR [-j N] [--force] [--only ID]... [--plugin-dir DIR]...",
     "simulate sessions of virtual subjects with known truth", kincal::cli::simulateCommand},
    {"read-sensor", "kincal read-sensor FILE [--json | --csv] [--decimal-separator . | ,] [--allow-non-finite]", "show what kincal reads from a .lvm or CSV sensor file",
     kincal::cli::readSensorCommand},
    {"run", "kincal run CONFIG [-o OUT.h5] [--set /json/pointer=VALUE]... [--force] [-q]",
     "identify, calibrate and reconstruct the swing from a config; write HDF5", kincal::cli::runCommand},
    {"compare", "kincal compare CONFIG --solvers a,b,name@{json},... [--repeat N] [-o OUT.h5] [--set /ptr=VALUE]... [--force]",
     "solve one config with several solvers side by side", kincal::cli::compareCommand},
    {"batch", "kincal batch DATASET -o DIR [-j N] [--config CONFIG] [--set /ptr=VALUE]... [--shard I/N|slurm] [--resume] [--force]",
     "run every session of a dataset; one result each plus summary.csv and summary.h5", kincal::cli::batchCommand},
    {"merge", "kincal merge DIR [DIR...] [-o OUT] [--list-missing] [--force]",
     "the shards of a batch (batch --shard I/N) into summary.csv and summary.h5", kincal::cli::mergeCommand},
    {"slurm-script",
     "kincal slurm-script DATASET --config CONFIG --array N -o DIR [--partition P] [--time T] [--mem M] [-j J]",
     "sbatch scripts: the batch as a Slurm job array, then the merge (afterok)", kincal::cli::slurmScriptCommand},
    {"study",
     "kincal study STUDY.json -o OUT.h5 [--force] [--subjects N] [--seed S] [--only-cell NAME]... [-j N] [--json]",
     "Monte-Carlo accuracy study over virtual subjects (profiles x protocols x noise levels)", kincal::cli::studyCommand},
    {"design",
     "kincal design --model NAME --touches K --baseline FILE -o PROTOCOL.json [--candidates N] [--bodies B] [--seed S] "
     "[--angle-sigma RAD] [--position-sigma MM] [--random-sets R] [--min-rcond R] [--force] [--json]",
     "a calibration protocol designed for a population of bodies (A-optimal rig points)", kincal::cli::designCommand},
    {"check", "kincal check RESULT --against GOLDEN [--rtol R] [--atol A] [--only PATTERN]... [--ignore PATTERN]... [--tolerances FILE]",
     "compare result files (or folders) value by value", kincal::cli::checkCommand},
    {"inspect", "kincal inspect RESULT [--tree]", "a readable summary of a result file", kincal::cli::inspectCommand},
    {"config", "kincal config --defaults CONFIG [--set /ptr=VALUE]...",
     "a run config with every default of its stages filled in", kincal::cli::configCommand},
    {"schema", "kincal schema config|session|touches", "the JSON Schema of a run config, a session.json or a touch file",
     kincal::cli::schemaCommand},
    {"export", "kincal export RESULT.h5 --format csv|json|mat|dh_table [-o OUT] [--force]",
     "a result as CSV tables, JSON, MATLAB .mat, or the calibrated subject as a dh_table model", kincal::cli::exportCommand},
    {"report", "kincal report RESULT.h5|BATCH_DIR [-o report.html] [--force]",
     "one self-contained HTML page with the figures of a result or a batch", kincal::cli::reportCommand},
};

void printHelp(std::ostream& out) {
  out << "kincal " KINCAL_VERSION " - body kinematics from gyro sensors\n\n"
      << "usage: kincal COMMAND [OPTIONS]\n"
      << "       kincal --version | --help\n"
      << "       kincal COMMAND --help\n\ncommands:\n";
  for (const auto& c : kCommands) {
    const std::string name = c.name;
    out << "  " << name << std::string(name.size() < 13 ? 13 - name.size() : 1, ' ') << c.summary << "\n";
  }
  out << "\nexit codes: 0 success, 1 an internal error (a defect; check: the files differ; batch:\n"
      << "a session's quality reached --fail-on), 2 bad usage or input (a file that cannot be read or\n"
      << "written included), 3 not identifiable or not converged, 4 run: its quality reached --fail-on,\n"
      << "130/143/129 interrupted by SIGINT/SIGTERM/SIGHUP (temporary files removed, nothing written)\n"
      << "plugins are searched in the build's plugin folder, then KINCAL_PLUGIN_PATH (colon-separated)\n";
}

}  // namespace

int main(int argc, char** argv) {
  kincal::keepFreedHeap();  // kincal/heap.hpp: the session-long matrices stay on the heap
  kincal::installOutputSignalHandlers();
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) {
    printHelp(std::cerr);
    return kincal::cli::kExitBadInput;
  }
  const std::string first = args.front();
  if (first == "--version" || first == "-V") {
    std::cout << "kincal " KINCAL_VERSION "\n";
    return 0;
  }
  if (first == "--help" || first == "-h" || first == "help") {
    printHelp(std::cout);
    return 0;
  }
  for (const auto& c : kCommands) {
    if (first != c.name) continue;
    const kincal::cli::Args rest(args.begin() + 1, args.end());
    try {
      return c.run(rest);
    } catch (const kincal::cli::UsageError& e) {
      std::cerr << "kincal " << c.name << ": " << e.message << "\nusage: " << c.usage << "\n";
      return kincal::cli::kExitBadInput;
    } catch (const boost::program_options::error& e) {
      std::cerr << "kincal " << c.name << ": " << e.what() << "\nusage: " << c.usage << "\n";
      return kincal::cli::kExitBadInput;
    } catch (const kincal::IdentifiabilityError& e) {
      std::cerr << "kincal " << c.name << ": " << e.what() << "\n";
      return kincal::cli::kExitNotIdentifiable;
    } catch (const kincal::Error& e) {
      std::cerr << "kincal " << c.name << ": " << e.what() << "\n";
      return kincal::cli::kExitBadInput;
    } catch (const nlohmann::json::exception& e) {
      std::cerr << "kincal " << c.name << ": " << e.what() << "\n";
      return kincal::cli::kExitBadInput;
    } catch (const std::filesystem::filesystem_error& e) {
      // A file or folder that cannot be read or written is bad input, not a defect.
      std::cerr << "kincal " << c.name << ": " << e.what() << "\n";
      return kincal::cli::kExitBadInput;
    } catch (const std::ios_base::failure& e) {
      std::cerr << "kincal " << c.name << ": cannot read or write a file: " << e.what() << "\n";
      return kincal::cli::kExitBadInput;
    } catch (const std::bad_alloc&) {
      std::cerr << "kincal " << c.name << ": out of memory (the input asks for more memory than there is)\n";
      return kincal::cli::kExitBadInput;
    } catch (const std::exception& e) {
      std::cerr << "kincal " << c.name << ": internal error: " << e.what() << "\n";
      return 1;
    } catch (...) {
      std::cerr << "kincal " << c.name << ": internal error: an exception of unknown type\n";
      return 1;
    }
  }
  std::cerr << "kincal: unknown command \"" << first << "\"; known:";
  for (const auto& c : kCommands) std::cerr << " " << c.name;
  std::cerr << " (hint: kincal --help)\n";
  return kincal::cli::kExitBadInput;
}
