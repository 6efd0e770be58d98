// Reader for LabVIEW measurement files (.lvm) and plain CSV; see kincal/lvm.hpp for the rules.
//
// One pass over the text, line by line, without copying it: lines and cells are string_views,
// numbers go through std::from_chars (a decimal comma is swapped for '.' in a small stack buffer),
// and the only per-row allocations are the column pushes and, when there is one, the comment.
// This file holds the entry points, the file reading and the `--json` view (nlohmann/json); the parser is in
// core/src/lvm/ (text.cpp, numbers.hpp, parser.hpp, header.cpp, table.cpp, csv.cpp).
#include "kincal/lvm.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <optional>
#include <system_error>
#include <utility>

#include <nlohmann/json.hpp>

#include "kincal/error.hpp"
#include "kincal/input_file.hpp"
#include "lvm/parser.hpp"

namespace kincal {
namespace {

using namespace lvm;


std::string readWholeFile(const std::string& path) {
  return readInputFile(path);  // regular files only, within the input size limit
}

}  // namespace

using namespace lvm;


std::vector<std::string> LvmOptions::validate() const {
  std::vector<std::string> problems;
  if (default_decimal_separator != '.' && default_decimal_separator != ',') {
    problems.push_back(
        "LvmOptions::default_decimal_separator: unsupported value; expected \".\" "
        "or \",\", got " +
        lvm::quoted(std::string(1, default_decimal_separator)));
  }
  return problems;
}

LvmTable parseLvm(std::string_view text, const std::string& source_name,
                  const LvmOptions& options) {
  return TableParser(text, source_name, options, false).run();
}

LvmTable readLvm(const std::string& path, const LvmOptions& options) {
  const std::string text = readWholeFile(path);
  return parseLvm(text, path, options);
}

LvmTable parseCsv(std::string_view text, const std::string& source_name,
                  const LvmOptions& options) {
  return TableParser(text, source_name, options, true).run();
}

LvmTable readCsv(const std::string& path, const LvmOptions& options) {
  const std::string text = readWholeFile(path);
  return parseCsv(text, path, options);
}


std::string lvmToJson(const LvmTable& table) {
  // The style of every --json output (nlohmann/json, one line, keys in this order); text as UTF-8
  // (non-UTF-8 bytes read as Latin-1), a non-finite number as null.
  using Json = nlohmann::ordered_json;
  Json out;
  out["format"] = toUtf8(table.format);
  out["segments"] = table.segments;
  out["decimal_separator"] = std::string(1, table.decimal_separator);
  out["x_columns"] = toUtf8(table.x_columns);
  out["channels"] = Json::array();
  for (const LvmChannel& channel : table.channels) {
    out["channels"].push_back({{"name", toUtf8(channel.name)},
                               {"unit", toUtf8(channel.unit)},
                               {"samples", channel.samples},
                               {"delta_x", std::isfinite(channel.delta_x) ? Json(channel.delta_x) : Json()}});
  }
  return out.dump() + "\n";
}

}  // namespace kincal
