// Forward kinematics against Orocos KDL, measured in the same run: one posture (full end pose),
// FK plus the body-parameter Jacobian, and a whole swing sample by sample.
#include <benchmark/benchmark.h>

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <random>
#include <vector>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"

using namespace kincal;

namespace {

constexpr int kPostures = 1024;  // cycled, so the branch predictor cannot learn one posture

std::vector<Eigen::VectorXd> postures(const Chain& chain, std::size_t count, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::VectorXd> out;
  for (std::size_t i = 0; i < count; ++i) {
    Eigen::VectorXd q(chain.dof());
    for (int k = 0; k < chain.dof(); ++k) {
      q[k] = std::uniform_real_distribution<double>(chain.lowerLimits()[k], chain.upperLimits()[k])(rng);
    }
    out.push_back(q);
  }
  return out;
}

KDL::Chain toKdl(const Chain& chain) {
  KDL::Chain kdl;
  for (int k = 0; k < chain.rowCount(); ++k) {
    const DhJoint& row = chain.row(k);
    const KDL::Joint joint = k < chain.dof() ? KDL::Joint(KDL::Joint::RotZ) : KDL::Joint(KDL::Joint::None);
    kdl.addSegment(KDL::Segment(joint, KDL::Frame::DH(chain.a(k), row.alpha, chain.d(k), row.home)));
  }
  return kdl;
}

void kincalFk(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  ChainData data(chain);
  const auto qs = postures(chain, kPostures, 1);
  std::size_t i = 0;
  for (auto _ : state) {
    forwardKinematics(chain, data, qs[i++ % kPostures]);
    benchmark::DoNotOptimize(data.base_T.back());
  }
}

void kdlFk(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  const KDL::Chain kdl = toKdl(chain);
  KDL::ChainFkSolverPos_recursive solver(kdl);
  const auto qs = postures(chain, kPostures, 1);
  std::vector<KDL::JntArray> qk;
  for (const auto& q : qs) {
    KDL::JntArray a(kdl.getNrOfJoints());
    a.data = q;
    qk.push_back(a);
  }
  KDL::Frame end;
  std::size_t i = 0;
  for (auto _ : state) {
    solver.JntToCart(qk[i++ % kPostures], end);
    benchmark::DoNotOptimize(end);
  }
}

void kincalFkJacobian(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  ChainData data(chain);
  Eigen::Matrix3Xd J(3, chain.parameterCount());
  const auto qs = postures(chain, kPostures, 2);
  std::size_t i = 0;
  for (auto _ : state) {
    forwardKinematics(chain, data, qs[i++ % kPostures]);
    parameterJacobian(chain, data, J);
    benchmark::DoNotOptimize(J.data());
  }
}

void kincalSwing(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  ChainData data(chain);
  const auto qs = postures(chain, 2000, 3);
  Eigen::Matrix3Xd path(3, 2000);
  for (auto _ : state) {
    for (std::size_t s = 0; s < qs.size(); ++s) {
      forwardKinematics(chain, data, qs[s]);
      path.col(static_cast<Eigen::Index>(s)) = data.endPosition();
    }
    benchmark::DoNotOptimize(path.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * 2000);
}

void kdlSwing(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  const KDL::Chain kdl = toKdl(chain);
  KDL::ChainFkSolverPos_recursive solver(kdl);
  const auto qs = postures(chain, 2000, 3);
  std::vector<KDL::JntArray> qk;
  for (const auto& q : qs) {
    KDL::JntArray a(kdl.getNrOfJoints());
    a.data = q;
    qk.push_back(a);
  }
  Eigen::Matrix3Xd path(3, 2000);
  KDL::Frame end;
  for (auto _ : state) {
    for (std::size_t s = 0; s < qk.size(); ++s) {
      solver.JntToCart(qk[s], end);
      path.col(static_cast<Eigen::Index>(s)) = Eigen::Vector3d(end.p.x(), end.p.y(), end.p.z());
    }
    benchmark::DoNotOptimize(path.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * 2000);
}

}  // namespace

BENCHMARK_CAPTURE(kincalFk, dh6, "dh6");
BENCHMARK_CAPTURE(kdlFk, dh6, "dh6");
BENCHMARK_CAPTURE(kincalFk, dh12, "dh12");
BENCHMARK_CAPTURE(kdlFk, dh12, "dh12");
BENCHMARK_CAPTURE(kincalFkJacobian, dh6, "dh6");
BENCHMARK_CAPTURE(kincalFkJacobian, dh12, "dh12");
BENCHMARK_CAPTURE(kincalSwing, dh6, "dh6");
BENCHMARK_CAPTURE(kdlSwing, dh6, "dh6");
BENCHMARK_CAPTURE(kincalSwing, dh12, "dh12");
BENCHMARK_CAPTURE(kdlSwing, dh12, "dh12");

BENCHMARK_MAIN();
