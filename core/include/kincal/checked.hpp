/// @file
/// Checked conversions of the numbers kincal reads from JSON and the command line: every integer
/// is checked to be an integer inside its range before it is narrowed (no wrap-around, no
/// out-of-range float-to-int cast), every physical quantity to be finite and inside a documented
/// range with its unit. Header-only, so plugins use the same checks.
///
/// The ranges (README, "Limits"):
/// | quantity | range | used for |
/// |---|---|---|
/// | kPositionMm | ±100 000 mm | rig points, touch targets, the ball, body lengths given on the command line |
/// | kSigmaMm | 0 … 10 000 mm | a touch's position σ |
/// | kTimeS | 0 … 1 000 000 s | window starts and ends (zero posture, touches, swings, returns) |
/// | kAngleRad | ±1 000 rad | joint angles and their spreads (touch files: the joint's range of motion) |
///
/// Each function has two forms: `...Problem` returns "" when the value is good (and stores it) or
/// the problem without a prefix (`expected an integer in 1..32, got 4294967306`), for readers
/// that collect every problem; the `checked...` form throws ConfigError `WHERE: problem`, where
/// `WHERE` names the file and the JSON pointer (or the option).
#pragma once

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

/// A physical quantity: its closed range and unit (for the messages).
struct Quantity {
  double min;
  double max;
  const char* unit;
};

inline constexpr Quantity kPositionMm{-1e5, 1e5, "mm"};
inline constexpr Quantity kSigmaMm{0.0, 1e4, "mm"};
inline constexpr Quantity kTimeS{0.0, 1e6, "s"};
inline constexpr Quantity kAngleRad{-1e3, 1e3, "rad"};

namespace checked_detail {
inline std::string shown(const nlohmann::json& j) {
  std::string text = j.dump();
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  return text;
}
inline std::string range(long long min, long long max) {
  if (min == max) return format("%lld", min);
  return format("an integer in %lld..%lld", min, max);
}
inline std::string range(const Quantity& q) {
  return format("a finite number in %.17g..%.17g%s%s", q.min, q.max, *q.unit ? " " : "", q.unit);
}
}  // namespace checked_detail

/// "" when `j` is an integer in [min, max] (a JSON integer, or a number with no fraction), with
/// the value in `out`; else the problem.
inline std::string integerProblem(const nlohmann::json& j, long long min, long long max, long long& out) {
  const std::string expected = "expected " + checked_detail::range(min, max) + ", got ";
  if (j.is_number_unsigned()) {
    const auto v = j.get<std::uint64_t>();
    if (v > static_cast<std::uint64_t>(std::numeric_limits<long long>::max()) || static_cast<long long>(v) > max ||
        static_cast<long long>(v) < min) {
      return expected + j.dump();
    }
    out = static_cast<long long>(v);
    return "";
  }
  if (j.is_number_integer()) {
    const auto v = j.get<long long>();
    if (v < min || v > max) return expected + j.dump();
    out = v;
    return "";
  }
  if (j.is_number_float()) {
    const double v = j.get<double>();
    // Compared as doubles before the cast, which is defined only inside the range of long long.
    if (!std::isfinite(v) || v != std::floor(v) || v < -9223372036854775808.0 || v >= 9223372036854775808.0) {
      return expected + checked_detail::shown(j);
    }
    const auto whole = static_cast<long long>(v);
    if (whole < min || whole > max) return expected + checked_detail::shown(j);
    out = whole;
    return "";
  }
  return expected + j.type_name() + " " + checked_detail::shown(j);
}

/// "" when `j` is a finite number inside `q` (value in `out`), else the problem.
inline std::string numberProblem(const nlohmann::json& j, const Quantity& q, double& out) {
  if (!j.is_number()) return "expected " + checked_detail::range(q) + ", got " + j.type_name() + " " + checked_detail::shown(j);
  const double v = j.get<double>();
  if (!std::isfinite(v) || v < q.min || v > q.max) return "expected " + checked_detail::range(q) + ", got " + checked_detail::shown(j);
  out = v;
  return "";
}

/// "" when the whole of `text` is a finite number inside `q` (value in `out`), else the problem.
inline std::string numberProblem(const std::string& text, const Quantity& q, double& out) {
  const std::string expected = "expected " + checked_detail::range(q) + ", got \"" + text + "\"";
  if (text.empty() || std::isspace(static_cast<unsigned char>(text[0]))) return expected;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v) || v < q.min || v > q.max) {
    return expected;
  }
  out = v;
  return "";
}

/// The integer at `where` in [min, max]; throws ConfigError `WHERE: expected ..., got ...`.
inline long long checkedInteger(const nlohmann::json& j, const std::string& where, long long min, long long max) {
  long long out = 0;
  const std::string problem = integerProblem(j, min, max, out);
  if (!problem.empty()) throw ConfigError(where + ": " + problem);
  return out;
}

/// The number at `where` inside `q`; throws ConfigError `WHERE: expected ..., got ...`.
inline double checkedNumber(const nlohmann::json& j, const std::string& where, const Quantity& q) {
  double out = 0;
  const std::string problem = numberProblem(j, q, out);
  if (!problem.empty()) throw ConfigError(where + ": " + problem);
  return out;
}

/// The number `text` (a command-line value) inside `q`; throws InputError `WHERE: expected ...`.
inline double checkedNumber(const std::string& text, const std::string& where, const Quantity& q) {
  double out = 0;
  const std::string problem = numberProblem(text, q, out);
  if (!problem.empty()) throw InputError(where + ": " + problem);
  return out;
}

}  // namespace kincal
