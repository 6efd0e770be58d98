/// @file
/// Reading input files with bounds: every file kincal reads (configs, session.json, truth.json,
/// touch files, recordings, tables, manifests) goes through readInputFile, and every JSON
/// document through parseJsonText / readJsonFile.
///
/// - Only regular files are read (a symbolic link is followed to one): a folder is refused with
///   "is a directory", a device, FIFO or socket with "is not a regular file", before anything is
///   opened for reading, so `/dev/zero` or a FIFO never blocks or fills the memory.
/// - A file larger than the input size limit is refused before it is read. The limit is
///   kDefaultMaxInputBytes (1 GiB); the environment variable `KINCAL_MAX_INPUT_BYTES` (a whole
///   number of bytes, at least 1) sets another. The read stops at the limit even when the file
///   grows while it is read.
/// - A JSON document may nest arrays and objects at most kMaxJsonDepth deep; deeper is refused
///   naming the file and the JSON pointer where the limit was passed. A number outside the range
///   of a double (`1e999`) is refused naming the file, the pointer, the line and the column.
#pragma once

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>

namespace kincal {

/// The input size limit when `KINCAL_MAX_INPUT_BYTES` is not set: 1 GiB.
inline constexpr std::uint64_t kDefaultMaxInputBytes = std::uint64_t{1} << 30;

/// How deep arrays and objects may nest in a JSON input (the top-level value is depth 1).
inline constexpr int kMaxJsonDepth = 100;

/// The input size limit in bytes: `KINCAL_MAX_INPUT_BYTES` when set, else kDefaultMaxInputBytes.
/// Throws InputError when the variable is set but not a whole number >= 1.
std::uint64_t maxInputBytes();

/// Reads a whole regular file (see the file comment). `what` names the file's role in the
/// messages ("the config", "the touch file"; may be empty). Throws IoError naming the file:
/// `PATH: no such file`, `PATH: is a directory; expected ...`, `PATH: is not a regular file (a
/// character device) ...`, `PATH: 2000000 bytes is larger than the input size limit ...`.
std::string readInputFile(const std::string& path, const std::string& what = "");

/// The size of a file that readInputFile would read, checked as it checks (regular file, within
/// the limit) without reading it: for readers that open the file themselves (HDF5). Throws IoError.
std::uint64_t inputFileSize(const std::string& path, const std::string& what = "");

/// Parses JSON text. `where` (the file name) starts every message. Throws ConfigError: `WHERE: not
/// valid JSON: ...` (nlohmann's message, with line and column), `WHERE: /a/b/0 (line 3, column
/// 9): the number 1e999 is out of range; expected a finite number ...`, `WHERE: /a/0/0/...:
/// nested deeper than 100 arrays and objects ...`.
nlohmann::json parseJsonText(const std::string& text, const std::string& where);

/// readInputFile then parseJsonText.
nlohmann::json readJsonFile(const std::string& path, const std::string& what = "");

}  // namespace kincal
