#include "quality_cli.hpp"
#include "batch_support.hpp"

#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <vector>

#include <ctime>

#include "kincal/config.hpp"
#include "kincal/error.hpp"
#include "kincal/output_file.hpp"
#include "kincal/provenance.hpp"
#include "kincal/format.hpp"
#include "kincal/status.hpp"

namespace fs = std::filesystem;

namespace kincal::cli {

void printRunQuality(const RunResult& run, std::ostream& out) { out << statusSummary(assessRun(run)); }

void printResultQuality(const ResultGroup& root, std::ostream& out) {
  for (const char* path : {"/input/flags", "/trajectory/flags"}) {
    const ResultValue* flags = root.dataset(path);
    if (!flags || flags->strings.empty()) continue;
    out << (std::string(path) == "/input/flags" ? "sensor flags:\n" : "trajectory flags:\n");
    for (const auto& f : flags->strings) out << "  " << f << "\n";
  }
  for (const char* stage : {"identify", "calibrate"}) {
    const std::string g = std::string("/") + stage;
    const ResultValue* chi2 = root.attribute(g, "chi2");
    const ResultValue* m = root.attribute(g, "equations");
    const ResultValue* n = root.attribute(g, "unknowns");
    const ResultValue* known = root.attribute(g, "noise_model_known");
    if (!chi2 || !m || !n || !known || known->numbers.empty() || known->numbers[0] == 0 || chi2->numbers[0] < 0) continue;
    const int dof = static_cast<int>(m->numbers[0] - n->numbers[0]);
    if (dof <= 0) continue;
    const auto [lo, hi] = chi2Interval(dof, QualityRules{}.chi2_interval);
    out << format("%s: chi2 %.2f for %d degrees of freedom (%.1f %% interval %.2f..%.2f)\n", stage, chi2->numbers[0], dof,
                  100.0 * QualityRules{}.chi2_interval, lo, hi);
  }
  if (const auto q = readStatus(root)) {
    out << statusSummary(*q);
  } else {
    out << "status: not stored (a file written before the quality rules)\n";
  }
}

void checkFailOn(const std::string& level) {
  if (level != "none" && level != "warning" && level != "failed") {
    throw UsageError{"--fail-on: expected none, warning or failed, got \"" + level + "\""};
  }
}

int batchQuality(const fs::path& out_dir, const std::string& fail_on, std::ostream& out,
                 const std::vector<fs::path>& result_dirs, const std::map<std::string, RunQuality>& written) {
  checkFailOn(fail_on);
  const fs::path h5 = out_dir / "summary.h5", csv_path = out_dir / "summary.csv";
  ResultGroup summary = readResultFile(h5.string());
  ResultGroup* g = summary.groups.count("summary") ? &summary.groups["summary"] : nullptr;
  if (!g) throw IoError(h5.string() + ": no /summary group");
  const std::vector<std::string> sessions = g->datasets["sessions"].strings;
  const std::vector<std::string> results = g->datasets["results"].strings;
  const std::vector<std::string> run_status = g->datasets["status"].strings;
  const auto n = sessions.size();
  std::vector<std::string> quality(n), reasons(n);
  std::vector<long long> saturated(n, 0), at_bound(n, 0);
  Eigen::VectorXd chi2_i = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(n), std::nan("")), chi2_c = chi2_i;
  int counts[3] = {0, 0, 0};
  for (std::size_t i = 0; i < n; ++i) {
    std::optional<RunQuality> q;
    if (i < results.size() && !results[i].empty()) {
      const auto known = written.find(results[i]);
      if (known != written.end()) {
        q = known->second;
      } else {
        // The result next to the summary, else in one of the other folders given (a merge's shards).
        for (const fs::path& dir : result_dirs.empty() ? std::vector<fs::path>{out_dir} : result_dirs) {
          if (!fs::exists(dir / results[i])) continue;
          q = readStatus(readResultFile((dir / results[i]).string()));
          break;
        }
      }
    }
    if (!q) {
      RunQuality failed;
      failed.status = Quality::kFailed;
      StageQuality s;
      s.stage = "run";
      s.add(Quality::kFailed, "the run did not finish: " + (i < run_status.size() ? run_status[i] : std::string("error")));
      failed.stages.push_back(s);
      q = failed;
    }
    quality[i] = toString(q->status);
    ++counts[static_cast<int>(q->status)];
    std::string joined;
    for (const auto& line : q->reasonLines()) joined += (joined.empty() ? "" : "; ") + line;
    reasons[i] = joined;
    saturated[i] = q->counts.saturated_touch_samples + q->counts.saturated_swing_samples;
    at_bound[i] = q->counts.at_bound;
    if (q->counts.chi2_dof_identify >= 0) chi2_i[static_cast<Eigen::Index>(i)] = q->counts.chi2_dof_identify;
    if (q->counts.chi2_dof_calibrate >= 0) chi2_c[static_cast<Eigen::Index>(i)] = q->counts.chi2_dof_calibrate;
  }
  // summary.csv: the same rows, the quality columns appended.
  {
    std::ifstream in(csv_path, std::ios::binary);
    if (!in) throw IoError(csv_path.string() + ": cannot read");
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    if (lines.size() != n + 1) throw IoError(csv_path.string() + format(": expected %zu rows, found %zu", n, lines.size() - 1));
    std::string text = lines[0] + ",quality,quality_reasons,saturated_samples,at_bound,chi2_dof_identify,chi2_dof_calibrate\n";
    for (std::size_t i = 0; i < n; ++i) {
      text += lines[i + 1] + "," + quality[i] + "," + csvField(reasons[i]) + "," + std::to_string(saturated[i]) + "," +
              std::to_string(at_bound[i]) + "," + csvNumber(chi2_i[static_cast<Eigen::Index>(i)]) + "," +
              csvNumber(chi2_c[static_cast<Eigen::Index>(i)]) + "\n";
    }
    // Replaced as every output is: a temporary of its own, removed on a signal, moved into place.
    writeOutputFile(csv_path.string(), text, true);
  }
  g->datasets["quality"] = ResultValue::stringList(quality);
  g->datasets["quality_reasons"] = ResultValue::stringList(reasons);
  g->datasets["saturated_samples"] = ResultValue::integers(saturated, "1");
  g->datasets["at_bound"] = ResultValue::integers(at_bound, "1");
  g->datasets["chi2_dof_identify"] = ResultValue::vector(chi2_i, "1");
  g->datasets["chi2_dof_calibrate"] = ResultValue::vector(chi2_c, "1");
  // The summary as batch (or merge) wrote it has its provenance; an older one gains the process's.
  if (!summary.groups.count("provenance")) summary.groups["provenance"] = processProvenance();
  stampResultRoot(summary);
  forgetInput(h5.string());  // read back above to amend it: this batch's own output
  writeResultFile(h5.string(), summary, true);
  out << format("quality: %d ok, %d warning, %d failed%s\n", counts[0], counts[1], counts[2],
                fail_on == "none" ? "" : (" (--fail-on " + fail_on + ")").c_str());
  for (std::size_t i = 0; i < n; ++i) {
    if (quality[i] == "ok") continue;
    const std::string first = reasons[i].substr(0, reasons[i].find("; "));
    out << "  " << sessions[i] << ": " << quality[i] << ": " << first << "\n";
  }
  const int worst_allowed = fail_on == "warning" ? 0 : fail_on == "failed" ? 1 : 2;
  for (int level = worst_allowed + 1; level <= 2; ++level) {
    if (counts[level] > 0) return 1;
  }
  return 0;
}

}  // namespace kincal::cli
