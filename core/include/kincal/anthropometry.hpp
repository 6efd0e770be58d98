/// @file
/// Segment lengths predicted from stature by published proportions, for initial guesses, priors
/// and virtual subjects.
///
/// Source: the segment-length proportions of Drillis & Contini (1966), "Body Segment Parameters",
/// Report 1166-03, New York University, as tabulated in D. A. Winter, "Biomechanics and Motor
/// Control of Human Movement", 4th ed., Wiley 2009, Fig. 4.1: shoulder height 0.818 H, shoulder
/// width 0.259 H, upper arm 0.186 H, forearm 0.146 H, hand 0.108 H (H = stature).
/// The spreads are ours: a coefficient of variation of about 4 % of each segment across adults,
/// the order reported by anthropometric surveys for limb segments at a given stature (ANSUR).
#pragma once

#include <string>
#include <vector>

namespace kincal {

/// One predicted length.
struct PredictedLength {
  std::string parameter;  ///< anatomical parameter name, e.g. "upper_arm"
  double mean_mm = 0.0;   ///< predicted value
  double sigma_mm = 0.0;  ///< 1σ spread across subjects of that stature
};

/// Predicts the five body parameters of the shipped models from stature (mm). `club_mm` is the
/// club's length from the grip to the contact point; the `club` parameter is the wrist joint to
/// the contact point, i.e. half a hand (0.054 H) plus the club. Throws InputError when stature is
/// outside 1000..2500 mm or the club outside 300..1400 mm.
std::vector<PredictedLength> predictFromStature(double stature_mm, double club_mm = 720.0);

}  // namespace kincal
