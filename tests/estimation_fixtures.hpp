// Shared helpers of the estimation tests: solver plugins through the registry, simulated touches.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/recording.hpp"
#include "kincal/registry.hpp"
#include "kincal/solver_plugin.hpp"

namespace fixtures {

using kincal::builtin::kDeg;

/// The build's plugin registry (loaded once per test executable).
inline kincal::PluginRegistry& registry() {
  static kincal::PluginRegistry* r = [] {
    auto* reg = new kincal::PluginRegistry();
    reg->scanDefault();
    return reg;
  }();
  return *r;
}

/// A solver plugin by name.
inline std::shared_ptr<kincal::SolverPlugin> solver(const std::string& name) {
  static std::map<std::string, std::shared_ptr<kincal::SolverPlugin>> cache;
  auto& s = cache[name];
  if (!s) s = registry().createAs<kincal::SolverPlugin>(kincal::PluginKind::kSolver, name);
  return s;
}

/// Body parameter values by name.
inline std::map<std::string, double> lengthsOf(const kincal::ModelDescription& m,
                                               const Eigen::VectorXd& v) {
  std::map<std::string, double> out;
  for (std::size_t i = 0; i < m.parameters.size(); ++i)
    out[m.parameters[i].name] = v[static_cast<Eigen::Index>(i)];
  return out;
}

/// The start 15 % off the truth, alternating signs.
inline std::map<std::string, double> offBy15(const kincal::ModelDescription& m,
                                             const Eigen::VectorXd& truth) {
  std::map<std::string, double> out;
  for (std::size_t i = 0; i < m.parameters.size(); ++i) {
    out[m.parameters[i].name] = truth[static_cast<Eigen::Index>(i)] * (i % 2 == 0 ? 1.15 : 0.85);
  }
  return out;
}

/// Options of the simulated touches.
struct TouchSpec {
  int count = 4;          ///< touches
  int wrist_at_home = 0;  ///< of which the first ones are made with the wrist at home (q5 = q6 = 0)
  bool use_ik = true;     ///< postures from the foundation's IK (else the random posture itself)
  double range = 0.6;     ///< fraction of each range of motion the random postures use
  Eigen::VectorXd offsets;   ///< true joint offsets (rad), empty: none
  Eigen::VectorXd scales;    ///< true joint scales, empty: ones
  std::string prefix = "T";  ///< touch ids prefix
};

/// Noise-free touches of a subject with the given true lengths (and offsets/scales).
inline std::vector<kincal::Touch> simulate(const kincal::ModelDescription& model,
                                           const Eigen::VectorXd& truth, const TouchSpec& spec,
                                           std::uint64_t seed) {
  kincal::Chain chain(model);
  chain.setParameters(truth);
  if (spec.offsets.size()) chain.setJointOffsets(spec.offsets);
  if (spec.scales.size()) chain.setJointScales(spec.scales);
  kincal::ChainData data(chain);
  std::mt19937_64 rng(seed);
  std::vector<kincal::Touch> out;
  const int dof = chain.dof();
  for (int i = 0; i < spec.count; ++i) {
    const bool home = i < spec.wrist_at_home;
    Eigen::VectorXd q(dof);
    for (int k = 0; k < dof; ++k) {
      const double lo = chain.lowerLimits()[k], hi = chain.upperLimits()[k];
      const double mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo) * spec.range;
      q[k] = std::uniform_real_distribution<double>(mid - half, mid + half)(rng);
    }
    if (home && dof >= 6) q[4] = q[5] = 0.0;
    kincal::Touch t;
    t.id = std::string(spec.prefix).append(std::to_string(i + 1));
    t.point = std::string("P").append(std::to_string(i + 1));  // not operator+: g++ 12 bug 105329
    t.wrist_at_home = home;
    forwardKinematics(chain, data, q);
    t.target_mm = data.endPosition();
    if (spec.use_ik) {
      kincal::Chain ik_chain = chain;
      if (home && dof >= 6) {
        ik_chain.freezeJoint(4, 0.0);
        ik_chain.freezeJoint(5, 0.0);
      }
      kincal::ChainData ik_data(ik_chain);
      Eigen::VectorXd start = Eigen::Map<const Eigen::VectorXd>(
          model.start_posture.data(), static_cast<Eigen::Index>(model.start_posture.size()));
      if (start.size() != dof) start = Eigen::VectorXd::Zero(dof);
      kincal::IkOptions options;
      options.tolerance_mm = 1e-10;
      const kincal::IkResult r =
          kincal::solveInverseKinematics(ik_chain, ik_data, t.target_mm, start, options);
      if (r.converged) {
        q = r.q;
        if (home && dof >= 6) q[4] = q[5] = 0.0;
        forwardKinematics(chain, data, q);
        t.target_mm = data.endPosition();  // exact to round-off
      }
    }
    t.q = q;
    out.push_back(t);
  }
  return out;
}

/// Adds Gaussian noise: σ_q (rad) to every measured angle, σ_p (mm) to every target.
inline std::vector<kincal::Touch> addNoise(std::vector<kincal::Touch> touches, double sigma_q,
                                           double sigma_p, std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  for (auto& t : touches) {
    for (Eigen::Index k = 0; k < t.q.size(); ++k) t.q[k] += sigma_q * normal(rng);
    for (int a = 0; a < 3; ++a) t.target_mm[a] += sigma_p * normal(rng);
  }
  return touches;
}

/// Largest |estimate − truth| over the named body parameters.
inline double maxLengthError(const std::map<std::string, double>& estimate,
                             const kincal::ModelDescription& model, const Eigen::VectorXd& truth) {
  double worst = 0;
  for (std::size_t i = 0; i < model.parameters.size(); ++i) {
    worst = std::max(worst, std::abs(estimate.at(model.parameters[i].name) -
                                     truth[static_cast<Eigen::Index>(i)]));
  }
  return worst;
}

}  // namespace fixtures
