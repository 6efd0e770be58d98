#include "kincal/design.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>

#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/mount_model.hpp"

namespace kincal {

namespace {

/// SplitMix64 (Steele, Lea & Flood 2014) as a stream: uniform in [0, 1) and Box–Muller normals.
class Stream {
 public:
  explicit Stream(std::uint64_t seed) : state_(seed ^ 0x9E3779B97F4A7C15ull) {}
  double uniform() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
  double normal() {
    const double u1 = std::max(uniform(), 1e-300), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
  }

 private:
  std::uint64_t state_;
};

/// The joints the simulator holds at home during a touch (the club's roll, thesis 3.2.1).
bool heldAtHome(const std::string& joint) { return joint == "club_roll"; }

/// One body: its chain for the Jacobians and a copy with the held joints frozen for the posture.
struct Body {
  Chain chain, ik_chain;
  Body(const ModelDescription& model, const Eigen::VectorXd& lengths) : chain(model), ik_chain(model) {
    chain.setParameters(lengths);
    ik_chain.setParameters(lengths);
    for (int j = 0; j < model.dof(); ++j) {
      if (heldAtHome(model.joints[static_cast<std::size_t>(j)].name)) ik_chain.freezeJoint(j, 0.0);
    }
  }
};

Eigen::VectorXd startPosture(const ModelDescription& model, const Chain& ik_chain) {
  Eigen::VectorXd q = model.start_posture.size() == static_cast<std::size_t>(model.dof())
                          ? Eigen::Map<const Eigen::VectorXd>(model.start_posture.data(), model.dof()).eval()
                          : Eigen::VectorXd::Zero(model.dof());
  for (int j = 0; j < model.dof(); ++j) {
    if (ik_chain.isFrozen(j)) q[j] = 0.0;
  }
  return q;
}

/// The posture the simulator's subject takes at `point` under the instruction `held` (those joints
/// at their angles, the club's roll at home, the others by inverse kinematics from the start
/// posture); false when it cannot reach it.
bool posture(const ModelDescription& model, const Body& b, const Eigen::Vector3d& point, Eigen::VectorXd& q,
             const HeldJoints& held = {}) {
  const Chain* ik = &b.ik_chain;
  std::optional<Chain> instructed;
  if (!held.empty()) {
    instructed.emplace(b.ik_chain);
    for (const auto& [j, v] : held) instructed->freezeJoint(j, v);
    ik = &*instructed;
  }
  Eigen::VectorXd q0 = startPosture(model, *ik);
  for (const auto& [j, v] : held) q0[j] = v;
  ChainData data(*ik);
  const IkResult r = solveInverseKinematics(*ik, data, point, q0);
  if (!r.converged || r.residual_mm > 1e-6) return false;
  q = r.q;
  for (int j = 0; j < model.dof(); ++j) {
    if (b.ik_chain.isFrozen(j)) q[j] = 0.0;
  }
  for (const auto& [j, v] : held) q[j] = v;
  return true;
}

/// The instruction "the wrist at home": every wrist joint (not already held) at 0.
HeldJoints wristAtHome(const ModelDescription& model, const Chain& ik_chain) {
  HeldJoints wrist;
  for (int j = 0; j < model.dof(); ++j) {
    if (!ik_chain.isFrozen(j) && model.joints[static_cast<std::size_t>(j)].name.find("wrist") != std::string::npos) {
      wrist.emplace_back(j, 0.0);
    }
  }
  return wrist;
}

/// The posture instructions offered with a candidate posture q: none (the club's roll at home
/// only), the wrist at home, the elbow held at q's angle, and both (each angle rounded to the
/// step, as a subject is told it); those that would hold no joint of this model are left out.
std::vector<HeldJoints> instructionsFor(const ModelDescription& model, const Chain& ik_chain, const Eigen::VectorXd& q,
                                        const DesignOptions& o) {
  std::vector<HeldJoints> out{{}};
  if (!o.posture_instructions) return out;
  const HeldJoints wrist = wristAtHome(model, ik_chain);
  HeldJoints elbow;
  for (int j = 0; j < model.dof(); ++j) {
    if (ik_chain.isFrozen(j)) continue;
    const std::string& name = model.joints[static_cast<std::size_t>(j)].name;
    const double told = std::round(q[j] / o.instruction_step_rad) * o.instruction_step_rad;
    if (name.find("elbow") != std::string::npos && told >= ik_chain.lowerLimits()[j] &&
        told <= ik_chain.upperLimits()[j]) {
      elbow.emplace_back(j, told);
    }
  }
  if (!wrist.empty()) out.push_back(wrist);
  if (!elbow.empty()) out.push_back(elbow);
  if (!wrist.empty() && !elbow.empty()) {
    HeldJoints both = elbow;
    both.insert(both.end(), wrist.begin(), wrist.end());
    out.push_back(both);
  }
  return out;
}

/// The mount model's reciprocal condition at q (0 when M(q) is rank deficient): where the gyros
/// hardly see some joint-rate combination, a reader flags the touches `ill_conditioned`.
double mountRcond(MountSolver& solver, const Eigen::VectorXd& q, int gyros) {
  try {
    solver.solve(q, Eigen::VectorXd::Zero(gyros));
  } catch (const InputError&) {
    return 0.0;
  }
  return solver.lastRcond();
}

/// The smallest reciprocal condition along the straight joint-space move from a to b (what the
/// simulator's minimum-jerk moves follow), at 20 points.
double pathRcond(MountSolver& solver, const Eigen::VectorXd& a, const Eigen::VectorXd& b, int gyros) {
  double worst = 1.0;
  for (int i = 0; i <= 20; ++i) worst = std::min(worst, mountRcond(solver, a + (b - a) * (i / 20.0), gyros));
  return worst;
}

/// The Fisher information of one touch at posture q (lengths, zero offsets, scales).
Eigen::MatrixXd information(const Chain& chain, const Eigen::VectorXd& q, const DesignOptions& o) {
  const int nl = chain.parameterCount(), dof = chain.dof();
  ChainData data(chain);
  forwardKinematics(chain, data, q);
  Eigen::Matrix3Xd Jl(3, nl), Jt(3, dof), Jq(3, dof);
  parameterJacobian(chain, data, Jl);
  thetaJacobian(chain, data, Jt);
  jointJacobian(chain, data, Jq);
  Eigen::MatrixXd J(3, nl + 2 * dof);
  J << Jl, Jt, Jt * q.asDiagonal();
  const Eigen::Matrix3d S = o.position_sigma_mm * o.position_sigma_mm * Eigen::Matrix3d::Identity() +
                            o.angle_sigma_rad * o.angle_sigma_rad * Jq * Jq.transpose();
  return J.transpose() * S.ldlt().solve(J);
}

Eigen::VectorXd priorDiagonal(int nl, int dof, const DesignOptions& o) {
  Eigen::VectorXd d(nl + 2 * dof);
  d.head(nl).setConstant(1.0 / (o.length_prior_sigma_mm * o.length_prior_sigma_mm));
  d.segment(nl, dof).setConstant(1.0 / (o.zero_prior_sigma_rad * o.zero_prior_sigma_rad));
  d.tail(dof).setConstant(1.0 / (o.scale_prior_sigma * o.scale_prior_sigma));
  return d;
}

/// diag of the lengths block of A⁻¹ (A symmetric positive definite), inverted after symmetric
/// scaling to unit diagonal (mm and rad differ by orders of magnitude).
Eigen::VectorXd lengthVariances(const Eigen::MatrixXd& A, int nl) {
  const Eigen::VectorXd s = A.diagonal().cwiseSqrt().cwiseInverse();
  const Eigen::MatrixXd B = s.asDiagonal() * A * s.asDiagonal();
  Eigen::MatrixXd E = Eigen::MatrixXd::Zero(A.rows(), nl);
  E.topRows(nl).setIdentity();
  const Eigen::MatrixXd X = B.ldlt().solve(E);
  Eigen::VectorXd v(nl);
  for (int i = 0; i < nl; ++i) v[i] = X(i, i) * s[i] * s[i];
  return v;
}

}  // namespace

std::vector<Eigen::VectorXd> designPopulation(const ModelDescription& model, const DesignOptions& o) {
  Stream rng(o.seed * 0x2545F4914F6CDD1Dull + 1);
  std::vector<Eigen::VectorXd> out;
  const Eigen::VectorXd d = model.defaults();
  for (int b = 0; b < o.bodies; ++b) {
    const double f = o.scale_min + (o.scale_max - o.scale_min) * rng.uniform();
    Eigen::VectorXd l = d * f;
    for (Eigen::Index k = 0; k < l.size(); ++k) l[k] *= 1.0 + o.length_sigma * rng.normal();
    out.push_back(l);
  }
  return out;
}

bool touchPosture(const ModelDescription& model, const Eigen::VectorXd& lengths, const Eigen::Vector3d& point,
                  Eigen::VectorXd& q, const HeldJoints& held) {
  return posture(model, Body(model, lengths), point, q, held);
}

/// The bodies every candidate is checked on: `check_bodies` drawn like the population (another
/// stream).
static std::vector<Eigen::VectorXd> checkPopulation(const ModelDescription& model, const DesignOptions& o) {
  DesignOptions c = o;
  c.bodies = o.check_bodies;
  c.seed = o.seed * 0x9E3779B97F4A7C15ull + 3;
  std::vector<Eigen::VectorXd> out = o.check_bodies > 0 ? designPopulation(model, c) : std::vector<Eigen::VectorXd>{};
  return out;
}

double protocolCriterion(const ModelDescription& model, const std::vector<Eigen::VectorXd>& bodies,
                         const std::vector<Eigen::Vector3d>& points, const DesignOptions& o,
                         Eigen::VectorXd* per_length, int* reached, const std::vector<HeldJoints>& held) {
  if (!held.empty() && held.size() != points.size()) {
    throw InputError(format("design: %zu posture instructions for %zu points", held.size(), points.size()));
  }
  const int nl = static_cast<int>(model.parameters.size()), dof = model.dof();
  const Eigen::VectorXd prior = priorDiagonal(nl, dof, o);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(nl);
  int used = 0;
  for (const auto& lengths : bodies) {
    const Body b(model, lengths);
    Eigen::MatrixXd A = prior.asDiagonal();
    bool all = true;
    for (std::size_t k = 0; k < points.size(); ++k) {
      Eigen::VectorXd q;
      if (!posture(model, b, points[k], q, held.empty() ? HeldJoints{} : held[k])) {
        all = false;
        break;
      }
      A += information(b.chain, q, o);
    }
    if (!all) continue;
    sum += lengthVariances(A, nl);
    ++used;
  }
  if (reached) *reached = used;
  if (used == 0) throw InputError("design: no body of the population reaches every point of the protocol");
  if (per_length) *per_length = (sum / used).cwiseSqrt();
  return std::sqrt(sum.sum() / (used * nl));
}

DesignResult designProtocol(const ModelDescription& model, const DesignOptions& o,
                            const std::vector<Eigen::Vector3d>& baseline,
                            const std::vector<Eigen::Vector3d>& start_points) {
  if (o.touches < 1) throw InputError(format("design: --touches: expected at least 1, got %d", o.touches));
  if (o.bodies < 1) throw InputError(format("design: --bodies: expected at least 1, got %d", o.bodies));
  const int nl = static_cast<int>(model.parameters.size()), dof = model.dof();
  DesignResult out;
  for (const auto& p : model.parameters) out.length_names.push_back(p.name);
  const std::vector<Eigen::VectorXd> population = designPopulation(model, o);
  out.bodies = static_cast<int>(population.size());
  std::vector<Body> bodies;
  for (const auto& l : population) bodies.emplace_back(model, l);
  const Body nominal(model, model.defaults());
  std::vector<Body> check;
  for (const auto& l : checkPopulation(model, o)) check.emplace_back(model, l);

  // Candidates: random postures of the nominal body inside its ranges of motion (a tenth of each
  // range kept clear at both ends, the club's roll at home), their club-head points, each with the
  // posture instructions offered there; a (point, instruction) pair is kept when every body makes
  // it the same way.
  Stream rng(o.seed * 0x9E3779B97F4A7C15ull + 7);
  struct Candidate {
    Eigen::Vector3d point;
    HeldJoints held;
    Eigen::VectorXd q_nominal;
    std::vector<Eigen::MatrixXd> info;  // per body
    std::vector<Eigen::VectorXd> q;     // per body
  };
  std::vector<Candidate> candidates;
  ChainData nominal_data(nominal.chain);
  const int gyros = static_cast<int>(model.gyros.size());
  MountSolver nominal_mounts(nominal.chain, model.gyros, "design");
  const Eigen::VectorXd start = startPosture(model, nominal.ik_chain);
  for (int c = 0; c < o.candidates; ++c) {
    Eigen::VectorXd q(dof);
    for (int j = 0; j < dof; ++j) {
      const double lo = nominal.chain.lowerLimits()[j], hi = nominal.chain.upperLimits()[j];
      q[j] = lo + (hi - lo) * (0.1 + 0.8 * rng.uniform());
      if (nominal.ik_chain.isFrozen(j)) q[j] = 0.0;
    }
    forwardKinematics(nominal.chain, nominal_data, q);
    const Eigen::Vector3d p = nominal_data.endPosition();
    if (p.z() < o.min_height_mm) continue;
    for (const HeldJoints& held : instructionsFor(model, nominal.ik_chain, q, o)) {
      Candidate cand;
      cand.point = p;
      cand.held = held;
      bool all = posture(model, nominal, p, cand.q_nominal, held) &&
                 mountRcond(nominal_mounts, cand.q_nominal, gyros) >= o.min_rcond &&
                 pathRcond(nominal_mounts, start, cand.q_nominal, gyros) >= o.min_rcond;
      // Made the same way by a body: reached, well conditioned there and on the way from the start
      // posture, on the nominal body's IK branch.
      auto madeWith = [&](const Body& body, const HeldJoints& h, Eigen::VectorXd& qb) {
        return posture(model, body, p, qb, h) && (qb - cand.q_nominal).cwiseAbs().maxCoeff() <= o.max_branch_rad &&
               mountRcond(nominal_mounts, qb, gyros) >= o.min_rcond &&
               pathRcond(nominal_mounts, startPosture(model, body.ik_chain), qb, gyros) >= o.min_rcond;
      };
      // The instruction followed 2σ off, both ways (a subject holds a told angle only so well).
      std::vector<HeldJoints> off;
      for (const double sign : {-2.0, 2.0}) {
        if (held.empty() || !(o.instruction_sigma_rad > 0)) break;
        HeldJoints h = held;
        for (auto& [j, v] : h) {
          v = std::clamp(v + sign * o.instruction_sigma_rad, nominal.chain.lowerLimits()[j], nominal.chain.upperLimits()[j]);
        }
        off.push_back(h);
      }
      auto madeBy = [&](const Body& body, Eigen::VectorXd& qb) {
        if (!madeWith(body, held, qb)) return false;
        Eigen::VectorXd qo;
        for (const HeldJoints& h : off) {
          if (!madeWith(body, h, qo)) return false;
        }
        return true;
      };
      for (std::size_t b = 0; b < bodies.size() && all; ++b) {
        Eigen::VectorXd qb;
        all = madeBy(bodies[b], qb);
        if (all) cand.info.push_back(information(bodies[b].chain, qb, o));
        if (all) cand.q.push_back(qb);
      }
      for (std::size_t b = 0; b < check.size() && all; ++b) {
        Eigen::VectorXd qb;
        all = madeBy(check[b], qb);
      }
      if (all) candidates.push_back(std::move(cand));
    }
  }
  out.candidates_reachable = static_cast<int>(candidates.size());
  const int K = o.touches;
  if (static_cast<int>(candidates.size()) < K) {
    throw InputError(format("design: only %zu (point, instruction) pairs of %d candidate postures are made the same way "
                            "by every body; expected at least --touches %d (hint: more --candidates)",
                            candidates.size(), o.candidates, K));
  }

  const Eigen::MatrixXd prior = priorDiagonal(nl, dof, o).asDiagonal();
  auto criterionOf = [&](const std::vector<int>& set, Eigen::VectorXd* per_length) {
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(nl);
    for (std::size_t b = 0; b < bodies.size(); ++b) {
      Eigen::MatrixXd A = prior;
      for (int c : set) A += candidates[static_cast<std::size_t>(c)].info[b];
      sum += lengthVariances(A, nl);
    }
    if (per_length) *per_length = (sum / static_cast<double>(bodies.size())).cwiseSqrt();
    return std::sqrt(sum.sum() / (static_cast<double>(bodies.size()) * nl));
  };

  // Greedy, then exchange while it helps.
  std::vector<int> chosen;
  std::vector<char> in(candidates.size(), 0);
  for (int k = 0; k < K; ++k) {
    int best = -1;
    double best_value = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      if (in[c]) continue;
      std::vector<int> trial = chosen;
      trial.push_back(static_cast<int>(c));
      const double v = criterionOf(trial, nullptr);
      if (v < best_value) best_value = v, best = static_cast<int>(c);
    }
    chosen.push_back(best);
    in[static_cast<std::size_t>(best)] = 1;
  }
  double value = criterionOf(chosen, nullptr);
  for (int pass = 0; pass < 3; ++pass) {
    bool improved = false;
    for (int i = 0; i < K; ++i) {
      for (std::size_t c = 0; c < candidates.size(); ++c) {
        if (in[c]) continue;
        std::vector<int> trial = chosen;
        trial[static_cast<std::size_t>(i)] = static_cast<int>(c);
        const double v = criterionOf(trial, nullptr);
        if (v < value * (1 - 1e-9)) {
          in[static_cast<std::size_t>(chosen[static_cast<std::size_t>(i)])] = 0;
          in[c] = 1;
          chosen = trial;
          value = v;
          improved = true;
        }
      }
    }
    if (!improved) break;
  }
  out.criterion_mm = criterionOf(chosen, &out.length_sigma_mm);

  // Session order: nearest neighbour in joint space (the nominal body), from each body's posture
  // at the last identify touch (`start_points`, the wrist at home) or else the start posture, among
  // the next postures the move to which keeps the mount model conditioned for every body (the
  // nearest of all otherwise, counted).
  std::vector<Eigen::VectorXd> at_body(bodies.size());
  Eigen::VectorXd at = start;
  for (std::size_t b = 0; b < bodies.size(); ++b) at_body[b] = startPosture(model, bodies[b].ik_chain);
  if (!start_points.empty()) {
    const HeldJoints wrist = wristAtHome(model, nominal.ik_chain);
    Eigen::VectorXd q;
    if (posture(model, nominal, start_points.back(), q, wrist)) at = q;
    for (std::size_t b = 0; b < bodies.size(); ++b) {
      if (posture(model, bodies[b], start_points.back(), q, wrist)) at_body[b] = q;
    }
  }
  std::vector<int> left = chosen;
  while (!left.empty()) {
    std::size_t best = 0;
    double d = std::numeric_limits<double>::infinity();
    bool best_clear = false;
    for (std::size_t i = 0; i < left.size(); ++i) {
      const Candidate& c = candidates[static_cast<std::size_t>(left[i])];
      const double di = (c.q_nominal - at).norm();
      if (best_clear && di >= d) continue;
      bool clear = true;
      for (std::size_t b = 0; b < bodies.size() && clear; ++b) {
        clear = pathRcond(nominal_mounts, at_body[b], c.q[b], gyros) >= o.min_rcond;
      }
      if ((clear && !best_clear) || (clear == best_clear && di < d)) d = di, best = i, best_clear = clear;
    }
    if (!best_clear) ++out.unconditioned_moves;
    const Candidate& c = candidates[static_cast<std::size_t>(left[best])];
    out.chosen.push_back({c.point, c.q_nominal, c.held});
    at = c.q_nominal;
    for (std::size_t b = 0; b < bodies.size(); ++b) at_body[b] = c.q[b];
    left.erase(left.begin() + static_cast<std::ptrdiff_t>(best));
  }

  // Random K-subsets of the same candidates.
  Stream pick(o.seed * 0xD1B54A32D192ED03ull + 3);
  for (int r = 0; r < o.random_sets; ++r) {
    std::vector<int> idx(candidates.size());
    std::iota(idx.begin(), idx.end(), 0);
    for (int k = 0; k < K; ++k) {  // partial Fisher–Yates
      const auto j = static_cast<std::size_t>(k) +
                     static_cast<std::size_t>(pick.uniform() * static_cast<double>(idx.size() - static_cast<std::size_t>(k)));
      std::swap(idx[static_cast<std::size_t>(k)], idx[std::min(j, idx.size() - 1)]);
    }
    idx.resize(static_cast<std::size_t>(K));
    out.random_criteria_mm.push_back(criterionOf(idx, nullptr));
  }
  std::sort(out.random_criteria_mm.begin(), out.random_criteria_mm.end());

  if (!baseline.empty()) {
    out.baseline_criterion_mm =
        protocolCriterion(model, population, baseline, o, &out.baseline_length_sigma_mm, &out.baseline_bodies);
  }
  return out;
}

}  // namespace kincal
