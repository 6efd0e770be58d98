/// @file
/// One run of the pipeline: a validated config → plugins → recording → identify → calibrate →
/// trajectory, and the result tree of the HDF5 layout (docs/pipeline.md). The stages stay plain
/// functions; this is the one place that wires the config, the registry and the stages together.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "kincal/config.hpp"
#include "kincal/estimate.hpp"
#include "kincal/recording.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/impact_error.hpp"
#include "kincal/saturation.hpp"
#include "kincal/trajectory.hpp"
#include "kincal/validate.hpp"

namespace kincal {

/// Everything a run used and produced.
struct RunResult {
  RunConfig config;             ///< the parsed config
  std::string config_where;     ///< the config's name in messages (its file)
  ModelDescription model;       ///< the model description
  std::string model_version, sensor_version, solver_version;  ///< plugin versions
  Recording recording;          ///< what the sensor read
  std::vector<Touch> left_out_touches;  ///< touches left out as untrustworthy (flagged), for the status
  std::optional<Estimate> identified;   ///< identify, when run
  std::optional<Estimate> calibrated;   ///< calibrate, when run
  std::optional<Trajectory> trajectory; ///< trajectory, when run
  /// The error at the ball of the trajectory (kincal/impact_error.hpp), when it ran after an estimate.
  std::optional<ImpactError> impact_error;
  /// The saturation repair of the trajectory's swing (kincal/saturation.hpp), when it had
  /// saturated samples (repaired or not: `repaired`, `reason`).
  std::optional<SaturationRepair> saturation_repair;
  /// The held-out touches predicted with the final estimate (kincal/validate.hpp), when asked.
  std::optional<Validation> validation;
  double seconds = 0.0;         ///< wall time of the run

  /// True when every solve converged.
  bool converged() const;
  /// The final lengths (calibrated, else identified, else the model defaults), mm.
  std::map<std::string, double> finalLengths() const;
};

/// Checks `doc` (every problem at once: structure, plugin names, solver options, parameter, joint,
/// touch and swing names) and runs it. `registry` must have scanned its default path; the
/// config's `plugin_dirs` are scanned here. Throws ConfigError (one, listing every problem),
/// InputError, IoError, PluginError, IdentifiabilityError. Not converged is in the result.
RunResult runPipeline(const nlohmann::json& doc, const std::string& where, PluginRegistry& registry);

/// The result tree of a run, in the layout of docs/pipeline.md; `result_file`, where it will be
/// written, gives the paths relative to it in the provenance.
ResultGroup resultTree(const RunResult& run, const std::string& result_file = "");

/// The short summary `kincal run` prints (lengths ± 1σ with truth and error, miss, impact speed,
/// solve times).
std::string runSummary(const RunResult& run);

/// The tree of one estimate (`/identify`, `/calibrate`), with `truth` when the recording has it.
ResultGroup estimateTree(const Estimate& e, const std::optional<Truth>& truth, const ModelDescription& model,
                         const std::string& solver_version);

/// The truth of each estimated name (lengths, offsets, scales), NaN where unknown; empty without
/// a truth.
Eigen::VectorXd estimateTruth(const Estimate& e, const std::optional<Truth>& truth, const ModelDescription& model);

}  // namespace kincal
