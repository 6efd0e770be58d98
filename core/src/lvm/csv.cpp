// CSV: the parser's CSV side (RFC 4180 quoting, the time column) and the `--csv` view of a table.
#include "lvm/parser.hpp"

namespace kincal {
namespace lvm {

void TableParser::splitCsv(std::string_view line, std::size_t number) {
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

bool TableParser::isTimeName(std::string_view name) {
  name = trimSpaces(name);
  if (name == kXValue) return true;
  if (name.size() == 1 && (name[0] == 't' || name[0] == 'T')) return true;
  if (!startsWithIgnoreCase(name, "time")) return false;
  if (name.size() == 4) return true;
  return std::isalpha(static_cast<unsigned char>(name[4])) == 0;
}

bool TableParser::fitsMulti(const std::vector<std::string>& names) {
  if (names.size() < 4 || names.size() % 2 != 0) return false;
  for (std::size_t i = 0; i < names.size(); ++i) {
    if ((i % 2 == 0) != (names[i] == kXValue)) return false;
  }
  return true;
}

void TableParser::runCsv() {
  Line line;
  bool header_found = false;
  while (reader_.next(line)) {
    if (isBlank(line.text, ',')) continue;
    if (header_found && plainDataRow(line)) continue;  // a row of plain decimals, in one pass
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

void TableParser::csvHeader(const Line& line) {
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

namespace {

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

}  // namespace lvm

using namespace lvm;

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

}  // namespace kincal
