// Table assembly: segments and their channel headers, the data rows (the hot path), and the table
// the parser returns.
#include "lvm/parser.hpp"

namespace kincal::lvm {

std::string TableParser::cellLabel(std::size_t cell) const {
  std::string name;
  if (cell < layout_.names.size()) {
    name = layout_.names[cell];
  } else if (layout_.has_comment && cell == layout_.names.size()) {
    name = kComment;
  }
  return "column " + std::to_string(cell + 1) + " " + quoted(name);
}

void TableParser::fail(std::size_t line, const std::string& what) const {
  throw InputError(at(line) + ": " + what);
}

std::size_t TableParser::outputColumns(const Layout& layout) const {
  std::size_t count = 0;
  for (const auto target : layout.target) count += target != kNone ? 1 : 0;
  return count;
}

void TableParser::startSegment(Layout layout, const ChannelHeader* header) {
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
  plain_rows_ = !layout_.names.empty() && std::none_of(layout_.target.begin(), layout_.target.end(),
                                                       [](std::size_t t) { return t == kNone; });
  row_values_.assign(layout_.names.size(), 0.0);
}

void TableParser::applyChannelHeader(const ChannelHeader& header, std::size_t segment) {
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

void TableParser::badNumber(const Line& line, std::size_t cell, NumberStatus status,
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
void TableParser::reserveRows(const Line& line) {
  const auto offset = static_cast<std::size_t>(line.text.data() - text_.data());
  const std::size_t estimate = (text_.size() - offset) / (line.text.size() + 1) + 1;
  for (auto& column : columns_) column.reserve(estimate);
}

void TableParser::dataRow(const Line& line) {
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

bool TableParser::plainDataRow(const Line& line) {
  if (!plain_rows_ || rows_ == 0) return false;  // the first row reserves the columns
  const Layout& layout = layout_;
  const std::size_t data_cells = layout.names.size();
  const char* p = line.text.data();
  const char* const end = p + line.text.size();
  double* const values = row_values_.data();
  for (std::size_t i = 0; i < data_cells; ++i) {
    const char* stop = scanPlainDecimal(p, end, decimal_, values[i]);
    if (stop == nullptr) return false;
    if (i + 1 < data_cells) {
      if (stop == end || *stop != separator_) return false;
      p = stop + 1;
    } else if (stop != end && !(*stop == separator_ && stop + 1 == end)) {
      return false;  // more cells, or text after the number: dataRow decides
    }
  }
  for (std::size_t i = 0; i < data_cells; ++i) {
    if (layout.is_x[i] != 0 && values[i] < last_x_[i]) return false;
  }
  for (std::size_t i = 0; i < data_cells; ++i) {
    if (layout.is_x[i] != 0) {
      last_x_[i] = values[i];
      last_x_line_[i] = line.number;
    }
    columns_[layout.target[i]].push_back(values[i]);
  }
  ++rows_;
  previous_data_cells_ = data_cells;
  return true;
}

bool TableParser::allEmpty(const std::vector<double>& column) {
  return std::all_of(column.begin(), column.end(), [](double v) { return std::isnan(v); });
}

// Header-less files: a first column empty in every row is the X_Value column of X_Columns No.
void TableParser::inferEmptyXColumn() {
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

LvmTable TableParser::finish() {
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

}  // namespace kincal::lvm
