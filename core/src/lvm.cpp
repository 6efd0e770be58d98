// Reader for LabVIEW measurement files (.lvm) and plain CSV; see kincal/lvm.hpp for the rules.
//
// One pass over the text, line by line, without copying it: lines and cells are string_views,
// numbers go through std::from_chars (a decimal comma is swapped for '.' in a small stack buffer),
// and the only per-row allocations are the column pushes and, when there is one, the comment.
// This file holds the entry points, the file reading and the `--json` view; the parser is in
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

#include "kincal/error.hpp"
#include "kincal/input_file.hpp"
#include "lvm/parser.hpp"

namespace kincal {
namespace {

using namespace lvm;


std::string readWholeFile(const std::string& path) {
  return readInputFile(path);  // regular files only, within the input size limit
}

void appendJsonString(std::string& out, std::string_view raw) {
  const std::string text = toUtf8(raw);
  out.push_back('"');
  for (const char c : text) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\b':
        out += "\\b";
        break;
      case '\f':
        out += "\\f";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\r':
        out += "\\r";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char escape[8];
          std::snprintf(escape, sizeof escape, "\\u%04x", static_cast<unsigned>(c));
          out += escape;
        } else {
          out.push_back(c);
        }
    }
  }
  out.push_back('"');
}

void appendJsonNumber(std::string& out, double value) {
  if (!std::isfinite(value)) {
    out += "null";
    return;
  }
  out += shortestNumber(value);
}


}  // namespace

using namespace lvm;


std::vector<std::string> LvmOptions::validate() const {
  std::vector<std::string> problems;
  if (default_decimal_separator != '.' && default_decimal_separator != ',') {
    problems.push_back(
        "LvmOptions::default_decimal_separator: unsupported value; expected \".\" "
        "or \",\", got " +
        quoted(std::string(1, default_decimal_separator)));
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
  std::string out = "{\"format\": ";
  appendJsonString(out, table.format);
  out += ", \"segments\": " + std::to_string(table.segments);
  out += ", \"decimal_separator\": ";
  appendJsonString(out, std::string(1, table.decimal_separator));
  out += ", \"x_columns\": ";
  appendJsonString(out, table.x_columns);
  out += ", \"channels\": [";
  for (std::size_t k = 0; k < table.channels.size(); ++k) {
    const LvmChannel& channel = table.channels[k];
    if (k > 0) out += ", ";
    out += "{\"name\": ";
    appendJsonString(out, channel.name);
    out += ", \"unit\": ";
    appendJsonString(out, channel.unit);
    out += ", \"samples\": " + std::to_string(channel.samples);
    out += ", \"delta_x\": ";
    appendJsonNumber(out, channel.delta_x);
    out += "}";
  }
  out += "]}\n";
  return out;
}

}  // namespace kincal
