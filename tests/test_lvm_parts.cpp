// The pieces of the .lvm/CSV reader on their own (core/src/lvm/): number scanning, cell splitting,
// text helpers. The whole reader is tested through its API in test_lvm.cpp.
#include <doctest/doctest.h>

#include <charconv>
#include <cmath>
#include <cstring>
#include <random>

#include "lvm/numbers.hpp"
#include "lvm/text.hpp"

using namespace kincal::lvm;

TEST_CASE("parseNumber: plain decimals, decimal comma, empty, bad, non-finite, out of range") {
  double v = 0;
  CHECK(parseNumber("32722", '.', v) == NumberStatus::kOk);
  CHECK(v == 32722.0);
  CHECK(parseNumber(" -1.5\t", '.', v) == NumberStatus::kOk);
  CHECK(v == -1.5);
  CHECK(parseNumber("+2", '.', v) == NumberStatus::kOk);
  CHECK(v == 2.0);
  CHECK(parseNumber("3,906250E-5", ',', v) == NumberStatus::kOk);
  CHECK(v == 3.90625e-05);
  CHECK(parseNumber("1.5", ',', v) == NumberStatus::kBad);  // a '.' with a decimal comma
  CHECK(parseNumber("  ", '.', v) == NumberStatus::kEmpty);
  CHECK(std::isnan(v));
  CHECK(parseNumber("1.5e", '.', v) == NumberStatus::kBad);
  CHECK(parseNumber("++1", '.', v) == NumberStatus::kBad);
  CHECK(parseNumber("nan", '.', v) == NumberStatus::kNonFinite);
  CHECK(parseNumber("1e999", '.', v) == NumberStatus::kOutOfRange);
}

TEST_CASE("scanPlainDecimal: where a plain decimal stops, and what it refuses") {
  auto scan = [](std::string_view text, char decimal, double& v) -> long {
    const char* end = scanPlainDecimal(text.data(), text.data() + text.size(), decimal, v);
    return end ? end - text.data() : -1;
  };
  double v = 0;
  CHECK(scan("32722\t1", '.', v) == 5);
  CHECK(v == 32722.0);
  CHECK(scan("-0.125,5", '.', v) == 6);
  CHECK(v == -0.125);
  CHECK(scan("0,5\t", ',', v) == 3);
  CHECK(v == 0.5);
  CHECK(scan("1e5", '.', v) == 1);  // the exponent is left to the caller
  CHECK(scan("7.", '.', v) == 2);
  CHECK(v == 7.0);
  CHECK(scan("-\t1", '.', v) == -1);
  CHECK(scan(".\t1", '.', v) == -1);
  CHECK(scan("\t1", '.', v) == -1);
  CHECK(scan("1234567890123456789", '.', v) == -1);  // 19 digits, above 2^53
  CHECK(scan("9007199254740992", '.', v) == 16);      // 2^53
  CHECK(v == 9007199254740992.0);
  CHECK(scan("9007199254740993", '.', v) == -1);      // above 2^53
  CHECK(scan("12345678901234567890", '.', v) == -1);  // 20 digits
  CHECK(scan("0.00000000000000000001", '.', v) == -1);  // 21 digits
  CHECK(scan("123456789012345678901234\t1", '.', v) == -1);
}

TEST_CASE("parseNumber gives from_chars' bits on random plain decimals") {
  std::mt19937_64 rng(7);
  int checked = 0;
  for (int i = 0; i < 20000; ++i) {
    char text[40];
    const double x = std::ldexp(static_cast<double>(rng() >> 11), -static_cast<int>(rng() % 40)) - 1e6;
    const int length = std::snprintf(text, sizeof text, "%.*f", static_cast<int>(rng() % 9), x);
    double fast = 0, reference = 0;
    REQUIRE(parseNumber(std::string_view(text, static_cast<std::size_t>(length)), '.', fast) == NumberStatus::kOk);
    std::from_chars(text, text + length, reference);
    CHECK(std::memcmp(&fast, &reference, sizeof fast) == 0);
    ++checked;
  }
  CHECK(checked == 20000);
}

TEST_CASE("splitCells keeps empty cells and a trailing empty one") {
  std::vector<std::string_view> cells;
  splitCells("a\t\tb\t", '\t', cells);
  CHECK(cells == std::vector<std::string_view>{"a", "", "b", ""});
  splitCells("", ',', cells);
  CHECK(cells == std::vector<std::string_view>{""});
  std::size_t n = 0;
  CHECK(parseWholeNumber(" 8192 ", n));
  CHECK(n == 8192);
  CHECK_FALSE(parseWholeNumber("81x", n));
}

TEST_CASE("text helpers: UTF-8 kept, Latin-1 converted, messages quoted and cut") {
  CHECK(isValidUtf8("Temperatura (\xC2\xB0" "C)"));
  CHECK_FALSE(isValidUtf8("\xB0"));
  CHECK(toUtf8("\xB0" "C") == "\xC2\xB0" "C");
  CHECK(quoted("abc") == "\"abc\"");
  CHECK(quoted(std::string(50, 'x')) == "\"" + std::string(40, 'x') + "...\"");
  CHECK(trimSpaces("  a b ") == "a b");
  CHECK(isTagLine("***End_of_Header***\t\t", "***End_of_Header***"));
  CHECK_FALSE(isTagLine("***End_of_Header***\tx", "***End_of_Header***"));
  CHECK(isBlank("\t\t ", '\t'));
  CHECK(isUnfinishedNumber("1.5e"));
  CHECK_FALSE(isUnfinishedNumber("1.5"));
}
