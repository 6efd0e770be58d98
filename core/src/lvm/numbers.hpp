// Number scanning of the .lvm and CSV reader: one cell to a double (the plain-decimal fast path,
// from_chars otherwise), whole numbers of header cells, a line split into cells. Inline: the data
// rows call them for every cell.
#pragma once

#include "lvm/text.hpp"

namespace kincal::lvm {

enum class NumberStatus { kOk, kEmpty, kBad, kNonFinite, kOutOfRange };

// The cells of a recording are mostly plain decimals (ADC counts, times): `[-]digits[.digits]`
// with at most 19 digits, a mantissa m ≤ 2^53 and k ≤ 22 digits after the point. Their value is
// m / 10^k: one correctly rounded division of two exact doubles (Clinger's fast path), so the
// value from_chars gives, for a third of its cost. Scans the longest such prefix of
// [first, last) and returns where it stops, or nullptr when the prefix is not one of those
// numbers (from_chars decides then).
inline const char* scanPlainDecimal(const char* first, const char* last, char decimal,
                                    double& value) {
  static constexpr double kPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                        1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                        1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const bool negative = first != last && *first == '-';
  if (negative) ++first;
  std::uint64_t mantissa = 0;
  const char* p = first;
  // At most 20 digits before the checks below refuse the number: the mantissa cannot wrap.
  const char* const stop = last - first > 21 ? first + 21 : last;
  while (p != stop && static_cast<unsigned char>(*p - '0') < 10)
    mantissa = mantissa * 10 + static_cast<unsigned char>(*p++ - '0');
  std::ptrdiff_t digits = p - first, fraction = 0;
  if (p != stop && *p == decimal) {
    const char* start = ++p;
    while (p != stop && static_cast<unsigned char>(*p - '0') < 10)
      mantissa = mantissa * 10 + static_cast<unsigned char>(*p++ - '0');
    fraction = p - start;
    digits += fraction;
  }
  if (p - first > 20 || digits == 0 || digits > 19 || mantissa > (std::uint64_t{1} << 53) ||
      fraction > 22)
    return nullptr;
  const double magnitude = static_cast<double>(mantissa) / kPow10[fraction];
  value = negative ? -magnitude : magnitude;
  return p;
}

// True, with its value, when the whole of [first, last) is such a plain decimal.
inline bool parsePlainDecimal(const char* first, const char* last, char decimal, double& value) {
  double scanned = 0.0;
  const char* end = scanPlainDecimal(first, last, decimal, scanned);
  if (end != last) return false;
  value = scanned;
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

inline bool parseWholeNumber(std::string_view cell, std::size_t& value) {
  cell = trimSpaces(cell);
  if (cell.empty()) return false;
  const auto result = std::from_chars(cell.data(), cell.data() + cell.size(), value);
  return result.ec == std::errc() && result.ptr == cell.data() + cell.size();
}

inline void splitCells(std::string_view line, char separator, std::vector<std::string_view>& cells) {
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

}  // namespace kincal::lvm
