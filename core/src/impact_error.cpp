#include "kincal/impact_error.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "kincal/angle_noise.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/integrator.hpp"

namespace kincal {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The samples around impact that the figures at impact depend on: the two beside the instant
/// and the five-point stencil of their speeds.
struct ImpactWindow {
  Eigen::Index lo = 0, hi = 0;  // rows [lo, hi) of the swing
  Eigen::Index a = 0;           // the sample before the instant (a, a + 1 in the window: a − lo)
  double u = 0.0;               // the instant is a + u
};

ImpactWindow impactWindow(const Trajectory& tr) {
  const Eigen::Index n = tr.q.rows();
  ImpactWindow w;
  const double s = tr.figures.impact_index + tr.figures.impact_fraction;
  w.a = std::clamp<Eigen::Index>(static_cast<Eigen::Index>(std::floor(s)), 0, std::max<Eigen::Index>(n - 2, 0));
  w.u = s - static_cast<double>(w.a);
  w.lo = std::max<Eigen::Index>(0, w.a - 3);
  w.hi = std::min<Eigen::Index>(n, w.a + 5);
  return w;
}

/// The figures at impact (position, mm; speed, m/s) on `chain` with the window's angles `q`.
struct AtImpact {
  Eigen::Vector3d x;
  double v;
  Eigen::Vector3d step;  ///< club head at the sample after the instant less at the one before, mm
};

AtImpact atImpact(const Chain& chain, const Eigen::MatrixXd& q, const Eigen::VectorXd& t, const ImpactWindow& w) {
  const Eigen::Index a = w.a - w.lo, b = std::min<Eigen::Index>(a + 1, q.rows() - 1);
  ChainData data(chain);
  forwardKinematics(chain, data, q.row(a).transpose());
  const Eigen::Vector3d xa = data.endPosition();
  forwardKinematics(chain, data, q.row(b).transpose());
  const Eigen::Vector3d xb = data.endPosition();
  const Eigen::VectorXd speed = jointRateSpeed(chain, q, t);
  return {(1 - w.u) * xa + w.u * xb, (1 - w.u) * speed[a] + w.u * speed[b], xb - xa};
}

/// The totals and shares of `out` from its position covariance and speed variance (the miss and
/// path directions set).
void setTotals(ImpactError& out, const Eigen::Matrix3d& total, double speed_var) {
  const Eigen::Vector3d& miss_direction = out.miss_direction;
  out.position_covariance_mm2 = total;
  out.position_sigma_mm = std::sqrt(std::max(0.0, total.trace()));
  out.miss_sigma_mm = miss_direction.allFinite() ? std::sqrt(std::max(0.0, miss_direction.dot(total * miss_direction))) : kNaN;
  out.speed_sigma_mps = std::sqrt(std::max(0.0, speed_var));
  if (out.path_direction.norm() > 0) {
    const Eigen::Vector3d& d = out.path_direction;
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    out.across_covariance_mm2 = P * total * P;
  }
  double sum = 0.0;
  for (const auto& s : out.sources) sum += std::isfinite(s.miss_sigma_mm) ? s.miss_sigma_mm * s.miss_sigma_mm : 0.0;
  for (auto& s : out.sources) {
    s.share = sum > 0 && std::isfinite(s.miss_sigma_mm) ? s.miss_sigma_mm * s.miss_sigma_mm / sum : 0.0;
  }
}

/// Which source a parameter name belongs to.
std::string sourceOf(const std::string& name, const ModelDescription& model) {
  auto starts = [&](const char* p) { return name.rfind(p, 0) == 0; };
  if (starts("offset_")) return "joint offsets";
  if (starts("scale_")) return "joint scales";
  if (starts("zero_")) return "zero posture";
  if (starts("gyro_scale_")) return "gyro gains";
  if (starts("gyro_bias_")) return "gyro biases";
  if (starts("gyro_tilt")) return "gyro tilts";
  if (model.parameterIndex(name) >= 0) return "lengths";
  return "other";
}

}  // namespace

double acrossPathMahalanobis2(const Eigen::Vector3d& error, const Eigen::Matrix3d& covariance,
                              const Eigen::Vector3d& velocity) {
  const double speed = velocity.norm();
  if (!(speed > 0)) return kNaN;
  const Eigen::Vector3d d = velocity / speed;
  // An orthonormal basis (e1, e2) across the path.
  const Eigen::Vector3d helper = std::abs(d.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d e1 = d.cross(helper).normalized(), e2 = d.cross(e1);
  Eigen::Matrix<double, 3, 2> B;
  B << e1, e2;
  const Eigen::Matrix2d S = B.transpose() * covariance * B;
  const Eigen::Vector2d e = B.transpose() * error;
  const Eigen::LDLT<Eigen::Matrix2d> ldlt(S);
  if (ldlt.info() != Eigen::Success || !(S.determinant() > 0)) return kNaN;
  return e.dot(ldlt.solve(e));
}

ImpactError impactError(const Chain& chain, const ModelDescription& model, const Estimate& estimate,
                        const Trajectory& trajectory, const GyroStream* gyro, long first_sample,
                        const std::string& where) {
  ImpactError out;
  const auto n = static_cast<Eigen::Index>(estimate.names.size());
  if (estimate.covariance.rows() != n || estimate.covariance.cols() != n || n == 0 ||
      !estimate.covariance.allFinite()) {
    out.notes.push_back("the estimate has no valid covariance: the error at the ball is not known");
    return out;
  }
  if (trajectory.q.rows() < 2 || trajectory.figures.impact_index < 0) {
    throw InputError(where + ": the trajectory has no impact");
  }
  const ImpactWindow w = impactWindow(trajectory);
  const Eigen::Index rows = w.hi - w.lo;
  const Eigen::MatrixXd q = trajectory.q.middleRows(w.lo, rows);
  const Eigen::VectorXd t = trajectory.t_s.segment(w.lo, rows);
  const int dof = model.dof();
  const int ng = static_cast<int>(model.gyros.size());

  // The sensitivities of the window's angles to every sensor parameter (pack order), when the
  // swing was read from the gyro stream.
  std::vector<Eigen::MatrixXd> dq_dp;  // per window row: dof × P
  std::vector<std::string> pack_names;
  auto packIndex = [&](const std::string& name) {
    const auto it = std::find(pack_names.begin(), pack_names.end(), name);
    return it == pack_names.end() ? -1 : static_cast<int>(it - pack_names.begin());
  };
  const bool sensors = gyro && first_sample >= 0 && first_sample + trajectory.q.rows() <= gyro->t_s.size();
  if (sensors) {
    const Chain home(model);  // the integrator reads rotations only; it keeps a reference to it
    const PostureIntegrator integrator(home, model.gyros, where);
    pack_names = integrator.parameterNames();
    Eigen::VectorXd p = Eigen::VectorXd::Zero(integrator.parameterCount());
    if (estimate.sensor_parameters.size() == p.size()) p = estimate.sensor_parameters;
    IntegrationRequest request;
    for (Eigen::Index r = 0; r < rows; ++r) request.rows.push_back(first_sample + w.lo + r);
    // The columns used below: the estimate's sensor parameters and every gyro's bias (the angle
    // noise goes through those).
    for (const std::string& name : estimate.names) {
      const int column = packIndex(name);
      if (column >= 0) request.columns.push_back(column);
    }
    for (int g = 0; g < ng; ++g) request.columns.push_back(dof + ng + g);
    const IntegrationResult res =
        integrator.integrate(*gyro, SensorParameters::unpack(p, dof, ng), request,
                             IntegrationScope{.condition = false, .every_row = false});
    dq_dp = res.row_dq_dp;
  }
  // A sensor-parameter column of the window's angles.
  auto angleColumn = [&](int p) {
    Eigen::MatrixXd dq(rows, dof);
    for (Eigen::Index r = 0; r < rows; ++r) dq.row(r) = dq_dp[static_cast<std::size_t>(r)].col(p).transpose();
    return dq;
  };
  // ∂(x, v)/∂(angles along `dq`) by central differences.
  auto alongAngles = [&](const Eigen::MatrixXd& dq, Eigen::Vector3d& dx, double& dv) {
    const double scale = std::max(dq.cwiseAbs().maxCoeff(), 1e-300);
    const double h = 1e-6 / scale;
    const AtImpact plus = atImpact(chain, q + h * dq, t, w), minus = atImpact(chain, q - h * dq, t, w);
    dx = (plus.x - minus.x) / (2 * h);
    dv = (plus.v - minus.v) / (2 * h);
  };

  out.position_jacobian = Eigen::MatrixXd::Zero(3, n);
  out.speed_gradient = Eigen::VectorXd::Zero(n);
  std::vector<std::string> source(static_cast<std::size_t>(n));
  for (Eigen::Index j = 0; j < n; ++j) {
    const std::string& name = estimate.names[static_cast<std::size_t>(j)];
    source[static_cast<std::size_t>(j)] = sourceOf(name, model);
    Eigen::Vector3d dx = Eigen::Vector3d::Zero();
    double dv = 0.0;
    const int body = model.parameterIndex(name);
    const std::string& s = source[static_cast<std::size_t>(j)];
    if (s == "lengths" && body >= 0) {
      const double h = 1e-3;  // mm; the position is linear in the lengths
      Chain plus = chain, minus = chain;
      plus.setParameter(name, chain.parameters()[body] + h);
      minus.setParameter(name, chain.parameters()[body] - h);
      const AtImpact a = atImpact(plus, q, t, w), b = atImpact(minus, q, t, w);
      dx = (a.x - b.x) / (2 * h);
      dv = (a.v - b.v) / (2 * h);
    } else if (s == "joint offsets" || s == "joint scales") {
      int k = -1;
      const std::string joint = name.substr(s == "joint offsets" ? 7 : 6);
      for (int i = 0; i < dof; ++i) {
        if (model.joints[static_cast<std::size_t>(i)].name == joint) k = i;
      }
      if (k < 0) throw InputError(where + ": unknown joint in " + name);
      const double h = 1e-6;
      Chain plus = chain, minus = chain;
      Eigen::VectorXd vp = s == "joint offsets" ? chain.jointOffsets() : chain.jointScales(), vm = vp;
      vp[k] += h;
      vm[k] -= h;
      if (s == "joint offsets") {
        plus.setJointOffsets(vp);
        minus.setJointOffsets(vm);
      } else {
        plus.setJointScales(vp);
        minus.setJointScales(vm);
      }
      const AtImpact a = atImpact(plus, q, t, w), b = atImpact(minus, q, t, w);
      dx = (a.x - b.x) / (2 * h);
      dv = (a.v - b.v) / (2 * h);
    } else if (sensors && packIndex(name) >= 0) {
      alongAngles(angleColumn(packIndex(name)), dx, dv);
    } else {
      out.notes.push_back("parameter " + name + " does not reach the swing's angles: not counted");
    }
    out.position_jacobian.col(j) = dx;
    out.speed_gradient[j] = dv;
  }

  // Where the club head goes at impact and the direction of the miss.
  const AtImpact nominal = atImpact(chain, q, t, w);
  Eigen::Vector3d miss_direction = Eigen::Vector3d::Constant(kNaN);
  if (trajectory.ball_mm) {
    const Eigen::Vector3d r = nominal.x - *trajectory.ball_mm;
    if (r.norm() > 0) miss_direction = r / r.norm();
  }
  const Eigen::Index a = w.a - w.lo;
  const Eigen::Vector3d velocity = nominal.step;

  // Per source: its own block of the covariance.
  const Eigen::MatrixXd& C = estimate.covariance;
  Eigen::Matrix3d total = out.position_jacobian * C * out.position_jacobian.transpose();
  double speed_var = out.speed_gradient.dot(C * out.speed_gradient);
  auto addSource = [&](const std::string& name, const Eigen::Matrix3d& cov, double v_var) {
    ImpactErrorSource src;
    src.name = name;
    src.position_sigma_mm = std::sqrt(std::max(0.0, cov.trace()));
    src.miss_sigma_mm = miss_direction.allFinite() ? std::sqrt(std::max(0.0, miss_direction.dot(cov * miss_direction))) : kNaN;
    src.speed_sigma_mps = std::sqrt(std::max(0.0, v_var));
    out.sources.push_back(src);
  };
  for (const char* name : {"lengths", "joint offsets", "joint scales", "zero posture", "gyro gains", "gyro biases",
                           "gyro tilts"}) {
    std::vector<Eigen::Index> idx;
    for (Eigen::Index j = 0; j < n; ++j) {
      if (source[static_cast<std::size_t>(j)] == name) idx.push_back(j);
    }
    if (idx.empty()) continue;
    Eigen::MatrixXd G(3, static_cast<Eigen::Index>(idx.size()));
    Eigen::VectorXd g(static_cast<Eigen::Index>(idx.size()));
    Eigen::MatrixXd Cb(G.cols(), G.cols());
    for (Eigen::Index r = 0; r < G.cols(); ++r) {
      G.col(r) = out.position_jacobian.col(idx[static_cast<std::size_t>(r)]);
      g[r] = out.speed_gradient[idx[static_cast<std::size_t>(r)]];
      for (Eigen::Index c = 0; c < G.cols(); ++c) Cb(r, c) = C(idx[static_cast<std::size_t>(r)], idx[static_cast<std::size_t>(c)]);
    }
    addSource(name, G * Cb * G.transpose(), g.dot(Cb * g));
  }

  // The swing's angle noise through the bias sensitivities: each gyro's white noise, the noise of
  // the still windows' means its bias was taken from and its bias walk, integrated from the zero
  // row to impact (kincal/angle_noise.hpp), as the constant bias that errs as much. With the
  // biases estimated, their constant part is in the covariance: the white noise and the walk remain.
  if (sensors && gyro->rate_noise.size() == ng && ng > 0) {
    const long impact_row = std::min<long>(first_sample + w.lo + a + (w.u > 0.5 ? 1 : 0),
                                           static_cast<long>(gyro->t_s.size()) - 1);
    bool biases_estimated = false;
    for (const auto& s : source) biases_estimated = biases_estimated || s == "gyro biases";
    Eigen::Matrix3d noise = Eigen::Matrix3d::Zero();
    double v_noise = 0.0;
    bool walk_known = false;
    for (int g = 0; g < ng; ++g) {
      const AngleNoise an = angleNoise(*gyro, g, impact_row);
      walk_known = walk_known || (g < gyro->bias_walk.size() && gyro->bias_walk[g] > 0);
      const double var = biases_estimated ? an.white + an.walk : an.total();
      if (!(var > 0)) continue;
      Eigen::Vector3d dx;
      double dv = 0.0;
      alongAngles(angleColumn(dof + ng + g), dx, dv);
      noise += var * dx * dx.transpose();
      v_noise += var * dv * dv;
    }
    addSource("angle noise", noise, v_noise);
    total += noise;
    speed_var += v_noise;
    if (!walk_known) out.notes.push_back("the gyro stream gives no bias walk: the angle noise counts white noise and the bias windows only");
  } else if (!sensors) {
    out.notes.push_back("the swing was not read from a gyro stream: its angle noise is not counted");
  }

  out.known = true;
  out.miss_direction = miss_direction;
  if (velocity.norm() > 0) out.path_direction = velocity.normalized();
  setTotals(out, total, speed_var);
  return out;
}

void addImpactErrorSource(ImpactError& error, const std::string& name, const Eigen::Matrix3d& position_covariance_mm2,
                          double speed_variance) {
  if (!error.known) return;
  ImpactErrorSource src;
  src.name = name;
  src.position_sigma_mm = std::sqrt(std::max(0.0, position_covariance_mm2.trace()));
  const Eigen::Vector3d& m = error.miss_direction;
  src.miss_sigma_mm = m.allFinite() ? std::sqrt(std::max(0.0, m.dot(position_covariance_mm2 * m))) : kNaN;
  src.speed_sigma_mps = std::sqrt(std::max(0.0, speed_variance));
  error.sources.push_back(src);
  setTotals(error, error.position_covariance_mm2 + position_covariance_mm2,
            error.speed_sigma_mps * error.speed_sigma_mps + speed_variance);
}

}  // namespace kincal
