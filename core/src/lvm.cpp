// Reader for LabVIEW measurement files (.lvm) and plain CSV; see kincal/lvm.hpp for the rules.
//
// One pass over the text, line by line, without copying it: lines and cells are string_views,
// numbers go through std::from_chars (a decimal comma is swapped for '.' in a small stack buffer),
// and the only per-row allocations are the column pushes and, when there is one, the comment.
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

namespace kincal {
namespace {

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

std::string_view xColumnsName(XColumns value) {
  for (const auto& entry : kXColumnsNames) {
    if (entry.value == value) return entry.name;
  }
  return "?";
}

std::optional<XColumns> xColumnsFromName(std::string_view name) {
  for (const auto& entry : kXColumnsNames) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// Text helpers.

bool isValidUtf8(std::string_view s) {
  std::size_t i = 0;
  const std::size_t n = s.size();
  while (i < n) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      ++i;
      continue;
    }
    std::size_t length = 0;
    std::uint32_t code = 0;
    if (c >= 0xC2 && c <= 0xDF) {
      length = 2;
      code = c & 0x1Fu;
    } else if (c >= 0xE0 && c <= 0xEF) {
      length = 3;
      code = c & 0x0Fu;
    } else if (c >= 0xF0 && c <= 0xF4) {
      length = 4;
      code = c & 0x07u;
    } else {
      return false;
    }
    if (i + length > n) return false;
    for (std::size_t k = 1; k < length; ++k) {
      const auto d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0u) != 0x80u) return false;
      code = (code << 6) | (d & 0x3Fu);
    }
    if ((length == 3 && code < 0x800) || (length == 4 && (code < 0x10000 || code > 0x10FFFF)) ||
        (code >= 0xD800 && code <= 0xDFFF)) {
      return false;
    }
    i += length;
  }
  return true;
}

// UTF-8 text of a field: kept when it is valid UTF-8, else read as Latin-1.
std::string toUtf8(std::string_view s) {
  bool ascii = true;
  for (const char c : s) {
    if (static_cast<unsigned char>(c) >= 0x80) {
      ascii = false;
      break;
    }
  }
  if (ascii || isValidUtf8(s)) return std::string(s);
  std::string out;
  out.reserve(s.size() + s.size() / 4);
  for (const char c : s) {
    const auto b = static_cast<unsigned char>(c);
    if (b < 0x80) {
      out.push_back(c);
    } else {
      out.push_back(static_cast<char>(0xC0u | (b >> 6)));
      out.push_back(static_cast<char>(0x80u | (b & 0x3Fu)));
    }
  }
  return out;
}

std::string_view trimSpaces(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// A cell for a message: quoted, UTF-8, at most ~40 characters.
std::string quoted(std::string_view s) {
  std::string text = toUtf8(s);
  constexpr std::size_t kMax = 40;
  if (text.size() > kMax) {
    std::size_t cut = kMax;
    while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0u) == 0x80u) --cut;
    text.resize(cut);
    text += "...";
  }
  return "\"" + text + "\"";
}

std::string shortestNumber(double value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  return std::string(buffer, result.ptr);
}

std::string joinQuoted(const std::vector<std::string>& names) {
  std::string out;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (i > 0) out += ", ";
    out += quoted(names[i]);
  }
  return out;
}

// True when `line` is `tag` followed only by separators or spaces (tags are recognised before the
// file's separator is known, and LabVIEW pads them with separators).
bool isTagLine(std::string_view line, std::string_view tag) {
  if (line.size() < tag.size() || line.compare(0, tag.size(), tag) != 0) return false;
  for (std::size_t i = tag.size(); i < line.size(); ++i) {
    const char c = line[i];
    if (c != '\t' && c != ',' && c != ' ') return false;
  }
  return true;
}

bool isBlank(std::string_view line, char separator) {
  for (const char c : line) {
    if (c != separator && c != ' ' && c != '\t') return false;
  }
  return true;
}

bool isChannelHeaderTag(std::string_view key) {
  return std::find(std::begin(kChannelHeaderTags), std::end(kChannelHeaderTags), key) !=
         std::end(kChannelHeaderTags);
}

bool startsWithIgnoreCase(std::string_view s, std::string_view prefix) {
  if (s.size() < prefix.size()) return false;
  for (std::size_t i = 0; i < prefix.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[i])) != prefix[i]) return false;
  }
  return true;
}

// A first cell that is meant as a number (possibly a bad one) rather than a header tag.
bool looksNumeric(std::string_view cell) {
  cell = trimSpaces(cell);
  if (cell.empty()) return true;
  const char c = cell.front();
  if ((c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.' || c == ',') return true;
  return startsWithIgnoreCase(cell, "nan") || startsWithIgnoreCase(cell, "inf");
}

// The start of a number cut off by the end of the file (`1.5e`, `-`, `2.`).
bool isUnfinishedNumber(std::string_view cell) {
  cell = trimSpaces(cell);
  if (cell.empty()) return false;
  for (const char c : cell) {
    if (!((c >= '0' && c <= '9') || c == '+' || c == '-' || c == '.' || c == ',' || c == 'e' ||
          c == 'E')) {
      return false;
    }
  }
  const char last = cell.back();
  return last == 'e' || last == 'E' || last == '+' || last == '-' || last == '.';
}

enum class NumberStatus { kOk, kEmpty, kBad, kNonFinite, kOutOfRange };

// The cells of a recording are mostly plain decimals (ADC counts, times): `[-]digits[.digits]`
// with at most 19 digits, a mantissa m ≤ 2^53 and k ≤ 22 digits after the point. Their value is
// m / 10^k: one correctly rounded division of two exact doubles (Clinger's fast path), so the
// value from_chars gives, for a third of its cost. False for anything else (from_chars decides).
inline bool parsePlainDecimal(const char* first, const char* last, char decimal, double& value) {
  static constexpr double kPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                                        1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const bool negative = first != last && *first == '-';
  if (negative) ++first;
  if (last - first > 20) return false;  // more than 19 digits and a point
  std::uint64_t mantissa = 0;
  const char* p = first;
  while (p != last && static_cast<unsigned char>(*p - '0') < 10) mantissa = mantissa * 10 + static_cast<unsigned char>(*p++ - '0');
  std::ptrdiff_t digits = p - first, fraction = 0;
  if (p != last && *p == decimal) {
    const char* start = ++p;
    while (p != last && static_cast<unsigned char>(*p - '0') < 10) mantissa = mantissa * 10 + static_cast<unsigned char>(*p++ - '0');
    fraction = p - start;
    digits += fraction;
  }
  if (p != last || digits == 0 || digits > 19 || mantissa > (std::uint64_t{1} << 53) || fraction > 22) return false;
  const double magnitude = static_cast<double>(mantissa) / kPow10[fraction];
  value = negative ? -magnitude : magnitude;
  return true;
}

// Parses one cell. Empty cells give NaN and kEmpty. `decimal` is '.' or ','.
inline NumberStatus parseNumber(std::string_view cell, char decimal, double& value) {
  const char* first = cell.data();
  const char* last = first + cell.size();
  while (first != last && (*first == ' ' || *first == '\t')) ++first;
  while (first != last && (last[-1] == ' ' || last[-1] == '\t')) --last;
  if (first == last) {
    value = kNaN;
    return NumberStatus::kEmpty;
  }
  if (*first == '+') {  // from_chars does not take a leading '+'
    ++first;
    if (first == last || *first == '+' || *first == '-') return NumberStatus::kBad;
  }
  if (parsePlainDecimal(first, last, decimal, value)) return NumberStatus::kOk;
  char buffer[64];
  std::string long_buffer;
  if (decimal == ',') {
    const auto length = static_cast<std::size_t>(last - first);
    char* out = buffer;
    if (length > sizeof buffer) {
      long_buffer.resize(length);
      out = long_buffer.data();
    }
    for (std::size_t i = 0; i < length; ++i) {
      const char c = first[i];
      if (c == '.') return NumberStatus::kBad;
      out[i] = c == ',' ? '.' : c;
    }
    first = out;
    last = out + length;
  }
  const auto result = std::from_chars(first, last, value, std::chars_format::general);
  if (result.ec == std::errc::result_out_of_range) return NumberStatus::kOutOfRange;
  if (result.ec != std::errc() || result.ptr != last) return NumberStatus::kBad;
  if (!std::isfinite(value)) return NumberStatus::kNonFinite;
  return NumberStatus::kOk;
}

bool parseWholeNumber(std::string_view cell, std::size_t& value) {
  cell = trimSpaces(cell);
  if (cell.empty()) return false;
  const auto result = std::from_chars(cell.data(), cell.data() + cell.size(), value);
  return result.ec == std::errc() && result.ptr == cell.data() + cell.size();
}

void splitCells(std::string_view line, char separator, std::vector<std::string_view>& cells) {
  cells.clear();
  std::size_t start = 0;
  while (true) {
    if (start >= line.size()) {
      cells.emplace_back();
      return;
    }
    const void* hit = std::memchr(line.data() + start, separator, line.size() - start);
    if (hit == nullptr) {
      cells.push_back(line.substr(start));
      return;
    }
    const auto position = static_cast<std::size_t>(static_cast<const char*>(hit) - line.data());
    cells.push_back(line.substr(start, position - start));
    start = position + 1;
  }
}

// ---------------------------------------------------------------------------------------------
// Lines.

struct Line {
  std::string_view text;
  std::size_t number = 0;
  bool terminated = false;  // ended with a line break (false only for an unterminated last line)
};

class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {
    // Old Mac files end lines with a bare CR.
    if (!text.empty() && std::memchr(text.data(), '\n', text.size()) == nullptr &&
        std::memchr(text.data(), '\r', text.size()) != nullptr) {
      terminator_ = '\r';
    }
  }

  bool next(Line& line) {
    if (position_ >= text_.size()) return false;
    const char* start = text_.data() + position_;
    const std::size_t left = text_.size() - position_;
    const void* hit = std::memchr(start, terminator_, left);
    std::size_t length = left;
    line.terminated = hit != nullptr;
    if (hit != nullptr) {
      length = static_cast<std::size_t>(static_cast<const char*>(hit) - start);
      position_ += length + 1;
    } else {
      position_ = text_.size();
    }
    if (length > 0 && start[length - 1] == '\r') --length;
    line.text = std::string_view(start, length);
    line.number = ++number_;
    return true;
  }

  std::size_t lastNumber() const { return number_; }

 private:
  std::string_view text_;
  std::size_t position_ = 0;
  std::size_t number_ = 0;
  char terminator_ = '\n';
};

// ---------------------------------------------------------------------------------------------
// The parser.

// How the cells of a data row map to output columns.
struct Layout {
  std::vector<std::string> names;    // per data cell, file order (Comment excluded)
  std::vector<std::size_t> target;   // per data cell: output column, kNone = must be empty
  std::vector<char> is_x;            // per data cell: an X (time) column
  std::vector<std::size_t> y_cells;  // per channel: its data cell
  std::vector<std::size_t> x_cell;   // per channel: its X cell, kNone without
  bool has_comment = false;
  XColumns x_columns = XColumns::kOne;
  std::size_t line = 0;  // the column row, or the first data row for a header-less layout
  bool from_column_row = true;
  bool inferred_one = false;  // no file header, one leading X_Value: may turn out to be No
  bool bare = false;          // no names at all: numeric rows only
};

struct ChannelHeaderRow {
  std::string key;
  std::vector<std::string> cells;  // cells[0] is the key; cells[c] belongs to column c
  std::size_t line = 0;
};

struct ChannelHeader {
  std::size_t first_line = 0;
  std::size_t end_line = 0;
  std::vector<ChannelHeaderRow> rows;
};

struct ChannelInfo {
  std::string unit;
  bool unit_set = false;
  std::size_t unit_segment = 0;
  double x0 = 0;
  bool x0_set = false;
  double delta_x = 0;
  bool delta_x_set = false;
  bool delta_x_has_samples = false;
  std::size_t delta_x_segment = 0;
  std::size_t header_samples = 0;
  std::map<std::string, std::string> properties;
};

enum class State { kStart, kAfterFileHeader, kAwaitColumnRow, kData };

class TableParser {
 public:
  TableParser(std::string_view text, const std::string& source, const LvmOptions& options, bool csv)
      : text_(text), source_(source), options_(options), csv_(csv), reader_(text) {
    const std::vector<std::string> problems = options.validate();
    if (!problems.empty()) {
      std::string message;
      for (const auto& problem : problems) {
        if (!message.empty()) message += "; ";
        message += problem;
      }
      throw InputError(message);
    }
    if (text_.size() >= 3 && text_.compare(0, 3, "\xEF\xBB\xBF") == 0) {
      text_.remove_prefix(3);
      reader_ = LineReader(text_);
    }
    decimal_ = csv ? '.' : options.default_decimal_separator;
    separator_ = csv ? ',' : '\t';
  }

  LvmTable run() {
    if (csv_) {
      runCsv();
    } else {
      runLvm();
    }
    return finish();
  }

 private:
  // ----- messages
  std::string at(std::size_t line) const { return source_ + ":" + std::to_string(line); }

  std::string cellLabel(std::size_t cell) const {
    std::string name;
    if (cell < layout_.names.size()) {
      name = layout_.names[cell];
    } else if (layout_.has_comment && cell == layout_.names.size()) {
      name = kComment;
    }
    return "column " + std::to_string(cell + 1) + " " + quoted(name);
  }

  std::string separatorWord() const { return separator_ == ',' ? "commas" : "tabs"; }

  [[noreturn]] void fail(std::size_t line, const std::string& what) const {
    throw InputError(at(line) + ": " + what);
  }

  // ----- CSV
  void splitCsv(std::string_view line, std::size_t number) {
    if (std::memchr(line.data(), '"', line.size()) == nullptr) {
      splitCells(line, ',', cells_);
      return;
    }
    csv_storage_.clear();
    std::size_t i = 0;
    while (true) {
      std::string cell;
      if (i < line.size() && line[i] == '"') {
        const std::size_t column = csv_storage_.size() + 1;
        ++i;
        bool closed = false;
        while (i < line.size()) {
          if (line[i] == '"') {
            if (i + 1 < line.size() && line[i + 1] == '"') {
              cell.push_back('"');
              i += 2;
              continue;
            }
            ++i;
            closed = true;
            break;
          }
          cell.push_back(line[i++]);
        }
        if (!closed) {
          fail(number, "column " + std::to_string(column) +
                           ": unterminated quoted cell; expected a closing '\"' before the end of "
                           "the line (hint: line breaks inside quoted cells are not supported)");
        }
        if (i < line.size() && line[i] != ',') {
          fail(number, "column " + std::to_string(column) +
                           ": text after a closing quote; expected ',' or the end of the line, "
                           "got " +
                           quoted(line.substr(i, 1)));
        }
      } else {
        const std::size_t end = std::min(line.find(',', i), line.size());
        cell.assign(line.substr(i, end - i));
        i = end;
      }
      csv_storage_.push_back(std::move(cell));
      if (i >= line.size()) break;
      ++i;  // the comma
      if (i == line.size()) {
        csv_storage_.emplace_back();
        break;
      }
    }
    cells_.clear();
    for (const auto& cell : csv_storage_) cells_.emplace_back(cell);
  }

  static bool isTimeName(std::string_view name) {
    name = trimSpaces(name);
    if (name == kXValue) return true;
    if (name.size() == 1 && (name[0] == 't' || name[0] == 'T')) return true;
    if (!startsWithIgnoreCase(name, "time")) return false;
    if (name.size() == 4) return true;
    return std::isalpha(static_cast<unsigned char>(name[4])) == 0;
  }

  static bool fitsMulti(const std::vector<std::string>& names) {
    if (names.size() < 4 || names.size() % 2 != 0) return false;
    for (std::size_t i = 0; i < names.size(); ++i) {
      if ((i % 2 == 0) != (names[i] == kXValue)) return false;
    }
    return true;
  }

  void runCsv() {
    Line line;
    bool header_found = false;
    while (reader_.next(line)) {
      if (isBlank(line.text, ',')) continue;
      splitCsv(line.text, line.number);
      if (!header_found) {
        header_found = true;
        csvHeader(line);
        continue;
      }
      dataRow(line);
    }
    if (!header_found) {
      if (text_.empty()) {
        throw InputError(source_ +
                         ": empty file; expected a header row of column names, got 0 "
                         "bytes");
      }
      throw InputError(source_ +
                       ": no header row; expected a header row of column names, got "
                       "only blank lines");
    }
  }

  void csvHeader(const Line& line) {
    std::vector<std::string> names;
    for (const auto cell : cells_) names.push_back(toUtf8(trimSpaces(cell)));
    while (!names.empty() && names.back().empty()) names.pop_back();
    bool all_numeric = true;
    for (const auto& name : names) {
      double value = 0;
      if (parseNumber(name, '.', value) != NumberStatus::kOk) all_numeric = false;
    }
    if (all_numeric) {
      fail(line.number, "no header row; expected column names in the first row, got " +
                            quoted(names.front()) + (names.size() > 1 ? ", ..." : "") +
                            " (hint: add a first row naming the columns)");
    }
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i].empty()) {
        fail(line.number,
             "column " + std::to_string(i + 1) + " has no name; expected a name in the header row");
      }
    }
    bool has_comment = false;
    if (names.size() > 1 && names.back() == kComment) {
      has_comment = true;
      names.pop_back();
    }
    XColumns mode = XColumns::kNo;
    if (fitsMulti(names)) {
      mode = XColumns::kMulti;
    } else if (isTimeName(names.front())) {
      mode = XColumns::kOne;
    }
    Layout layout = makeLayout(std::move(names), has_comment, mode, false, line.number);
    startSegment(std::move(layout), nullptr);
  }

  // ----- LVM
  void runLvm() {
    Line line;
    while (reader_.next(line)) {
      if (isBlank(line.text, separator_)) {
        previous_blank_ = true;
        continue;
      }
      if (isTagLine(line.text, kStartSpecial)) {
        skipSpecial(line);
        continue;
      }
      if (state_ == State::kAwaitColumnRow) {
        splitCells(line.text, separator_, cells_);
        if (trimSpaces(cells_[0]) != kXValue) missingColumnRow(line.number, firstText());
        columnRow(line);
        continue;
      }
      if (isTagLine(line.text, kFileTag)) {
        fileHeader(line);
        previous_blank_ = false;
        continue;
      }
      if (isTagLine(line.text, kEndOfHeader)) {
        fail(line.number,
             "unexpected ***End_of_Header***; expected it only at the end of a file "
             "header or a channel header");
      }
      splitCells(line.text, separator_, cells_);
      const std::string_view first = trimSpaces(cells_[0]);
      if (first == kXValue) {
        columnRow(line);
      } else if (looksNumeric(first)) {
        if (!have_layout_) headerlessLayout(line);
        dataRow(line);
      } else if (state_ == State::kStart && !isChannelHeaderTag(first)) {
        fail(line.number,
             "not a LabVIEW measurement file; expected \"LabVIEW Measurement\", a "
             "column row starting with X_Value or numeric rows, got " +
                 quoted(first));
      } else if (state_ == State::kStart || state_ == State::kAfterFileHeader ||
                 isChannelHeaderTag(first) || previous_blank_) {
        channelHeader(line);
      } else {
        dataRow(line);  // text where a number belongs: reports the cell
      }
      previous_blank_ = false;
    }
    if (state_ == State::kAwaitColumnRow) missingColumnRow(pending_->end_line, std::nullopt);
    if (!have_layout_) {
      if (file_header_seen_) {
        fail(file_header_end_line_,
             "no data; expected a channel header, a column row or numeric "
             "rows after the file header, got the end of the file");
      }
      if (text_.empty()) {
        throw InputError(source_ +
                         ": empty file; expected a LabVIEW measurement file or numeric "
                         "rows, got 0 bytes");
      }
      throw InputError(source_ +
                       ": no data; expected a LabVIEW measurement file or numeric rows, "
                       "got only blank lines");
    }
  }

  std::string firstText() const {
    for (const auto cell : cells_) {
      if (!trimSpaces(cell).empty()) return quoted(trimSpaces(cell));
    }
    return "\"\"";
  }

  [[noreturn]] void missingColumnRow(std::size_t line, std::optional<std::string> got) const {
    fail(line,
         "missing column-name row; expected a row starting with X_Value after the channel "
         "header ending on line " +
             std::to_string(pending_->end_line) + ", got " +
             (got ? *got : std::string("the end of the file")));
  }

  void skipSpecial(const Line& start) {
    Line line;
    while (reader_.next(line)) {
      if (isTagLine(line.text, kEndSpecial)) return;
    }
    fail(start.number,
         "***Start_Special*** block has no ***End_Special***; expected it before the "
         "end of the file");
  }

  void fileHeader(const Line& start) {
    std::vector<Line> lines;
    Line line;
    bool ended = false;
    std::size_t end_line = 0;
    while (reader_.next(line)) {
      if (isTagLine(line.text, kEndOfHeader)) {
        ended = true;
        end_line = line.number;
        break;
      }
      if (isTagLine(line.text, kStartSpecial)) {
        skipSpecial(line);
        continue;
      }
      if (isBlank(line.text, '\t') || isBlank(line.text, ',')) continue;
      lines.push_back(line);
    }
    if (!ended) {
      fail(start.number,
           "file header has no ***End_of_Header***; expected it before the end of "
           "the file");
    }

    // The separator decides how to split the header, so find it first: tags hold no tab or comma.
    char separator =
        start.text.size() > kFileTag.size() && start.text[kFileTag.size()] == ',' ? ',' : '\t';
    for (const auto& header_line : lines) {
      const std::string_view text = header_line.text;
      constexpr std::string_view kTag = "Separator";
      if (text.size() > kTag.size() && text.compare(0, kTag.size(), kTag) == 0 &&
          (text[kTag.size()] == '\t' || text[kTag.size()] == ',')) {
        std::string_view value = text.substr(kTag.size() + 1);
        value = value.substr(0, std::min(value.find_first_of("\t,"), value.size()));
        value = trimSpaces(value);
        if (value == "Tab") {
          separator = '\t';
        } else if (value == "Comma") {
          separator = ',';
        } else {
          fail(header_line.number,
               "unsupported Separator; expected Tab or Comma, got " + quoted(value));
        }
      }
    }

    std::map<std::string, std::string> values;
    std::map<std::string, std::size_t> value_lines;
    char decimal = separator == ',' ? '.' : options_.default_decimal_separator;
    XColumns x_columns = XColumns::kOne;
    bool multi_headings = false;
    for (const auto& header_line : lines) {
      splitCells(header_line.text, separator, cells_);
      const std::string key(trimSpaces(cells_[0]));
      const std::string_view value = cells_.size() > 1 ? trimSpaces(cells_[1]) : std::string_view();
      values[toUtf8(key)] = toUtf8(value);
      value_lines[key] = header_line.number;
      if (key == "Decimal_Separator") {
        if (separator == ',' && cells_.size() > 2 && value.empty()) {
          fail(header_line.number,
               "Decimal_Separator \",\" cannot be used with Separator Comma; expected \".\"");
        }
        if (value != "." && value != ",") {
          fail(header_line.number,
               "unsupported Decimal_Separator; expected \".\" or \",\", got " + quoted(value));
        }
        decimal = value[0];
      } else if (key == "X_Columns") {
        const auto parsed = xColumnsFromName(value);
        if (!parsed) {
          fail(header_line.number,
               "unsupported X_Columns; expected One, No or Multi, got " + quoted(value));
        }
        x_columns = *parsed;
      } else if (key == "Multi_Headings") {
        if (value != "Yes" && value != "No") {
          fail(header_line.number,
               "unsupported Multi_Headings; expected Yes or No, got " + quoted(value));
        }
        multi_headings = value == "Yes";
      }
    }

    if (file_header_seen_) {
      // A second file header (files appended to each other) must read the same way.
      const auto lineOf = [&](const char* key) {
        const auto found = value_lines.find(key);
        return found != value_lines.end() ? found->second : start.number;
      };
      const auto changed = [&](const char* key, const std::string& expected,
                               const std::string& got) {
        fail(lineOf(key), std::string("second file header changes ") + key + "; expected " +
                              expected + " as in the file header on line " +
                              std::to_string(file_header_line_) + ", got " + got);
      };
      if (separator != separator_) {
        changed("Separator", separator_ == ',' ? "Comma" : "Tab",
                separator == ',' ? "Comma" : "Tab");
      }
      if (decimal != decimal_) {
        changed("Decimal_Separator", quoted(std::string(1, decimal_)),
                quoted(std::string(1, decimal)));
      }
      if (x_columns != x_columns_) {
        changed("X_Columns", std::string(xColumnsName(x_columns_)),
                std::string(xColumnsName(x_columns)));
      }
    } else {
      file_header_seen_ = true;
      file_header_line_ = start.number;
      header_ = std::move(values);
      separator_ = separator;
      decimal_ = decimal;
      x_columns_ = x_columns;
      multi_headings_ = multi_headings;
    }
    file_header_end_line_ = end_line;
    state_ = State::kAfterFileHeader;
  }

  void channelHeader(const Line& start) {
    ChannelHeader header;
    header.first_line = start.number;
    const auto addRow = [&](std::size_t number) {
      ChannelHeaderRow row;
      row.key = std::string(trimSpaces(cells_[0]));
      for (const auto cell : cells_) row.cells.emplace_back(cell);
      row.line = number;
      header.rows.push_back(std::move(row));
    };
    addRow(start.number);
    const std::string no_end = "channel header has no ***End_of_Header***; expected it before ";
    Line line;
    while (reader_.next(line)) {
      if (isBlank(line.text, separator_)) continue;
      if (isTagLine(line.text, kEndOfHeader)) {
        header.end_line = line.number;
        pending_ = std::move(header);
        state_ = State::kAwaitColumnRow;
        return;
      }
      if (isTagLine(line.text, kStartSpecial)) {
        skipSpecial(line);
        continue;
      }
      if (isTagLine(line.text, kFileTag)) {
        fail(start.number, no_end + "the file header on line " + std::to_string(line.number));
      }
      splitCells(line.text, separator_, cells_);
      const std::string_view first = trimSpaces(cells_[0]);
      if (first == kXValue) {
        fail(start.number, no_end + "the column row on line " + std::to_string(line.number));
      }
      if (looksNumeric(first)) {
        fail(start.number, no_end + "the data row on line " + std::to_string(line.number) +
                               ", got " + firstText() + " (hint: if line " +
                               std::to_string(start.number) +
                               " is data, its first cell is not a number)");
      }
      addRow(line.number);
    }
    fail(start.number, no_end + "the end of the file");
  }

  void columnRow(const Line& line) {
    std::vector<std::string> names;
    for (const auto cell : cells_) names.push_back(toUtf8(cell));
    while (!names.empty() && trimSpaces(names.back()).empty()) names.pop_back();
    for (auto& name : names) {
      if (trimSpaces(name) == kXValue) name = std::string(kXValue);
    }
    bool has_comment = false;
    if (names.size() > 1 && trimSpaces(names.back()) == kComment) {
      has_comment = true;
      names.pop_back();
    }
    XColumns mode = x_columns_;
    bool inferred_one = false;
    if (file_header_seen_) {
      checkColumnRow(names, mode, line.number, false);
    } else if (fitsMulti(names)) {
      mode = XColumns::kMulti;
    } else {
      checkColumnRow(names, XColumns::kOne, line.number, true);
      mode = XColumns::kOne;
      inferred_one = true;
    }
    Layout layout = makeLayout(std::move(names), has_comment, mode, true, line.number);
    layout.inferred_one = inferred_one;
    std::optional<ChannelHeader> header = std::move(pending_);
    pending_.reset();
    startSegment(std::move(layout), header ? &*header : nullptr);
    state_ = State::kData;
  }

  void checkColumnRow(const std::vector<std::string>& names, XColumns mode, std::size_t line,
                      bool inferred) const {
    if (mode == XColumns::kMulti) {
      for (std::size_t i = 0; i < names.size(); ++i) {
        const bool want_x = i % 2 == 0;
        if (want_x && names[i] != kXValue) {
          fail(line,
               "column row does not fit X_Columns Multi; expected X_Value before each "
               "channel, got " +
                   quoted(names[i]) + " in column " + std::to_string(i + 1));
        }
        if (!want_x && names[i] == kXValue) {
          fail(line,
               "column row does not fit X_Columns Multi; expected a channel after X_Value, "
               "got X_Value in column " +
                   std::to_string(i + 1));
        }
      }
      if (names.size() % 2 == 1) {
        fail(line,
             "column row does not fit X_Columns Multi; expected a channel after X_Value in "
             "column " +
                 std::to_string(names.size()) + ", got the end of the row");
      }
      return;
    }
    for (std::size_t i = 1; i < names.size(); ++i) {
      if (names[i] == kXValue) {
        if (inferred) {
          fail(line,
               "column row fits no X_Columns layout; expected X_Value in column 1 only or "
               "before each channel, got X_Value in column " +
                   std::to_string(i + 1));
        }
        fail(line, "column row does not fit X_Columns " + std::string(xColumnsName(mode)) +
                       "; expected X_Value in column 1 only, got X_Value in column " +
                       std::to_string(i + 1));
      }
    }
  }

  // Names for columns without a column row: X_Value for X cells, Untitled, Untitled 1, … else.
  static std::string untitled(std::size_t index) {
    return index == 0 ? std::string("Untitled") : "Untitled " + std::to_string(index);
  }

  void headerlessLayout(const Line& line) {
    const std::size_t count = cells_.size();
    std::vector<std::string> names;
    XColumns mode = XColumns::kNo;
    bool bare = false;
    if (!file_header_seen_) {
      bare = true;
      for (std::size_t i = 0; i < count; ++i) names.push_back(untitled(i));
    } else {
      mode = x_columns_;
      std::size_t channel = 0;
      for (std::size_t i = 0; i < count; ++i) {
        const bool x = mode == XColumns::kMulti ? i % 2 == 0 : i == 0;
        names.push_back(x ? std::string(kXValue) : untitled(channel++));
      }
      if (mode == XColumns::kMulti && count % 2 == 1) {
        fail(line.number,
             "data row does not fit X_Columns Multi; expected an even number of "
             "cells (X and Y per channel), got " +
                 std::to_string(count));
      }
    }
    Layout layout = makeLayout(std::move(names), false, mode, !bare, line.number);
    layout.from_column_row = false;
    layout.bare = bare;
    startSegment(std::move(layout), nullptr);
    state_ = State::kData;
  }

  static Layout makeLayout(std::vector<std::string> names, bool has_comment, XColumns mode,
                           bool no_mode_has_x_cell, std::size_t line) {
    Layout layout;
    layout.has_comment = has_comment;
    layout.x_columns = mode;
    layout.line = line;
    std::size_t next_target = 0;
    std::size_t last_x = kNone;
    for (std::size_t i = 0; i < names.size(); ++i) {
      bool x = false;
      bool must_be_empty = false;
      if (mode == XColumns::kOne) {
        x = i == 0;
      } else if (mode == XColumns::kMulti) {
        x = i % 2 == 0;
      } else if (no_mode_has_x_cell) {
        must_be_empty = i == 0;
      }
      layout.is_x.push_back(x ? 1 : 0);
      layout.target.push_back(must_be_empty ? kNone : next_target++);
      if (x) {
        last_x = i;
      } else if (!must_be_empty) {
        layout.y_cells.push_back(i);
        layout.x_cell.push_back(last_x);
      }
    }
    layout.names = std::move(names);
    return layout;
  }

  std::size_t outputColumns(const Layout& layout) const {
    std::size_t count = 0;
    for (const auto target : layout.target) count += target != kNone ? 1 : 0;
    return count;
  }

  void startSegment(Layout layout, const ChannelHeader* header) {
    const std::size_t segment = segment_first_row_.size() + 1;
    if (header != nullptr) {
      for (const auto& row : header->rows) {
        if (row.key != "Channels") continue;
        std::size_t channels = 0;
        if (!parseWholeNumber(row.cells.size() > 1 ? row.cells[1] : std::string(), channels)) {
          fail(row.line, "Channels: cannot read " +
                             quoted(row.cells.size() > 1 ? row.cells[1] : std::string()) +
                             " as a whole number");
        }
        if (channels != layout.y_cells.size()) {
          fail(layout.line, "column row does not match the channel header; expected " +
                                std::to_string(channels) + " channels (Channels on line " +
                                std::to_string(row.line) + "), got " +
                                std::to_string(layout.y_cells.size()));
        }
      }
    }
    if (!have_layout_) {
      columns_.resize(outputColumns(layout));
      channel_info_.resize(layout.y_cells.size());
      first_layout_line_ = layout.line;
      have_layout_ = true;
    } else if (layout.names != layout_.names || layout.target != layout_.target) {
      fail(layout.line,
           "segment " + std::to_string(segment) +
               " has a different channel layout; expected columns " + joinQuoted(layout_.names) +
               " as in segment 1 (line " + std::to_string(first_layout_line_) + "), got " +
               joinQuoted(layout.names) + " (hint: read the segments into separate tables)");
    }
    layout_ = std::move(layout);
    if (header != nullptr) applyChannelHeader(*header, segment);
    segment_first_row_.push_back(rows_);
    last_x_.assign(layout_.names.size(), -std::numeric_limits<double>::infinity());
    last_x_line_.assign(layout_.names.size(), 0);
    previous_data_cells_ = 0;
  }

  void applyChannelHeader(const ChannelHeader& header, std::size_t segment) {
    const bool first_header = !channel_header_seen_;
    channel_header_seen_ = true;
    if (first_header) {
      for (const auto& row : header.rows) {
        segment_header_[toUtf8(row.key)] =
            row.cells.size() > 1 ? toUtf8(trimSpaces(row.cells[1])) : std::string();
      }
    }
    for (std::size_t k = 0; k < layout_.y_cells.size(); ++k) {
      const std::size_t cell = layout_.y_cells[k];
      ChannelInfo& info = channel_info_[k];
      const std::string& name = layout_.names[cell];
      std::string unit;
      std::size_t unit_line = layout_.line;
      std::optional<std::size_t> samples;
      std::optional<double> x0;
      std::optional<double> delta_x;
      std::size_t delta_x_line = layout_.line;
      for (const auto& row : header.rows) {
        const std::string_view value =
            cell < row.cells.size() ? trimSpaces(row.cells[cell]) : std::string_view();
        if (row.key == "Channels" || row.key == "Notes") continue;
        if (first_header) info.properties[toUtf8(row.key)] = toUtf8(value);
        if (row.key == "Y_Unit_Label") {
          unit = toUtf8(value);
          unit_line = row.line;
        } else if (row.key == "Samples" && !value.empty()) {
          std::size_t count = 0;
          if (!parseWholeNumber(value, count)) {
            fail(row.line, "Samples of channel " + quoted(name) + ": cannot read " + quoted(value) +
                               " as a whole number");
          }
          samples = count;
        } else if ((row.key == "X0" || row.key == "Delta_X") && !value.empty()) {
          double number = 0;
          if (parseNumber(value, decimal_, number) != NumberStatus::kOk) {
            fail(row.line, row.key + " of channel " + quoted(name) + ": cannot read " +
                               quoted(value) + " as a number");
          }
          if (row.key == "X0") {
            x0 = number;
          } else {
            delta_x = number;
            delta_x_line = row.line;
          }
        }
      }
      if (!info.unit_set) {
        info.unit = unit;
        info.unit_set = true;
        info.unit_segment = segment;
      } else if (unit != info.unit) {
        fail(unit_line, "segment " + std::to_string(segment) +
                            " has a different channel layout; expected unit " + quoted(info.unit) +
                            " for channel " + quoted(name) + " as in segment " +
                            std::to_string(info.unit_segment) + ", got " + quoted(unit) +
                            " (hint: read the segments into separate tables)");
      }
      if (samples) info.header_samples += *samples;
      if (x0 && !info.x0_set) {
        info.x0 = *x0;
        info.x0_set = true;
      }
      if (delta_x) {
        // A channel without samples carries LabVIEW's default Delta_X (1), so it neither sets the
        // channel's step for good nor conflicts with a later one.
        const bool has_samples = !samples || *samples > 0;
        if (!info.delta_x_set || (!info.delta_x_has_samples && has_samples)) {
          info.delta_x = *delta_x;
          info.delta_x_set = true;
          info.delta_x_has_samples = has_samples;
          info.delta_x_segment = segment;
        } else if (has_samples && *delta_x != info.delta_x) {
          fail(delta_x_line, "segment " + std::to_string(segment) + " changes Delta_X of channel " +
                                 quoted(name) + "; expected " + shortestNumber(info.delta_x) +
                                 " as in segment " + std::to_string(info.delta_x_segment) +
                                 ", got " + shortestNumber(*delta_x) +
                                 " (hint: read the segments into separate tables)");
        }
      }
    }
  }

  // ----- data rows (the hot path)
  [[noreturn]] void badNumber(const Line& line, std::size_t cell, NumberStatus status,
                              std::size_t cell_count) const {
    const std::string_view text = trimSpaces(cells_[cell]);
    const std::string label = cellLabel(cell) + ": ";
    if (status == NumberStatus::kNonFinite) {
      fail(line.number, label + "not a finite number; expected a finite number, got " +
                            quoted(text) +
                            " (hint: set LvmOptions::allow_non_finite to accept NaN and Inf)");
    }
    if (status == NumberStatus::kOutOfRange) {
      fail(line.number,
           label + "number out of range; expected a value a double can hold, got " + quoted(text));
    }
    if (!line.terminated && cell + 1 == cell_count && isUnfinishedNumber(text)) {
      fail(line.number, "truncated last row; " + label + "cannot read " + quoted(text) +
                            " as a number (hint: the file ends without a newline in the middle "
                            "of a number; was the recording cut off?)");
    }
    std::string hint;
    if (!csv_ && decimal_ == '.' && text.find(',') != std::string_view::npos) {
      hint =
          " (hint: the file's decimal separator is \".\" but the cell has \",\"; check the "
          "Decimal_Separator line or LvmOptions::default_decimal_separator)";
    } else if (decimal_ == ',' && text.find('.') != std::string_view::npos) {
      hint =
          " (hint: the file's decimal separator is \",\" but the cell has \".\", which is not "
          "accepted)";
    }
    fail(line.number, label + "cannot read " + quoted(text) + " as a number" + hint);
  }

  // Reserves the columns for the rows the rest of the text holds if they are as long as this one,
  // so that a long recording is not copied over and over while the columns grow.
  void reserveRows(const Line& line) {
    const auto offset = static_cast<std::size_t>(line.text.data() - text_.data());
    const std::size_t estimate = (text_.size() - offset) / (line.text.size() + 1) + 1;
    for (auto& column : columns_) column.reserve(estimate);
  }

  void dataRow(const Line& line) {
    if (rows_ == 0) reserveRows(line);
    const Layout& layout = layout_;
    const std::size_t cell_count = cells_.size();
    const std::size_t data_cells = layout.names.size();
    const std::size_t limit = data_cells + (layout.has_comment ? 1 : 0);
    if (cell_count > limit) {
      for (std::size_t i = limit; i < cell_count; ++i) {
        if (!trimSpaces(cells_[i]).empty()) {
          const std::string origin =
              layout.from_column_row
                  ? "the columns named on line " + std::to_string(layout.line)
                  : "as in the first data row, line " + std::to_string(layout.line);
          fail(line.number, "too many cells; expected at most " + std::to_string(limit) + " (" +
                                origin + "), got " + std::to_string(cell_count) + " (hint: cell " +
                                std::to_string(i + 1) + " holds " + quoted(cells_[i]) +
                                "; is the separator right?)");
        }
      }
    }
    if (cell_count == 1 && data_cells >= 2) {
      fail(line.number, "truncated row; expected " + std::to_string(data_cells) +
                            " cells separated by " + separatorWord() + ", got 1 (" +
                            quoted(cells_[0]) +
                            ") (hint: the line has no separator; was the recording cut off?)");
    }
    const std::size_t row_data_cells = std::min(cell_count, data_cells);
    if (!line.terminated && row_data_cells < previous_data_cells_) {
      fail(line.number, "truncated last row; expected " + std::to_string(previous_data_cells_) +
                            " cells like the row before, got " + std::to_string(row_data_cells) +
                            " (hint: the file ends without a newline in the middle of a row; was "
                            "the recording cut off?)");
    }
    for (std::size_t i = 0; i < data_cells; ++i) {
      double value = kNaN;
      if (i < cell_count) {
        const NumberStatus status = parseNumber(cells_[i], decimal_, value);
        if (status != NumberStatus::kOk && status != NumberStatus::kEmpty &&
            !(status == NumberStatus::kNonFinite && options_.allow_non_finite)) {
          badNumber(line, i, status, cell_count);
        }
      }
      const std::size_t target = layout.target[i];
      if (target == kNone) {
        if (i < cell_count && !trimSpaces(cells_[i]).empty()) {
          fail(line.number, cellLabel(i) +
                                ": holds a value although X_Columns is No; expected an "
                                "empty cell, got " +
                                quoted(trimSpaces(cells_[i])));
        }
        continue;
      }
      if (layout.is_x[i] != 0 && !std::isnan(value)) {
        if (value < last_x_[i]) {
          fail(line.number, cellLabel(i) + ": time goes backwards within segment " +
                                std::to_string(segment_first_row_.size()) + "; expected at least " +
                                shortestNumber(last_x_[i]) + " (line " +
                                std::to_string(last_x_line_[i]) + "), got " +
                                shortestNumber(value) +
                                " (hint: sort the rows, or split the file where the time "
                                "restarts)");
        }
        last_x_[i] = value;
        last_x_line_[i] = line.number;
      }
      columns_[target].push_back(value);
    }
    if (layout.has_comment && cell_count > data_cells && !cells_[data_cells].empty()) {
      comments_.emplace_back(rows_, toUtf8(cells_[data_cells]));
    }
    ++rows_;
    previous_data_cells_ = row_data_cells;
  }

  // ----- result
  static bool allEmpty(const std::vector<double>& column) {
    return std::all_of(column.begin(), column.end(), [](double v) { return std::isnan(v); });
  }

  // Header-less files: a first column empty in every row is the X_Value column of X_Columns No.
  void inferEmptyXColumn() {
    if (file_header_seen_ || csv_ || rows_ == 0 || layout_.names.empty()) return;
    if (!(layout_.inferred_one || (layout_.bare && layout_.names.size() >= 2))) return;
    if (layout_.target[0] != 0 || !allEmpty(columns_[0])) return;
    columns_.erase(columns_.begin());
    layout_.target[0] = kNone;
    for (std::size_t i = 1; i < layout_.target.size(); ++i) {
      if (layout_.target[i] != kNone) --layout_.target[i];
    }
    if (layout_.bare) {
      layout_.y_cells.erase(layout_.y_cells.begin());
      layout_.x_cell.erase(layout_.x_cell.begin());
      channel_info_.erase(channel_info_.begin());
      layout_.names[0] = std::string(kXValue);
      for (std::size_t k = 0; k < layout_.y_cells.size(); ++k) {
        layout_.names[layout_.y_cells[k]] = untitled(k);
      }
    } else {
      layout_.is_x[0] = 0;
      std::fill(layout_.x_cell.begin(), layout_.x_cell.end(), kNone);
    }
    layout_.x_columns = XColumns::kNo;
  }

  LvmTable finish() {
    inferEmptyXColumn();
    LvmTable table;
    table.format = csv_ ? "csv" : "lvm";
    table.segments = segment_first_row_.size();
    table.segment_first_row = segment_first_row_;
    table.decimal_separator = decimal_;
    table.x_columns = std::string(xColumnsName(file_header_seen_ ? x_columns_ : layout_.x_columns));
    table.multi_headings = multi_headings_;
    table.rows = rows_;
    for (std::size_t i = 0; i < layout_.names.size(); ++i) {
      if (layout_.target[i] != kNone) table.column_names.push_back(layout_.names[i]);
    }
    table.columns = std::move(columns_);
    table.comments.resize(rows_);
    for (auto& [row, comment] : comments_) table.comments[row] = std::move(comment);
    table.header = std::move(header_);
    table.segment_header = std::move(segment_header_);
    for (std::size_t k = 0; k < layout_.y_cells.size(); ++k) {
      const std::size_t cell = layout_.y_cells[k];
      ChannelInfo& info = channel_info_[k];
      LvmChannel channel;
      channel.name = layout_.names[cell];
      channel.unit = info.unit;
      channel.column = layout_.target[cell];
      channel.values = table.columns[channel.column];
      channel.samples = static_cast<std::size_t>(std::count_if(
          channel.values.begin(), channel.values.end(), [](double v) { return !std::isnan(v); }));
      channel.header_samples = info.header_samples;
      if (layout_.x_cell[k] != kNone) channel.x = table.columns[layout_.target[layout_.x_cell[k]]];
      // X0 and Delta_X from the header; without one, from the X values when there are any.
      double first_x = kNaN;
      double last_x = kNaN;
      std::size_t x_count = 0;
      for (const double x : channel.x) {
        if (std::isnan(x)) continue;
        if (x_count == 0) first_x = x;
        last_x = x;
        ++x_count;
      }
      if (info.x0_set) {
        channel.x0 = info.x0;
      } else if (x_count > 0) {
        channel.x0 = first_x;
      }
      if (info.delta_x_set) {
        channel.delta_x = info.delta_x;
      } else if (x_count >= 2) {
        channel.delta_x = (last_x - first_x) / static_cast<double>(x_count - 1);
      }
      channel.properties = std::move(info.properties);
      table.channels.push_back(std::move(channel));
    }
    return table;
  }

  // ----- state
  std::string_view text_;
  const std::string& source_;
  LvmOptions options_;
  bool csv_ = false;
  LineReader reader_;
  std::vector<std::string_view> cells_;
  std::vector<std::string> csv_storage_;

  State state_ = State::kStart;
  bool previous_blank_ = false;
  char separator_ = '\t';
  char decimal_ = '.';
  XColumns x_columns_ = XColumns::kOne;
  bool multi_headings_ = false;
  bool file_header_seen_ = false;
  std::size_t file_header_line_ = 0;
  std::size_t file_header_end_line_ = 0;
  std::map<std::string, std::string> header_;

  std::optional<ChannelHeader> pending_;
  bool channel_header_seen_ = false;
  std::map<std::string, std::string> segment_header_;

  bool have_layout_ = false;
  Layout layout_;
  std::size_t first_layout_line_ = 0;
  std::vector<std::vector<double>> columns_;
  std::vector<std::pair<std::size_t, std::string>> comments_;  // (row, text), non-empty only
  std::vector<std::size_t> segment_first_row_;
  std::vector<ChannelInfo> channel_info_;
  std::size_t rows_ = 0;

  std::vector<double> last_x_;
  std::vector<std::size_t> last_x_line_;
  std::size_t previous_data_cells_ = 0;
};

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

void appendCsvName(std::string& out, std::string_view raw) {
  const std::string name = toUtf8(raw);
  if (name.find_first_of(",\"\r\n") == std::string::npos) {
    out += name;
    return;
  }
  out.push_back('"');
  for (const char c : name) {
    if (c == '"') out.push_back('"');
    out.push_back(c);
  }
  out.push_back('"');
}

}  // namespace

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

std::string lvmToCsv(const LvmTable& table) {
  std::string out;
  for (std::size_t c = 0; c < table.column_names.size(); ++c) {
    if (c > 0) out.push_back(',');
    appendCsvName(out, table.column_names[c]);
  }
  out.push_back('\n');
  std::size_t rows = 0;
  for (const auto& column : table.columns) rows = std::max(rows, column.size());
  out.reserve(out.size() + rows * table.columns.size() * 12);
  char buffer[40];
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < table.columns.size(); ++c) {
      if (c > 0) out.push_back(',');
      const auto& column = table.columns[c];
      if (r >= column.size() || std::isnan(column[r])) continue;
      const int length = std::snprintf(buffer, sizeof buffer, "%.17g", column[r]);
      if (length > 0) out.append(buffer, static_cast<std::size_t>(length));
    }
    out.push_back('\n');
  }
  return out;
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
