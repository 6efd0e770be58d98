// Forward kinematics against Orocos KDL, measured in the same run: one posture (full end pose),
// FK plus the body-parameter Jacobian, and a whole swing sample by sample.
#include <benchmark/benchmark.h>

#include <kdl/chain.hpp>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainfksolvervel_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <random>
#include <vector>

#include "builtin_models.hpp"
#include "kdl_support.hpp"
#include "kincal/chain.hpp"

using namespace kincal;
using kincal::test::toKdl;

namespace {

constexpr int kPostures = 1024;  // cycled, so the branch predictor cannot learn one posture

std::vector<Eigen::VectorXd> postures(const Chain& chain, std::size_t count, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::VectorXd> out;
  for (std::size_t i = 0; i < count; ++i) {
    Eigen::VectorXd q(chain.dof());
    for (int k = 0; k < chain.dof(); ++k) {
      q[k] = std::uniform_real_distribution<double>(chain.lowerLimits()[k],
                                                    chain.upperLimits()[k])(rng);
    }
    out.push_back(q);
  }
  return out;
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

/// FK + the joint Jacobian (3 × dof, position rows), the figure KDL can give too.
void kincalFkJointJacobian(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  ChainData data(chain);
  Eigen::Matrix3Xd J(3, chain.dof());
  const auto qs = postures(chain, kPostures, 2);
  std::size_t i = 0;
  for (auto _ : state) {
    forwardKinematics(chain, data, qs[i++ % kPostures]);
    jointJacobian(chain, data, J);
    benchmark::DoNotOptimize(J.data());
  }
}

/// KDL: ChainFkSolverPos_recursive + ChainJntToJacSolver (6 × dof, end-point reference).
void kdlFkJointJacobian(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  const KDL::Chain kdl = toKdl(chain);
  KDL::ChainFkSolverPos_recursive fk(kdl);
  KDL::ChainJntToJacSolver jac(kdl);
  const auto qs = postures(chain, kPostures, 2);
  std::vector<KDL::JntArray> qk;
  for (const auto& q : qs) {
    KDL::JntArray a(kdl.getNrOfJoints());
    a.data = q;
    qk.push_back(a);
  }
  KDL::Frame end;
  KDL::Jacobian J(kdl.getNrOfJoints());
  std::size_t i = 0;
  for (auto _ : state) {
    const KDL::JntArray& q = qk[i++ % kPostures];
    fk.JntToCart(q, end);
    jac.JntToJac(q, J);
    benchmark::DoNotOptimize(end);
    benchmark::DoNotOptimize(J.data.data());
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

/// A whole swing through the batch API: positions only.
void kincalSwingBatch(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  const auto qs = postures(chain, 2000, 3);
  Eigen::MatrixXd q(2000, chain.dof());
  for (std::size_t s = 0; s < qs.size(); ++s)
    q.row(static_cast<Eigen::Index>(s)) = qs[s].transpose();
  Eigen::MatrixXd path(2000, 3);
  for (auto _ : state) {
    forwardKinematicsBatch(chain, q, path);
    benchmark::DoNotOptimize(path.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * 2000);
}

/// Joint rates of a swing-like size (rad/s) for the speed benchmarks.
Eigen::MatrixXd rates(const Chain& chain, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 10.0);
  Eigen::MatrixXd r(2000, chain.dof());
  for (Eigen::Index j = 0; j < r.rows(); ++j) {
    for (int k = 0; k < chain.dof(); ++k) r(j, k) = normal(rng);
  }
  return r;
}

/// A whole swing through the batch API: club-head positions and speeds.
void kincalSwingSpeed(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  const auto qs = postures(chain, 2000, 3);
  Eigen::MatrixXd q(2000, chain.dof());
  for (std::size_t s = 0; s < qs.size(); ++s)
    q.row(static_cast<Eigen::Index>(s)) = qs[s].transpose();
  const Eigen::MatrixXd rate = rates(chain, 4);
  Eigen::MatrixXd path(2000, 3);
  Eigen::VectorXd speed(2000);
  for (auto _ : state) {
    forwardKinematicsBatch(chain, q, rate, path, speed);
    benchmark::DoNotOptimize(path.data());
    benchmark::DoNotOptimize(speed.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * 2000);
}

/// KDL sample by sample: ChainFkSolverVel_recursive gives the pose and the twist of the end.
void kdlSwingSpeed(benchmark::State& state, const char* model) {
  Chain chain(builtin::byName(model));
  const KDL::Chain kdl = toKdl(chain);
  KDL::ChainFkSolverVel_recursive solver(kdl);
  const auto qs = postures(chain, 2000, 3);
  const Eigen::MatrixXd rate = rates(chain, 4);
  std::vector<KDL::JntArrayVel> qk;
  for (std::size_t s = 0; s < qs.size(); ++s) {
    KDL::JntArrayVel a(kdl.getNrOfJoints());
    a.q.data = qs[s];
    a.qdot.data = rate.row(static_cast<Eigen::Index>(s)).transpose();
    qk.push_back(a);
  }
  Eigen::Matrix3Xd path(3, 2000);
  Eigen::VectorXd speed(2000);
  KDL::FrameVel end;
  for (auto _ : state) {
    for (std::size_t s = 0; s < qk.size(); ++s) {
      solver.JntToCart(qk[s], end);
      const KDL::Vector p = end.GetFrame().p;
      path.col(static_cast<Eigen::Index>(s)) = Eigen::Vector3d(p.x(), p.y(), p.z());
      speed[static_cast<Eigen::Index>(s)] = end.GetTwist().vel.Norm() * 1e-3;
    }
    benchmark::DoNotOptimize(path.data());
    benchmark::DoNotOptimize(speed.data());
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
BENCHMARK_CAPTURE(kincalFkJointJacobian, dh6, "dh6");
BENCHMARK_CAPTURE(kdlFkJointJacobian, dh6, "dh6");
BENCHMARK_CAPTURE(kincalFkJointJacobian, dh12, "dh12");
BENCHMARK_CAPTURE(kdlFkJointJacobian, dh12, "dh12");
BENCHMARK_CAPTURE(kincalSwing, dh6, "dh6");
BENCHMARK_CAPTURE(kdlSwing, dh6, "dh6");
BENCHMARK_CAPTURE(kincalSwing, dh12, "dh12");
BENCHMARK_CAPTURE(kdlSwing, dh12, "dh12");
BENCHMARK_CAPTURE(kincalSwingBatch, dh6, "dh6");
BENCHMARK_CAPTURE(kincalSwingBatch, dh12, "dh12");
BENCHMARK_CAPTURE(kincalSwingSpeed, dh6, "dh6");
BENCHMARK_CAPTURE(kdlSwingSpeed, dh6, "dh6");
BENCHMARK_CAPTURE(kincalSwingSpeed, dh12, "dh12");
BENCHMARK_CAPTURE(kdlSwingSpeed, dh12, "dh12");

BENCHMARK_MAIN();
