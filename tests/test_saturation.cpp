// Saturation repair against a known truth: a fast out-and-back motion of every joint simulated
// through the mount model, its gyro rates clipped at a limit below their peaks, the body back in
// the zero posture afterwards. The repair must bring the posture at the return back to the zero
// posture and the angles and rates inside the clipped stretches close to the truth (where the
// clipped rates are far off), refuse without a return after the stretches, and keep a zero
// return behind saturated rows away from calibrate.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "builtin_models.hpp"
#include "integrator_support.hpp"
#include "kincal/chain.hpp"
#include "kincal/integrator.hpp"
#include "kincal/saturation.hpp"

using namespace kincal;
using namespace kincal::test;

namespace {

/// q(t) = D ∘ exp(−((t − tc)/w)²) per joint with w = w_out before the centre and w_back after:
/// out slowly and back fast (a backswing and a downswing), at rest in the zero posture before and
/// after; only the fast way back exceeds the limit, so the clipped rates lose angle on one side.
struct Pulse {
  Eigen::VectorXd D;
  double tc = 1.0, w_out = 0.3, w_back = 0.06;
  Eigen::VectorXd q(double t) const {
    const double x = (t - tc) / (t < tc ? w_out : w_back);
    return D * std::exp(-x * x);
  }
  Eigen::VectorXd dq(double t) const {
    const double w = t < tc ? w_out : w_back, x = (t - tc) / w;
    return D * (-2.0 * x / w * std::exp(-x * x));
  }
};

struct Clipped {
  ModelDescription model = builtin::byName("dh6");
  int gyros = static_cast<int>(model.gyros.size());
  Chain chain{model};
  SensorParameters p = someParameters(model, gyros);
  GyroStream truth, clipped;
  Eigen::MatrixXd q_true;
  double limit = 0.0;
  std::pair<long, long> before{-1, -1}, after{-1, -1};
  Clipped() {
    Pulse m;
    m.D.resize(model.dof());
    for (int k = 0; k < model.dof(); ++k) m.D[k] = 0.35 * (1.0 + 0.15 * k) * (k % 2 ? -1.0 : 1.0);
    m.tc = 1.2;  // the zero row is at t = 0.45 s: the pulse's centre 1.2 s after it
    truth = simulate(chain, model.gyros, m, p, 2.6, 200, &q_true);
    limit = 0.6 * truth.omega.cwiseAbs().maxCoeff();
    clipped = truth;
    const auto n = static_cast<std::size_t>(truth.omega.rows());
    clipped.saturated_by_gyro.assign(n * static_cast<std::size_t>(gyros), 0);
    clipped.limit = Eigen::VectorXd::Constant(gyros, limit);
    for (std::size_t i = 0; i < n; ++i) {
      for (int g = 0; g < gyros; ++g) {
        double& w = clipped.omega(static_cast<Eigen::Index>(i), g);
        if (std::abs(w) > limit) {
          w = std::copysign(limit, w);
          clipped.saturated_by_gyro[i * static_cast<std::size_t>(gyros) + static_cast<std::size_t>(g)] = 1;
          clipped.saturated[i] = 1;
        }
      }
    }
    before = {400, 600};   // still in the zero posture, before the pulse (t 0.65..0.85 s)
    after = {2300, 2500};  // back in it (t 2.55..2.75 s)
    clipped.zero_returns = {before, after};
  }
  /// The angles of `s` integrated with the true sensor parameters.
  Eigen::MatrixXd angles(const GyroStream& s) const {
    const PostureIntegrator integrator(chain, model.gyros, "test");
    IntegrationRequest request;
    request.sensitivities = false;
    return integrator.integrate(s, p, request).q;
  }
  /// Rows where any gyro is saturated: [first, last).
  std::pair<long, long> saturatedRows() const {
    long first = -1, last = -1;
    for (long i = 0; i < static_cast<long>(clipped.saturated.size()); ++i) {
      if (!clipped.saturated[static_cast<std::size_t>(i)]) continue;
      if (first < 0) first = i;
      last = i + 1;
    }
    return {first, last};
  }
};

double maxAngleError(const Eigen::MatrixXd& q, const Eigen::MatrixXd& truth, long first, long last) {
  return (q.middleRows(first, last - first) - truth.middleRows(first, last - first)).cwiseAbs().maxCoeff();
}

}  // namespace

TEST_CASE("saturation repair: the return to the zero posture recovers the clipped angles and rates") {
  const Clipped c;
  const auto [first, last] = c.saturatedRows();
  REQUIRE(first > 600);
  REQUIRE(last < 2300);
  const double clipped_error = maxAngleError(c.angles(c.clipped), c.q_true, first, 2300);
  CHECK(clipped_error > 0.1);  // what the clipped rates give: a tenth of a radian

  const SaturationRepair r =
      repairSaturation(c.chain, c.model.gyros, c.clipped, c.p, 0, 2600, c.clipped.zero_returns, 0.005, "test");
  REQUIRE(r.needed);
  REQUIRE_MESSAGE(r.repaired, r.reason);
  CHECK(r.return_rows == c.after);
  CHECK(r.return_residual_before_rad.norm() > 0.1);
  CHECK(r.return_residual_rad.norm() < 1e-3);
  CHECK(r.stretches.size() >= 4);  // the gyros that exceed the limit on the way back
  const GyroStream repaired = repairedStream(c.clipped, r.stretches, repairAmplitudes(r, RepairShape::kHermite),
                                             RepairShape::kHermite);
  // Inside every stretch: at least the clipped rate on its side, and near the true rate.
  double worst_rate = 0.0;
  for (const SaturatedStretch& st : r.stretches) {
    for (long i = st.first; i < st.last; ++i) {
      CHECK(st.sign * repaired.omega(i, st.gyro) >= c.limit - 1e-12);
      worst_rate = std::max(worst_rate, std::abs(repaired.omega(i, st.gyro) - c.truth.omega(i, st.gyro)));
    }
  }
  const double peak = c.truth.omega.cwiseAbs().maxCoeff();
  CHECK(worst_rate < 0.03 * peak);
  // The angles through the clipped stretches and on to the return: within a few mrad (0.9 mrad
  // when this was written, against 125 mrad clipped).
  const double repaired_error = maxAngleError(c.angles(repaired), c.q_true, first, 2300);
  MESSAGE("max angle error: clipped ", clipped_error, " rad, repaired ", repaired_error, " rad; worst rate error ",
          worst_rate, " rad/s of a peak ", peak);
  CHECK(repaired_error < 0.005);
  CHECK(repaired_error < clipped_error / 20);
  // The alternative shape returns the body too, with different amplitudes.
  // So do the shapes with the excess peaking early and late in each stretch: the return fixes how
  // far each gyro turned, not where inside the stretch, so they differ inside it.
  for (const RepairShape shape : {RepairShape::kSine, RepairShape::kEarly, RepairShape::kLate}) {
    const GyroStream alt = repairedStream(c.clipped, r.stretches, repairAmplitudes(r, shape), shape);
    const Eigen::MatrixXd q = c.angles(alt);
    CHECK(maxAngleError(q, c.q_true, first, 2300) < 0.1);
    // Back at the return: the posture there as with the default shape, to the fit's precision.
    CHECK((q.row(2400) - c.angles(repaired).row(2400)).cwiseAbs().maxCoeff() < 0.02);
  }
  const GyroStream early = repairedStream(c.clipped, r.stretches, repairAmplitudes(r, RepairShape::kEarly), RepairShape::kEarly);
  const GyroStream late = repairedStream(c.clipped, r.stretches, repairAmplitudes(r, RepairShape::kLate), RepairShape::kLate);
  const SaturatedStretch& s0 = r.stretches.front();
  const long third = s0.first + (s0.last - s0.first) / 3;
  CHECK(s0.sign * early.omega(third, s0.gyro) > s0.sign * late.omega(third, s0.gyro));
  // The amplitudes' covariance: positive definite, one per stretch.
  CHECK(r.amplitude_covariance.rows() == static_cast<Eigen::Index>(r.stretches.size()));
  CHECK(r.amplitude_covariance.llt().info() == Eigen::Success);
}

TEST_CASE("saturation repair: refused without a return after the stretches, and nothing to do without saturation") {
  const Clipped c;
  SaturationRepair r = repairSaturation(c.chain, c.model.gyros, c.clipped, c.p, 0, 2600, {c.before}, 0.005, "test");
  CHECK(r.needed);
  CHECK_FALSE(r.repaired);
  CHECK(r.reason ==
        "no return to the zero posture after the saturated samples (session.json zero_returns; the protocol's return "
        "after the swing) to tell how far the gyros turned");
  r = repairSaturation(c.chain, c.model.gyros, c.truth, c.p, 0, 2600, {c.after}, 0.005, "test");
  CHECK_FALSE(r.needed);
  CHECK_FALSE(r.repaired);
  CHECK_THROWS_WITH(repairSaturation(c.chain, c.model.gyros, c.clipped, c.p, 0, 2600, {c.after}, 0.0, "here"),
                    "here: expected a return repeatability > 0 rad, got 0");
}

TEST_CASE("zero returns behind saturated rows are not used as posture observations") {
  const Clipped c;
  const auto clear = returnsClearOfSaturation(c.clipped);
  REQUIRE(clear.size() == 1);
  CHECK(clear[0] == c.before);
  GyroStream t = c.truth;
  t.zero_returns = {c.before, c.after};
  CHECK(returnsClearOfSaturation(t).size() == 2);
}

TEST_CASE("saturation repair: a stretch of the other side one sample away still has a slope; none between is refused") {
  // At impact a club gyro can swing from one limit to the other within a few samples; with one
  // unclipped sample between the two stretches the repair takes the slope over the clipped one (a
  // lower bound of its magnitude). Here a stretch of the other side is put one sample after the
  // first stretch of a gyro (the recording's rates as clipped, the flags set).
  const Clipped c;
  const SaturationRepair base =
      repairSaturation(c.chain, c.model.gyros, c.clipped, c.p, 0, 2600, c.clipped.zero_returns, 0.005, "test");
  REQUIRE(base.repaired);
  const SaturatedStretch st = base.stretches.front();
  const auto ng = static_cast<std::size_t>(c.gyros);
  auto clipAt = [&](GyroStream& s, long i) {
    s.omega(i, st.gyro) = -st.sign * c.limit;
    s.saturated_by_gyro[static_cast<std::size_t>(i) * ng + static_cast<std::size_t>(st.gyro)] = 1;
    s.saturated[static_cast<std::size_t>(i)] = 1;
  };
  GyroStream one_apart = c.clipped;
  for (long i = st.last + 1; i <= st.last + 3; ++i) clipAt(one_apart, i);
  const SaturationRepair r =
      repairSaturation(c.chain, c.model.gyros, one_apart, c.p, 0, 2600, one_apart.zero_returns, 0.005, "test");
  REQUIRE_MESSAGE(r.repaired, r.reason);
  CHECK(r.stretches.size() == base.stretches.size() + 1);
  // The made-up stretch has no true excess to find (its clipped rates are wrong, and the repair
  // only adds beyond the limit), so the return is matched only as far as the other stretches can.
  MESSAGE("return residual ", r.return_residual_before_rad.norm(), " rad before, ", r.return_residual_rad.norm(), " after");
  CHECK(r.return_residual_rad.norm() < 0.5 * r.return_residual_before_rad.norm());
  const GyroStream repaired = repairedStream(one_apart, r.stretches, repairAmplitudes(r, RepairShape::kHermite),
                                             RepairShape::kHermite);
  for (const SaturatedStretch& s : r.stretches) {
    for (long i = s.first; i < s.last; ++i) CHECK(s.sign * repaired.omega(i, s.gyro) >= c.limit - 1e-12);
  }
  GyroStream adjacent = one_apart;
  clipAt(adjacent, st.last);
  const SaturationRepair none =
      repairSaturation(c.chain, c.model.gyros, adjacent, c.p, 0, 2600, adjacent.zero_returns, 0.005, "test");
  CHECK(none.needed);
  CHECK_FALSE(none.repaired);
  CHECK(none.reason ==
        "a gyro's rate jumps from one limit to the other between two samples (no unsaturated sample between its "
        "stretches)");
}
