// Shared helpers of the unit tests: deterministic random postures and parameter sets.
#pragma once

#include <Eigen/Core>
#include <random>

#include "kincal/chain.hpp"

namespace kincal::test {

/// A posture drawn uniformly inside the chain's ranges of motion.
inline Eigen::VectorXd randomPosture(const Chain& chain, std::mt19937_64& rng) {
  Eigen::VectorXd q(chain.dof());
  for (int k = 0; k < chain.dof(); ++k) {
    q[k] = std::uniform_real_distribution<double>(chain.lowerLimits()[k], chain.upperLimits()[k])(rng);
  }
  return q;
}

/// Body parameters drawn uniformly within ±fraction of the defaults.
inline Eigen::VectorXd randomParameters(const Chain& chain, std::mt19937_64& rng, double fraction = 0.2) {
  Eigen::VectorXd p = chain.model().defaults();
  for (Eigen::Index i = 0; i < p.size(); ++i) {
    p[i] *= 1.0 + std::uniform_real_distribution<double>(-fraction, fraction)(rng);
  }
  return p;
}

}  // namespace kincal::test
