/// @file
/// Result files (HDF5, the layout of docs/pipeline.md). A result is held in memory as a tree of
/// groups, attributes and datasets (`ResultGroup`); `writeResultFile` writes any tree and
/// `readResultFile` reads any HDF5 file of numbers and strings back into one, so `kincal check`
/// and `kincal inspect` work on every file kincal writes. Datasets are row-major, carry a
/// `units` attribute, and strings are UTF-8, variable-length (h5py, h5dump and MATLAB read them).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <map>
#include <string>
#include <vector>

namespace kincal {

/// One attribute or dataset: numbers (floating or integer) or strings, of any shape.
struct ResultValue {
  enum class Kind { kNumber, kInteger, kString };
  Kind kind = Kind::kNumber;
  std::vector<std::size_t> dims;     ///< shape; empty = scalar
  std::vector<double> numbers;       ///< kNumber / kInteger values, row-major
  std::vector<std::string> strings;  ///< kString values, row-major
  std::string units;  ///< datasets: the `units` attribute ("" when absent); attributes have none

  /// Number of elements (1 for a scalar).
  std::size_t size() const;
  /// A scalar number / integer / string.
  static ResultValue number(double v);
  static ResultValue integer(long long v);
  static ResultValue text(const std::string& s);
  /// A 1-D dataset of numbers with units.
  static ResultValue vector(const Eigen::VectorXd& v, const std::string& units);
  /// A 1-D attribute or dataset of numbers from a fixed-size vector.
  static ResultValue vector3(const Eigen::Vector3d& v, const std::string& units = "");
  /// A 2-D dataset (rows × cols, written row-major) with units.
  static ResultValue matrix(const Eigen::MatrixXd& m, const std::string& units);
  /// A 1-D dataset of strings.
  static ResultValue stringList(const std::vector<std::string>& s);
  /// A 1-D dataset of integers with units.
  static ResultValue integers(const std::vector<long long>& v, const std::string& units);

  /// The values as a matrix (1-D: a column; scalar: 1 × 1). Throws InputError for strings.
  Eigen::MatrixXd asMatrix() const;
  /// A short text rendering: the scalar, the string, or "[r × c]".
  std::string brief() const;
};

/// A group: attributes, datasets and sub-groups by name.
struct ResultGroup {
  std::map<std::string, ResultValue> attributes;
  std::map<std::string, ResultValue> datasets;
  std::map<std::string, ResultGroup> groups;

  /// The group at `path` ("/a/b", "" or "/" = this one), or nullptr.
  const ResultGroup* group(const std::string& path) const;
  /// The dataset at `path` ("/a/b/name"), or nullptr.
  const ResultValue* dataset(const std::string& path) const;
  /// The attribute `name` of the group at `path`, or nullptr.
  const ResultValue* attribute(const std::string& path, const std::string& name) const;
};

class OutputFile;

/// Writes `root` to `path` as HDF5 through an OutputFile (kincal/output_file.hpp: a unique
/// temporary in the target's folder, moved into place on success and removed on failure or on a
/// signal; an existing `path` only with `force`, and only a regular file that is no input of the
/// run). The file is built in memory by HDF5's core driver and written with plain writes. Throws
/// IoError naming the file with the cause first (`permission denied`, `file too large`), then
/// the object path and the HDF5 error stack.
void writeResultFile(const std::string& path, const ResultGroup& root, bool force);

/// The same into an OutputFile made (and so checked) before the work; commits it.
void writeResultFile(OutputFile& out, const ResultGroup& root);

/// Reads an HDF5 file (groups, datasets, attributes of numbers and strings) into a tree. Throws
/// IoError naming the file, the object and the HDF5 error stack. The file is read in a child
/// process with resource limits (kincal/isolated.hpp; readResultFileInProcess there, the tree sent
/// back through encodeResultTree): a file that crashes libhdf5, or passes a limit, is InputError
/// `PATH: not a readable kincal result (libhdf5 crashed while reading it: SIGSEGV)`.
ResultGroup readResultFile(const std::string& path);

/// What readResultFile does in its child, in this process: for the fuzz harness and the child.
ResultGroup readResultFileInProcess(const std::string& path);

/// A tree as bytes and back (a private format of this build: the answer of a reading child).
/// decodeResultTree throws Error on bytes that are not one.
std::string encodeResultTree(const ResultGroup& root);
ResultGroup decodeResultTree(const std::string& bytes);

/// A tolerance for the values whose path matches `pattern` (a glob: `*` any characters, `?` one;
/// matched against the object path `/group/name`, `/group/@attribute`, and each element's named
/// path `/group/name[label]`): |a − b| ≤ atol + rtol·|b|, in `unit`. The unit must be the
/// value's when that is known (the dataset's `units`, by name for mixed datasets, by suffix for
/// attributes such as `miss_mm`); `where` names the rule in messages (file and JSON pointer).
struct Tolerance {
  std::string pattern, unit, where;
  double atol = 0.0, rtol = 0.0;
};

/// Options of `compareResults`.
struct CompareOptions {
  double rtol = 1e-9;  ///< relative tolerance
  double atol = 1e-9;  ///< absolute tolerance: |a − b| ≤ atol + rtol·|b| agrees
  /// Attributes and datasets left out of the comparison (by name, anywhere): run-dependent.
    std::vector<std::string> ignore = {"created_utc", "seconds", "kincal_version",
                                     // the provenance of the machine and the build (docs/pipeline.md)
                                     "command_line", "host", "git_commit", "git_dirty", "library_versions",
                                     "working_directory", "plugin_files", "plugin_sha256", "files_absolute",
                                     // paths relative to where the result was written, and where
                                     "files_relative", "plugin_files_relative", "config_file",
                                     "config_file_relative", "result_file"};
  /// Path patterns (globs as in Tolerance): when not empty, only matching objects are compared.
  std::vector<std::string> only;
  /// Path patterns left out (a group that matches is left out whole).
  std::vector<std::string> skip;
  /// Per-quantity tolerances; the first that matches a value applies, else atol/rtol.
  std::vector<Tolerance> tolerances;
  /// Attributes that describe how a value was reached rather than the value (reported apart).
  std::vector<std::string> metadata = {"iterations", "evaluations", "termination", "passes",
                                       "solver_version", "sensor_version", "version"};
};

/// What `compareResultTrees` found: differences in values, and in metadata, one line each.
struct CompareReport {
  std::vector<std::string> values, metadata;
};

/// Compares two trees value by value: `/identify/values[forearm]: 315.18 vs 315.19 (|diff| 0.01 >
/// tol 3.2e-07)`, missing objects, shapes, kinds, units. Elements are named where the file
/// names them (estimated names, touch and axis, joint, session, sample); `@config` (JSON) is
/// compared key by key, by JSON pointer. NaN equals NaN. Throws InputError when a tolerance's
/// unit is not the value's.
CompareReport compareResultTrees(const ResultGroup& result, const ResultGroup& golden, const CompareOptions& options);

/// The lines of `compareResultTrees`, values then metadata (empty when they agree).
std::vector<std::string> compareResults(const ResultGroup& result, const ResultGroup& golden,
                                        const CompareOptions& options);

/// Whether `text` matches the glob `pattern` (`*` any characters, `?` one).
bool globMatch(const std::string& pattern, const std::string& text);

}  // namespace kincal
