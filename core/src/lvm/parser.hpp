// The .lvm and CSV parser: lines, the layout of a segment's cells, channel headers, and the parser
// class, whose members are defined by concern in header.cpp, table.cpp and csv.cpp.
#pragma once

#include "kincal/error.hpp"
#include "lvm/numbers.hpp"

namespace kincal::lvm {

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

  std::string cellLabel(std::size_t cell) const;

  std::string separatorWord() const { return separator_ == ',' ? "commas" : "tabs"; }

  [[noreturn]] void fail(std::size_t line, const std::string& what) const;

  // ----- CSV
  void splitCsv(std::string_view line, std::size_t number);

  static bool isTimeName(std::string_view name);

  static bool fitsMulti(const std::vector<std::string>& names);

  void runCsv();

  void csvHeader(const Line& line);

  // ----- LVM
  void runLvm();

  std::string firstText() const;

  [[noreturn]] void missingColumnRow(std::size_t line, std::optional<std::string> got) const;

  void skipSpecial(const Line& start);

  void fileHeader(const Line& start);

  void channelHeader(const Line& start);

  void columnRow(const Line& line);

  void checkColumnRow(const std::vector<std::string>& names, XColumns mode, std::size_t line,
                      bool inferred) const;

  // Names for columns without a column row: X_Value for X cells, Untitled, Untitled 1, … else.
  static std::string untitled(std::size_t index);

  void headerlessLayout(const Line& line);

  static Layout makeLayout(std::vector<std::string> names, bool has_comment, XColumns mode,
                           bool no_mode_has_x_cell, std::size_t line);

  std::size_t outputColumns(const Layout& layout) const;

  void startSegment(Layout layout, const ChannelHeader* header);

  void applyChannelHeader(const ChannelHeader& header, std::size_t segment);

  // ----- data rows (the hot path)
  [[noreturn]] void badNumber(const Line& line, std::size_t cell, NumberStatus status,
                              std::size_t cell_count) const;

  // Reserves the columns for the rows the rest of the text holds if they are as long as this one,
  // so that a long recording is not copied over and over while the columns grow.
  void reserveRows(const Line& line);

  void dataRow(const Line& line);

  // A data row of plain decimals (scanPlainDecimal) in every data cell, separated by single
  // separators (and at most a trailing one), in a layout without cells that must stay empty,
  // whose times do not go backwards: stored as dataRow stores it, in one pass over the line, and
  // true. False for anything else, with nothing stored: dataRow then reads it (and names what is
  // wrong).
  bool plainDataRow(const Line& line);

  // ----- result
  static bool allEmpty(const std::vector<double>& column);

  // Header-less files: a first column empty in every row is the X_Value column of X_Columns No.
  void inferEmptyXColumn();

  LvmTable finish();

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

  bool plain_rows_ = false;         // the layout lets plainDataRow take rows
  std::vector<double> row_values_;  // plainDataRow's values before they are stored
  std::vector<double> last_x_;
  std::vector<std::size_t> last_x_line_;
  std::size_t previous_data_cells_ = 0;
};

}  // namespace kincal::lvm
