/// @file
/// Provenance and units a program can read, added to a run's result tree: who made the file, how
/// (command line, host, the build's git commit and whether its tree was dirty, library versions,
/// each plugin file's SHA-256), the frame, the per-element units of mixed vectors and the column
/// labels of matrices (docs/pipeline.md, "Provenance").
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kincal/results.hpp"

namespace kincal {

struct RunResult;

/// Adds `/provenance` and the units and labels beside the datasets of `root` (the tree of `run`):
/// the resolved config, the recordings' LabVIEW header fields, and, when `result_file` (where the
/// tree will be written) is given, the input, plugin and config paths relative to its folder.
void addProvenance(const RunResult& run, ResultGroup& root, const std::string& result_file = "");

/// `path` relative to the folder of `result_file` (lexically, both made absolute first).
std::string relativeTo(const std::string& path, const std::string& result_file);

/// `/provenance` without a run: command line, host, git commit and dirty flag, library versions,
/// working directory (what a batch summary carries).
ResultGroup processProvenance();

/// `/provenance` of a file made from a config rather than from one run of it (a batch summary, a
/// comparison, a study): processProvenance(), the config resolved with every default filled in
/// (`config_resolved`, what `kincal config --defaults` prints), the plugins it names (and the
/// `solvers` beside its own) with their files and SHA-256, `config_file` when the config came from
/// `config_file`, and, when `result_file` is given, those paths relative to its folder. A config
/// that does not parse keeps its problems in `config_resolved_problems` instead.
ResultGroup configProvenance(const nlohmann::json& config, const std::string& config_file = "",
                             const std::string& result_file = "", const std::vector<std::string>& solvers = {});

/// Sets the root attributes every result file carries when they are not there yet:
/// `kincal_version`, `schema_version` (the config schema) and `created_utc` (now).
void stampResultRoot(ResultGroup& root);

/// The process's command line, arguments joined by spaces (each quoted when it needs it).
std::string commandLine();

/// "Ceres 2.1.0; Eigen 3.4.0; HDF5 1.10.8; NLopt 2.7.1; Boost 1.74.0" as the build found them.
std::string libraryVersions();

}  // namespace kincal
