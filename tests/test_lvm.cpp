// Tests of the .lvm / CSV reader: the real LabVIEW files in tests/data/lvm, every shape and every
// error on small inline files, the CSV and JSON views, and a throughput run.
#include <doctest/doctest.h>

#include <algorithm>
#include <charconv>
#include <random>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/lvm.hpp"

// The repository's own copies (tests/data/lvm, see its README); tests/CMakeLists.txt defines
// KINCAL_TEST_DATA_DIR as the source tree's tests/data.
#define KINCAL_LVM_DATA_DIR KINCAL_TEST_DATA_DIR "/lvm"

using kincal::InputError;
using kincal::IoError;
using kincal::LvmOptions;
using kincal::LvmTable;

namespace {

std::string dataFile(const std::string& name) {
  return std::string(KINCAL_LVM_DATA_DIR) + "/" + name;
}

// Joins lines with "\n" (and one after the last): line k of the text is lines[k - 1].
std::string lines(const std::vector<std::string>& text_lines) {
  std::string out;
  for (const auto& line : text_lines) out += line + "\n";
  return out;
}

LvmTable parse(const std::string& text, const LvmOptions& options = {}) {
  return kincal::parseLvm(text, "file.lvm", options);
}

LvmTable parseCsvText(const std::string& text) { return kincal::parseCsv(text, "file.csv"); }

// The 13 lines LabVIEW writes before the first channel header.
std::vector<std::string> fileHeader(const std::string& x_columns = "One",
                                    const std::string& decimal = ".",
                                    const std::string& multi_headings = "No") {
  return {"LabVIEW Measurement\t",
          "Writer_Version\t2",
          "Reader_Version\t2",
          "Separator\tTab",
          "Decimal_Separator\t" + decimal,
          "Multi_Headings\t" + multi_headings,
          "X_Columns\t" + x_columns,
          "Time_Pref\tRelative",
          "Operator\ttester",
          "Date\t2024/01/02",
          "Time\t10:00:00.5",
          "***End_of_Header***\t",
          "\t"};
}

// A 9-line channel header for two channels (units N and V, Delta_X 0.5) in X_Columns One / No;
// its numbers use `decimal` as LabVIEW's do.
std::vector<std::string> channelHeader(const std::string& samples = "3",
                                       const std::string& unit_b = "V",
                                       const std::string& delta_b = "0.5", char decimal = '.') {
  std::vector<std::string> header = {"Channels\t2\t\t",
                                     "Samples\t" + samples + "\t" + samples + "\t",
                                     "Date\t2024/01/02\t2024/01/02\t",
                                     "Time\t10:00:00.5\t10:00:00.5\t",
                                     "Y_Unit_Label\tN\t" + unit_b + "\t",
                                     "X_Dimension\tTime\tTime\t",
                                     "X0\t0.0000000000000000E+0\t0.0000000000000000E+0\t",
                                     "Delta_X\t0.5\t" + delta_b + "\t",
                                     "***End_of_Header***\t\t\t"};
  if (decimal != '.') {
    for (auto& line : header) std::replace(line.begin(), line.end(), '.', decimal);
  }
  return header;
}

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// File header + channel header + column row: the data starts on line 24.
std::string standardFile(const std::vector<std::string>& data, const std::string& x_columns = "One",
                         const std::string& decimal = ".") {
  return lines(fileHeader(x_columns, decimal) + channelHeader("3", "V", "0.5", decimal[0]) +
               std::vector<std::string>{"X_Value\tA\tB\tComment"} + data);
}

bool isNaN(double value) { return std::isnan(value); }

}  // namespace

// =============================================================================================
// The real files. Expected values are read off the file text (see the comments), not produced by
// the reader.

TEST_CASE("real file short.lvm: decimal comma, X_Columns No, Multi_Headings, no final newline") {
  const LvmTable t = kincal::readLvm(dataFile("short.lvm"));
  CHECK(t.format == "lvm");
  CHECK(t.segments == 1);
  CHECK(t.decimal_separator == ',');
  CHECK(t.x_columns == "No");
  CHECK(t.multi_headings);
  CHECK(t.rows == 10);
  CHECK(t.column_names == std::vector<std::string>{"Excitation (Trigger)", "Response (Trigger)"});
  REQUIRE(t.columns.size() == 2);
  REQUIRE(t.channels.size() == 2);
  CHECK(t.channels[0].name == "Excitation (Trigger)");
  CHECK(t.channels[0].unit == "Newtons");
  CHECK(t.channels[1].name == "Response (Trigger)");
  CHECK(t.channels[1].unit == "m/s^2");
  for (const auto& channel : t.channels) {
    CHECK(channel.samples == 10);
    CHECK(channel.header_samples == 10);
    CHECK(channel.delta_x == 3.90625e-5);  // "3,906250E-5"
    CHECK(channel.x0 == 0.0);
    CHECK(channel.x.empty());
    CHECK(channel.values.size() == 10);
  }
  // line 24 "\t0,914018\t1,204792", line 30 "\t1,046658\t1,213408", line 33 "\t0,680572\t1,212775"
  CHECK(t.channels[0].values[0] == 0.914018);
  CHECK(t.channels[1].values[0] == 1.204792);
  CHECK(t.channels[0].values[6] == 1.046658);
  CHECK(t.channels[1].values[6] == 1.213408);
  CHECK(t.channels[0].values[9] == 0.680572);
  CHECK(t.channels[1].values[9] == 1.212775);
  CHECK(t.columns[1] == t.channels[1].values);
  CHECK(t.comments == std::vector<std::string>(10, ""));
  CHECK(t.header.at("Operator") == "JS");
  CHECK(t.header.at("Time") == "09:51:39,1970510124996275989");
  CHECK(t.header.at("Decimal_Separator") == ",");
  CHECK(t.segment_header.at("Channels") == "2");
  CHECK(t.channels[0].properties.at("X_Dimension") == "Time");
  CHECK(t.channels[1].properties.at("Date") == "2013/02/19");
  CHECK(t.segment_first_row == std::vector<std::size_t>{0});
}

TEST_CASE("real file short_new_line_end.lvm reads the same as short.lvm") {
  const LvmTable a = kincal::readLvm(dataFile("short.lvm"));
  const LvmTable b = kincal::readLvm(dataFile("short_new_line_end.lvm"));
  CHECK(b.rows == 10);
  CHECK(a.columns == b.columns);
  CHECK(kincal::lvmToJson(a) == kincal::lvmToJson(b));
  CHECK(kincal::lvmToCsv(a) == kincal::lvmToCsv(b));
}

TEST_CASE("real file no_decimal_separator.lvm: no Decimal_Separator line, X_Columns Multi") {
  const LvmTable t = kincal::readLvm(dataFile("no_decimal_separator.lvm"));
  CHECK(t.decimal_separator == '.');
  CHECK(t.header.count("Decimal_Separator") == 0);
  CHECK(t.header.at("Writer_Version") == "0.92");
  CHECK(t.x_columns == "Multi");
  CHECK(t.rows == 4);
  CHECK(t.column_names ==
        std::vector<std::string>{"X_Value", "ax", "X_Value", "ay", "X_Value", "az"});
  REQUIRE(t.channels.size() == 3);
  const char* names[] = {"ax", "ay", "az"};
  for (std::size_t k = 0; k < 3; ++k) {
    CHECK(t.channels[k].name == names[k]);
    CHECK(t.channels[k].unit == "g");
    CHECK(t.channels[k].samples == 4);
    CHECK(t.channels[k].header_samples == 4);
    CHECK(t.channels[k].delta_x == 0.00025);  // "0.000250"
    CHECK(t.channels[k].column == 2 * k + 1);
    CHECK(t.channels[k].x == std::vector<double>{0.0, 0.00025, 0.0005, 0.00075});
  }
  // line 23 "0.000000 -0.008807 0.000000 -0.028189 0.000000 0.021503"
  CHECK(t.channels[0].values[0] == -0.008807);
  CHECK(t.channels[1].values[0] == -0.028189);
  CHECK(t.channels[2].values[0] == 0.021503);
  // line 26 "0.000750 0.059248 0.000750 -0.021172 0.000750 -0.009433"
  CHECK(t.channels[0].values[3] == 0.059248);
  CHECK(t.channels[1].values[3] == -0.021172);
  CHECK(t.channels[2].values[3] == -0.009433);
  CHECK(t.columns[4][3] == 0.00075);
}

TEST_CASE("real file multi_time_column.lvm: one X column per channel, header Samples not checked") {
  const LvmTable t = kincal::readLvm(dataFile("multi_time_column.lvm"));
  CHECK(t.x_columns == "Multi");
  CHECK(t.rows == 3);
  CHECK(t.column_names ==
        std::vector<std::string>{"X_Value", "Voltage", "X_Value", "Acceleration"});
  REQUIRE(t.channels.size() == 2);
  CHECK(t.channels[0].name == "Voltage");
  CHECK(t.channels[0].unit == "Volts");
  CHECK(t.channels[1].name == "Acceleration");
  CHECK(t.channels[1].unit == "g");
  for (const auto& channel : t.channels) {
    CHECK(channel.samples == 3);
    CHECK(channel.header_samples == 51200);  // the file was cut after 3 rows
    CHECK(channel.delta_x == 1.953125e-5);
    CHECK(channel.x == std::vector<double>{0.0, 1.953125e-5, 3.906250e-5});
  }
  // README: row 1 = 0.000000, -0.035229, 0.000000, 0.532608
  CHECK(t.columns[0][0] == 0.0);
  CHECK(t.columns[1][0] == -0.035229);
  CHECK(t.columns[2][0] == 0.0);
  CHECK(t.columns[3][0] == 0.532608);
  // line 25 "3.906250E-5 -0.034191 3.906250E-5 0.467541"
  CHECK(t.channels[0].values[2] == -0.034191);
  CHECK(t.channels[1].values[2] == 0.467541);
}

TEST_CASE("real file with_empty_fields.lvm: channels with no samples are empty cells") {
  const LvmTable t = kincal::readLvm(dataFile("with_empty_fields.lvm"));
  CHECK(t.x_columns == "One");
  CHECK_FALSE(t.multi_headings);
  CHECK(t.rows == 7);
  CHECK(t.segment_header.at("Notes") == "X values guaranteed valid only for Dev0/Ai0");
  const std::vector<std::string> names = {"Dev0/Ai0",   "Dev0/Ai2",   "Untitled",  "Untitled 1",
                                          "Untitled 2", "Untitled 3", "Dev0/Ai0 1"};
  const std::vector<std::size_t> samples = {7, 7, 0, 0, 0, 0, 7};
  const std::vector<std::size_t> header_samples = {100, 100, 0, 0, 0, 0, 100};
  const std::vector<double> delta_x = {0.001, 0.001, 1, 1, 1, 1, 0.001};
  REQUIRE(t.channels.size() == 7);
  CHECK(t.column_names.front() == "X_Value");
  CHECK(t.column_names.size() == 8);
  for (std::size_t k = 0; k < 7; ++k) {
    CAPTURE(k);
    CHECK(t.channels[k].name == names[k]);
    CHECK(t.channels[k].unit == "");  // no Y_Unit_Label row
    CHECK(t.channels[k].samples == samples[k]);
    CHECK(t.channels[k].header_samples == header_samples[k]);
    CHECK(t.channels[k].delta_x == delta_x[k]);
    CHECK(t.channels[k].x == t.columns[0]);
  }
  CHECK(t.columns[0] == std::vector<double>{0, 0.001, 0.002, 0.003, 0.004, 0.005, 0.006});
  // line 24 "0.000000 -0.011923 7.254639 (5 empty) -0.011923"
  CHECK(t.channels[0].values[0] == -0.011923);
  CHECK(t.channels[1].values[0] == 7.254639);
  CHECK(isNaN(t.channels[2].values[0]));
  CHECK(isNaN(t.channels[5].values[6]));
  CHECK(t.channels[6].values[0] == -0.011923);
  // line 30 "0.006000 -0.020074 7.254639 ... -0.020074"
  CHECK(t.channels[0].values[6] == -0.020074);
  CHECK(t.channels[6].values[6] == -0.020074);
  const std::string csv = kincal::lvmToCsv(t);
  CHECK(csv.rfind("X_Value,Dev0/Ai0,Dev0/Ai2,Untitled,Untitled 1,Untitled 2,Untitled 3,"
                  "Dev0/Ai0 1\n0,-0.011923,7.2546390000000001,,,,,-0.011923\n",
                  0) == 0);
}

TEST_CASE("real file with_comments.lvm: Comment column, Latin-1 names and units") {
  const LvmTable t = kincal::readLvm(dataFile("with_comments.lvm"));
  CHECK(t.x_columns == "One");
  CHECK(t.rows == 9);
  REQUIRE(t.channels.size() == 3);
  // The file has 0xE3 (ã) and 0xB0 (°) in Latin-1; they come out as UTF-8.
  CHECK(t.channels[0].name == "Press\xC3\xA3o ABS. (MPa)");
  CHECK(t.channels[1].name ==
        "Temperatura (\xC2\xB0"
        "C)");
  CHECK(t.channels[2].name == "Volume (ml)");
  CHECK(t.channels[0].unit == "MPa");
  CHECK(t.channels[1].unit ==
        "\xC2\xB0"
        "C");
  CHECK(t.channels[2].unit == "ml");
  CHECK(t.column_names == std::vector<std::string>{"X_Value", "Press\xC3\xA3o ABS. (MPa)",
                                                   "Temperatura (\xC2\xB0"
                                                   "C)",
                                                   "Volume (ml)"});
  for (const auto& channel : t.channels) {
    CHECK(channel.samples == 9);
    CHECK(channel.header_samples == 1);  // written one sample at a time under one header
    CHECK(channel.delta_x == 1.0);
  }
  const std::string lost = "LOST COMMUNICATION";
  CHECK(t.comments ==
        std::vector<std::string>{lost, "OK", "OK", "OK", "OK", "OK", "OK", lost, lost});
  // line 24 "0.000000 1.833787 5.479238 0.000000 LOST COMMUNICATION"
  CHECK(t.columns[0][0] == 0.0);
  CHECK(t.channels[0].values[0] == 1.833787);
  CHECK(t.channels[1].values[0] == 5.479238);
  CHECK(t.channels[2].values[0] == 0.0);
  // line 32 "9.723275 1.717152 5.407475 89.821700 LOST COMMUNICATION"
  CHECK(t.columns[0][8] == 9.723275);
  CHECK(t.channels[0].values[8] == 1.717152);
  CHECK(t.channels[1].values[8] == 5.407475);
  CHECK(t.channels[2].values[8] == 89.8217);
  CHECK(t.channels[0].x[7] == 7.961557);
  const std::string json = kincal::lvmToJson(t);
  CHECK(json.find("{\"name\":\"Temperatura (\xC2\xB0"
                  "C)\",\"unit\":\"\xC2\xB0"
                  "C\","
                  "\"samples\":9,\"delta_x\":1.0}") != std::string::npos);
}

TEST_CASE("real file long_single_header_multi_ch.lvm: every value against an independent read") {
  const LvmTable t = kincal::readLvm(dataFile("long_single_header_multi_ch.lvm"));
  CHECK(t.x_columns == "No");
  CHECK(t.segments == 1);
  CHECK(t.rows == 16384);  // lines 23..16406
  REQUIRE(t.channels.size() == 3);
  CHECK(t.channels[0].name == "F");
  CHECK(t.channels[0].unit == "g");
  CHECK(t.channels[1].name == "m_1");
  CHECK(t.channels[1].unit == "m/s^2");
  CHECK(t.channels[2].name == "m_2");
  CHECK(t.channels[2].unit == "m/s^2");
  for (const auto& channel : t.channels) {
    CHECK(channel.samples == 16384);
    CHECK(channel.header_samples == 8192);  // two writes under one header
    CHECK(channel.delta_x == 0.000977);
  }
  // Spot values (sed -n 23p / 1000p / 16406p).
  CHECK(t.channels[0].values[0] == 0.052530);
  CHECK(t.channels[2].values[0] == 0.244440);
  CHECK(t.channels[0].values[977] == 0.054397);
  CHECK(t.channels[1].values[977] == 0.121191);
  CHECK(t.channels[2].values[977] == -0.121979);
  CHECK(t.channels[0].values[16383] == 0.052073);
  CHECK(t.channels[1].values[16383] == 0.235689);
  CHECK(t.channels[2].values[16383] == 0.263686);

  // Independent read: getline + strtod over the data lines.
  std::ifstream in(dataFile("long_single_header_multi_ch.lvm"), std::ios::binary);
  REQUIRE(in.good());
  std::string text_line;
  std::size_t number = 0;
  std::size_t row = 0;
  std::size_t mismatches = 0;
  double min_f = 1e300;
  while (std::getline(in, text_line)) {
    if (++number < 23) continue;
    std::vector<std::string> cells;
    std::stringstream split(text_line);
    std::string cell;
    while (std::getline(split, cell, '\t')) cells.push_back(cell);
    REQUIRE(cells.size() == 4);
    REQUIRE(cells[0].empty());
    for (std::size_t k = 0; k < 3; ++k) {
      const double expected = std::strtod(cells[k + 1].c_str(), nullptr);
      if (t.channels[k].values[row] != expected) ++mismatches;
    }
    min_f = std::min(min_f, std::strtod(cells[1].c_str(), nullptr));
    ++row;
  }
  CHECK(row == t.rows);
  CHECK(mismatches == 0);
  CHECK(min_f == -18.032922);
  CHECK(*std::min_element(t.channels[0].values.begin(), t.channels[0].values.end()) == min_f);
}

TEST_CASE("the views of short.lvm, exactly") {
  const LvmTable t = kincal::readLvm(dataFile("short.lvm"));
  CHECK(kincal::lvmToJson(t) ==
        "{\"format\":\"lvm\",\"segments\":1,\"decimal_separator\":\",\",\"x_columns\":"
        "\"No\",\"channels\":[{\"name\":\"Excitation (Trigger)\",\"unit\":\"Newtons\","
        "\"samples\":10,\"delta_x\":3.90625e-05},{\"name\":\"Response (Trigger)\",\"unit\":"
        "\"m/s^2\",\"samples\":10,\"delta_x\":3.90625e-05}]}\n");
  const std::string csv = kincal::lvmToCsv(t);
  CHECK(csv.rfind("Excitation (Trigger),Response (Trigger)\n0.914018,1.2047920000000001\n"
                  "0.53732100000000005,1.2084029999999999\n",
                  0) == 0);
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 11);
  CHECK(csv.substr(csv.rfind('\n', csv.size() - 2) + 1) ==
        "0.68057199999999995,1.2127749999999999\n");
}

TEST_CASE("the views of multi_time_column.lvm keep every X column, and the CSV reads back") {
  const LvmTable t = kincal::readLvm(dataFile("multi_time_column.lvm"));
  const std::string csv = kincal::lvmToCsv(t);
  CHECK(
      csv ==
      "X_Value,Voltage,X_Value,Acceleration\n"
      "0,-0.035229000000000003,0,0.53260799999999997\n"
      "1.953125e-05,-0.034882000000000003,1.953125e-05,0.50299099999999997\n"
      "3.9062500000000001e-05,-0.034190999999999999,3.9062500000000001e-05,0.46754099999999998\n");
  const LvmTable back = parseCsvText(csv);
  CHECK(back.format == "csv");
  CHECK(back.x_columns == "Multi");
  CHECK(back.columns == t.columns);
  CHECK(back.channels.size() == 2);
  CHECK(back.channels[1].x == t.channels[1].x);
  CHECK(back.channels[1].delta_x == 1.953125e-5);
}

// =============================================================================================
// Shapes, on inline files.

TEST_CASE("full header, X_Columns One, comments, empty cells") {
  const LvmTable t = kincal::parseLvm(
      standardFile({"0.0\t1.5\t-2\tfirst", "0.5\t\t3e2", "1.0\t2.25\t\tlast"}), "file.lvm");
  CHECK(t.rows == 3);
  CHECK(t.column_names == std::vector<std::string>{"X_Value", "A", "B"});
  CHECK(t.columns[0] == std::vector<double>{0.0, 0.5, 1.0});
  CHECK(t.channels[0].values[0] == 1.5);
  CHECK(isNaN(t.channels[0].values[1]));
  CHECK(t.channels[0].values[2] == 2.25);
  CHECK(t.channels[1].values[1] == 300.0);
  CHECK(isNaN(t.channels[1].values[2]));
  CHECK(t.channels[0].samples == 2);
  CHECK(t.channels[1].samples == 2);
  CHECK(t.channels[0].unit == "N");
  CHECK(t.channels[1].unit == "V");
  CHECK(t.channels[0].delta_x == 0.5);
  CHECK(t.channels[0].x == t.columns[0]);
  CHECK(t.comments == std::vector<std::string>{"first", "", "last"});
  CHECK(kincal::lvmToCsv(t) == "X_Value,A,B\n0,1.5,-2\n0.5,,300\n1,2.25,\n");
}

// Written out as parseLvm to show the signature; parse() is the same with "file.lvm".
TEST_CASE("decimal comma and X_Columns No") {
  const LvmTable t = parse(standardFile({"\t1,5\t-2,25", "\t0,125\t3,0E-1"}, "No", ","));
  CHECK(t.decimal_separator == ',');
  CHECK(t.x_columns == "No");
  CHECK(t.column_names == std::vector<std::string>{"A", "B"});
  CHECK(t.channels[0].values == std::vector<double>{1.5, 0.125});
  CHECK(t.channels[1].values == std::vector<double>{-2.25, 0.3});
  CHECK(t.channels[0].x.empty());
  CHECK(kincal::lvmToCsv(t) == "A,B\n1.5,-2.25\n0.125,0.29999999999999999\n");
}

TEST_CASE("X_Columns Multi with channels of different lengths") {
  const std::string text = lines(
      fileHeader("Multi") +
      std::vector<std::string>{"Channels\t2\t\t\t", "Samples\t3\t\t2\t", "Y_Unit_Label\tV\t\tA\t",
                               "Delta_X\t0.1\t\t0.2\t", "***End_of_Header***\t\t\t\t",
                               "X_Value\tU\tX_Value\tI\tComment", "0.0\t1\t0.0\t10",
                               "0.1\t2\t0.2\t20", "0.2\t3\t\t"});
  const LvmTable t = parse(text);
  CHECK(t.x_columns == "Multi");
  CHECK(t.column_names == std::vector<std::string>{"X_Value", "U", "X_Value", "I"});
  CHECK(t.channels[0].x == std::vector<double>{0.0, 0.1, 0.2});
  REQUIRE(t.channels[1].x.size() == 3);
  CHECK(t.channels[1].x[1] == 0.2);
  CHECK(isNaN(t.channels[1].x[2]));
  CHECK(t.channels[1].samples == 2);
  CHECK(t.channels[1].header_samples == 2);
  CHECK(t.channels[1].unit == "A");
  CHECK(t.channels[1].delta_x == 0.2);
  CHECK(kincal::lvmToCsv(t) ==
        "X_Value,U,X_Value,I\n0,1,0,10\n0.10000000000000001,2,0.20000000000000001,20\n"
        "0.20000000000000001,3,,\n");
}

TEST_CASE("two segments (Multi_Headings Yes) are concatenated; time restarts per segment") {
  const std::vector<std::string> column_row = {"X_Value\tA\tB\tComment"};
  const std::string text =
      lines(fileHeader("One", ".", "Yes") + channelHeader("2") + column_row +
            std::vector<std::string>{"0.0\t1\t2", "0.5\t3\t4", "\t"} + channelHeader("3") +
            column_row + std::vector<std::string>{"0.0\t5\t6\tsecond", "0.5\t7\t8", "1.0\t9\t10"});
  const LvmTable t = parse(text);
  CHECK(t.segments == 2);
  CHECK(t.segment_first_row == std::vector<std::size_t>{0, 2});
  CHECK(t.rows == 5);
  CHECK(t.columns[0] == std::vector<double>{0.0, 0.5, 0.0, 0.5, 1.0});
  CHECK(t.channels[0].values == std::vector<double>{1, 3, 5, 7, 9});
  CHECK(t.channels[1].values == std::vector<double>{2, 4, 6, 8, 10});
  CHECK(t.channels[0].header_samples == 5);
  CHECK(t.channels[0].samples == 5);
  CHECK(t.comments == std::vector<std::string>{"", "", "second", "", ""});
  CHECK(kincal::lvmToJson(t) ==
        "{\"format\":\"lvm\",\"segments\":2,\"decimal_separator\":\".\",\"x_columns\":"
        "\"One\",\"channels\":[{\"name\":\"A\",\"unit\":\"N\",\"samples\":5,\"delta_x\":"
        "0.5},{\"name\":\"B\",\"unit\":\"V\",\"samples\":5,\"delta_x\":0.5}]}\n");
}

TEST_CASE("a new channel header without a blank line before it still starts a segment") {
  const std::vector<std::string> column_row = {"X_Value\tA\tB"};
  const std::string text =
      lines(fileHeader() + channelHeader() + column_row + std::vector<std::string>{"0\t1\t2"} +
            channelHeader() + column_row + std::vector<std::string>{"0\t3\t4"});
  const LvmTable t = parse(text);
  CHECK(t.segments == 2);
  CHECK(t.channels[0].values == std::vector<double>{1, 3});
}

TEST_CASE("column-name row only: X_Columns inferred") {
  SUBCASE("One") {
    const LvmTable t = parse("X_Value\tA\tB\tComment\n0\t1\t2\tc\n1\t3\t4\n");
    CHECK(t.x_columns == "One");
    CHECK(t.header.empty());
    CHECK(t.column_names == std::vector<std::string>{"X_Value", "A", "B"});
    CHECK(t.channels[0].x == std::vector<double>{0, 1});
    CHECK(t.channels[0].delta_x == 1.0);  // mean spacing of the X values
    CHECK(t.comments == std::vector<std::string>{"c", ""});
  }
  SUBCASE("No, when the X_Value column is empty in every row") {
    const LvmTable t = parse("X_Value\tA\tB\n\t1\t2\n\t3\t4\n");
    CHECK(t.x_columns == "No");
    CHECK(t.column_names == std::vector<std::string>{"A", "B"});
    CHECK(t.channels[1].values == std::vector<double>{2, 4});
    CHECK(t.channels[1].x.empty());
    CHECK(t.channels[1].delta_x == 0.0);
    CHECK(kincal::lvmToCsv(t) == "A,B\n1,2\n3,4\n");
  }
  SUBCASE("Multi") {
    const LvmTable t = parse("X_Value\tA\tX_Value\tB\n0\t1\t0\t2\n2\t3\t4\t5\n");
    CHECK(t.x_columns == "Multi");
    CHECK(t.channels[1].x == std::vector<double>{0, 4});
    CHECK(t.channels[1].delta_x == 4.0);
    CHECK(t.channels[1].x0 == 0.0);
  }
}

TEST_CASE("no header at all: numeric rows") {
  SUBCASE("every column is a channel") {
    const LvmTable t = parse("0.1\t1\t2\n0.2\t3\t4");
    CHECK(t.x_columns == "No");
    CHECK(t.segments == 1);
    CHECK(t.rows == 2);
    CHECK(t.column_names == std::vector<std::string>{"Untitled", "Untitled 1", "Untitled 2"});
    CHECK(t.channels[0].values == std::vector<double>{0.1, 0.2});
    CHECK(t.channels[2].values == std::vector<double>{2, 4});
    CHECK(t.channels[0].delta_x == 0.0);
  }
  SUBCASE("a first column empty in every row is the X_Value column of X_Columns No") {
    const LvmTable t = parse("\t1\t2\n\t3\t4\n");
    CHECK(t.x_columns == "No");
    CHECK(t.column_names == std::vector<std::string>{"Untitled", "Untitled 1"});
    CHECK(t.channels[0].values == std::vector<double>{1, 3});
  }
  SUBCASE("a header-less decimal-comma file needs the option") {
    LvmOptions options;
    options.default_decimal_separator = ',';
    const LvmTable t = parse("1,5\t2,5\n", options);
    CHECK(t.channels[1].values == std::vector<double>{2.5});
    CHECK_THROWS_WITH_AS(parse("1,5\t2,5\n"),
                         "file.lvm:1: column 1 \"Untitled\": cannot read \"1,5\" as a number "
                         "(hint: the file's decimal separator is \".\" but the cell has \",\"; "
                         "check the Decimal_Separator line or "
                         "LvmOptions::default_decimal_separator)",
                         InputError);
  }
}

TEST_CASE("file header followed directly by data: names from X_Columns") {
  const LvmTable t =
      parse(lines(fileHeader("One") + std::vector<std::string>{"0\t1\t2", "1\t3\t4"}));
  CHECK(t.column_names == std::vector<std::string>{"X_Value", "Untitled", "Untitled 1"});
  CHECK(t.channels[1].x == std::vector<double>{0, 1});
  CHECK(t.channels[1].delta_x == 1.0);
}

TEST_CASE("line endings: CRLF, CR, trailing newline or none; byte-order mark") {
  const std::string lf = standardFile({"0\t1\t2\tx", "1\t3\t4"});
  const LvmTable reference = parse(lf);
  std::string crlf;
  for (const char c : lf) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  std::string cr = lf;
  std::replace(cr.begin(), cr.end(), '\n', '\r');
  std::string none = lf.substr(0, lf.size() - 1);
  for (const std::string& text : {crlf, cr, none, "\xEF\xBB\xBF" + lf, lf + "\n\n"}) {
    const LvmTable t = parse(text);
    CHECK(t.columns == reference.columns);
    CHECK(t.comments == reference.comments);
    CHECK(t.channels[1].unit == "V");
  }
  // Messages count CRLF lines as lines.
  std::string bad = standardFile({"0\t1\t2", "1\tx\t4"});
  std::string bad_crlf;
  for (const char c : bad) {
    if (c == '\n') bad_crlf += '\r';
    bad_crlf += c;
  }
  CHECK_THROWS_WITH_AS(parse(bad_crlf),
                       "file.lvm:25: column 2 \"A\": cannot read \"x\" as a number", InputError);
}

TEST_CASE("Separator Comma") {
  const std::string text =
      "LabVIEW Measurement,\nWriter_Version,2\nReader_Version,2\nSeparator,Comma\n"
      "Decimal_Separator,.\nMulti_Headings,No\nX_Columns,One\nTime_Pref,Absolute\n"
      "***End_of_Header***,\n,\nChannels,2,,\nSamples,2,2,\nY_Unit_Label,Volts,Volts,\n"
      "Delta_X,2.000000E-6,2.000000E-6,\n***End_of_Header***,,,\nX_Value,a,b,Comment\n"
      "0.000000,1.5,2.5\n0.000002,-1.5,,ok\n";
  const LvmTable t = parse(text);
  CHECK(t.header.at("Separator") == "Comma");
  CHECK(t.column_names == std::vector<std::string>{"X_Value", "a", "b"});
  CHECK(t.channels[0].values == std::vector<double>{1.5, -1.5});
  CHECK(isNaN(t.channels[1].values[1]));
  CHECK(t.channels[1].delta_x == 2e-6);
  CHECK(t.comments == std::vector<std::string>{"", "ok"});
}

TEST_CASE("Latin-1 and UTF-8 text both come out as UTF-8") {
  const std::string latin1 =
      "X_Value\tTemp (\xB0"
      "C)\tComment\n0\t1\tr\xE9sum\xE9\n";
  const LvmTable a = parse(latin1);
  CHECK(a.channels[0].name ==
        "Temp (\xC2\xB0"
        "C)");
  CHECK(a.comments[0] == "r\xC3\xA9sum\xC3\xA9");
  const std::string utf8 =
      "X_Value\tTemp (\xC2\xB0"
      "C)\n0\t1\n";
  CHECK(parse(utf8).channels[0].name ==
        "Temp (\xC2\xB0"
        "C)");
}

TEST_CASE("special blocks are skipped, a repeated file header is accepted") {
  const std::string text =
      lines(fileHeader() +
            std::vector<std::string>{"***Start_Special***", "anything\there", "***End_Special***"} +
            channelHeader() + std::vector<std::string>{"X_Value\tA\tB", "0\t1\t2"} + fileHeader() +
            channelHeader() + std::vector<std::string>{"X_Value\tA\tB", "0\t3\t4"});
  const LvmTable t = parse(text);
  CHECK(t.segments == 2);
  CHECK(t.channels[0].values == std::vector<double>{1, 3});
}

TEST_CASE("NaN and Inf texts are accepted only when asked for") {
  LvmOptions options;
  options.allow_non_finite = true;
  const LvmTable t = parse(standardFile({"0\tNaN\tInf", "1\t-inf\t2"}), options);
  CHECK(isNaN(t.channels[0].values[0]));
  CHECK(t.channels[1].values[0] == HUGE_VAL);
  CHECK(t.channels[0].values[1] == -HUGE_VAL);
  CHECK(t.channels[0].samples == 1);
}

// =============================================================================================
// Errors: every message pinned.

TEST_CASE("a non-numeric cell names file, line, column and text") {
  // The data starts on line 24, so the fourth data row is line 27.
  const std::string text =
      lines(fileHeader("One", ",") + channelHeader("3", "V", "0.5", ',') +
            std::vector<std::string>{"X_Value\tResponse\tB", "0,0\t1,0\t1", "0,1\t1,1\t1",
                                     "0,2\t1,2\t1", "0,3\t1,2x\t1"});
  CHECK_THROWS_WITH_AS(parse(text),
                       "file.lvm:27: column 2 \"Response\": cannot read \"1,2x\" as a number",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1,5\t2"})),
                       "file.lvm:24: column 2 \"A\": cannot read \"1,5\" as a number (hint: the "
                       "file's decimal separator is \".\" but the cell has \",\"; check the "
                       "Decimal_Separator line or LvmOptions::default_decimal_separator)",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1.5\t2"}, "One", ",")),
                       "file.lvm:24: column 2 \"A\": cannot read \"1.5\" as a number (hint: the "
                       "file's decimal separator is \",\" but the cell has \".\", which is not "
                       "accepted)",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t2", "oops\t1\t2"})),
                       "file.lvm:25: column 1 \"X_Value\": cannot read \"oops\" as a number",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t0x1A"})),
                       "file.lvm:24: column 3 \"B\": cannot read \"0x1A\" as a number", InputError);
}

TEST_CASE("NaN, Inf and out-of-range texts are errors by default") {
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\tnan\t1"})),
                       "file.lvm:24: column 2 \"A\": not a finite number; expected a finite "
                       "number, got \"nan\" (hint: set LvmOptions::allow_non_finite to accept NaN "
                       "and Inf)",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t-Inf"})),
                       "file.lvm:24: column 3 \"B\": not a finite number; expected a finite "
                       "number, got \"-Inf\" (hint: set LvmOptions::allow_non_finite to accept "
                       "NaN and Inf)",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1e999\t1"})),
                       "file.lvm:24: column 2 \"A\": number out of range; expected a value a "
                       "double can hold, got \"1e999\"",
                       InputError);
}

TEST_CASE("truncated rows") {
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t2", "0.5", "1\t2\t3"})),
                       "file.lvm:25: truncated row; expected 3 cells separated by tabs, got 1 "
                       "(\"0.5\") (hint: the line has no separator; was the recording cut off?)",
                       InputError);
  const std::string cut_row = standardFile({"0\t1\t2", "1\t3"});
  CHECK_THROWS_WITH_AS(parse(cut_row.substr(0, cut_row.size() - 1)),
                       "file.lvm:25: truncated last row; expected 3 cells like the row before, "
                       "got 2 (hint: the file ends without a newline in the middle of a row; was "
                       "the recording cut off?)",
                       InputError);
  // The same row with its newline is a row whose last channel is empty.
  CHECK(isNaN(parse(cut_row).channels[1].values[1]));
  const std::string cut_number = standardFile({"0\t1\t2", "1\t3\t4.5e"});
  CHECK_THROWS_WITH_AS(parse(cut_number.substr(0, cut_number.size() - 1)),
                       "file.lvm:25: truncated last row; column 3 \"B\": cannot read \"4.5e\" as a "
                       "number (hint: the file ends without a newline in the middle of a number; "
                       "was the recording cut off?)",
                       InputError);
}

TEST_CASE("more cells than columns") {
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t2\tok\textra"})),
                       "file.lvm:24: too many cells; expected at most 4 (the columns named on line "
                       "23), got 5 (hint: cell 5 holds \"extra\"; is the separator right?)",
                       InputError);
  CHECK_THROWS_WITH_AS(parse("1\t2\n1\t2\t3\n"),
                       "file.lvm:2: too many cells; expected at most 2 (as in the first data row, "
                       "line 1), got 3 (hint: cell 3 holds \"3\"; is the separator right?)",
                       InputError);
  // Trailing empty cells are separators, not data.
  CHECK(parse(standardFile({"0\t1\t2\tok\t\t"})).rows == 1);
}

TEST_CASE("time going backwards within a segment") {
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t2", "0.002\t1\t2", "0.001\t1\t2"})),
                       "file.lvm:26: column 1 \"X_Value\": time goes backwards within segment 1; "
                       "expected at least 0.002 (line 25), got 0.001 (hint: sort the rows, or "
                       "split the file where the time restarts)",
                       InputError);
}

TEST_CASE("rows of plain decimals, read in one pass, have the bits of rows read cell by cell") {
  // The reader takes a row of plain decimals (digits, a decimal separator, a leading minus) in
  // one pass over the line, and any other row cell by cell; a row that starts with a space is
  // always read cell by cell (its first cell is trimmed). The same rows both ways: the same bits.
  std::mt19937_64 rng(20261217);
  for (const std::string decimal : {".", ","}) {
    std::vector<std::string> rows;
    for (int i = 0; i < 3000; ++i) {
      auto cell = [&](int kind) {
        char text[64];
        const double x = std::ldexp(static_cast<double>(rng() >> 11), -static_cast<int>(rng() % 60));
        switch (kind) {
          case 0: std::snprintf(text, sizeof text, "%llu", static_cast<unsigned long long>(rng() % 65536)); break;
          case 1: std::snprintf(text, sizeof text, "%.*f", static_cast<int>(rng() % 19), -x); break;
          case 2: std::snprintf(text, sizeof text, "%.17g", x); break;  // often an exponent
          case 3: std::snprintf(text, sizeof text, "%.20f", x); break;  // more digits than the scan takes
          default: std::snprintf(text, sizeof text, "-0"); break;
        }
        std::string out = text;
        if (decimal == ",") std::replace(out.begin(), out.end(), '.', ',');
        return out;
      };
      char time[32];
      std::snprintf(time, sizeof time, "%.6f", 0.001 * i);
      std::string row = time;
      if (decimal == ",") std::replace(row.begin(), row.end(), '.', ',');
      const std::string a = cell(static_cast<int>(rng() % 5)), b = cell(static_cast<int>(rng() % 2));
      row.append(1, '\t').append(a).append(1, '\t').append(b);
      if (rng() % 4 == 0) row += "\t";  // an empty Comment cell
      rows.push_back(row);
    }
    std::vector<std::string> spaced = rows;
    for (auto& row : spaced) row.insert(row.begin(), ' ');
    const LvmTable a = parse(standardFile(rows, "One", decimal));
    const LvmTable b = parse(standardFile(spaced, "One", decimal));
    REQUIRE(a.rows == 3000);
    REQUIRE(b.rows == 3000);
    REQUIRE(a.channels.size() == 2);
    for (std::size_t k = 0; k < 2; ++k) {
      REQUIRE(a.channels[k].values.size() == 3000);
      REQUIRE(b.channels[k].values.size() == 3000);
      CHECK(std::memcmp(a.channels[k].values.data(), b.channels[k].values.data(), 3000 * sizeof(double)) == 0);
      CHECK(std::memcmp(a.channels[k].x.data(), b.channels[k].x.data(), 3000 * sizeof(double)) == 0);
    }
    // The same rows as CSV (the decimal point only).
    if (decimal == ".") {
      std::string csv = "time,A,B\n", csv_spaced = csv;
      for (std::string row : rows) {
        std::replace(row.begin(), row.end(), '\t', ',');
        if (!row.empty() && row.back() == ',') row.pop_back();
        csv += row + "\n";
        csv_spaced += " " + row + "\n";
      }
      const LvmTable c = parseCsvText(csv);
      const LvmTable d = parseCsvText(csv_spaced);
      REQUIRE(c.rows == 3000);
      REQUIRE(d.rows == 3000);
      for (std::size_t k = 0; k < 2; ++k) {
        CHECK(std::memcmp(c.channels[k].values.data(), a.channels[k].values.data(), 3000 * sizeof(double)) == 0);
        CHECK(std::memcmp(d.channels[k].values.data(), a.channels[k].values.data(), 3000 * sizeof(double)) == 0);
        CHECK(std::memcmp(c.channels[k].x.data(), a.channels[k].x.data(), 3000 * sizeof(double)) == 0);
      }
    }
  }
  // A plain row after plain rows whose time goes back: the message names the row before it.
  CHECK_THROWS_WITH_AS(parse(standardFile({"0\t1\t2", "0.001\t1\t2", "0.002\t-1\t2", "0.0015\t1\t2"})),
                       "file.lvm:27: column 1 \"X_Value\": time goes backwards within segment 1; "
                       "expected at least 0.002 (line 26), got 0.0015 (hint: sort the rows, or "
                       "split the file where the time restarts)",
                       InputError);
}

TEST_CASE("a value in the X_Value column of an X_Columns No file") {
  CHECK_THROWS_WITH_AS(parse(standardFile({"\t1\t2", "0.5\t1\t2"}, "No")),
                       "file.lvm:25: column 1 \"X_Value\": holds a value although X_Columns is "
                       "No; expected an empty cell, got \"0.5\"",
                       InputError);
}

TEST_CASE("segments with differing layouts are refused") {
  const std::vector<std::string> first =
      channelHeader() + std::vector<std::string>{"X_Value\tA\tB", "0\t1\t2", ""};
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + first + channelHeader() +
                  std::vector<std::string>{"X_Value\tA\tC", "0\t1\t2"})),
      "file.lvm:35: segment 2 has a different channel layout; expected columns \"X_Value\", "
      "\"A\", \"B\" as in segment 1 (line 23), got \"X_Value\", \"A\", \"C\" (hint: read the "
      "segments into separate tables)",
      InputError);
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + first + channelHeader("3", "mV") +
                  std::vector<std::string>{"X_Value\tA\tB", "0\t1\t2"})),
      "file.lvm:30: segment 2 has a different channel layout; expected unit \"V\" for channel "
      "\"B\" as in segment 1, got \"mV\" (hint: read the segments into separate tables)",
      InputError);
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + first + channelHeader("3", "V", "0.25") +
                  std::vector<std::string>{"X_Value\tA\tB", "0\t1\t2"})),
      "file.lvm:33: segment 2 changes Delta_X of channel \"B\"; expected 0.5 as in segment 1, got "
      "0.25 (hint: read the segments into separate tables)",
      InputError);
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + first + fileHeader("Multi"))),
      "file.lvm:32: second file header changes X_Columns; expected One as in the file header on "
      "line 1, got Multi",
      InputError);
}

TEST_CASE("header problems") {
  CHECK_THROWS_WITH_AS(parse("LabVIEW Measurement\t\nSeparator\tTab\nX_Columns\tOne\n"),
                       "file.lvm:1: file header has no ***End_of_Header***; expected it before the "
                       "end of the file",
                       InputError);
  std::vector<std::string> header = fileHeader();
  header[3] = "Separator\tSemicolon";
  CHECK_THROWS_WITH_AS(
      parse(lines(header)),
      "file.lvm:4: unsupported Separator; expected Tab or Comma, got \"Semicolon\"", InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader("One", ";"))),
                       "file.lvm:5: unsupported Decimal_Separator; expected \".\" or \",\", got "
                       "\";\"",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader("Two"))),
                       "file.lvm:7: unsupported X_Columns; expected One, No or Multi, got \"Two\"",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader("One", ".", "Maybe"))),
                       "file.lvm:6: unsupported Multi_Headings; expected Yes or No, got \"Maybe\"",
                       InputError);
  CHECK_THROWS_WITH_AS(parse("LabVIEW Measurement,\nSeparator,Comma\nDecimal_Separator,,\n"
                             "***End_of_Header***,\n"),
                       "file.lvm:3: Decimal_Separator \",\" cannot be used with Separator Comma; "
                       "expected \".\"",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader())),
                       "file.lvm:12: no data; expected a channel header, a column row or numeric "
                       "rows after the file header, got the end of the file",
                       InputError);
  std::vector<std::string> no_end = channelHeader();
  no_end.pop_back();
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + no_end + std::vector<std::string>{"X_Value\tA\tB"})),
      "file.lvm:14: channel header has no ***End_of_Header***; expected it before "
      "the column row on line 22",
      InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader() + no_end)),
                       "file.lvm:14: channel header has no ***End_of_Header***; expected it before "
                       "the end of the file",
                       InputError);
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + channelHeader() + std::vector<std::string>{"0\t1\t2"})),
      "file.lvm:23: missing column-name row; expected a row starting with X_Value "
      "after the channel header ending on line 22, got \"0\"",
      InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader() + channelHeader())),
                       "file.lvm:22: missing column-name row; expected a row starting with X_Value "
                       "after the channel header ending on line 22, got the end of the file",
                       InputError);
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + channelHeader() + std::vector<std::string>{"X_Value\tA\tB\tC"})),
      "file.lvm:23: column row does not match the channel header; expected 2 "
      "channels (Channels on line 14), got 3",
      InputError);
  CHECK_THROWS_WITH_AS(parse(lines(fileHeader("Multi") +
                                   std::vector<std::string>{"X_Value\tA\tB\tX_Value", "0\t1"})),
                       "file.lvm:14: column row does not fit X_Columns Multi; expected X_Value "
                       "before each channel, got \"B\" in column 3",
                       InputError);
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader("One") + std::vector<std::string>{"X_Value\tA\tX_Value\tB", "0\t1"})),
      "file.lvm:14: column row does not fit X_Columns One; expected X_Value in "
      "column 1 only, got X_Value in column 3",
      InputError);
  std::vector<std::string> bad_samples = channelHeader("1.5");
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + bad_samples + std::vector<std::string>{"X_Value\tA\tB"})),
      "file.lvm:15: Samples of channel \"A\": cannot read \"1.5\" as a whole "
      "number",
      InputError);
  std::vector<std::string> bad_delta = channelHeader("3", "V", "fast");
  CHECK_THROWS_WITH_AS(
      parse(lines(fileHeader() + bad_delta + std::vector<std::string>{"X_Value\tA\tB"})),
      "file.lvm:21: Delta_X of channel \"B\": cannot read \"fast\" as a number", InputError);
  CHECK_THROWS_WITH_AS(parse("X_Value\tA\n0\t1\n***End_of_Header***\n"),
                       "file.lvm:3: unexpected ***End_of_Header***; expected it only at the end of "
                       "a file header or a channel header",
                       InputError);
  CHECK_THROWS_WITH_AS(parse("X_Value\tA\n***Start_Special***\n0\t1\n"),
                       "file.lvm:2: ***Start_Special*** block has no ***End_Special***; expected "
                       "it before the end of the file",
                       InputError);
}

TEST_CASE("not a measurement file, or no data") {
  CHECK_THROWS_WITH_AS(parse("hello world\n1\t2\n"),
                       "file.lvm:1: not a LabVIEW measurement file; expected \"LabVIEW "
                       "Measurement\", a column row starting with X_Value or numeric rows, got "
                       "\"hello world\"",
                       InputError);
  CHECK_THROWS_WITH_AS(parse(""),
                       "file.lvm: empty file; expected a LabVIEW measurement file or numeric rows, "
                       "got 0 bytes",
                       InputError);
  CHECK_THROWS_WITH_AS(parse("\n\t\n  \n"),
                       "file.lvm: no data; expected a LabVIEW measurement file or numeric rows, "
                       "got only blank lines",
                       InputError);
}

TEST_CASE("files that cannot be read, and bad options") {
  CHECK_THROWS_WITH_AS(kincal::readLvm("/nonexistent/dir/x.lvm"),
                       "/nonexistent/dir/x.lvm: cannot open the file; expected a readable file, "
                       "got \"No such file or directory\" (hint: check the path and the "
                       "permissions)",
                       IoError);
  CHECK_THROWS_AS(kincal::readCsv("/nonexistent/dir/x.csv"), IoError);
  CHECK_THROWS_AS(kincal::readLvm(KINCAL_LVM_DATA_DIR), IoError);  // a directory
  LvmOptions options;
  options.default_decimal_separator = ';';
  CHECK(options.validate().size() == 1);
  CHECK(LvmOptions{}.validate().empty());
  CHECK_THROWS_WITH_AS(parse("1\n", options),
                       "LvmOptions::default_decimal_separator: unsupported value; expected \".\" "
                       "or \",\", got \";\"",
                       InputError);
}

// =============================================================================================
// CSV.

TEST_CASE("CSV with a time column") {
  const LvmTable t =
      parseCsvText("Time (s),Force,\"Angle, deg\"\r\n0,1.5,2\r\n0.5,,3\r\n1.0,-1,4\r\n");
  CHECK(t.format == "csv");
  CHECK(t.segments == 1);
  CHECK(t.x_columns == "One");
  CHECK(t.decimal_separator == '.');
  CHECK(t.column_names == std::vector<std::string>{"Time (s)", "Force", "Angle, deg"});
  REQUIRE(t.channels.size() == 2);
  CHECK(t.channels[0].values[0] == 1.5);
  CHECK(isNaN(t.channels[0].values[1]));
  CHECK(t.channels[0].samples == 2);
  CHECK(t.channels[1].x == std::vector<double>{0, 0.5, 1.0});
  CHECK(t.channels[1].delta_x == 0.5);
  CHECK(t.channels[1].unit == "");
  CHECK(kincal::lvmToCsv(t) == "Time (s),Force,\"Angle, deg\"\n0,1.5,2\n0.5,,3\n1,-1,4\n");
  CHECK(kincal::lvmToJson(t) ==
        "{\"format\":\"csv\",\"segments\":1,\"decimal_separator\":\".\",\"x_columns\":"
        "\"One\",\"channels\":[{\"name\":\"Force\",\"unit\":\"\",\"samples\":2,"
        "\"delta_x\":0.5},{\"name\":\"Angle, deg\",\"unit\":\"\",\"samples\":3,"
        "\"delta_x\":0.5}]}\n");
}

TEST_CASE("CSV without a time column, with a Comment column and quoted names") {
  const LvmTable t = parseCsvText("\"say \"\"hi\"\"\",timer,Comment\n1,2,\"a, b\"\n3,4\n");
  CHECK(t.x_columns == "No");  // "timer" is not a time name: a letter follows "time"
  CHECK(t.column_names == std::vector<std::string>{"say \"hi\"", "timer"});
  CHECK(t.channels[0].values == std::vector<double>{1, 3});
  CHECK(t.channels[0].x.empty());
  CHECK(t.comments == std::vector<std::string>{"a, b", ""});
  CHECK(kincal::lvmToCsv(t) == "\"say \"\"hi\"\"\",timer\n1,2\n3,4\n");
}

TEST_CASE("CSV view round trip through readCsv for an lvm file") {
  const LvmTable t = kincal::readLvm(dataFile("with_empty_fields.lvm"));
  const LvmTable back = parseCsvText(kincal::lvmToCsv(t));
  CHECK(back.x_columns == "One");
  CHECK(back.column_names == t.column_names);
  REQUIRE(back.columns.size() == t.columns.size());
  for (std::size_t c = 0; c < t.columns.size(); ++c) {
    for (std::size_t r = 0; r < t.rows; ++r) {
      const double a = t.columns[c][r];
      const double b = back.columns[c][r];
      CHECK(((isNaN(a) && isNaN(b)) || a == b));
    }
  }
}

TEST_CASE("CSV errors") {
  CHECK_THROWS_WITH_AS(parseCsvText("1,2\n3,4\n"),
                       "file.csv:1: no header row; expected column names in the first row, got "
                       "\"1\", ... (hint: add a first row naming the columns)",
                       InputError);
  CHECK_THROWS_WITH_AS(parseCsvText("a,,c\n1,2,3\n"),
                       "file.csv:1: column 2 has no name; expected a name in the header row",
                       InputError);
  CHECK_THROWS_WITH_AS(parseCsvText("a,b\n1,\"2\n"),
                       "file.csv:2: column 2: unterminated quoted cell; expected a closing '\"' "
                       "before the end of the line (hint: line breaks inside quoted cells are not "
                       "supported)",
                       InputError);
  CHECK_THROWS_WITH_AS(parseCsvText("a,b\n\"1\"x,2\n"),
                       "file.csv:2: column 1: text after a closing quote; expected ',' or the end "
                       "of the line, got \"x\"",
                       InputError);
  CHECK_THROWS_WITH_AS(parseCsvText("time,b\n0,1\n1,1;5\n"),
                       "file.csv:3: column 2 \"b\": cannot read \"1;5\" as a number", InputError);
  CHECK_THROWS_WITH_AS(parseCsvText("time,b\n1,1\n0,1\n"),
                       "file.csv:3: column 1 \"time\": time goes backwards within segment 1; "
                       "expected at least 1 (line 2), got 0 (hint: sort the rows, or split the "
                       "file where the time restarts)",
                       InputError);
  CHECK_THROWS_WITH_AS(parseCsvText("a,b\n1,2,3\n"),
                       "file.csv:2: too many cells; expected at most 2 (the columns named on line "
                       "1), got 3 (hint: cell 3 holds \"3\"; is the separator right?)",
                       InputError);
  CHECK_THROWS_WITH_AS(parseCsvText(""),
                       "file.csv: empty file; expected a header row of column names, got 0 bytes",
                       InputError);
}

// =============================================================================================
// JSON escaping.

TEST_CASE("JSON strings are escaped and converted to UTF-8") {
  LvmTable t;
  t.format = "lvm";
  t.segments = 1;
  t.x_columns = "One";
  kincal::LvmChannel channel;
  channel.name = "a\"b\\c\td\x01\n";
  const std::string latin1_unit = {'\xB0', 'C'};  // a Latin-1 byte put in by hand
  channel.unit = latin1_unit;
  channel.samples = 3;
  channel.delta_x = 0.001;
  t.channels.push_back(channel);
  channel.name = "inf";
  channel.unit = "\xC2\xB5m";  // already UTF-8
  channel.delta_x = HUGE_VAL;
  t.channels.push_back(channel);
  CHECK(kincal::lvmToJson(t) ==
        "{\"format\":\"lvm\",\"segments\":1,\"decimal_separator\":\".\",\"x_columns\":"
        "\"One\",\"channels\":[{\"name\":\"a\\\"b\\\\c\\td\\u0001\\n\",\"unit\":"
        "\"\xC2\xB0"
        "C\",\"samples\":3,\"delta_x\":0.001},{\"name\":\"inf\",\"unit\":"
        "\"\xC2\xB5m\",\"samples\":3,\"delta_x\":null}]}\n");
}

// =============================================================================================
// Throughput: 60 s × 6 channels × 1 kHz, as LabVIEW writes it (X_Columns One, "%.6f").

TEST_CASE("a 60 s x 6-channel x 1 kHz recording") {
  std::string text = lines(
      fileHeader() + std::vector<std::string>{
                         "Channels\t6", "Samples\t60000\t60000\t60000\t60000\t60000\t60000",
                         "Delta_X\t0.001000\t0.001000\t0.001000\t0.001000\t0.001000\t0.001000",
                         "***End_of_Header***", "X_Value\tc0\tc1\tc2\tc3\tc4\tc5\tComment"});
  char cell[32];
  for (int row = 0; row < 60000; ++row) {
    std::snprintf(cell, sizeof cell, "%.6f", row * 0.001);
    text += cell;
    for (int k = 0; k < 6; ++k) {
      std::snprintf(cell, sizeof cell, "\t%.6f", std::sin(row * 0.01 + k) * (k + 1));
      text += cell;
    }
    text += "\n";
  }
  // The first parse also pays for faulting in fresh pages for the result; the second shows the
  // parser itself. Reported, not checked: the machine and the build type decide the figure.
  const double megabytes = static_cast<double>(text.size()) / 1e6;
  LvmTable t;
  for (const char* run : {"first", "second"}) {
    const auto start = std::chrono::steady_clock::now();
    t = parse(text);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    MESSAGE(std::string(run) << " parse of " << megabytes << " MB: " << seconds * 1e3 << " ms, "
                             << megabytes / seconds << " MB/s");
  }
  CHECK(t.rows == 60000);
  REQUIRE(t.channels.size() == 6);
  CHECK(t.channels[5].samples == 60000);
  CHECK(t.columns[0][59999] == 59.999);
  std::snprintf(cell, sizeof cell, "%.6f", std::sin(59999 * 0.01 + 5) * 6);
  CHECK(t.channels[5].values[59999] == std::strtod(cell, nullptr));
}

TEST_CASE("numbers: the plain-decimal fast path gives from_chars' bits") {
  // 200 000 cells of every shape the fast path takes (integers, signs, up to 19 digits, up to 22
  // decimals) and some it hands on (exponents, long mantissas), each against std::from_chars.
  std::mt19937_64 rng(99);
  std::vector<std::string> cells;
  for (int i = 0; i < 200000; ++i) {
    const int digits = 1 + static_cast<int>(rng() % 23);
    const int mode = static_cast<int>(rng() % 4);
    // A decimal point between two digits (modes 1–3), an exponent (mode 3).
    const int point = mode >= 1 && digits >= 2 ? 1 + static_cast<int>(rng() % static_cast<unsigned>(digits - 1)) : -1;
    std::string cell;
    if (rng() % 3 == 0) cell.push_back('-');
    for (int d = 0; d < digits; ++d) {
      if (d == point) cell.push_back('.');
      cell.push_back(static_cast<char>('0' + rng() % 10));
    }
    if (mode == 3) {
      cell.push_back('e');
      cell.append(std::to_string(static_cast<int>(rng() % 40) - 20));
    }
    cells.push_back(cell);
  }
  std::string text;
  for (std::size_t i = 0; i < cells.size(); i += 2) text += cells[i] + "\t" + cells[i + 1] + "\n";
  const LvmTable t = parse(text);
  REQUIRE(t.channels.size() == 2);
  REQUIRE(t.channels[0].values.size() == cells.size() / 2);
  int mismatches = 0;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    double expected = 0.0;
    const std::string& c = cells[i];
    std::from_chars(c.data(), c.data() + c.size(), expected);
    const double got = t.channels[i % 2].values[i / 2];
    if (!(got == expected) && !(std::isnan(got) && std::isnan(expected))) {
      if (++mismatches < 5) MESSAGE(c << ": " << got << " vs from_chars " << expected);
    }
  }
  CHECK(mismatches == 0);
}
