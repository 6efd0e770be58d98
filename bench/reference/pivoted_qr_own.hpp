// The column-pivoted Householder QR that core/src/mount_model.cpp had before Eigen's
// ColPivHouseholderQR (Eigen 3.4's algorithm step for step on plain column-major arrays sized once);
// bench_linalg times both on the dh6 mount matrix.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>
#include <vector>

namespace bench {

class PivotedQr {
 public:
  void resize(int rows, int cols) {
    m_ = rows;
    n_ = cols;
    size_ = std::min(rows, cols);
    qr_.assign(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols), 0.0);
    tau_.assign(static_cast<std::size_t>(size_), 0.0);
    norm_updated_.assign(static_cast<std::size_t>(cols), 0.0);
    norm_direct_.assign(static_cast<std::size_t>(cols), 0.0);
    perm_.assign(static_cast<std::size_t>(cols), 0);
    c_.assign(static_cast<std::size_t>(rows), 0.0);
  }

  /// Factorises the m×n column-major matrix `a` (leading dimension m).
  void compute(const double* a) {
    const int m = m_, n = n_;
    double* qr = qr_.data();
    std::copy(a, a + static_cast<std::ptrdiff_t>(m) * n, qr);
    double* nu = norm_updated_.data();
    double* nd = norm_direct_.data();
    int* perm = perm_.data();
    double max_norm = 0.0;
    for (int j = 0; j < n; ++j) {
      const double* col = qr + static_cast<std::ptrdiff_t>(j) * m;
      double sq = 0.0;
      for (int i = 0; i < m; ++i) sq += col[i] * col[i];
      nd[j] = nu[j] = std::sqrt(sq);
      if (j == 0 || nu[j] > max_norm) max_norm = nu[j];
      perm[j] = j;
    }
    const double eps = std::numeric_limits<double>::epsilon();
    const double threshold_helper = (max_norm * eps) * (max_norm * eps) / static_cast<double>(m);
    const double norm_downdate_threshold = std::sqrt(eps);
    nonzero_pivots_ = size_;
    max_pivot_ = 0.0;
    for (int k = 0; k < size_; ++k) {
      // The column with the largest (updated) norm; the first of equals.
      int best = k;
      for (int j = k + 1; j < n; ++j) {
        if (nu[j] > nu[best]) best = j;
      }
      const double best_sq = nu[best] * nu[best];
      if (nonzero_pivots_ == size_ && best_sq < threshold_helper * static_cast<double>(m - k)) nonzero_pivots_ = k;
      double* ck = qr + static_cast<std::ptrdiff_t>(k) * m;
      if (best != k) {
        double* cb = qr + static_cast<std::ptrdiff_t>(best) * m;
        for (int i = 0; i < m; ++i) std::swap(ck[i], cb[i]);
        std::swap(nu[k], nu[best]);
        std::swap(nd[k], nd[best]);
        std::swap(perm[k], perm[best]);
      }
      // Householder vector of ck[k..m): Eigen's makeHouseholderInPlace.
      const double c0 = ck[k];
      double tail_sq = 0.0;
      for (int i = k + 1; i < m; ++i) tail_sq += ck[i] * ck[i];
      double tau, beta;
      if (tail_sq <= std::numeric_limits<double>::min()) {
        tau = 0.0;
        beta = c0;
        for (int i = k + 1; i < m; ++i) ck[i] = 0.0;
      } else {
        beta = std::sqrt(c0 * c0 + tail_sq);
        if (c0 >= 0.0) beta = -beta;
        const double denom = c0 - beta;
        for (int i = k + 1; i < m; ++i) ck[i] = ck[i] / denom;
        tau = (beta - c0) / beta;
      }
      ck[k] = beta;
      tau_[static_cast<std::size_t>(k)] = tau;
      if (std::abs(beta) > max_pivot_) max_pivot_ = std::abs(beta);
      // Apply it to the columns right of k (rows k..m): Eigen's applyHouseholderOnTheLeft.
      for (int j = k + 1; j < n; ++j) {
        double* cj = qr + static_cast<std::ptrdiff_t>(j) * m;
        if (m - k == 1) {
          cj[k] *= 1.0 - tau;
        } else if (tau != 0.0) {
          double t = 0.0;
          for (int i = k + 1; i < m; ++i) t += ck[i] * cj[i];
          t += cj[k];
          cj[k] -= tau * t;
          for (int i = k + 1; i < m; ++i) cj[i] -= (tau * ck[i]) * t;
        }
      }
      // Norm downdates (LAPACK lawn176), recomputed when they become inaccurate.
      for (int j = k + 1; j < n; ++j) {
        if (nu[j] == 0.0) continue;
        const double* cj = qr + static_cast<std::ptrdiff_t>(j) * m;
        double temp = std::abs(cj[k]) / nu[j];
        temp = (1.0 + temp) * (1.0 - temp);
        temp = temp < 0.0 ? 0.0 : temp;
        const double ratio = nu[j] / nd[j];
        const double temp2 = temp * (ratio * ratio);
        if (temp2 <= norm_downdate_threshold) {
          double sq = 0.0;
          for (int i = k + 1; i < m; ++i) sq += cj[i] * cj[i];
          nd[j] = nu[j] = std::sqrt(sq);
        } else {
          nu[j] *= std::sqrt(temp);
        }
      }
    }
  }

  /// Eigen's rank(): the nonzero pivots above `threshold` times the largest pivot.
  int rank(double threshold) const {
    const double limit = std::abs(max_pivot_) * threshold;
    int r = 0;
    for (int i = 0; i < nonzero_pivots_; ++i) r += std::abs(diag(i)) > limit ? 1 : 0;
    return r;
  }

  /// min |R_kk| / max |R_kk| over the first `k` diagonal entries (0 when k = 0 or R = 0).
  double rcond(int k) const {
    k = std::min(k, size_);
    if (k <= 0) return 0.0;
    double lo = std::abs(diag(0)), hi = lo;
    for (int i = 1; i < k; ++i) {
      const double d = std::abs(diag(i));
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    return hi > 0 ? lo / hi : 0.0;
  }

  /// x (n) = the least-squares solution of A x = b (m), through the nonzero pivots: Eigen's solve.
  void solve(const double* b, double* x) {
    const int m = m_, nz = nonzero_pivots_;
    if (nz == 0) {
      std::fill(x, x + n_, 0.0);
      return;
    }
    const double* qr = qr_.data();
    double* c = c_.data();
    std::copy(b, b + m, c);
    for (int k = 0; k < nz; ++k) {  // c = Qᵀ b
      const double* ck = qr + static_cast<std::ptrdiff_t>(k) * m;
      const double tau = tau_[static_cast<std::size_t>(k)];
      if (m - k == 1) {
        c[k] *= 1.0 - tau;
      } else if (tau != 0.0) {
        double t = 0.0;
        for (int i = k + 1; i < m; ++i) t += ck[i] * c[i];
        t += c[k];
        c[k] -= tau * t;
        for (int i = k + 1; i < m; ++i) c[i] -= (tau * ck[i]) * t;
      }
    }
    for (int i = nz - 1; i >= 0; --i) {  // R c = Qᵀ b, back substitution by columns
      const double* ci = qr + static_cast<std::ptrdiff_t>(i) * m;
      c[i] /= ci[i];
      for (int r = 0; r < i; ++r) c[r] -= c[i] * ci[r];
    }
    for (int i = 0; i < nz; ++i) x[perm_[static_cast<std::size_t>(i)]] = c[i];
    for (int i = nz; i < n_; ++i) x[perm_[static_cast<std::size_t>(i)]] = 0.0;
  }

 private:
  double diag(int i) const { return qr_[static_cast<std::size_t>(i) * static_cast<std::size_t>(m_) + static_cast<std::size_t>(i)]; }

  int m_ = 0, n_ = 0, size_ = 0, nonzero_pivots_ = 0;
  double max_pivot_ = 0.0;
  std::vector<double> qr_, tau_, norm_updated_, norm_direct_, c_;
  std::vector<int> perm_;
};

}  // namespace bench
