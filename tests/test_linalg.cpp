// kincal's thin SVD (one-sided Jacobi after a QR) against Eigen's JacobiSVD, the independent
// reference: singular values, orthogonality, the reconstruction, rank-deficient and ill-conditioned
// matrices.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <random>

#include "kincal/error.hpp"
#include "kincal/linalg.hpp"

using namespace kincal;

namespace {

/// A random m × n matrix with singular values spread over `decades` decades (log-uniform), and
/// `rank_drop` of them exactly zero.
Eigen::MatrixXd randomMatrix(int m, int n, double decades, int rank_drop, std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  auto orthogonal = [&](int size) {
    Eigen::MatrixXd G(size, size);
    for (int i = 0; i < G.size(); ++i) G.data()[i] = normal(rng);
    return Eigen::MatrixXd(Eigen::HouseholderQR<Eigen::MatrixXd>(G).householderQ());
  };
  Eigen::VectorXd s(n);
  for (int i = 0; i < n; ++i) s[i] = std::pow(10.0, -decades * std::uniform_real_distribution<double>()(rng));
  for (int i = 0; i < rank_drop; ++i) s[i] = 0.0;
  const Eigen::MatrixXd U = orthogonal(m).leftCols(n);
  return U * s.asDiagonal() * orthogonal(n).transpose();
}

}  // namespace

TEST_CASE("thin SVD equals Eigen's JacobiSVD on random, ill-conditioned and rank-deficient matrices") {
  std::mt19937_64 rng(2026);
  ThinSvd svd;
  const int shapes[][2] = {{6, 5}, {12, 5}, {24, 5}, {40, 11}, {5, 5}, {3, 1}, {100, 30}};
  for (const auto& shape : shapes) {
    for (double decades : {0.0, 3.0, 9.0}) {
      for (int drop : {0, 1}) {
        if (drop >= shape[1]) continue;
        const Eigen::MatrixXd A = randomMatrix(shape[0], shape[1], decades, drop, rng);
        CAPTURE(shape[0]);
        CAPTURE(shape[1]);
        CAPTURE(decades);
        CAPTURE(drop);
        svd.compute(A);
        const Eigen::JacobiSVD<Eigen::MatrixXd> ref(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
        const double smax = ref.singularValues()[0];
        // Singular values: to round-off relative to the largest (Eigen's own accuracy).
        CHECK((svd.s - ref.singularValues()).cwiseAbs().maxCoeff() <= 1e-13 * smax);
        // Descending.
        for (Eigen::Index i = 1; i < svd.s.size(); ++i) CHECK(svd.s[i] <= svd.s[i - 1]);
        // V orthogonal, and A·V has orthogonal columns of norms s: A = U S Vᵀ.
        const Eigen::Index n = A.cols();
        CHECK((svd.V.transpose() * svd.V - Eigen::MatrixXd::Identity(n, n)).cwiseAbs().maxCoeff() < 1e-13);
        const Eigen::MatrixXd AV = A * svd.V;
        for (Eigen::Index j = 0; j < n; ++j) CHECK(std::abs(AV.col(j).norm() - svd.s[j]) <= 1e-13 * smax);
        const Eigen::MatrixXd G = AV.transpose() * AV;
        CHECK((G - Eigen::MatrixXd(G.diagonal().asDiagonal())).cwiseAbs().maxCoeff() <= 1e-13 * smax * smax);
        // The null space, when there is one: A·v = 0 for the last column.
        if (drop > 0) CHECK(AV.col(n - 1).norm() <= 1e-13 * smax);
      }
    }
  }
}

TEST_CASE("thin SVD: high relative accuracy of small singular values of a column-scaled matrix") {
  // A = B·D with B well conditioned and D spanning 10 decades: one-sided Jacobi finds the small
  // singular values to a few ulps relative (Demmel–Veselić), where a method on AᵀA would lose
  // them entirely.
  std::mt19937_64 rng(7);
  const Eigen::MatrixXd B = randomMatrix(20, 6, 0.5, 0, rng);
  Eigen::VectorXd d(6);
  d << 1, 1e-2, 1e-4, 1e-6, 1e-8, 1e-10;
  const Eigen::MatrixXd A = B * d.asDiagonal();
  ThinSvd svd;
  svd.compute(A);
  // The reference in long double (64-bit mantissa): Eigen's JacobiSVD of the same matrix.
  using MatrixL = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
  const Eigen::JacobiSVD<MatrixL> ref(A.cast<long double>());
  for (Eigen::Index i = 0; i < 6; ++i) {
    CAPTURE(i);
    const auto exact = static_cast<double>(ref.singularValues()[i]);
    CHECK(std::abs(svd.s[i] - exact) <= 1e-12 * exact);
  }
}

TEST_CASE("thin SVD refuses a wide matrix") {
  ThinSvd svd;
  CHECK_THROWS_WITH_AS(svd.compute(Eigen::MatrixXd::Ones(2, 3)),
                       "thin SVD: expected at least as many rows as columns, got 2 x 3", InputError);
}
