// Helpers shared by the sensor plugins (header-only, compiled into each plugin).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal::sensors {

/// Checks an options object, naming `where` + JSON pointer in every error (ConfigError).
class JsonChecker {
 public:
  explicit JsonChecker(std::string where) : where_(std::move(where)) {}

  [[noreturn]] void fail(const std::string& ptr, const std::string& what) const {
    throw ConfigError(where_ + (ptr.empty() ? std::string() : ptr) + ": " + what);
  }
  void object(const nlohmann::json& j, const std::string& ptr, std::initializer_list<const char*> allowed) const {
    if (!j.is_object()) fail(ptr, std::string("expected an object, got ") + j.type_name());
    for (const auto& item : j.items()) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || item.key() == a;
      if (!ok) {
        std::string known;
        for (const char* a : allowed) known += (known.empty() ? "" : ", ") + std::string(a);
        fail(ptr + "/" + item.key(), "unknown key; known: " + known);
      }
    }
  }
  double number(const nlohmann::json& parent, const std::string& ptr, const char* key, double fallback) const {
    if (!parent.contains(key)) return fallback;
    const auto& v = parent[key];
    if (!v.is_number() || !std::isfinite(v.get<double>())) fail(ptr + "/" + key, "expected a number, got " + v.dump());
    return v.get<double>();
  }
  double nonNegative(const nlohmann::json& parent, const std::string& ptr, const char* key, double fallback) const {
    const double v = number(parent, ptr, key, fallback);
    if (v < 0) fail(ptr + "/" + key, format("expected a value >= 0, got %.17g", v));
    return v;
  }
  double positive(const nlohmann::json& parent, const std::string& ptr, const char* key, double fallback) const {
    const double v = number(parent, ptr, key, fallback);
    if (!(v > 0)) fail(ptr + "/" + key, format("expected a value > 0, got %.17g", v));
    return v;
  }
  std::string string(const nlohmann::json& parent, const std::string& ptr, const char* key, const std::string& fallback) const {
    if (!parent.contains(key)) return fallback;
    if (!parent[key].is_string()) fail(ptr + "/" + key, "expected a string, got " + parent[key].dump());
    return parent[key].get<std::string>();
  }
  bool boolean(const nlohmann::json& parent, const std::string& ptr, const char* key, bool fallback) const {
    if (!parent.contains(key)) return fallback;
    if (!parent[key].is_boolean()) fail(ptr + "/" + key, "expected true or false, got " + parent[key].dump());
    return parent[key].get<bool>();
  }
  Eigen::VectorXd vector(const nlohmann::json& j, const std::string& ptr, Eigen::Index n) const {
    if (!j.is_array() || (n >= 0 && static_cast<Eigen::Index>(j.size()) != n)) {
      fail(ptr, format("expected an array of %ld numbers, got %s", static_cast<long>(n), j.dump().c_str()));
    }
    Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
    for (std::size_t k = 0; k < j.size(); ++k) {
      if (!j[k].is_number()) fail(ptr + "/" + std::to_string(k), "expected a number, got " + j[k].dump());
      v[static_cast<Eigen::Index>(k)] = j[k].get<double>();
    }
    return v;
  }
  const std::string& where() const { return where_; }

 private:
  std::string where_;
};

/// A deterministic random source: splitmix64 (fully specified here) with our own
/// uniform and Box–Muller normal, so the same seed gives the same numbers with every library.
class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed ^ 0x9E3779B97F4A7C15ull) { next(); }
  std::uint64_t next() {  // splitmix64
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in (0, 1).
  double uniform() { return (static_cast<double>(next() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }
  /// Uniform in [-1, 1].
  double symmetric() { return 2.0 * uniform() - 1.0; }
  /// Standard normal.
  double normal() {
    const double u1 = uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::uint64_t state_;
};

/// `%.17g`, the shortest text that is certain to read back to the same double on every system.
inline std::string full(double v) { return format("%.17g", v); }

inline constexpr double kDegPerRad = 57.295779513082320876798154814105;

}  // namespace kincal::sensors
