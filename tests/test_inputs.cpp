// The bounded input reader, the JSON parser's limits and the checked conversions, with the exact
// messages the user sees.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/input_file.hpp"

using kincal::ConfigError;
using kincal::InputError;
using kincal::IoError;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

std::string integerProblem(const json& j, long long min, long long max) {
  long long v = 0;
  return kincal::integerProblem(j, min, max, v);
}

std::string scratchFile(const std::string& name, const std::string& content) {
  const fs::path dir = fs::temp_directory_path() / "kincal_test_inputs";
  fs::create_directories(dir);
  const fs::path path = dir / name;
  std::ofstream(path, std::ios::binary) << content;
  return path.string();
}

}  // namespace

TEST_CASE("integers are checked in their range before they are narrowed") {
  long long v = 0;
  CHECK(kincal::integerProblem(json(16), 1, 32, v).empty());
  CHECK(v == 16);
  CHECK(kincal::integerProblem(json(16.0), 1, 32, v).empty());  // a number with no fraction
  CHECK(v == 16);
  CHECK(integerProblem(json(4294967306LL), 1, 32) == "expected an integer in 1..32, got 4294967306");
  CHECK(integerProblem(json(18446744073709551615ULL), 0, 10) == "expected an integer in 0..10, got 18446744073709551615");
  CHECK(integerProblem(json(1e300), 4, 30) == "expected an integer in 4..30, got 1e+300");
  CHECK(integerProblem(json(9223372036854775808.0), -9223372036854775807LL - 1, 9223372036854775807LL) ==
        "expected an integer in -9223372036854775808..9223372036854775807, got 9.223372036854776e+18");
  CHECK(integerProblem(json(2.5), 1, 1000000) == "expected an integer in 1..1000000, got 2.5");
  CHECK(integerProblem(json("16"), 1, 32) == "expected an integer in 1..32, got string \"16\"");
  CHECK(integerProblem(json(2), 1, 1) == "expected 1, got 2");
  CHECK_THROWS_WITH_AS(kincal::checkedInteger(json(-3), "f.json: /a", 0, 9), "f.json: /a: expected an integer in 0..9, got -3",
                       ConfigError);
}

TEST_CASE("quantities are finite and inside their range, with the unit") {
  double v = 0;
  CHECK(kincal::numberProblem(json(-250.5), kincal::kPositionMm, v).empty());
  CHECK(v == -250.5);
  CHECK(kincal::numberProblem(json(1e19), kincal::kPositionMm, v) ==
        "expected a finite number in -100000..100000 mm, got 1e+19");
  CHECK(kincal::numberProblem(json(-1), kincal::kSigmaMm, v) == "expected a finite number in 0..10000 mm, got -1");
  CHECK(kincal::numberProblem(json(4294967297LL), kincal::kTimeS, v) ==
        "expected a finite number in 0..1000000 s, got 4294967297");
  CHECK(kincal::numberProblem(json(true), kincal::kAngleRad, v) ==
        "expected a finite number in -1000..1000 rad, got boolean true");
  CHECK_THROWS_WITH_AS(kincal::checkedNumber(std::string("1e308"), "--param club", kincal::kPositionMm),
                       "--param club: expected a finite number in -100000..100000 mm, got \"1e308\"", InputError);
  for (const char* text : {"1e999", "12abc", " 5", "", "nan", "inf"}) {
    CHECK_THROWS_AS(kincal::checkedNumber(std::string(text), "--x", kincal::kPositionMm), InputError);
  }
  CHECK(kincal::checkedNumber(std::string("-12.5"), "--x", kincal::kPositionMm) == -12.5);
}

TEST_CASE("the JSON parser builds what nlohmann builds, within its nesting limit") {
  const std::string text = R"({"a": [1, -2, 3.5, "x", null, true, {"b": {}}], "c": 18446744073709551615, "a2": []})";
  CHECK(kincal::parseJsonText(text, "t.json") == json::parse(text));
  const std::string limit = std::string(100, '[') + std::string(100, ']');
  CHECK(kincal::parseJsonText(limit, "t.json").is_array());
  std::string pointer;
  for (int k = 0; k < 100; ++k) pointer += "/0";
  CHECK_THROWS_WITH_AS(kincal::parseJsonText(std::string(101, '[') + std::string(101, ']'), "t.json"),
                       ("t.json: " + pointer + ": nested deeper than 100 arrays and objects; expected at most 100 levels")
                           .c_str(),
                       ConfigError);
  CHECK_THROWS_WITH_AS(kincal::parseJsonText("{\"a\": [1,\n  1e999]}", "t.json"),
                       "t.json: /a/1 (line 2, column 3): the number 1e999 is out of range; expected a finite number (a "
                       "double, at most 1.8e308 in magnitude)",
                       ConfigError);
  CHECK_THROWS_WITH_AS(kincal::parseJsonText("{\"a~/b\": -1e400}", "t.json"),
                       "t.json: /a~0~1b (line 1, column 10): the number -1e400 is out of range; expected a finite "
                       "number (a double, at most 1.8e308 in magnitude)",
                       ConfigError);
  CHECK_THROWS_WITH_AS(kincal::parseJsonText("", "t.json"),
                       "t.json: not valid JSON: [json.exception.parse_error.101] parse error at line 1, column 1: "
                       "syntax error while parsing value - unexpected end of input; expected '[', '{', or a literal",
                       ConfigError);
}

TEST_CASE("only regular files within the size limit are read") {
  const std::string path = scratchFile("eleven.txt", "0123456789\n");
  CHECK(kincal::readInputFile(path) == "0123456789\n");
  CHECK(kincal::inputFileSize(path) == 11);
  const fs::path dir = fs::path(path).parent_path();
  CHECK_THROWS_WITH_AS(kincal::readInputFile(dir.string(), "a run config"),
                       (dir.string() + ": is a directory; expected a run config (a regular file)").c_str(), IoError);
  CHECK_THROWS_WITH_AS(kincal::readInputFile("/dev/zero"),
                       "/dev/zero: is not a regular file (a character device); expected a file (a regular file)",
                       IoError);
  CHECK_THROWS_WITH_AS(kincal::readInputFile(dir.string() + "/missing.json"),
                       (dir.string() + "/missing.json: cannot open the file; expected a readable file, got \"No such "
                                       "file or directory\" (hint: check the path and the permissions)")
                           .c_str(),
                       IoError);
  ::setenv("KINCAL_MAX_INPUT_BYTES", "11", 1);
  CHECK(kincal::maxInputBytes() == 11);
  CHECK(kincal::readInputFile(path).size() == 11);
  ::setenv("KINCAL_MAX_INPUT_BYTES", "10", 1);
  CHECK_THROWS_WITH_AS(kincal::readInputFile(path),
                       (path + ": 11 bytes is larger than the input size limit of 10 bytes (hint: set "
                               "KINCAL_MAX_INPUT_BYTES to raise it)")
                           .c_str(),
                       IoError);
  ::setenv("KINCAL_MAX_INPUT_BYTES", "1k", 1);
  CHECK_THROWS_WITH_AS(kincal::maxInputBytes(),
                       "KINCAL_MAX_INPUT_BYTES: expected a whole number of bytes >= 1, got \"1k\"", InputError);
  ::unsetenv("KINCAL_MAX_INPUT_BYTES");
  CHECK(kincal::maxInputBytes() == kincal::kDefaultMaxInputBytes);
}
