// The .lvm side of the parser: the file header, channel headers, special blocks, column rows and
// the layout of header-less files.
#include "lvm/parser.hpp"

namespace kincal::lvm {

void TableParser::runLvm() {
  Line line;
  while (reader_.next(line)) {
    // The rows of a recording first: a row of plain decimals in one pass.
    if (state_ == State::kData && plainDataRow(line)) {
      previous_blank_ = false;
      continue;
    }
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

std::string TableParser::firstText() const {
  for (const auto cell : cells_) {
    if (!trimSpaces(cell).empty()) return quoted(trimSpaces(cell));
  }
  return "\"\"";
}

void TableParser::missingColumnRow(std::size_t line, std::optional<std::string> got) const {
  fail(line,
       "missing column-name row; expected a row starting with X_Value after the channel "
       "header ending on line " +
           std::to_string(pending_->end_line) + ", got " +
           (got ? *got : std::string("the end of the file")));
}

void TableParser::skipSpecial(const Line& start) {
  Line line;
  while (reader_.next(line)) {
    if (isTagLine(line.text, kEndSpecial)) return;
  }
  fail(start.number,
       "***Start_Special*** block has no ***End_Special***; expected it before the "
       "end of the file");
}

void TableParser::fileHeader(const Line& start) {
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

void TableParser::channelHeader(const Line& start) {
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

void TableParser::columnRow(const Line& line) {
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

void TableParser::checkColumnRow(const std::vector<std::string>& names, XColumns mode, std::size_t line,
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
std::string TableParser::untitled(std::size_t index) {
  return index == 0 ? std::string("Untitled") : "Untitled " + std::to_string(index);
}

void TableParser::headerlessLayout(const Line& line) {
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

Layout TableParser::makeLayout(std::vector<std::string> names, bool has_comment, XColumns mode,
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

}  // namespace kincal::lvm
