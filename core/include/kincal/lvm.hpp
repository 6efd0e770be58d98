/// @file
/// Reader for LabVIEW measurement files (`.lvm`, written by "Write To Measurement File") and for
/// plain CSV, with the `--csv` and `--json` views of what was read.
///
/// Shapes read (`.lvm`):
/// - full header: the file header (`LabVIEW Measurement` … `***End_of_Header***`), then per
///   segment a channel header (… `***End_of_Header***`), a column-name row starting with `X_Value`
///   and the data rows;
/// - column-name row only (the file starts with `X_Value …`);
/// - no header at all (the file starts with numeric rows);
/// - `Separator` Tab or Comma, `Decimal_Separator` `.` or `,` (absent: `.`, or
///   LvmOptions::default_decimal_separator), `X_Columns` One / No / Multi, `Multi_Headings` Yes /
///   No, CRLF / LF / CR line ends, a last line with or without a newline, a UTF-8 byte-order mark,
///   `***Start_Special***` … `***End_Special***` blocks (skipped), a second file header appended
///   later (must repeat the first one's Separator, Decimal_Separator and X_Columns).
///
/// Conventions (the decisions for the cases the format leaves open):
/// - **Lines** are numbered from 1, as an editor shows them. Lines holding only separators and
///   spaces are blank and skipped everywhere (LabVIEW writes such lines between header blocks).
/// - **Columns** in messages are the 1-based cell position in the line, the `X_Value` cell
///   counted, as a spreadsheet shows them.
/// - **Segments**: every channel header starts a segment; so does a column-name row that is not
///   preceded by a channel header. Segments are concatenated row-wise and must have the same
///   layout (data column names, units, and Delta_X of each channel that has samples), otherwise
///   InputError names the line. In the data, a text line starts a new channel header when its
///   first cell is a known channel-header tag (`Channels`, `Notes`, `Samples`, …) or it follows a
///   blank line; any other text where a number belongs is a bad cell.
/// - **X columns**: with `X_Columns No` LabVIEW still writes the `X_Value` column, empty; that
///   column is dropped (not in column_names / columns / the CSV view) and a value in it is an
///   error. With One the shared X column is `columns[0]` and copied into every channel's `x`;
///   with Multi each channel's own X column precedes it and is copied into its `x`.
///   Without a file header: a column row with one leading `X_Value` is One, or No when that column
///   is empty in every row; one `X_Value` before every channel is Multi; bare numeric rows are all
///   channels (`X_Columns` "No", names "Untitled", "Untitled 1", …), except that a first column
///   that is empty in every row is taken as the empty `X_Value` column of an `X_Columns No` file.
/// - **Row length**: LabVIEW writes empty cells for channels with fewer samples and omits an
///   empty Comment, so a row with fewer cells than columns is padded with empty cells (NaN).
///   Truncated, and refused, are: a row without any separator where two or more cells were
///   expected; a last line without a newline that has fewer cells than the data row before it or
///   ends in an unfinished number (`1.5e`, `-`). More non-empty cells than columns is an error;
///   extra *empty* cells (trailing separators) are ignored.
/// - **Numbers**: plain decimal numbers (`-1.5`, `+2`, `.5`, `3,906250E-5` with a decimal comma).
///   With a decimal comma a `.` in a number is refused (it would be a thousands separator).
///   `nan` / `inf` texts are refused unless LvmOptions::allow_non_finite; a value outside the
///   range of a double is refused. Empty cells are NaN.
/// - **Time**: within one segment an X column must not decrease (empty X cells are skipped).
/// - **Samples**: LvmChannel::samples is the number of non-empty values in the data. The header's
///   `Samples` is kept in LvmChannel::header_samples but not checked: LabVIEW writes the sample
///   count of the segment's first write only (the real files show 8192 written for 16383 rows,
///   1 for 9 rows, 51200 for a file cut to 3 rows).
/// - **Text**: names, units, comments and header values are converted to UTF-8: a field that is
///   valid UTF-8 is kept, any other is read as Latin-1 (ISO 8859-1, byte = code point).
/// - **CSV** (parseCsv / readCsv): comma-separated, first non-blank line = column names (RFC 4180
///   quoting allowed, no line breaks inside quotes), `.` decimal separator, a last column named
///   `Comment` is text as in `.lvm`. The first column is time when its name is `X_Value`, `t`,
///   `time`, or starts with `time` followed by a non-letter (`Time (s)`, `time_s`, `Time [s]`;
///   case-insensitive): then X_Columns is One, or Multi when `X_Value` precedes every other column
///   (the CSV view of a Multi file reads back as Multi). Otherwise X_Columns is No. Units are "".
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace kincal {

/// Choices for reading `.lvm` and CSV files. The defaults are what a LabVIEW file needs.
struct LvmOptions {
  /// Accept `nan`, `inf`, `-inf` (any case) as cell values. Off because a NaN written by LabVIEW
  /// usually means a broken sensor read, and it would be indistinguishable from an empty cell.
  bool allow_non_finite = false;
  /// Decimal separator for `.lvm` files whose header has no `Decimal_Separator` line, or no header
  /// at all: `.` or `,`. Set it to `,` for header-less files written on a decimal-comma system.
  /// Not used by parseCsv.
  char default_decimal_separator = '.';

  /// Every violation, one message each (empty when the options are usable).
  std::vector<std::string> validate() const;
};

/// One Y channel of a table.
struct LvmChannel {
  /// Name from the column-name row (UTF-8), or "Untitled", "Untitled 1", … without one.
  std::string name;
  /// `Y_Unit_Label` of the channel (UTF-8); "" when the header has none.
  std::string unit;
  /// Number of non-empty values (NaN cells not counted).
  std::size_t samples = 0;
  /// `Samples` summed over the channel headers of all segments; informational, see the file doc.
  std::size_t header_samples = 0;
  /// Start of the X axis (`X0` of the first segment); without a header the first X value, else 0.
  double x0 = 0;
  /// X step (`Delta_X`, seconds for time); without a header the mean X spacing, else 0.
  double delta_x = 0;
  /// Index of this channel's values in LvmTable::columns / column_names.
  std::size_t column = 0;
  /// One value per table row, NaN for empty cells.
  std::vector<double> values;
  /// This channel's X value per row when the file has X values (One: the shared column, Multi: its
  /// own), NaN for empty cells; empty when the file has none (X_Columns No).
  std::vector<double> x;
  /// The channel's cell of every other row of the first segment's channel header, by tag
  /// (`Date`, `Time`, `X_Dimension`, `X0`, `Delta_X`, `Samples`, `Y_Unit_Label`, …), raw text.
  std::map<std::string, std::string> properties;
};

/// Everything read from one `.lvm` or CSV file.
struct LvmTable {
  /// "lvm" or "csv".
  std::string format;
  /// Number of data segments (channel headers, or column rows without one; 1 for header-less
  /// data and for CSV).
  std::size_t segments = 0;
  /// Row index at which each segment starts (size == segments).
  std::vector<std::size_t> segment_first_row;
  /// The file's decimal separator, `.` or `,` (CSV: always `.`).
  char decimal_separator = '.';
  /// "One", "No" or "Multi" (see the file doc for header-less files and CSV).
  std::string x_columns;
  /// `Multi_Headings` of the file header (false without one).
  bool multi_headings = false;
  /// Number of data rows (the length of every column).
  std::size_t rows = 0;
  /// Data columns in file order: X_Value columns included when the file has X values (One,
  /// Multi), left out for X_Columns No; the Comment column left out.
  std::vector<std::string> column_names;
  /// Same order as column_names; each `rows` long, NaN for empty cells.
  std::vector<std::vector<double>> columns;
  /// The Y channels in file order.
  std::vector<LvmChannel> channels;
  /// Comment column per row (UTF-8), "" when the row or the file has none; `rows` long.
  std::vector<std::string> comments;
  /// Tag → value of the (first) file header (`Writer_Version`, `Separator`, `Date`, …).
  std::map<std::string, std::string> header;
  /// Tag → first value cell of each row of the first segment's channel header (`Channels`,
  /// `Notes`, …; for per-channel rows that is the first cell).
  std::map<std::string, std::string> segment_header;
};

/// Reads a `.lvm` file (see the file doc for the shapes and rules). Throws IoError when the file
/// cannot be read, InputError (`<file>:<line>: …`) when its content is not a valid table.
LvmTable readLvm(const std::string& path, const LvmOptions& options = {});

/// Parses `.lvm` text from memory; source_name stands for the file in messages. Throws InputError
/// as readLvm does, and when the options are invalid.
LvmTable parseLvm(std::string_view text, const std::string& source_name,
                  const LvmOptions& options = {});

/// Reads a CSV file: comma-separated, a header row of column names, `.` decimal separator. Throws
/// IoError when the file cannot be read, InputError (`<file>:<line>: …`) on bad content.
LvmTable readCsv(const std::string& path, const LvmOptions& options = {});

/// Parses CSV text from memory; source_name stands for the file in messages.
LvmTable parseCsv(std::string_view text, const std::string& source_name,
                  const LvmOptions& options = {});

/// The `--csv` view: a row of column_names (RFC 4180 quoting where needed), then one row per data
/// row with every column in file order, empty cells empty, `.` decimal separator, `%.17g`;
/// each row ends with "\n". Comments are left out.
std::string lvmToCsv(const LvmTable& table);

/// The `--json` view, one object on one line followed by "\n", in the style of every `--json`
/// output (nlohmann/json's compact dump):
/// `{"format":…,"segments":n,"decimal_separator":".","x_columns":"One",
///  "channels":[{"name":…,"unit":…,"samples":n,"delta_x":x},…]}`.
/// Strings are escaped for JSON and converted to UTF-8 (non-UTF-8 bytes read as Latin-1); numbers
/// are the shortest text that reads back to the same double (with ".0" when whole), a non-finite
/// one is null.
std::string lvmToJson(const LvmTable& table);

}  // namespace kincal
