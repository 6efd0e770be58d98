// Tolerances of the unit tests' checks that hold what they say.
//
// doctest::Approx(v).epsilon(e) accepts |x - v| < e * (1 + max(|x|, |v|)): for values well below 1
// (radians, variances, small sigmas) that tolerance is the absolute e, whatever e was meant to be
// relative to, and such a check cannot fail. These two say which tolerance a check holds:
//
//   CHECK(x == test::relative(v, 1e-9));  // |x - v| <= 1e-9 * max(|x|, |v|)  (x == v always passes)
//   CHECK(x == test::absolute(v, 1e-6));  // |x - v| <= 1e-6, in the unit of v
//
// A failing check prints the value and the tolerance, e.g. "0.00013 (relative 0.08)".
#pragma once

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <ostream>

namespace kincal::test {

/// `value` to within the fraction `eps` of the larger magnitude of the two compared numbers.
struct Relative {
  double value;
  double eps;
  friend bool operator==(double x, const Relative& r) {
    return x == r.value || std::abs(x - r.value) <= r.eps * std::max(std::abs(x), std::abs(r.value));
  }
  friend bool operator!=(double x, const Relative& r) { return !(x == r); }
  friend std::ostream& operator<<(std::ostream& os, const Relative& r) {
    const auto precision = os.precision();
    os << std::setprecision(17) << r.value << " (relative " << std::setprecision(3) << r.eps << ")";
    os.precision(precision);
    return os;
  }
};

/// `value` to within `tolerance`, in the unit of the value.
struct Absolute {
  double value;
  double tolerance;
  friend bool operator==(double x, const Absolute& a) { return std::abs(x - a.value) <= a.tolerance; }
  friend bool operator!=(double x, const Absolute& a) { return !(x == a); }
  friend std::ostream& operator<<(std::ostream& os, const Absolute& a) {
    const auto precision = os.precision();
    os << std::setprecision(17) << a.value << " (+- " << std::setprecision(3) << a.tolerance << ")";
    os.precision(precision);
    return os;
  }
};

inline Relative relative(double value, double eps) { return {value, eps}; }
inline Absolute absolute(double value, double tolerance) { return {value, tolerance}; }

}  // namespace kincal::test
