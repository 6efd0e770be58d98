/// @file
/// Provenance and units a program can read, added to a run's result tree: who made the file, how
/// (command line, host, the build's git commit and whether its tree was dirty, library versions,
/// each plugin file's SHA-256), the frame, the per-element units of mixed vectors and the column
/// labels of matrices (docs/pipeline.md, "Provenance").
#pragma once

#include "kincal/results.hpp"

namespace kincal {

struct RunResult;

/// Adds `/provenance` and the units and labels beside the datasets of `root` (the tree of `run`).
void addProvenance(const RunResult& run, ResultGroup& root);

/// `/provenance` without a run: command line, host, git commit and dirty flag, library versions,
/// working directory (what a batch summary carries).
ResultGroup processProvenance();

/// The process's command line, arguments joined by spaces (each quoted when it needs it).
std::string commandLine();

/// "Ceres 2.1.0; Eigen 3.4.0; HDF5 1.10.8; NLopt 2.7.1; Boost 1.74.0" as the build found them.
std::string libraryVersions();

}  // namespace kincal
