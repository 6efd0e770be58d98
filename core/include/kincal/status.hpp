/// @file
/// The quality status of a run: every stage (sensor, identify, calibrate, trajectory) and the run
/// as a whole get `ok`, `warning` (with the reasons) or `failed` from the explicit rules of
/// docs/quality.md — saturated samples in a touch window or in the swing, values on a bound, a
/// strong correlation, a large relative σ of a length, χ² outside its interval, trajectory figures
/// from saturated or cut-off data, a solve that did not converge. Stored as `/status` in the
/// result file, printed by `kincal run` and `kincal inspect`, summed up by `kincal batch`.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "kincal/estimate.hpp"
#include "kincal/model.hpp"
#include "kincal/results.hpp"

namespace kincal {

struct RunResult;

/// The three levels, in order of severity.
enum class Quality { kOk = 0, kWarning = 1, kFailed = 2 };
/// "ok", "warning", "failed".
const char* toString(Quality q);
/// Parses "ok", "warning", "failed"; false on anything else.
bool qualityFromString(const std::string& text, Quality& q);

/// The thresholds of the rules (docs/quality.md says why each is where it is).
struct QualityRules {
  /// Two estimated values correlated beyond this |ρ| are a warning: the data hardly separate them.
  double max_abs_correlation = 0.95;
  /// A length (mm) whose 1σ exceeds this fraction of its value is a warning.
  double max_relative_sigma = 0.10;
  /// χ² outside the central interval of this probability (for the stage's degrees of freedom) is
  /// a warning: the residuals disagree with the noise model, so the σ are off.
  double chi2_interval = 0.998;
};

/// One finding of a rule.
struct QualityReason {
  Quality level = Quality::kWarning;
  std::string text;  ///< one sentence, naming the touch, parameter or sample count
};

/// The status of one stage.
struct StageQuality {
  std::string stage;  ///< "sensor", "identify", "calibrate", "trajectory"
  Quality status = Quality::kOk;
  std::vector<QualityReason> reasons;
  void add(Quality level, const std::string& text);
};

/// The figures the rules counted, for tables (NaN / 0 where a stage was not run).
struct QualityCounts {
  long saturated_touch_samples = 0;   ///< saturated samples inside touch windows (all touches)
  long saturated_swing_samples = 0;   ///< saturated samples of the analysed swing
  long saturated_before_impact = 0;   ///< of those, at or before the impact sample
  int touches_left_out = 0;           ///< touches left out as untrustworthy
  int at_bound = 0;                   ///< values on a bound (identify + calibrate)
  double chi2_dof_identify = -1.0;    ///< χ²/dof of identify (-1 when unknown)
  double chi2_dof_calibrate = -1.0;   ///< χ²/dof of calibrate (-1 when unknown)
  double max_abs_correlation = 0.0;   ///< largest |ρ| between two estimated values
};

/// The status of a run: the worst of its stages.
struct RunQuality {
  Quality status = Quality::kOk;
  std::vector<StageQuality> stages;
  QualityCounts counts;
  QualityRules rules;
  /// Every reason as "stage: level: text", in stage order.
  std::vector<std::string> reasonLines() const;
};

/// The rules on one estimate (identify or calibrate; also `kincal identify`): not converged or a
/// non-finite value → failed; a value on a bound, |ρ| above the threshold, a length's relative σ
/// above the threshold, σ not determined, χ² outside its interval → warning.
StageQuality assessEstimate(const Estimate& e, const ModelDescription& model, const QualityRules& rules = {});

/// The rules on a whole run.
RunQuality assessRun(const RunResult& run, const QualityRules& rules = {});

/// `/status`: attrs status, the counts and the rules; datasets stages, stage_status, reasons,
/// reason_stage, reason_level (strings).
ResultGroup statusTree(const RunQuality& q);

/// The status read back from a result file's tree; nullopt when it has no `/status`.
std::optional<RunQuality> readStatus(const ResultGroup& root);

/// What `run` and `inspect` print: `status: warning` and one line per reason.
std::string statusSummary(const RunQuality& q);

/// The lower and upper end of the central `probability` interval of χ² with `dof` degrees of
/// freedom.
std::pair<double, double> chi2Interval(int dof, double probability);

}  // namespace kincal
