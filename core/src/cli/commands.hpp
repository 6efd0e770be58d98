// The subcommands of the `kincal` command line. Each takes its own arguments (after the
// subcommand's name) and returns the exit code; errors are thrown and mapped in main.cpp.
#pragma once

#include <boost/program_options.hpp>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

namespace kincal::cli {

/// Exit codes: 0 success, 2 bad usage or input, 3 not identifiable / not converged.
inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitNotIdentifiable = 3;

/// Thrown for bad command-line usage; main prints it with the subcommand's usage line.
struct UsageError {
  std::string message;
};

using Args = std::vector<std::string>;

/// Parses a subcommand's arguments with its options (and `--help`); `help` says whether it was given.
boost::program_options::variables_map parseArgs(const Args& args,
                                                const boost::program_options::options_description& desc,
                                                const boost::program_options::positional_options_description& positional,
                                                bool& help);

/// Prints a command's help: usage, a paragraph of what it does, an example, its exit codes and
/// its options (with their defaults as written).
void printCommandHelp(std::ostream& out, const std::string& usage, const std::string& what,
                      const std::string& example, const std::string& exit_codes,
                      const boost::program_options::options_description& desc);

/// The run config at `path` with the `--set /ptr=VALUE` edits applied (core/src/cli/run.cpp).
nlohmann::json loadRunConfig(const std::string& path, const std::vector<std::string>& sets);

int pluginsCommand(const Args& args);
int fkCommand(const Args& args);
int designCommand(const Args& args);
int identifyCommand(const Args& args);
int simulateCommand(const Args& args);
int readSensorCommand(const Args& args);
int runCommand(const Args& args);
int inspectCommand(const Args& args);
int checkCommand(const Args& args);
int compareCommand(const Args& args);
int batchCommand(const Args& args);
int studyCommand(const Args& args);
int mergeCommand(const Args& args);
int slurmScriptCommand(const Args& args);

}  // namespace kincal::cli
