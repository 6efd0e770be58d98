// The quality status on the command line: what `run` and `inspect` print, the columns `batch`
// adds to its summary (and `--fail-on`), and the `export` and `report` commands.
#pragma once

#include <filesystem>
#include <map>
#include <ostream>
#include <string>

#include "commands.hpp"
#include "kincal/pipeline.hpp"
#include "kincal/results.hpp"
#include "kincal/status.hpp"

namespace kincal::cli {

/// `kincal run`: the status of the run and its reasons.
void printRunQuality(const RunResult& run, std::ostream& out);

/// `kincal inspect`: the flags, the χ² lines and the status stored in a result file.
void printResultQuality(const ResultGroup& root, std::ostream& out);

/// Checks the value of `--fail-on` (none, warning, failed); throws UsageError otherwise.
void checkFailOn(const std::string& level);

/// `kincal batch`, once summary.csv and summary.h5 are written: reads each session's `/status`,
/// adds the columns quality, quality_reasons, saturated_samples, at_bound, chi2_dof_identify,
/// chi2_dof_calibrate to both, prints the counts, and returns 1 when some session's quality is at
/// or beyond `fail_on` ("warning" or "failed"; "none" never), else 0.
/// `result_dirs`: where the results the rows name are (each row's result relative to one of them;
/// empty: `out_dir`). `written`: the `/status` of results this process has just written (readStatus
/// of the tree it wrote), by the row's result name; those are taken as they are instead of being
/// read back from their files (one child process each, kincal/isolated.hpp).
int batchQuality(const std::filesystem::path& out_dir, const std::string& fail_on, std::ostream& out,
                 const std::vector<std::filesystem::path>& result_dirs = {},
                 const std::map<std::string, RunQuality>& written = {});

int exportCommand(const Args& args);
int reportCommand(const Args& args);

}  // namespace kincal::cli
