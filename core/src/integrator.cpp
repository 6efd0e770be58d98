#include "kincal/integrator.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <utility>

#include "dh_step.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/mount_model.hpp"
#include "mount/shortcut.hpp"
#include "sincos.hpp"

namespace kincal {

// ---- SensorParameters ---------------------------------------------------------------------------

SensorParameters SensorParameters::zero(int dof, int gyros) {
  SensorParameters p;
  p.zero_posture_rad.setZero(dof);
  p.gyro_scale.setZero(gyros);
  p.gyro_bias.setZero(gyros);
  p.gyro_tilt.setZero(2 * static_cast<Eigen::Index>(gyros));
  return p;
}

Eigen::VectorXd SensorParameters::pack() const {
  Eigen::VectorXd p(zero_posture_rad.size() + gyro_scale.size() + gyro_bias.size() +
                    gyro_tilt.size());
  p << zero_posture_rad, gyro_scale, gyro_bias, gyro_tilt;
  return p;
}

SensorParameters SensorParameters::unpack(const Eigen::Ref<const Eigen::VectorXd>& p, int dof,
                                          int gyros) {
  const Eigen::Index expected =
      static_cast<Eigen::Index>(dof) + 4 * static_cast<Eigen::Index>(gyros);
  if (dof < 0 || gyros < 0 || p.size() != expected) {
    throw InputError(format(
        "SensorParameters::unpack: wrong size; expected %ld (%d joints + 4 x %d gyros), got %ld",
        static_cast<long>(expected), dof, gyros, static_cast<long>(p.size())));
  }
  SensorParameters s;
  s.zero_posture_rad = p.head(dof);
  s.gyro_scale = p.segment(dof, gyros);
  s.gyro_bias = p.segment(dof + gyros, gyros);
  s.gyro_tilt = p.tail(2 * static_cast<Eigen::Index>(gyros));
  return s;
}

// ---- misalignment -------------------------------------------------------------------------------

void gyroTiltBasis(const Eigen::Vector3d& u, Eigen::Vector3d& t1, Eigen::Vector3d& t2) {
  int k = 0;
  for (int i = 1; i < 3; ++i) {
    if (std::abs(u[i]) < std::abs(u[k])) k = i;
  }
  const Eigen::Vector3d e = Eigen::Vector3d::Unit(k);
  t1 = u.cross(e).normalized();
  t2 = u.cross(t1).normalized();
}

namespace {

/// The misaligned axis u' and its derivatives du'/dm1, du'/dm2 (all in the link's frame).
void tiltedAxis(const Eigen::Vector3d& u, double m1, double m2, Eigen::Vector3d& axis,
                Eigen::Vector3d& d1, Eigen::Vector3d& d2) {
  Eigen::Vector3d t1, t2;
  gyroTiltBasis(u, t1, t2);
  const Eigen::Vector3d v = u + m1 * t1 + m2 * t2;
  const double norm = v.norm();
  axis = m1 == 0.0 && m2 == 0.0 ? u : Eigen::Vector3d(v / norm);
  const Eigen::Vector3d w = v / norm;
  d1 = (t1 - w * w.dot(t1)) / norm;
  d2 = (t2 - w * w.dot(t2)) / norm;
}

}  // namespace

Eigen::Vector3d tiltedGyroAxis(const Eigen::Vector3d& u, double m1, double m2) {
  Eigen::Vector3d axis, d1, d2;
  tiltedAxis(u, m1, m2, axis, d1, d2);
  return axis;
}

std::vector<GyroMount> tiltedMounts(const std::vector<GyroMount>& mounts,
                                    const Eigen::Ref<const Eigen::VectorXd>& gyro_tilt) {
  const auto ng = static_cast<Eigen::Index>(mounts.size());
  if (gyro_tilt.size() != 2 * ng) {
    throw InputError(format("tiltedMounts: wrong size; expected %ld (2 x %ld gyros), got %ld",
                            static_cast<long>(2 * ng), static_cast<long>(ng),
                            static_cast<long>(gyro_tilt.size())));
  }
  std::vector<GyroMount> out = mounts;
  for (Eigen::Index g = 0; g < ng; ++g) {
    GyroMount& m = out[static_cast<std::size_t>(g)];
    m.axis = tiltedGyroAxis(m.axis, gyro_tilt[g], gyro_tilt[ng + g]);
  }
  return out;
}

// ---- the sensitivity pass -----------------------------------------------------------------------

namespace {

/// The per-evaluation workspace of the sensitivities: sized once per `integrate` call, so the
/// pass allocates nothing per sample. Matrices are row-major arrays; "free" indexes the joints
/// that are not frozen (c), "joint" all of them (j, k).
struct Sensitivity {
  const Chain& chain;
  const std::vector<GyroMount>& mounts;
  int dof = 0, ng = 0, n = 0, P = 0;  // joints, gyros, free joints, parameters
  bool least_squares = false;         // more gyros than free joints
  int fixed = 0;                      // D of the fixed-size kernels when they apply, else 0
  std::vector<int> free_joint;        // free index c → joint
  std::vector<int> link;              // per gyro: its link L (it sees joints 0..L-1)
  std::vector<double> scale;          // per joint: the chain's joint scale
  std::vector<double> axis;           // per gyro: the misaligned axis u' (3)
  std::vector<double> daxis;          // per gyro: du'/dm1, du'/dm2 (6)
  // Per joint, for evaluateFixed's rotations: theta = home + (offset + scale·q), the DH twist's
  // sine and cosine with forwardKinematics' exact zeros.
  std::vector<double> home, offset, cos_alpha, sin_alpha;
  std::vector<double> inv_gain;  // per gyro: 1 / (1 + e)
  ChainData data;
  // Scratch of one evaluation.
  std::vector<double> z;     // per joint: its axis z in the base frame (3)
  std::vector<double> a;     // per gyro: R_L u in the base frame (3)
  std::vector<double> cw;    // per joint: z_k × Σ_{j≤k} s_j f_j z_j (3)
  std::vector<double> wpre;  // per link L = 0..dof: Σ_{j<L} s_j f_j z_j (3)
  std::vector<double> dm;    // per gyro: (R_L du'/dm_i)·wpre[L], i = 1, 2 (2)
  std::vector<double> rdaxis;  // per gyro: R_L du'/dm1, R_L du'/dm2 in the base frame (6)
  std::vector<double> m;     // M on the free joints (ng × n)
  std::vector<double> work;  // the factorisation's copy of M
  std::vector<double> minv;  // M⁻¹, or the pseudo-inverse (n × ng)
  std::vector<double> kinv;  // (MᵀM)⁻¹ (n × n), least squares only
  std::vector<double> rinv;  // R⁻¹ of the QR (n × n), least squares only
  std::vector<double> refl;  // Householder vectors (ng × n, column c from row c)
  std::vector<double> gp;    // Σ_j ∂M(g, j)/∂q_k f_j with the sign flipped (ng × n)
  std::vector<double> h;     // Σ_g r_g ∂M(g, j)/∂q_k (n × n), least squares only
  std::vector<double> jac;   // ∂f/∂q on the free joints (n × n)
  std::vector<double> f_free, resid, bsum;
  /// Per free joint c: row c of ∂f/∂q can be nonzero only in columns [0, block_end[c]). With the
  /// gyros grouped by link and each group adding as many free joints as it has gyros, M is block
  /// lower triangular (gyro g sees joints below its link only), so are M⁻¹ and Σ_j ∂M/∂q_k f_j
  /// (same pattern as M), and so is their product; else every column.
  std::vector<int> block_end;
  /// evaluateBlocked applies (fixed size, square diagonal blocks of 1 or 2): the gyros in link
  /// order (row r is gyro order[r]), group b is rows and free joints [group_begin[b],
  /// group_begin[b + 1]).
  bool blocked = false;
  std::vector<int> order, group_begin;
  /// evaluateBlocked's groups of P columns to propagate (zero posture, gains, biases, first and
  /// second tilts): all unless the request names columns (the other kernels compute all).
  bool chunks[5] = {true, true, true, true, true};
  /// evaluateBlocked also checks the mount solver's bound on the condition of M (its shortcut's,
  /// kShortcutMaxCondition) and sets `ill` where it fails: the angles of a pass that integrates
  /// them with its own rates are then made again by the mount solver (the QR there).
  bool check_condition = false;
  bool ill = false;
  double frob_bound = 0.0;  // ‖T‖_F² ≤ this at every posture (unit axes: |T_rc| ≤ |scale_c|)

  /// `the_mounts` are the nominal mounts; the axes used are those misaligned by p.gyro_tilt.
  Sensitivity(const Chain& the_chain, const std::vector<GyroMount>& the_mounts,
              const SensorParameters& p)
      : chain(the_chain), mounts(the_mounts), data(the_chain) {
    dof = chain.dof();
    ng = static_cast<int>(mounts.size());
    for (int k = 0; k < dof; ++k) {
      if (!chain.isFrozen(k)) free_joint.push_back(k);
      scale.push_back(chain.jointScales()[k]);
      offset.push_back(chain.jointOffsets()[k]);
      const DhJoint& joint = chain.row(k);
      home.push_back(joint.home);
      const double sa = std::sin(joint.alpha), ca = std::cos(joint.alpha);
      sin_alpha.push_back(std::abs(sa) < 1e-15 ? 0.0 : sa);
      cos_alpha.push_back(std::abs(ca) < 1e-15 ? 0.0 : ca);
    }
    n = static_cast<int>(free_joint.size());
    P = dof + 4 * ng;
    least_squares = ng > n;
    for (int g = 0; g < ng; ++g) {
      const GyroMount& mount = mounts[static_cast<std::size_t>(g)];
      link.push_back(mount.link);
      Eigen::Vector3d u, d1, d2;
      tiltedAxis(mount.axis, p.gyro_tilt[g], p.gyro_tilt[ng + g], u, d1, d2);
      for (int i = 0; i < 3; ++i) axis.push_back(u[i]);
      for (int i = 0; i < 3; ++i) daxis.push_back(d1[i]);
      for (int i = 0; i < 3; ++i) daxis.push_back(d2[i]);
    }
    for (int g = 0; g < ng; ++g) inv_gain.push_back(1.0 / (1.0 + p.gyro_scale[g]));
    if (n == dof && ng == dof && (dof == 4 || dof == 6 || dof == 11 || dof == 12)) fixed = dof;
    block_end.assign(static_cast<std::size_t>(n), n);
    if (ng == n) {
      // The gyros by link (stable), a group per link, the free joints each group adds.
      for (int g = 0; g < ng; ++g) order.push_back(g);
      std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
        return link[static_cast<std::size_t>(x)] < link[static_cast<std::size_t>(y)];
      });
      std::vector<int> end(static_cast<std::size_t>(n), -1);
      bool square_blocks = true, small_blocks = true;
      int c = 0;  // free joints below the current group's link
      group_begin.assign(1, 0);
      for (std::size_t r = 0; r < order.size();) {
        const int group_link = link[static_cast<std::size_t>(order[r])];
        std::size_t r1 = r;
        while (r1 < order.size() && link[static_cast<std::size_t>(order[r1])] == group_link) ++r1;
        int c1 = c;
        while (c1 < n && free_joint[static_cast<std::size_t>(c1)] < group_link) ++c1;
        if (c1 - c != static_cast<int>(r1 - r)) square_blocks = false;
        if (r1 - r > 2) small_blocks = false;
        for (int k = c; k < c1; ++k) end[static_cast<std::size_t>(k)] = c1;
        group_begin.push_back(static_cast<int>(r1));
        c = c1;
        r = r1;
      }
      if (square_blocks && c == n) {
        block_end = end;
        blocked = fixed > 0 && small_blocks;
        for (int r = 0; r < n; ++r) {
          for (int k = 0; k < end[static_cast<std::size_t>(r)]; ++k) {
            const double sk = scale[static_cast<std::size_t>(free_joint[static_cast<std::size_t>(k)])];
            frob_bound += sk * sk;
          }
        }
        frob_bound *= 1.0 + 1e-6;
      }
    }
    const auto d = static_cast<std::size_t>(dof), gs = static_cast<std::size_t>(ng),
               nn = static_cast<std::size_t>(n);
    z.assign(3 * d, 0.0);
    a.assign(3 * gs, 0.0);
    cw.assign(3 * d, 0.0);
    wpre.assign(3 * (d + 1), 0.0);
    dm.assign(2 * gs, 0.0);
    rdaxis.assign(6 * gs, 0.0);
    m.assign(gs * nn, 0.0);
    minv.assign(nn * gs, 0.0);
    gp.assign(gs * nn, 0.0);
    jac.assign(nn * nn, 0.0);
    f_free.assign(nn, 0.0);
    if (least_squares) {
      work.assign(gs * nn, 0.0);  // M for the QR
      kinv.assign(nn * nn, 0.0);
      rinv.assign(nn * nn, 0.0);
      refl.assign(gs * nn, 0.0);
      h.assign(nn * nn, 0.0);
      resid.assign(gs, 0.0);
      bsum.assign(3 * d, 0.0);
    } else {
      work.assign(nn * 2 * nn, 0.0);  // [M | I] for Gauss-Jordan
    }
  }

  /// M⁻¹ by Gauss-Jordan elimination with partial pivoting (square M).
  void invertSquare() {
    const int w = 2 * n;
    double* A = work.data();
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) A[r * w + c] = m[static_cast<std::size_t>(r * n + c)];
      for (int c = 0; c < n; ++c) A[r * w + n + c] = r == c ? 1.0 : 0.0;
    }
    for (int c = 0; c < n; ++c) {
      int pivot = c;
      for (int r = c + 1; r < n; ++r) {
        if (std::abs(A[r * w + c]) > std::abs(A[pivot * w + c])) pivot = r;
      }
      if (pivot != c) {
        for (int k = 0; k < w; ++k) std::swap(A[c * w + k], A[pivot * w + k]);
      }
      const double inv = 1.0 / A[c * w + c];
      for (int k = c; k < w; ++k) A[c * w + k] *= inv;
      for (int r = 0; r < n; ++r) {
        if (r == c) continue;
        const double factor = A[r * w + c];
        for (int k = c; k < w; ++k) A[r * w + k] -= factor * A[c * w + k];
      }
    }
    for (int r = 0; r < n; ++r) {
      for (int g = 0; g < n; ++g) minv[static_cast<std::size_t>(r * ng + g)] = A[r * w + n + g];
    }
  }

  /// The pseudo-inverse R⁻¹Q₁ᵀ and (MᵀM)⁻¹ = R⁻¹R⁻ᵀ from a Householder QR of M (ng > n).
  void invertLeastSquares() {
    const int rows = ng;
    double* A = work.data();  // column-major rows × n
    for (int g = 0; g < rows; ++g) {
      for (int c = 0; c < n; ++c) A[c * rows + g] = m[static_cast<std::size_t>(g * n + c)];
    }
    double* V = refl.data();  // column-major rows × n
    std::fill(refl.begin(), refl.end(), 0.0);
    for (int c = 0; c < n; ++c) {
      double* col = A + c * rows;
      double norm2 = 0.0;
      for (int r = c; r < rows; ++r) norm2 += col[r] * col[r];
      const double norm = std::sqrt(norm2);
      const double alpha = col[c] >= 0.0 ? -norm : norm;
      double* v = V + c * rows;
      for (int r = c; r < rows; ++r) v[r] = col[r];
      v[c] -= alpha;
      double vv = 0.0;
      for (int r = c; r < rows; ++r) vv += v[r] * v[r];
      const double beta = vv > 0.0 ? 2.0 / vv : 0.0;
      for (int r = c; r < rows; ++r) v[r] *= std::sqrt(beta);  // H = I − v vᵀ
      for (int k = c; k < n; ++k) {
        double* x = A + k * rows;
        double s = 0.0;
        for (int r = c; r < rows; ++r) s += v[r] * x[r];
        for (int r = c; r < rows; ++r) x[r] -= s * v[r];
      }
    }
    // R⁻¹ (upper triangular), column by column.
    std::fill(rinv.begin(), rinv.end(), 0.0);
    for (int c = 0; c < n; ++c) {
      for (int r = c; r >= 0; --r) {
        double s = r == c ? 1.0 : 0.0;
        for (int k = r + 1; k <= c; ++k)
          s -= A[k * rows + r] * rinv[static_cast<std::size_t>(k * n + c)];
        rinv[static_cast<std::size_t>(r * n + c)] = s / A[r * rows + r];
      }
    }
    // Q₁ᵀ e_g for every gyro g: the reflectors applied in order, then the first n entries; the
    // pseudo-inverse column g = R⁻¹ · that.
    for (int g = 0; g < rows; ++g) {
      double* e = resid.data();
      for (int r = 0; r < rows; ++r) e[r] = r == g ? 1.0 : 0.0;
      for (int c = 0; c < n; ++c) {
        const double* v = V + c * rows;
        double s = 0.0;
        for (int r = c; r < rows; ++r) s += v[r] * e[r];
        for (int r = c; r < rows; ++r) e[r] -= s * v[r];
      }
      for (int r = 0; r < n; ++r) {
        double s = 0.0;
        for (int k = r; k < n; ++k) s += rinv[static_cast<std::size_t>(r * n + k)] * e[k];
        minv[static_cast<std::size_t>(r * ng + g)] = s;
      }
    }
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        double s = 0.0;
        for (int k = std::max(r, c); k < n; ++k)
          s +=
              rinv[static_cast<std::size_t>(r * n + k)] * rinv[static_cast<std::size_t>(c * n + k)];
        kinv[static_cast<std::size_t>(r * n + c)] = s;
      }
    }
  }

  /// Per gyro g (mount order): Σ_j ∂M(g, j)/∂m_i f_j = (R_L ∂u'/∂m_i) · w_L, i = 1, 2, with
  /// w_L = Σ_{j<L} s_j f_j z_j (`wp[L]`) and R_L the rotation of frame L (`rot[L]`, columns x, y, z).
  template <int D>
  void tiltTerms(double (&rot)[D + 1][9], double (&wp)[D + 1][3], double (&dms)[D][2]) {
    for (int g = 0; g < D; ++g) {
      const int L = link[static_cast<std::size_t>(g)];
      const double* R = rot[L];
      const double* v = wp[L];
      const double r0 = R[0] * v[0] + R[1] * v[1] + R[2] * v[2];  // R_Lᵀ w_L
      const double r1 = R[3] * v[0] + R[4] * v[1] + R[5] * v[2];
      const double r2 = R[6] * v[0] + R[7] * v[1] + R[8] * v[2];
      const double* d = daxis.data() + 6 * g;
      dms[g][0] = d[0] * r0 + d[1] * r1 + d[2] * r2;
      dms[g][1] = d[3] * r0 + d[4] * r1 + d[5] * r2;
    }
  }

  /// `evaluate` for D joints, all free, D gyros and M block lower triangular in link order with
  /// diagonal blocks of 1 or 2 (every shipped model): no inverse; f = M⁻¹ω and
  /// F = M⁻¹ (Σ_j ∂M/∂q · f · X − ∂ω_true/∂p) by block forward substitution, the right-hand sides'
  /// rows vectorised. M nonsingular makes every diagonal block nonsingular (det M = Π det D_b).
  template <int D>
  void evaluateBlocked(const double* x, const double* omega, const double* X, double* f,
                       double* F) {
    constexpr int kP = 5 * D;
    double zs[D][3], as[D][3], s[D], rot[D + 1][9], sn[D], cs[D], theta[D];
    // Every joint's sine and cosine at once (branch-free: they vectorise), glibc for huge angles.
    for (int k = 0; k < D; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      theta[k] = home[kk] + (offset[kk] + scale[kk] * x[k]);
    }
    for (int k = 0; k < D; ++k) detail::sinCosReduced(theta[k], sn[k], cs[k]);
    for (int k = 0; k < D; ++k) {
      if (!(std::abs(theta[k]) < detail::kSinCosLimit)) [[unlikely]]
        ::sincos(theta[k], &sn[k], &cs[k]);
    }
    {
      detail::Axes frame;
      auto store = [&](int k) {
        double* R = rot[k];
        R[0] = frame.x0, R[1] = frame.x1, R[2] = frame.x2, R[3] = frame.y0, R[4] = frame.y1,
        R[5] = frame.y2;
        R[6] = frame.z0, R[7] = frame.z1, R[8] = frame.z2;
      };
      store(0);
      for (int k = 0; k < D; ++k) {
        const auto kk = static_cast<std::size_t>(k);
        detail::rotateStep(cs[k], sn[k], cos_alpha[kk], sin_alpha[kk], frame);
        store(k + 1);
      }
    }
    for (int k = 0; k < D; ++k) {
      for (int i = 0; i < 3; ++i) zs[k][i] = rot[k][6 + i];
      s[k] = scale[static_cast<std::size_t>(k)];
    }
    const int* ord = order.data();
    const int* end = block_end.data();  // per row too: rows and joints share the groups
    const int* begin = group_begin.data();
    const int groups = static_cast<int>(group_begin.size()) - 1;
    for (int r = 0; r < D; ++r) {
      const double* R = rot[link[static_cast<std::size_t>(ord[r])]];
      const double* u = axis.data() + 3 * ord[r];
      for (int i = 0; i < 3; ++i) as[r][i] = R[i] * u[0] + R[3 + i] * u[1] + R[6 + i] * u[2];
    }
    // T: M with its rows in link order (row r nonzero in columns [0, end[r])).
    double T[D][D];
    for (int r = 0; r < D; ++r) {
      for (int c = 0; c < end[r]; ++c)
        T[r][c] = (as[r][0] * zs[c][0] + as[r][1] * zs[c][1] + as[r][2] * zs[c][2]) * s[c];
    }
    double inv[D][2][2];  // per group: D_b⁻¹
    for (int b = 0; b < groups; ++b) {
      const int r0 = begin[b];
      if (begin[b + 1] - r0 == 1) {
        inv[b][0][0] = 1.0 / T[r0][r0];
      } else {
        const double det_inv =
            1.0 / (T[r0][r0] * T[r0 + 1][r0 + 1] - T[r0][r0 + 1] * T[r0 + 1][r0]);
        inv[b][0][0] = T[r0 + 1][r0 + 1] * det_inv, inv[b][0][1] = -T[r0][r0 + 1] * det_inv;
        inv[b][1][0] = -T[r0 + 1][r0] * det_inv, inv[b][1][1] = T[r0][r0] * det_inv;
      }
    }
    if (check_condition) {
      // The mount solver's bound (mount/shortcut.hpp, `substitute`): for ‖v‖∞ ≤ 1 and x = T⁻¹v,
      // group by group ‖x_b‖∞ ≤ ‖D_b⁻¹‖∞ · max over its rows of (1 + Σ_c |T_rc| · bound_c), and
      // cond₂(M)² ≤ n · ‖T‖_F² · ‖T⁻¹‖∞².
      double bound_of[D], inv_norm = 0.0;
      for (int b = 0; b < groups; ++b) {
        const int r0 = begin[b], r1 = begin[b + 1];
        double reach = 0.0;
        for (int r = r0; r < r1; ++r) {
          double sum = 1.0;
          for (int c = 0; c < r0; ++c) sum += std::abs(T[r][c]) * bound_of[c];
          reach = std::max(reach, sum);
        }
        const double block_bound =
            r1 - r0 == 1 ? reach * std::abs(inv[b][0][0])
                         : reach * std::max(std::abs(inv[b][0][0]) + std::abs(inv[b][0][1]),
                                            std::abs(inv[b][1][0]) + std::abs(inv[b][1][1]));
        for (int r = r0; r < r1; ++r) bound_of[r] = block_bound;
        inv_norm = std::max(inv_norm, block_bound);
      }
      if (!(D * frob_bound * inv_norm * inv_norm <=
            mount::kShortcutMaxCondition * mount::kShortcutMaxCondition)) {
        ill = true;
      }
    }
    for (int b = 0; b < groups; ++b) {
      const int r0 = begin[b];
      double v[2] = {0.0, 0.0};
      for (int r = r0; r < begin[b + 1]; ++r) {
        double t = omega[ord[r]];
        for (int c = 0; c < r0; ++c) t -= T[r][c] * f[c];
        v[r - r0] = t;
      }
      if (begin[b + 1] - r0 == 1) {
        f[r0] = inv[b][0][0] * v[0];
      } else {
        f[r0] = inv[b][0][0] * v[0] + inv[b][0][1] * v[1];
        f[r0 + 1] = inv[b][1][0] * v[0] + inv[b][1][1] * v[1];
      }
    }
    if (!X) return;

    double cws[D][3], w[3] = {0.0, 0.0, 0.0}, wp[D + 1][3], dms[D][2];
    wp[0][0] = wp[0][1] = wp[0][2] = 0.0;
    for (int k = 0; k < D; ++k) {
      const double sf = s[k] * f[k];
      for (int i = 0; i < 3; ++i) w[i] += sf * zs[k][i];
      for (int i = 0; i < 3; ++i) wp[k + 1][i] = w[i];
      cws[k][0] = zs[k][1] * w[2] - zs[k][2] * w[1];
      cws[k][1] = zs[k][2] * w[0] - zs[k][0] * w[2];
      cws[k][2] = zs[k][0] * w[1] - zs[k][1] * w[0];
    }
    tiltTerms<D>(rot, wp, dms);
    // Row by row in link order: the right-hand side W_r = Σ_k gp(r, k) X_k − ∂ω_true,r/∂p, less
    // the earlier groups' solution, then the group's 1×1 or 2×2 solve. The P columns in 5 groups
    // of D (zero posture, gains, biases, first and second tilts), those of `chunks` only; every
    // entry summed in the same order as when all P are computed row by row.
    for (int b = 0; b < groups; ++b) {
      const int r0 = begin[b], r1 = begin[b + 1];
      double rhs[2][kP];
      for (int r = r0; r < r1; ++r) {
        double* out = rhs[r - r0];
        double coef[D];
        for (int k = 0; k < end[r]; ++k)
          coef[k] = s[k] * (as[r][0] * cws[k][0] + as[r][1] * cws[k][1] + as[r][2] * cws[k][2]);
        const int g = ord[r];
        const double ig = inv_gain[static_cast<std::size_t>(g)];
        const double own[5] = {0.0, ig * omega[g], ig, dms[g][0], dms[g][1]};
        for (int chunk = 0; chunk < 5; ++chunk) {
          if (!chunks[chunk]) continue;
          double acc[D];
          for (int i = 0; i < D; ++i) acc[i] = 0.0;
          for (int k = 0; k < end[r]; ++k) {
            const double ck = coef[k];
            const double* xr = X + k * kP + chunk * D;
            for (int i = 0; i < D; ++i) acc[i] += ck * xr[i];
          }
          acc[g] -= own[chunk];  // the zero posture's own term is 0 (x − 0 = x, bit for bit)
          for (int c = 0; c < r0; ++c) {
            const double tc = T[r][c];
            const double* yr = F + c * kP + chunk * D;
            for (int i = 0; i < D; ++i) acc[i] -= tc * yr[i];
          }
          for (int i = 0; i < D; ++i) out[chunk * D + i] = acc[i];
        }
      }
      for (int chunk = 0; chunk < 5; ++chunk) {
        if (!chunks[chunk]) continue;
        const int o = chunk * D;
        if (r1 - r0 == 1) {
          double* y = F + r0 * kP + o;
          const double a00 = inv[b][0][0];
          for (int i = 0; i < D; ++i) y[i] = a00 * rhs[0][o + i];
        } else {
          double* y0 = F + r0 * kP + o;
          double* y1 = y0 + kP;
          const double a00 = inv[b][0][0], a01 = inv[b][0][1], a10 = inv[b][1][0], a11 = inv[b][1][1];
          for (int i = 0; i < D; ++i) {
            y0[i] = a00 * rhs[0][o + i] + a01 * rhs[1][o + i];
            y1[i] = a10 * rhs[0][o + i] + a11 * rhs[1][o + i];
          }
        }
      }
    }
  }

  /// `evaluate` for D joints, all free, and D gyros: the same operations on stack arrays with
  /// loops of fixed length (they unroll, and the rows of F vectorise).
  template <int D>
  void evaluateFixed(const double* x, const double* omega, const double* X, double* f, double* F) {
    constexpr int kP = 5 * D;
    // The axes of frames 0..D (forwardKinematics' rotation step, without the origins).
    double zs[D][3], as[D][3], minv_s[D][D], s[D], rot[D + 1][9];
    {
      detail::Axes frame;
      auto store = [&](int k) {
        double* R = rot[k];
        R[0] = frame.x0, R[1] = frame.x1, R[2] = frame.x2, R[3] = frame.y0, R[4] = frame.y1,
        R[5] = frame.y2;
        R[6] = frame.z0, R[7] = frame.z1, R[8] = frame.z2;
      };
      store(0);
      for (int k = 0; k < D; ++k) {
        const auto kk = static_cast<std::size_t>(k);
        double sn, cs;
        detail::sinCos(home[kk] + (offset[kk] + scale[kk] * x[k]), sn, cs);
        detail::rotateStep(cs, sn, cos_alpha[kk], sin_alpha[kk], frame);
        store(k + 1);
      }
    }
    for (int k = 0; k < D; ++k) {
      for (int i = 0; i < 3; ++i) zs[k][i] = rot[k][6 + i];
      s[k] = scale[static_cast<std::size_t>(k)];
    }
    const int* L = link.data();
    for (int g = 0; g < D; ++g) {
      const double* R = rot[L[g]];
      const double* u = axis.data() + 3 * g;
      for (int i = 0; i < 3; ++i) as[g][i] = R[i] * u[0] + R[3 + i] * u[1] + R[6 + i] * u[2];
    }
    // M⁻¹ by Gauss-Jordan elimination in place with partial pivoting: the rows swapped give
    // (ΠM)⁻¹ = M⁻¹Πᵀ, whose columns are swapped back in reverse order.
    double* const minv_flat = &minv_s[0][0];
    for (int g = 0; g < D; ++g) {
      for (int j = 0; j < D; ++j) {
        minv_s[g][j] =
            j < L[g] ? (as[g][0] * zs[j][0] + as[g][1] * zs[j][1] + as[g][2] * zs[j][2]) * s[j]
                     : 0.0;
      }
    }
    int swapped[D];
    for (int c = 0; c < D; ++c) {
      int pivot = c;
      for (int r = c + 1; r < D; ++r) {
        if (std::abs(minv_s[r][c]) > std::abs(minv_s[pivot][c])) pivot = r;
      }
      swapped[c] = pivot;
      if (pivot != c) {
        for (int k = 0; k < D; ++k) std::swap(minv_s[c][k], minv_s[pivot][k]);
      }
      const double inv = 1.0 / minv_s[c][c];
      minv_s[c][c] = 1.0;
      for (int k = 0; k < D; ++k) minv_s[c][k] *= inv;
      for (int r = 0; r < D; ++r) {
        if (r == c) continue;
        const double factor = minv_s[r][c];
        minv_s[r][c] = 0.0;
        for (int k = 0; k < D; ++k) minv_s[r][k] -= factor * minv_s[c][k];
      }
    }
    for (int c = D - 1; c >= 0; --c) {
      if (swapped[c] == c) continue;
      for (int r = 0; r < D; ++r) std::swap(minv_flat[r * D + c], minv_flat[r * D + swapped[c]]);
    }
    for (int c = 0; c < D; ++c) {
      double v = 0.0;
      for (int g = 0; g < D; ++g) v += minv_s[c][g] * omega[g];
      f[c] = v;
    }
    if (!X) return;

    double cws[D][3], w[3] = {0.0, 0.0, 0.0}, gps[D][D], jacs[D][D], wp[D + 1][3], dms[D][2];
    wp[0][0] = wp[0][1] = wp[0][2] = 0.0;
    for (int k = 0; k < D; ++k) {
      const double sf = s[k] * f[k];
      for (int i = 0; i < 3; ++i) w[i] += sf * zs[k][i];
      for (int i = 0; i < 3; ++i) wp[k + 1][i] = w[i];
      cws[k][0] = zs[k][1] * w[2] - zs[k][2] * w[1];
      cws[k][1] = zs[k][2] * w[0] - zs[k][0] * w[2];
      cws[k][2] = zs[k][0] * w[1] - zs[k][1] * w[0];
    }
    tiltTerms<D>(rot, wp, dms);
    for (int g = 0; g < D; ++g) {
      for (int k = 0; k < D; ++k) {
        gps[g][k] =
            k < L[g] ? s[k] * (as[g][0] * cws[k][0] + as[g][1] * cws[k][1] + as[g][2] * cws[k][2])
                     : 0.0;
      }
    }
    const int* end = block_end.data();
    for (int c = 0; c < D; ++c) {
      for (int k = 0; k < end[c]; ++k) {
        double v = 0.0;
        for (int g = 0; g < D; ++g) v += minv_s[c][g] * gps[g][k];
        jacs[c][k] = v;
      }
    }
    for (int c = 0; c < D; ++c) {
      double row[kP];
      for (int i = 0; i < kP; ++i) row[i] = 0.0;
      for (int k = 0; k < end[c]; ++k) {
        const double coef = jacs[c][k];
        const double* xr = X + k * kP;
        for (int i = 0; i < kP; ++i) row[i] += coef * xr[i];
      }
      for (int g = 0; g < D; ++g) {
        const double mi = minv_s[c][g] * inv_gain[static_cast<std::size_t>(g)];
        row[D + g] -= mi * omega[g];
        row[2 * D + g] -= mi;
        row[3 * D + g] -= minv_s[c][g] * dms[g][0];
        row[4 * D + g] -= minv_s[c][g] * dms[g][1];
      }
      double* out = F + c * kP;
      for (int i = 0; i < kP; ++i) out[i] = row[i];
    }
  }

  /// The rates f = M(x)⁺ ω (dof; frozen joints 0) and, when X (dof × P, dq/dp of x) is given,
  /// F = ∂f/∂q · X + ∂f/∂p (dof × P). `omega` are the true rates (ng).
  void evaluate(const double* x, const double* omega, const double* X, double* f, double* F) {
    if (blocked) {
      switch (fixed) {
        case 4:
          return evaluateBlocked<4>(x, omega, X, f, F);
        case 6:
          return evaluateBlocked<6>(x, omega, X, f, F);
        case 11:
          return evaluateBlocked<11>(x, omega, X, f, F);
        case 12:
          return evaluateBlocked<12>(x, omega, X, f, F);
        default:
          break;
      }
    }
    switch (fixed) {
      case 4:
        return evaluateFixed<4>(x, omega, X, f, F);
      case 6:
        return evaluateFixed<6>(x, omega, X, f, F);
      case 11:
        return evaluateFixed<11>(x, omega, X, f, F);
      case 12:
        return evaluateFixed<12>(x, omega, X, f, F);
      default:
        break;
    }
    forwardKinematics(chain, data, Eigen::Map<const Eigen::VectorXd>(x, dof));
    for (int k = 0; k < dof; ++k) {
      const auto& T = data.base_T[static_cast<std::size_t>(k)];
      for (int i = 0; i < 3; ++i) z[static_cast<std::size_t>(3 * k + i)] = T(i, 2);
    }
    for (int g = 0; g < ng; ++g) {
      const auto& T = data.base_T[static_cast<std::size_t>(link[static_cast<std::size_t>(g)])];
      const double* u = axis.data() + 3 * g;
      for (int i = 0; i < 3; ++i)
        a[static_cast<std::size_t>(3 * g + i)] = T(i, 0) * u[0] + T(i, 1) * u[1] + T(i, 2) * u[2];
    }
    // M(g, j) = s_j (R_L u)·z_j for j < L (mountMatrix's entries).
    for (int g = 0; g < ng; ++g) {
      const double* ag = a.data() + 3 * g;
      const int L = link[static_cast<std::size_t>(g)];
      for (int c = 0; c < n; ++c) {
        const int j = free_joint[static_cast<std::size_t>(c)];
        const double* zj = z.data() + 3 * j;
        m[static_cast<std::size_t>(g * n + c)] =
            j < L ? (ag[0] * zj[0] + ag[1] * zj[1] + ag[2] * zj[2]) *
                        scale[static_cast<std::size_t>(j)]
                  : 0.0;
      }
    }
    if (least_squares) {
      invertLeastSquares();
    } else {
      invertSquare();
    }
    for (int k = 0; k < dof; ++k) f[k] = 0.0;
    for (int c = 0; c < n; ++c) {
      double s = 0.0;
      for (int g = 0; g < ng; ++g) s += minv[static_cast<std::size_t>(c * ng + g)] * omega[g];
      f_free[static_cast<std::size_t>(c)] = s;
      f[free_joint[static_cast<std::size_t>(c)]] = s;
    }
    if (!X) return;

    // ∂M(g, j)/∂q_k = −s_j s_k (R_L u)·(z_k × z_j) for j ≤ k < L (0 otherwise): the gyro's axis
    // turns with every joint below its link, joint j's axis with the joints below j, and for k < j
    // the two cancel. So Σ_j ∂M(g, j)/∂q_k f_j = −s_k (R_L u)·(z_k × w_k), w_k = Σ_{j≤k} s_j f_j
    // z_j.
    double w[3] = {0.0, 0.0, 0.0};
    for (int k = 0; k < dof; ++k) {
      const double* zk = z.data() + 3 * k;
      const double sf = scale[static_cast<std::size_t>(k)] * f[k];
      w[0] += sf * zk[0], w[1] += sf * zk[1], w[2] += sf * zk[2];
      for (int i = 0; i < 3; ++i) wpre[static_cast<std::size_t>(3 * (k + 1) + i)] = w[i];
      double* out = cw.data() + 3 * k;
      out[0] = zk[1] * w[2] - zk[2] * w[1];
      out[1] = zk[2] * w[0] - zk[0] * w[2];
      out[2] = zk[0] * w[1] - zk[1] * w[0];
    }
    for (int g = 0; g < ng; ++g) {
      const double* ag = a.data() + 3 * g;
      const int L = link[static_cast<std::size_t>(g)];
      for (int c = 0; c < n; ++c) {
        const int k = free_joint[static_cast<std::size_t>(c)];
        const double* ck = cw.data() + 3 * k;
        gp[static_cast<std::size_t>(g * n + c)] =
            k < L ? scale[static_cast<std::size_t>(k)] *
                        (ag[0] * ck[0] + ag[1] * ck[1] + ag[2] * ck[2])
                  : 0.0;
      }
    }
    // ∂f/∂q = −M⁺ (∂M/∂q) f  (+ (MᵀM)⁻¹ (∂M/∂q)ᵀ r for least squares, r = ω − M f).
    for (int c = 0; c < n; ++c) {
      for (int c2 = 0; c2 < n; ++c2) {
        double s = 0.0;
        for (int g = 0; g < ng; ++g)
          s +=
              minv[static_cast<std::size_t>(c * ng + g)] * gp[static_cast<std::size_t>(g * n + c2)];
        jac[static_cast<std::size_t>(c * n + c2)] = s;
      }
    }
    if (least_squares) residualTerm(omega);
    // Misalignment: Σ_j ∂M(g, j)/∂m_i f_j = (R_L ∂u'/∂m_i)·w_L, w_L = Σ_{j<L} s_j f_j z_j.
    for (int g = 0; g < ng; ++g) {
      const int L = link[static_cast<std::size_t>(g)];
      const auto& T = data.base_T[static_cast<std::size_t>(L)];
      const double* v = wpre.data() + 3 * L;
      const double* d = daxis.data() + 6 * g;
      double* ad = rdaxis.data() + 6 * g;
      for (int i = 0; i < 3; ++i) {
        ad[i] = T(i, 0) * d[0] + T(i, 1) * d[1] + T(i, 2) * d[2];
        ad[3 + i] = T(i, 0) * d[3] + T(i, 1) * d[4] + T(i, 2) * d[5];
      }
      dm[static_cast<std::size_t>(2 * g)] = ad[0] * v[0] + ad[1] * v[1] + ad[2] * v[2];
      dm[static_cast<std::size_t>(2 * g + 1)] = ad[3] * v[0] + ad[4] * v[1] + ad[5] * v[2];
    }

    // F = ∂f/∂q · X + ∂f/∂p: gains ∂ω_true/∂e_g = −ω_true_g/(1 + e_g), biases −1/(1 + e_g),
    // misalignments −M⁺ (∂M/∂m) f (+ (MᵀM)⁻¹ (∂M/∂m)ᵀ r for least squares).
    for (int k = 0; k < dof * P; ++k) F[k] = 0.0;
    for (int c = 0; c < n; ++c) {
      double* row = F + static_cast<std::ptrdiff_t>(free_joint[static_cast<std::size_t>(c)]) * P;
      for (int c2 = 0; c2 < block_end[static_cast<std::size_t>(c)]; ++c2) {
        const double coef = jac[static_cast<std::size_t>(c * n + c2)];
        const double* xr =
            X + static_cast<std::ptrdiff_t>(free_joint[static_cast<std::size_t>(c2)]) * P;
        for (int i = 0; i < P; ++i) row[i] += coef * xr[i];
      }
      for (int g = 0; g < ng; ++g) {
        const double mi =
            minv[static_cast<std::size_t>(c * ng + g)] * inv_gain[static_cast<std::size_t>(g)];
        row[dof + g] -= mi * omega[g];
        row[dof + ng + g] -= mi;
        const double mg = minv[static_cast<std::size_t>(c * ng + g)];
        row[dof + 2 * ng + g] -= mg * dm[static_cast<std::size_t>(2 * g)];
        row[dof + 3 * ng + g] -= mg * dm[static_cast<std::size_t>(2 * g + 1)];
      }
      if (least_squares) {
        // (MᵀM)⁻¹ (∂M/∂m)ᵀ r: row g of ∂M/∂m_i is s_j (R_L ∂u'/∂m_i)·z_j for j < L.
        for (int g = 0; g < ng; ++g) {
          const int L = link[static_cast<std::size_t>(g)];
          const double rg = resid[static_cast<std::size_t>(g)];
          const double* ad = rdaxis.data() + 6 * g;
          double t1 = 0.0, t2 = 0.0;
          for (int c2 = 0; c2 < n; ++c2) {
            const int j = free_joint[static_cast<std::size_t>(c2)];
            if (j >= L) continue;
            const double* zj = z.data() + 3 * j;
            const double kc = kinv[static_cast<std::size_t>(c * n + c2)] * rg *
                              scale[static_cast<std::size_t>(j)];
            t1 += kc * (ad[0] * zj[0] + ad[1] * zj[1] + ad[2] * zj[2]);
            t2 += kc * (ad[3] * zj[0] + ad[4] * zj[1] + ad[5] * zj[2]);
          }
          row[dof + 2 * ng + g] += t1;
          row[dof + 3 * ng + g] += t2;
        }
      }
    }
  }

  /// Adds (MᵀM)⁻¹ H to jac, H(j, k) = Σ_g r_g ∂M(g, j)/∂q_k = −s_j s_k (z_k × z_j)·b_k with
  /// b_k = Σ_{g: k < L_g} r_g (R_L u) (j ≤ k).
  void residualTerm(const double* omega) {
    for (int g = 0; g < ng; ++g) {
      double s = omega[g];
      for (int c = 0; c < n; ++c)
        s -= m[static_cast<std::size_t>(g * n + c)] * f_free[static_cast<std::size_t>(c)];
      resid[static_cast<std::size_t>(g)] = s;
    }
    std::fill(bsum.begin(), bsum.end(), 0.0);
    for (int g = 0; g < ng; ++g) {
      const double* ag = a.data() + 3 * g;
      for (int k = 0; k < link[static_cast<std::size_t>(g)]; ++k) {
        for (int i = 0; i < 3; ++i)
          bsum[static_cast<std::size_t>(3 * k + i)] += resid[static_cast<std::size_t>(g)] * ag[i];
      }
    }
    for (int c = 0; c < n; ++c) {
      const int j = free_joint[static_cast<std::size_t>(c)];
      const double* zj = z.data() + 3 * j;
      for (int c2 = 0; c2 < n; ++c2) {
        const int k = free_joint[static_cast<std::size_t>(c2)];
        double value = 0.0;
        if (j < k) {
          const double* zk = z.data() + 3 * k;
          const double* bk = bsum.data() + 3 * k;
          const double x0 = zk[1] * zj[2] - zk[2] * zj[1];
          const double x1 = zk[2] * zj[0] - zk[0] * zj[2];
          const double x2 = zk[0] * zj[1] - zk[1] * zj[0];
          value = -scale[static_cast<std::size_t>(j)] * scale[static_cast<std::size_t>(k)] *
                  (x0 * bk[0] + x1 * bk[1] + x2 * bk[2]);
        }
        h[static_cast<std::size_t>(c * n + c2)] = value;
      }
    }
    for (int c = 0; c < n; ++c) {
      for (int c2 = 0; c2 < n; ++c2) {
        double s = 0.0;
        for (int k = 0; k < n; ++k)
          s += kinv[static_cast<std::size_t>(c * n + k)] * h[static_cast<std::size_t>(k * n + c2)];
        jac[static_cast<std::size_t>(c * n + c2)] += s;
      }
    }
  }
};

}  // namespace

// ---- PostureIntegrator --------------------------------------------------------------------------

struct PostureIntegrator::Impl {
  const Chain& chain;
  std::vector<GyroMount> mounts;
  std::string where;
};

PostureIntegrator::PostureIntegrator(const Chain& chain, std::vector<GyroMount> mounts,
                                     std::string where) {
  MountSolver check(chain, mounts, where);  // throws on mounts that do not fit
  impl_ = std::make_unique<Impl>(Impl{chain, std::move(mounts), std::move(where)});
}

PostureIntegrator::~PostureIntegrator() = default;
PostureIntegrator::PostureIntegrator(PostureIntegrator&&) noexcept = default;

int PostureIntegrator::parameterCount() const {
  return impl_->chain.dof() + 4 * static_cast<int>(impl_->mounts.size());
}

std::vector<std::string> PostureIntegrator::parameterNames() const {
  std::vector<std::string> names;
  const ModelDescription& model = impl_->chain.model();
  for (int k = 0; k < impl_->chain.dof(); ++k)
    names.push_back("zero_" + model.joints[static_cast<std::size_t>(k)].name);
  for (const GyroMount& m : impl_->mounts) names.push_back("gyro_scale_" + m.name);
  for (const GyroMount& m : impl_->mounts) names.push_back("gyro_bias_" + m.name);
  for (const GyroMount& m : impl_->mounts) names.push_back("gyro_tilt1_" + m.name);
  for (const GyroMount& m : impl_->mounts) names.push_back("gyro_tilt2_" + m.name);
  return names;
}

IntegrationResult PostureIntegrator::integrate(const GyroStream& stream, const SensorParameters& p,
                                               const IntegrationRequest& request) const {
  return integrate(stream, p, request, IntegrationScope{});
}

IntegrationResult PostureIntegrator::integrate(const GyroStream& stream, const SensorParameters& p,
                                               const IntegrationRequest& request,
                                               IntegrationScope scope) const {
  const Chain& chain = impl_->chain;
  const std::vector<GyroMount>& mounts = impl_->mounts;
  const char* where = impl_->where.c_str();
  const int dof = chain.dof();
  const int ng = static_cast<int>(mounts.size());
  const Eigen::Index n = stream.t_s.size();
  const long rows = static_cast<long>(n);

  if (stream.omega.rows() != n || stream.omega.cols() != ng) {
    throw InputError(
        format("%s: gyro stream: omega has the wrong size; expected %ld x %d (rows of t_s x "
               "gyros), got %ld x %ld",
               where, rows, ng, static_cast<long>(stream.omega.rows()),
               static_cast<long>(stream.omega.cols())));
  }
  if (p.zero_posture_rad.size() != dof || p.gyro_scale.size() != ng || p.gyro_bias.size() != ng ||
      p.gyro_tilt.size() != 2 * ng) {
    throw InputError(
        format("%s: sensor parameters: wrong sizes; expected zero posture %d, gyro scale %d, "
               "gyro bias %d and gyro tilt %d, got %ld, %ld, %ld and %ld",
               where, dof, ng, ng, 2 * ng, static_cast<long>(p.zero_posture_rad.size()),
               static_cast<long>(p.gyro_scale.size()), static_cast<long>(p.gyro_bias.size()),
               static_cast<long>(p.gyro_tilt.size())));
  }
  if (stream.zero_index < 0 || stream.zero_index >= rows) {
    throw InputError(
        format("%s: gyro stream: zero row outside the stream; expected a row in [0, %ld), got %ld",
               where, rows, stream.zero_index));
  }
  for (int g = 0; g < ng; ++g) {
    if (!(1.0 + p.gyro_scale[g] > 0.0)) {
      throw InputError(
          format("%s: gyro %d (\"%s\"): gain error out of range; expected 1 + e > 0, got e = %.17g",
                 where, g + 1, mounts[static_cast<std::size_t>(g)].name.c_str(), p.gyro_scale[g]));
    }
  }
  for (std::size_t w = 0; w < request.windows.size(); ++w) {
    const auto [first, last] = request.windows[w];
    if (!(first >= 0 && first < last && last <= rows)) {
      throw InputError(
          format("%s: window %zu outside the stream; expected rows [first, last) with 0 <= first < "
                 "last <= %ld, got [%ld, %ld)",
                 where, w + 1, rows, first, last));
    }
  }
  for (std::size_t r = 0; r < request.rows.size(); ++r) {
    if (request.rows[r] < 0 || request.rows[r] >= rows) {
      throw InputError(format("%s: row %zu outside the stream; expected a row in [0, %ld), got %ld",
                              where, r + 1, rows, request.rows[r]));
    }
  }

  const int parameters = dof + 4 * ng;
  for (std::size_t c = 0; c < request.columns.size(); ++c) {
    if (request.columns[c] < 0 || request.columns[c] >= parameters) {
      throw InputError(format("%s: column %zu of dq/dp outside the sensor parameters; expected a column in [0, %d), got %d",
                              where, c + 1, parameters, request.columns[c]));
    }
  }

  // The true rates, and the angles by the mount solver: forwards from the zero row, and backwards
  // as a forward integration in reversed, negated time with negated rates (IEEE arithmetic is
  // symmetric under negation, so those are the bits of the same scheme with negative steps).
  Eigen::MatrixXd omega_true(n, ng);
  for (int g = 0; g < ng; ++g) {
    const double e1 = 1.0 + p.gyro_scale[g], b = p.gyro_bias[g];
    for (Eigen::Index i = 0; i < n; ++i) omega_true(i, g) = (stream.omega(i, g) - b) / e1;
  }
  const Eigen::Index z = stream.zero_index;
  // The rows the request names, with the zero row: first_named..last_named. The sensitivity pass
  // goes that far each way (a row's sensitivity depends only on the steps before it).
  Eigen::Index first_named = z, last_named = z;
  for (const auto& [first, last] : request.windows) {
    first_named = std::min<Eigen::Index>(first_named, first);
    last_named = std::max<Eigen::Index>(last_named, last - 1);
  }
  for (const long row : request.rows) {
    first_named = std::min<Eigen::Index>(first_named, row);
    last_named = std::max<Eigen::Index>(last_named, row);
  }
  // The rows integrated: lo..hi (all, or the named ones).
  const Eigen::Index lo = scope.every_row ? 0 : first_named, hi = scope.every_row ? n - 1 : last_named;
  const Eigen::Index ahead = hi - z + 1, behind = z - lo + 1;  // rows z..hi, and z..lo backwards
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  IntegrationResult result;
  result.q.setConstant(n, dof, kNaN);
  if (scope.condition) result.rcond.setConstant(n, kNaN);
  // The steps where the gyros hardly turn take one solve instead of three (quietSteps). Judged
  // on the stream's rates, not the corrected ones, so the same steps at every sensor parameter:
  // dq/dp below stays the derivative of one scheme.
  const Eigen::VectorXd t_back = -stream.t_s.segment(lo, behind).reverse();
  const std::vector<unsigned char> quiet_forward =
      quietSteps(stream.t_s.segment(z, ahead), stream.omega.middleRows(z, ahead), kQuietStepRad);
  const std::vector<unsigned char> quiet_backward =
      quietSteps(t_back, stream.omega.middleRows(lo, behind).colwise().reverse(), kQuietStepRad);
  // The angles by the mount solver (its shortcut, else the QR with its rank check).
  auto anglesBySolver = [&] {
    // The mounts with their misaligned axes (the nominal ones, bit for bit, at zero tilt).
    MountSolver solver(chain, tiltedMounts(mounts, p.gyro_tilt), impl_->where);
    Eigen::VectorXd rc;
    Eigen::VectorXd* const rc_wanted = scope.condition ? &rc : nullptr;
    result.q.middleRows(z, ahead) = solver.integrate(stream.t_s.segment(z, ahead), omega_true.middleRows(z, ahead),
                                                     p.zero_posture_rad, rc_wanted, quiet_forward);
    if (scope.condition) result.rcond.segment(z, ahead) = rc;
    if (z > lo) {
      const Eigen::MatrixXd omega_back = -omega_true.middleRows(lo, behind).colwise().reverse();
      const Eigen::MatrixXd q_back = solver.integrate(t_back, omega_back, p.zero_posture_rad, rc_wanted, quiet_backward);
      result.q.middleRows(lo, z - lo) = q_back.bottomRows(z - lo).colwise().reverse();
      if (scope.condition) result.rcond.segment(lo, z - lo) = rc.tail(z - lo).reverse();
    }
  };
  auto windowFigures = [&] {
    for (const auto& [first, last] : request.windows) {
      const Eigen::MatrixXd block = result.q.middleRows(first, last - first);
      const Eigen::VectorXd mean = block.colwise().mean().transpose();
      result.window_q.push_back(mean);
      result.window_spread.push_back(
          ((block.rowwise() - mean.transpose()).array().square().colwise().sum() /
           static_cast<double>(last - first))
              .sqrt()
              .transpose());
    }
  };
  if (!request.sensitivities) {
    anglesBySolver();
    windowFigures();
    return result;
  }

  // dq/dp of the discrete scheme, step by step along the rows the angles went through: per step
  //   p1 = q + dt f0,  p2 = q + h (f0 + f1),  q' = q + h (f0 + f2),  h = dt/2,
  // (a quiet step: q' = p2 and f0' = f1) with f1 = f(p1), f2 = f(p2), f0' = f(q'), and the same for their
  // derivatives:  d(f(x))/dp = ∂f/∂q · dx/dp + ∂f/∂p.
  Sensitivity sens(chain, mounts, p);
  const int P = sens.P;
  std::vector<char> wanted(static_cast<std::size_t>(P), request.columns.empty() ? 1 : 0);
  for (const int c : request.columns) wanted[static_cast<std::size_t>(c)] = 1;
  if (!request.columns.empty() && P == 5 * dof) {  // the groups of D columns of evaluateBlocked
    for (int chunk = 0; chunk < 5; ++chunk) {
      sens.chunks[chunk] = false;
      for (int i = 0; i < dof; ++i) sens.chunks[chunk] = sens.chunks[chunk] || wanted[static_cast<std::size_t>(chunk * dof + i)];
    }
  }
  const auto dp = static_cast<std::size_t>(dof) * static_cast<std::size_t>(P);
  std::vector<double> S(dp), F0(dp), P1(dp), F1(dp), P2(dp), F2(dp), S_zero(dp, 0.0), F_zero(dp);
  std::vector<double> f0(static_cast<std::size_t>(dof)), f1(f0), f2(f0), p1(f0), p2(f0), q_prev(f0),
      q_row(f0), f_zero(f0);
  std::vector<double> om(static_cast<std::size_t>(ng));
  for (int k = 0; k < dof; ++k)
    S_zero[static_cast<std::size_t>(k * P + k)] = 1.0;  // dq/dq0 = I at the zero row

  // Where the rows' sensitivities go: the windows' sums and the requested rows.
  std::vector<std::vector<double>> window_sum(request.windows.size(), std::vector<double>(dp, 0.0));
  std::vector<unsigned char> in_window(static_cast<std::size_t>(n), 0);
  for (const auto& [first, last] : request.windows)
    std::fill(in_window.begin() + first, in_window.begin() + last, 1);
  std::vector<long> row_request(static_cast<std::size_t>(n), -1),
      next_request(request.rows.size(), -1);
  for (std::size_t r = request.rows.size(); r-- > 0;) {  // a list per row, in request order
    const auto row = static_cast<std::size_t>(request.rows[r]);
    next_request[r] = row_request[row];
    row_request[row] = static_cast<long>(r);
  }
  result.row_dq_dp.assign(request.rows.size(), Eigen::MatrixXd());
  auto record = [&](Eigen::Index i) {
    const auto row = static_cast<std::size_t>(i);
    if (in_window[row]) {
      for (std::size_t w = 0; w < request.windows.size(); ++w) {
        if (i < request.windows[w].first || i >= request.windows[w].second) continue;
        double* sum = window_sum[w].data();
        for (std::size_t k = 0; k < dp; ++k) sum[k] += S[k];
      }
    }
    for (long r = row_request[row]; r >= 0; r = next_request[static_cast<std::size_t>(r)]) {
      result.row_dq_dp[static_cast<std::size_t>(r)] =
          Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
              S.data(), dof, P);
    }
  };
  auto loadRow = [&](Eigen::Index i, std::vector<double>& q, bool rates) {
    for (int k = 0; k < dof; ++k) q[static_cast<std::size_t>(k)] = result.q(i, k);
    if (rates) {
      for (int g = 0; g < ng; ++g) om[static_cast<std::size_t>(g)] = omega_true(i, g);
    }
  };

  // q' = q + h (fa + fb) of row i, as the mount solver's step makes it, into the result and q_row.
  auto storeAngles = [&](Eigen::Index i, const std::vector<double>& q, const std::vector<double>& fa,
                         const std::vector<double>& fb, double h) {
    for (int k = 0; k < dof; ++k) {
      const auto kk = static_cast<std::size_t>(k);
      q_row[kk] = q[kk] + h * (fa[kk] + fb[kk]);
      result.q(i, k) = q_row[kk];
    }
  };
  // The pass. `own_angles`: the angles are this pass's, q' of each step from its own rates (the
  // mount solver's scheme, its rates from evaluateBlocked instead of the solver's: the same to
  // rounding), and false as soon as a posture fails the solver's condition bound.
  auto propagate = [&](bool own_angles) {
    for (auto& sum : window_sum) std::fill(sum.begin(), sum.end(), 0.0);
    if (own_angles) result.q.row(z) = p.zero_posture_rad.transpose();
    loadRow(z, q_row, true);
    sens.evaluate(q_row.data(), om.data(), S_zero.data(), f_zero.data(), F_zero.data());
    if (sens.ill) return false;
    S = S_zero;
    record(z);
    for (const int direction : {+1, -1}) {
      S = S_zero;
      F0 = F_zero;
      f0 = f_zero;
      const Eigen::Index end = direction > 0 ? last_named + 1 : first_named - 1;
      for (Eigen::Index i = z + direction; i != end; i += direction) {
        const Eigen::Index prev = i - direction;
        const double dt = stream.t_s[i] - stream.t_s[prev];
        const double h = 0.5 * dt;
        loadRow(prev, q_prev, false);
        loadRow(i, q_row, true);
        for (int k = 0; k < dof; ++k) {
          const auto kk = static_cast<std::size_t>(k);
          p1[kk] = q_prev[kk] + dt * f0[kk];
        }
        for (std::size_t k = 0; k < dp; ++k) P1[k] = S[k] + dt * F0[k];
        sens.evaluate(p1.data(), om.data(), P1.data(), f1.data(), F1.data());
        const bool quiet = direction > 0 ? quiet_forward[static_cast<std::size_t>(i - z)]
                                         : quiet_backward[static_cast<std::size_t>(z - i)];
        if (quiet) {  // f1 and its derivative start the next step
          if (own_angles) storeAngles(i, q_prev, f0, f1, h);
          for (std::size_t k = 0; k < dp; ++k) S[k] += h * (F0[k] + F1[k]);
          f0.swap(f1);
          F0.swap(F1);
        } else {
          for (int k = 0; k < dof; ++k) {
            const auto kk = static_cast<std::size_t>(k);
            p2[kk] = q_prev[kk] + h * (f0[kk] + f1[kk]);
          }
          for (std::size_t k = 0; k < dp; ++k) P2[k] = S[k] + h * (F0[k] + F1[k]);
          sens.evaluate(p2.data(), om.data(), P2.data(), f2.data(), F2.data());
          if (own_angles) storeAngles(i, q_prev, f0, f2, h);
          for (std::size_t k = 0; k < dp; ++k) S[k] += h * (F0[k] + F2[k]);
        }
        if (sens.ill) return false;
        record(i);
        if (!quiet && i + direction != end) sens.evaluate(q_row.data(), om.data(), S.data(), f0.data(), F0.data());
      }
    }
    return !sens.ill;
  };
  // A pass that needs neither the angles of every row nor their condition estimates integrates the
  // angles itself (the fixed-size blocked kernel evaluates the rates at the solver's postures
  // anyway): no mount-solver pass before it. Where a posture fails the solver's bound, the
  // solver makes the angles (its QR there, or its rank error) and the pass is made again on them.
  const bool own_angles = sens.blocked && !scope.every_row && !scope.condition;
  sens.check_condition = own_angles;
  if (!own_angles || !propagate(true)) {
    sens.check_condition = false;
    sens.ill = false;
    anglesBySolver();
    propagate(false);
  }
  windowFigures();
  for (std::size_t w = 0; w < request.windows.size(); ++w) {
    const double count = static_cast<double>(request.windows[w].second - request.windows[w].first);
    result.window_dq_dp.push_back(
        Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
            window_sum[w].data(), dof, P) /
        count);
  }
  if (!request.columns.empty()) {  // the columns not asked for
    for (int c = 0; c < P; ++c) {
      if (wanted[static_cast<std::size_t>(c)]) continue;
      for (auto& m : result.window_dq_dp) m.col(c).setConstant(std::numeric_limits<double>::quiet_NaN());
      for (auto& m : result.row_dq_dp) m.col(c).setConstant(std::numeric_limits<double>::quiet_NaN());
    }
  }
  return result;
}

}  // namespace kincal
