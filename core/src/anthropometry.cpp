#include "kincal/anthropometry.hpp"

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

std::vector<PredictedLength> predictFromStature(double stature_mm, double club_mm) {
  if (!(stature_mm >= 1000.0 && stature_mm <= 2500.0)) {
    throw InputError(format("stature: expected 1000..2500 mm, got %g", stature_mm));
  }
  if (!(club_mm >= 300.0 && club_mm <= 1400.0)) {
    throw InputError(format("club length: expected 300..1400 mm, got %g", club_mm));
  }
  const double h = stature_mm;
  constexpr double kCv = 0.04;  // coefficient of variation of a segment at given stature
  const double shoulder_height = 0.818 * h;
  const double shoulder_offset = 0.5 * 0.259 * h;  // half the biacromial width
  const double upper_arm = 0.186 * h;
  const double forearm = 0.146 * h;
  const double club = 0.5 * 0.108 * h + club_mm;
  return {
      {"shoulder_height", shoulder_height, kCv * shoulder_height},
      {"shoulder_offset", shoulder_offset, kCv * shoulder_offset},
      {"upper_arm", upper_arm, kCv * upper_arm},
      {"forearm", forearm, kCv * forearm},
      // The club's own length is known to a few mm; the spread is the half hand's.
      {"club", club, kCv * 0.5 * 0.108 * h + 5.0},
  };
}

}  // namespace kincal
