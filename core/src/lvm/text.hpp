// The pieces of the .lvm and CSV reader share these: the format's tags, the X_Columns names, the
// text helpers (UTF-8, trimming, message quoting, tag and number recognition). core/src/lvm.cpp
// holds the public entry points (kincal/lvm.hpp); the parser is split by concern in core/src/lvm/:
// text.cpp, numbers.hpp (number scanning), parser.hpp (lines, layouts, the parser class),
// header.cpp (file and channel headers, column rows), table.cpp (data rows, table assembly),
// csv.cpp (CSV and the CSV view).
#pragma once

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
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "kincal/lvm.hpp"

namespace kincal::lvm {


constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();

constexpr std::string_view kFileTag = "LabVIEW Measurement";
constexpr std::string_view kEndOfHeader = "***End_of_Header***";
constexpr std::string_view kStartSpecial = "***Start_Special***";
constexpr std::string_view kEndSpecial = "***End_Special***";
constexpr std::string_view kXValue = "X_Value";
constexpr std::string_view kComment = "Comment";

// Tags that start a channel (segment) header; a text line in the data that starts with one of
// these begins a new segment.
constexpr std::string_view kChannelHeaderTags[] = {
    "Channels",     "Notes",       "Samples",  "Date",    "Time",
    "Y_Unit_Label", "X_Dimension", "X0",       "Delta_X", "Test_Name",
    "Test_Numbers", "Test_Series", "UUT_Name", "UUT_M/N", "UUT_Serial_Number",
};

enum class XColumns { kNo, kOne, kMulti };

struct XColumnsName {
  XColumns value;
  std::string_view name;
};
constexpr XColumnsName kXColumnsNames[] = {
    {XColumns::kNo, "No"}, {XColumns::kOne, "One"}, {XColumns::kMulti, "Multi"}};

inline std::string_view xColumnsName(XColumns value) {
  for (const auto& entry : kXColumnsNames) {
    if (entry.value == value) return entry.name;
  }
  return "?";
}

inline std::optional<XColumns> xColumnsFromName(std::string_view name) {
  for (const auto& entry : kXColumnsNames) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// Text helpers (text.cpp).

inline std::string_view trimSpaces(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

bool isValidUtf8(std::string_view s);
// UTF-8 text of a field: kept when it is valid UTF-8, else read as Latin-1.
std::string toUtf8(std::string_view s);
// A cell for a message: quoted, UTF-8, at most ~40 characters.
std::string quoted(std::string_view s);
std::string shortestNumber(double value);
std::string joinQuoted(const std::vector<std::string>& names);
// True when `line` is `tag` followed only by separators or spaces (tags are recognised before the
// file's separator is known, and LabVIEW pads them with separators).
bool isTagLine(std::string_view line, std::string_view tag);
bool isBlank(std::string_view line, char separator);
bool isChannelHeaderTag(std::string_view key);
bool startsWithIgnoreCase(std::string_view s, std::string_view prefix);
// A first cell that is meant as a number (possibly a bad one) rather than a header tag.
bool looksNumeric(std::string_view cell);
// The start of a number cut off by the end of the file (`1.5e`, `-`, `2.`).
bool isUnfinishedNumber(std::string_view cell);

}  // namespace kincal::lvm
