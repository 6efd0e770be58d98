// Hand-written linear algebra against Eigen's decompositions, on the matrices kincal gives them, so
// that each hand-written kernel is kept only where it pays:
//  - the thin SVD of the column-scaled touch Jacobian (what identify and calibrate decompose for
//    their rank check and diagnostics): identify's five dh6 lengths from 2, 4, 8 touches (6, 12,
//    24 × 5) and calibrate's lengths + 5 joint offsets from 12 touches (36 × 10), by ThinSvd
//    (core/src/linalg.cpp) and by Eigen's JacobiSVD (dynamic; fixed-size for 24 × 5) and BDCSVD;
//  - the column-pivoted QR factorisation and solve of the dh6 mount matrix (6 × 6), by the
//    hand-written code the mount model had (bench/reference/pivoted_qr_own.hpp) and by Eigen's
//    ColPivHouseholderQR (dynamic with its storage sized once, as core/src/mount_model.cpp uses
//    it, and fixed 6 × 6).
// Each benchmark checks its result against the other's first (singular values, solution).
#include <benchmark/benchmark.h>

#include <Eigen/QR>
#include <Eigen/SVD>
#include <random>
#include <string>
#include <vector>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/linalg.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/problem.hpp"
#include "reference/pivoted_qr_own.hpp"

using namespace kincal;

namespace {

/// The column-scaled Jacobian J·D (unit columns) of a dh6 touch problem at its start: `count`
/// touches at postures in the middle half of each range of motion, the five lengths free, and with
/// `offsets` the zero offsets of joints 1–5 too.
Eigen::MatrixXd scaledJacobian(int count, bool offsets) {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  ChainData data(chain);
  std::mt19937_64 rng(300u + static_cast<unsigned>(count));
  std::vector<Touch> touches;
  for (int i = 0; i < count; ++i) {
    Touch t;
    const std::string number = std::to_string(i + 1), id_prefix = "T", point_prefix = "P";
    t.id = id_prefix + number;
    t.point = point_prefix + number;
    t.q.resize(6);
    for (int k = 0; k < 6; ++k) {
      const double lo = chain.lowerLimits()[k], hi = chain.upperLimits()[k];
      t.q[k] = std::uniform_real_distribution<double>(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo))(rng);
    }
    forwardKinematics(chain, data, t.q);
    t.target_mm = data.endPosition();
    touches.push_back(t);
  }
  ProblemSpec spec;
  for (const auto& p : model.parameters) spec.free.push_back(p.name);
  if (offsets) spec.joint_offsets = {1, 2, 3, 4, 5};
  const TouchProblem problem(chain, touches, spec, "bench");
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  problem.evaluate(problem.initial(), r, &J);
  for (Eigen::Index c = 0; c < J.cols(); ++c) J.col(c) /= J.col(c).norm();
  return J;
}

/// Largest relative difference of two sets of singular values (descending).
double svDifference(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return ((a - b).cwiseAbs().array() / b.array().max(1e-300)).maxCoeff();
}

Eigen::VectorXd referenceSingularValues(const Eigen::MatrixXd& A) {
  return Eigen::JacobiSVD<Eigen::MatrixXd>(A).singularValues();
}

void svdOwn(benchmark::State& state, int count, bool offsets) {
  const Eigen::MatrixXd A = scaledJacobian(count, offsets);
  ThinSvd svd;
  svd.compute(A);
  if (svDifference(svd.s, referenceSingularValues(A)) > 1e-12) return state.SkipWithError("SVDs disagree");
  for (auto _ : state) {
    svd.compute(A);
    benchmark::DoNotOptimize(svd.s.data());
  }
  state.counters["rows"] = static_cast<double>(A.rows());
}

template <class Svd>
void svdEigen(benchmark::State& state, int count, bool offsets) {
  const Eigen::MatrixXd A = scaledJacobian(count, offsets);
  typename Svd::MatrixType a = A;
  Svd svd(A.rows(), A.cols(), Eigen::ComputeFullV);
  svd.compute(a, Eigen::ComputeFullV);
  if (svDifference(svd.singularValues(), referenceSingularValues(A)) > 1e-12) return state.SkipWithError("SVDs disagree");
  for (auto _ : state) {
    svd.compute(a, Eigen::ComputeFullV);
    benchmark::DoNotOptimize(svd.matrixV().data());
  }
}

void svdJacobi(benchmark::State& state, int count, bool offsets) {
  svdEigen<Eigen::JacobiSVD<Eigen::MatrixXd>>(state, count, offsets);
}
void svdJacobiFixed24x5(benchmark::State& state) { svdEigen<Eigen::JacobiSVD<Eigen::Matrix<double, 24, 5>>>(state, 8, false); }
void svdBdc(benchmark::State& state, int count, bool offsets) { svdEigen<Eigen::BDCSVD<Eigen::MatrixXd>>(state, count, offsets); }

/// The dh6 mount matrix at a posture in the middle of the ranges, and gyro rates.
struct MountCase {
  Eigen::MatrixXd M;
  Eigen::VectorXd omega;
};

MountCase mountCase() {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  ChainData data(chain);
  Eigen::VectorXd q(6);
  q << 0.3, -0.4, 0.7, 0.9, 0.2, -0.5;
  forwardKinematics(chain, data, q);
  MountCase c;
  c.M.resize(6, 6);
  mountMatrix(chain, data, model.gyros, c.M);
  c.omega = Eigen::VectorXd::LinSpaced(6, -2.0, 3.0);
  return c;
}

Eigen::VectorXd referenceSolve(const MountCase& c) { return c.M.colPivHouseholderQr().solve(c.omega); }

void mountQrOwn(benchmark::State& state) {
  const MountCase c = mountCase();
  bench::PivotedQr qr;
  qr.resize(6, 6);
  Eigen::VectorXd x(6);
  qr.compute(c.M.data());
  qr.solve(c.omega.data(), x.data());
  if (!((x - referenceSolve(c)).cwiseAbs().maxCoeff() < 1e-12)) return state.SkipWithError("solutions disagree");
  for (auto _ : state) {
    qr.compute(c.M.data());
    qr.solve(c.omega.data(), x.data());
    benchmark::DoNotOptimize(x.data());
  }
}

template <class Matrix, class Vector>
void mountQrEigen(benchmark::State& state) {
  const MountCase c = mountCase();
  const Matrix M = c.M;
  const Vector omega = c.omega;
  Eigen::ColPivHouseholderQR<Matrix> qr(6, 6);
  Vector x(6);
  qr.compute(M);
  x = qr.solve(omega);
  if (!((Eigen::VectorXd(x) - referenceSolve(c)).cwiseAbs().maxCoeff() < 1e-12)) return state.SkipWithError("solutions disagree");
  for (auto _ : state) {
    qr.compute(M);
    x = qr.solve(omega);
    benchmark::DoNotOptimize(x.data());
  }
}

void mountQrEigenDynamic(benchmark::State& state) { mountQrEigen<Eigen::MatrixXd, Eigen::VectorXd>(state); }
void mountQrEigenFixed(benchmark::State& state) { mountQrEigen<Eigen::Matrix<double, 6, 6>, Eigen::Matrix<double, 6, 1>>(state); }

}  // namespace

BENCHMARK_CAPTURE(svdOwn, t2, 2, false);
BENCHMARK_CAPTURE(svdOwn, t4, 4, false);
BENCHMARK_CAPTURE(svdOwn, t8, 8, false);
BENCHMARK_CAPTURE(svdOwn, calibrate_t12, 12, true);
BENCHMARK_CAPTURE(svdJacobi, t2, 2, false);
BENCHMARK_CAPTURE(svdJacobi, t4, 4, false);
BENCHMARK_CAPTURE(svdJacobi, t8, 8, false);
BENCHMARK_CAPTURE(svdJacobi, calibrate_t12, 12, true);
BENCHMARK(svdJacobiFixed24x5);
BENCHMARK_CAPTURE(svdBdc, t8, 8, false);
BENCHMARK_CAPTURE(svdBdc, calibrate_t12, 12, true);
BENCHMARK(mountQrOwn);
BENCHMARK(mountQrEigenDynamic);
BENCHMARK(mountQrEigenFixed);

BENCHMARK_MAIN();
