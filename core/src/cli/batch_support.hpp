// What kincal batch, kincal merge and kincal slurm-script share: the sessions of a dataset and
// their ids, the shard a session belongs to, the per-session row (summary.csv's line, kept as
// DIR/rows/ID.json so that a shard's work survives it being killed), the shard manifest and the
// summary files.
#pragma once

#include <cstddef>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace kincal {
class PluginRegistry;
}

namespace kincal::cli {

/// One session of a dataset: its id (the session folder relative to the dataset's folder, with
/// `/`; results are named by it) and its session.json.
struct BatchSession {
  std::string id;
  std::filesystem::path file;
};

/// The sessions of a dataset (a dataset.json, a folder with one, or a folder searched for
/// session.json files), in a stable order. Refuses two sessions with the same id and ids whose
/// result would be one of the batch's own files (summary.h5, rows/, shards/), naming both paths.
std::vector<BatchSession> datasetSessions(const std::filesystem::path& dataset);

/// Shard I of N (0 <= I < N).
struct Shard {
  std::size_t index = 0, count = 1;
  std::string name() const;  ///< "I-of-N", the stem of its files in DIR/shards/
};

/// `I/N`, or `slurm` (SLURM_ARRAY_TASK_ID with SLURM_ARRAY_TASK_COUNT or the array's min/max).
Shard parseShard(const std::string& text);

/// The shard of a session: FNV-1a (64 bit) of its id, modulo the shard count. Depends on the id
/// only, so a shard's sessions do not depend on the other shards or on the order of the dataset.
std::size_t shardOf(const std::string& id, std::size_t count);

/// Provenance every row and manifest carries: the config (its text and sha256), kincal's
/// version and the version of each plugin the config names.
struct BatchProvenance {
  std::string config_text, config_sha256, kincal_version;
  nlohmann::json plugins = nlohmann::json::object();  ///< {"model": "dh6 1.0.0", ...}
  nlohmann::json toJson() const;
  /// The first difference from `other` ("config sha256 ... vs ..."), or "" when they agree.
  std::string differenceFrom(const BatchProvenance& other) const;
  static BatchProvenance fromJson(const nlohmann::json& j, const std::string& where);
};
BatchProvenance batchProvenance(const nlohmann::json& config, PluginRegistry& registry);

/// A CSV field: quoted (quotes doubled, newlines as spaces) when it holds a comma, quote or newline.
std::string csvField(const std::string& s);
/// A CSV number with `digits` significant digits; empty when not finite.
std::string csvNumber(double v, int digits = 10);

/// One line of summary.csv: the session's outcome.
struct BatchRow {
  std::string session, status = "error", message, result;
  std::vector<std::string> length_names;
  std::vector<double> lengths, errors;
  double miss_mm, impact_speed_mps, seconds;
  BatchRow();
};

/// The row as JSON (NaN as null; doubles round-trip exactly) with the provenance.
nlohmann::json rowToJson(const BatchRow& row, const BatchProvenance& provenance);
BatchRow rowFromJson(const nlohmann::json& j, const std::string& where);

/// DIR/rows/ID.json, DIR/shards/I-of-N.json.
std::filesystem::path rowPath(const std::filesystem::path& dir, const std::string& id);
std::filesystem::path manifestPath(const std::filesystem::path& dir, const Shard& shard);

/// Reads and parses a JSON file; InputError naming the file.
nlohmann::json readJsonFile(const std::filesystem::path& path);
/// Writes a file through a temporary of its own in the same folder (created exclusively), renamed
/// over `path` on success; the temporary is removed on failure.
void writeFileAtomically(const std::filesystem::path& path, const std::string& bytes);

/// Writes STEM.csv and STEM.h5 in `dir` (STEM "summary" or "shards/I-of-N"): one row per
/// session in the order given, the length columns of `length_names` (rows without lengths empty).
/// STEM.h5 carries the provenance of the config (configProvenance; `config_file`: where it came
/// from, "" for none).
void writeBatchSummary(const std::filesystem::path& dir, const std::string& stem,
                       std::vector<BatchRow> rows, const std::string& config_text,
                       const std::string& config_file = "");

/// The counts of a set of rows, the line batch and merge print, and the exit code they return
/// (2 when a session failed, 3 when one did not converge or was not identifiable, else 0).
int reportRows(const std::vector<BatchRow>& rows, const std::string& what, const std::string& wrote);

}  // namespace kincal::cli
