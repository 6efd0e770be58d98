// gyro_adc: raw single-axis gyro recordings (LabVIEW .lvm or CSV, ADC counts or volts) into joint
// angles. Per channel counts → volts → rate; the bias from the zero-posture window, re-estimated
// at every still window (linear in between); saturation flagged per sample and per touch; the
// absolute segment rates turned into joint rates by solving the mount model at every sample and
// integrated (trapezoidal) from the zero posture; touch windows from the marker channel, explicit
// windows or stillness detection; touch angles = the mean over the window, with their spread.
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../common/sensor_common.hpp"
#include "kincal/angle_noise.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/input_file.hpp"
#include "kincal/integrator.hpp"
#include "kincal/lvm.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"

using nlohmann::json;
namespace fs = std::filesystem;

namespace kincal::sensors {
namespace {

constexpr double kRadPerDeg = 1.0 / kDegPerRad;

enum class BiasMode { kStillWindows, kZeroWindow, kNone };

struct Options {
  std::string session;
  BiasMode bias = BiasMode::kStillWindows;
  double still_tolerance_rad = 0.01;  // a touch window whose angles move more than this is "not_still"
  double rate_tolerance = 0.01;       // allowed relative deviation of the sample spacing from 1/rate
  double min_rcond = 0.02;            // mount-model solves worse conditioned than this are flagged
};

Options parseOptions(const json& options, const JsonChecker& c) {
  c.object(options, "", {"session", "bias", "still_tolerance_rad", "rate_tolerance", "min_rcond"});
  Options o;
  o.session = c.string(options, "", "session", "");
  if (o.session.empty()) c.fail("/session", "missing (the session.json to read)");
  const std::string bias = c.string(options, "", "bias", "still_windows");
  if (bias == "still_windows") {
    o.bias = BiasMode::kStillWindows;
  } else if (bias == "zero_window") {
    o.bias = BiasMode::kZeroWindow;
  } else if (bias == "none") {
    o.bias = BiasMode::kNone;
  } else {
    c.fail("/bias", "unknown bias mode \"" + bias + "\"; expected still_windows, zero_window or none");
  }
  o.still_tolerance_rad = c.positive(options, "", "still_tolerance_rad", o.still_tolerance_rad);
  o.rate_tolerance = c.positive(options, "", "rate_tolerance", o.rate_tolerance);
  o.min_rcond = c.nonNegative(options, "", "min_rcond", o.min_rcond);
  return o;
}

/// Rows [first, last) whose time lies in the window.
std::pair<Eigen::Index, Eigen::Index> rowsIn(const Eigen::VectorXd& t, const TimeWindow& w) {
  const double* begin = t.data();
  const double* end = t.data() + t.size();
  const auto first = std::lower_bound(begin, end, w.start_s) - begin;
  const auto last = std::upper_bound(begin, end, w.end_s) - begin;
  return {first, last};
}

struct Still {
  TimeWindow window;  // trimmed
  bool used = false;
};

class GyroAdc final : public SensorPlugin {
 public:
  Recording read(const ModelDescription& model, const json& options, const std::string& where) const override {
    const JsonChecker c(where);
    const Options opt = parseOptions(options, c);
    const Session session = readSession(opt.session);
    const fs::path folder = fs::path(opt.session).parent_path();
    const std::string sname = opt.session;

    // --- the channel map against the model's gyros
    std::vector<const ChannelSpec*> by_gyro(model.gyros.size(), nullptr);
    for (const auto& ch : session.channels) {
      std::size_t g = 0;
      while (g < model.gyros.size() && model.gyros[g].name != ch.gyro) ++g;
      if (g == model.gyros.size()) {
        std::string known;
        for (const auto& m : model.gyros) known += (known.empty() ? "" : ", ") + m.name;
        throw InputError(sname + ": /channels/" + ch.name + "/gyro: unknown gyro \"" + ch.gyro + "\" for model " +
                         model.name + "; known: " + known);
      }
      by_gyro[g] = &ch;
    }
    for (std::size_t g = 0; g < model.gyros.size(); ++g) {
      if (!by_gyro[g]) {
        throw InputError(sname + ": /channels: no channel carries gyro \"" + model.gyros[g].name + "\" of model " +
                         model.name + " (hint: every gyro of the model needs a channel)");
      }
    }

    // --- the file
    const SessionFileRef& file_ref = session.files.front();
    const std::string file = (folder / file_ref.path).string();
    const std::string bytes = readFileBytes(file);
    const std::string digest = sha256Hex(bytes);
    if (!file_ref.sha256.empty() && file_ref.sha256 != digest) {
      throw InputError(file + ": sha256 does not match the session; expected " + file_ref.sha256 + ", got " + digest +
                       " (hint: the file changed since the session was written; remove /files/0/sha256 to accept it)");
    }
    const LvmTable table = file_ref.format == "csv" ? parseCsv(bytes, file) : parseLvm(bytes, file);
    for (const auto& ch : table.channels) {
      if (ch.header_samples > 0 && ch.header_samples != table.rows) {
        throw InputError(file + format(": channel \"%s\": the header's Samples says %zu, the file holds %zu data rows; "
                                       "expected them to agree (a truncated or edited recording?)",
                                       ch.name.c_str(), ch.header_samples, table.rows));
      }
    }

    std::map<std::string, const LvmChannel*> columns;
    for (const auto& ch : table.channels) columns[ch.name] = &ch;
    for (const auto& ch : table.channels) {
      bool known = ch.name == session.marker_channel;
      for (const auto& spec : session.channels) known = known || spec.name == ch.name;
      for (const auto& ig : session.ignore_channels) known = known || ig == ch.name;
      if (!known) {
        throw InputError(file + ": unknown channel \"" + ch.name + "\"; expected one of the session's channels (hint: "
                         "map it in /channels, name it /marker_channel or list it in /ignore_channels of " + sname + ")");
      }
    }
    for (const auto& spec : session.channels) {
      if (!columns.count(spec.name)) {
        throw InputError(file + ": channel \"" + spec.name + "\" of " + sname + " is missing from the file");
      }
    }
    if (!session.marker_channel.empty() && !columns.count(session.marker_channel)) {
      throw InputError(file + ": marker channel \"" + session.marker_channel + "\" of " + sname + " is missing from the file");
    }
    const auto n = static_cast<Eigen::Index>(table.rows);
    if (n < 2) throw InputError(file + format(": expected at least 2 data rows, got %ld", static_cast<long>(n)));

    // --- time
    Eigen::VectorXd t(n);
    const double dt_nominal = 1.0 / session.sample_rate_hz;
    const LvmChannel& first = *columns.at(session.channels.front().name);
    for (Eigen::Index i = 0; i < n; ++i) {
      t[i] = first.x.empty() ? static_cast<double>(i) * dt_nominal : first.x[static_cast<std::size_t>(i)];
      if (!std::isfinite(t[i])) throw InputError(file + format(": data row %ld: no time value", static_cast<long>(i + 1)));
      if (i > 0) {
        const double dt = t[i] - t[i - 1];
        if (!(dt > 0)) {
          throw InputError(file + format(": data row %ld: time goes backwards or repeats; expected > %.17g s, got %.17g s",
                                         static_cast<long>(i + 1), t[i - 1], t[i]));
        }
        if (std::abs(dt - dt_nominal) > opt.rate_tolerance * dt_nominal) {
          throw InputError(file + format(": data row %ld: sample spacing %.9g s does not match the session's %g Hz; "
                                         "expected %.9g s (hint: a gap or a wrong /sample_rate_hz)",
                                         static_cast<long>(i + 1), dt, session.sample_rate_hz, dt_nominal));
        }
      }
    }

    // --- counts → volts → rate (°/s), saturation
    const std::size_t ng = model.gyros.size();
    Eigen::MatrixXd rate_dps(n, static_cast<Eigen::Index>(ng));
    std::vector<unsigned char> saturated(static_cast<std::size_t>(n), 0);
    std::vector<unsigned char> saturated_by_gyro(static_cast<std::size_t>(n) * ng, 0);
    std::vector<long> saturated_count(ng, 0);
    for (std::size_t g = 0; g < ng; ++g) {
      const ChannelSpec& spec = *by_gyro[g];
      const LvmChannel& col = *columns.at(spec.name);
      const double full_scale = std::ldexp(1.0, spec.adc_bits);
      const double lsb_dps = spec.vref_V / full_scale * 1000.0 / spec.sensitivity_mV_per_dps;
      const bool counts = spec.values == "counts";
      for (Eigen::Index i = 0; i < n; ++i) {
        const double value = col.values[static_cast<std::size_t>(i)];
        if (!std::isfinite(value)) {
          throw InputError(file + format(": channel \"%s\", data row %ld (t = %.6g s): no value (empty or not a number); "
                                         "expected a reading",
                                         spec.name.c_str(), static_cast<long>(i + 1), t[i]));
        }
        double volts = value;
        bool sat = false;
        if (counts && !(value >= 0.0 && value <= full_scale - 1.0)) {
          throw InputError(file + format(": channel \"%s\", data row %ld (t = %.6g s): count %.17g outside the ADC's "
                                         "range; expected 0..%.17g (%d bits)",
                                         spec.name.c_str(), static_cast<long>(i + 1), t[i], value, full_scale - 1.0,
                                         spec.adc_bits));
        }
        if (counts) {
          volts = value * spec.vref_V / full_scale;
          sat = value <= 0.0 || value >= full_scale - 1.0;
        }
        const double r = spec.sign * (volts - spec.v_zero_V) / (spec.sensitivity_mV_per_dps / 1000.0);
        if (spec.range_dps > 0 && std::abs(r) >= spec.range_dps - (counts ? lsb_dps : 0.0)) sat = true;
        rate_dps(i, static_cast<Eigen::Index>(g)) = r;
        if (sat) {
          saturated[static_cast<std::size_t>(i)] = 1;
          saturated_by_gyro[static_cast<std::size_t>(i) * ng + g] = 1;
          ++saturated_count[g];
        }
      }
    }

    Recording rec;
    rec.session = opt.session;
    rec.subject = session.subject;
    rec.subject_info = session.subject_info;
    rec.model = model.name;
    for (const auto& j : model.joints) rec.joint_names.push_back(j.name);
    rec.files.push_back({opt.session, sha256Hex(readFileBytes(opt.session))});
    rec.files.push_back({file, digest});
    rec.ball_mm = session.ball_mm;
    for (std::size_t g = 0; g < ng; ++g) {
      if (saturated_count[g] > 0) {
        rec.flags.push_back(format("saturated: channel \"%s\" (gyro %s) at its limit in %ld of %ld samples",
                                   by_gyro[g]->name.c_str(), model.gyros[g].name.c_str(), saturated_count[g],
                                   static_cast<long>(n)));
      }
    }

    // --- bias from the zero-posture window
    const auto [z0, z1] = rowsIn(t, session.zero_posture);
    if (z1 - z0 < 2) {
      throw InputError(sname + format(": /zero_posture: the window %.6g..%.6g s holds %ld samples of the recording; "
                                      "expected at least 2 (the recording spans %.6g..%.6g s)",
                                      session.zero_posture.start_s, session.zero_posture.end_s, static_cast<long>(z1 - z0),
                                      t[0], t[n - 1]));
    }
    const Eigen::RowVectorXd bias0 = rate_dps.middleRows(z0, z1 - z0).colwise().mean();

    // --- stillness detection on the bias-corrected rates
    const StillnessSpec& st = session.stillness;
    std::vector<Still> stills;
    std::vector<char> still(static_cast<std::size_t>(n), 0);
    std::vector<double> motion_dps(static_cast<std::size_t>(n), 0.0);  // max |smoothed rate − bias0|
    {
      const auto half = std::max<Eigen::Index>(0, static_cast<Eigen::Index>(std::llround(0.5 * st.smoothing_s * session.sample_rate_hz)));
      // Prefix sums for the moving average, channel by channel (contiguous columns).
      Eigen::MatrixXd cum(n + 1, static_cast<Eigen::Index>(ng));
      for (Eigen::Index g = 0; g < cum.cols(); ++g) {
        const double* rate = rate_dps.col(g).data();
        double* sum = cum.col(g).data();
        const double centre = bias0[g];
        sum[0] = 0.0;
        for (Eigen::Index i = 0; i < n; ++i) sum[i + 1] = sum[i] + (rate[i] - centre);
      }
      for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Index a = std::max<Eigen::Index>(0, i - half), b = std::min<Eigen::Index>(n, i + half + 1);
        double motion = 0.0;  // max over the channels of |mean of the centred rates over [a, b)|
        for (Eigen::Index g = 0; g < cum.cols(); ++g) {
          motion = std::max(motion, std::abs((cum(b, g) - cum(a, g)) / static_cast<double>(b - a)));
        }
        motion_dps[static_cast<std::size_t>(i)] = motion;
        still[static_cast<std::size_t>(i)] = motion_dps[static_cast<std::size_t>(i)] < st.threshold_dps && !saturated[static_cast<std::size_t>(i)];
      }
      Eigen::Index i = 0;
      while (i < n) {
        if (!still[static_cast<std::size_t>(i)]) {
          ++i;
          continue;
        }
        Eigen::Index j = i;
        while (j + 1 < n && still[static_cast<std::size_t>(j + 1)]) ++j;
        if (t[j] - t[i] >= st.min_duration_s) {
          const TimeWindow w{t[i] + st.margin_s, t[j] - st.margin_s};
          if (w.end_s > w.start_s) stills.push_back({w, false});
        }
        i = j + 1;
      }
    }

    // --- the zero-posture returns: still windows that belong to no touch
    checkWindowsInRecording(session, t[0], t[n - 1], sname);
    for (auto& st_window : stills) {
      for (const auto& w : session.zero_returns) {
        if (st_window.window.start_s <= w.end_s && st_window.window.end_s >= w.start_s) st_window.used = true;
      }
    }

    // --- touch windows
    const LvmChannel* marker = session.marker_channel.empty() ? nullptr : columns.at(session.marker_channel);
    std::vector<TimeWindow> touch_windows;
    double previous_end = session.zero_posture.end_s;
    for (std::size_t k = 0; k < session.touches.size(); ++k) {
      const TouchSpec& ts = session.touches[k];
      const std::string tp = format("/touches/%zu", k);
      TimeWindow w;
      switch (ts.timing) {
        case TouchTiming::kMarker: {
          Eigen::Index a = -1, b = -1;
          for (Eigen::Index i = 0; i < n; ++i) {
            const double v = marker->values[static_cast<std::size_t>(i)];
            if (v == ts.marker_value) {
              if (a < 0) a = i;
              if (b >= 0 && b != i - 1) {
                throw InputError(file + format(": marker channel \"%s\": value %d appears in two separate stretches "
                                               "(t = %.6g s and %.6g s); expected one hold per touch",
                                               session.marker_channel.c_str(), ts.marker_value, t[a], t[i]));
              }
              b = i;
            }
          }
          if (a < 0) {
            throw InputError(file + format(": marker channel \"%s\": touch \"%s\" (%s): value %d never appears; expected "
                                           "the marker during the touch's hold",
                                           session.marker_channel.c_str(), ts.id.c_str(), tp.c_str(), ts.marker_value));
          }
          w = {t[a], t[b]};
          break;
        }
        case TouchTiming::kWindow:
          w = ts.window;
          if (w.start_s < t[0] || w.end_s > t[n - 1]) {
            throw InputError(sname + format(": %s/time: touch \"%s\": window %.6g..%.6g s lies outside the recording "
                                            "(%.6g..%.6g s)",
                                            tp.c_str(), ts.id.c_str(), w.start_s, w.end_s, t[0], t[n - 1]));
          }
          break;
        case TouchTiming::kStillness: {
          Still* found = nullptr;
          for (auto& s : stills) {
            if (!s.used && s.window.start_s >= previous_end) {
              found = &s;
              break;
            }
          }
          if (!found) {
            throw InputError(sname + format(": %s/time: touch \"%s\": no still window found after t = %.6g s; expected "
                                            "the subject to hold still >= %g s below %g deg/s (hint: give the touch an "
                                            "explicit window or a marker)",
                                            tp.c_str(), ts.id.c_str(), previous_end, st.min_duration_s, st.threshold_dps));
          }
          found->used = true;
          w = found->window;
          break;
        }
      }
      if (!touch_windows.empty() && !(w.start_s > touch_windows.back().end_s)) {
        throw InputError(sname + format(": %s/time: touch \"%s\" (%.6g..%.6g s) begins before touch \"%s\" ends "
                                        "(%.6g s); expected the touches in time order, their windows not overlapping",
                                        tp.c_str(), ts.id.c_str(), w.start_s, w.end_s, session.touches[k - 1].id.c_str(),
                                        touch_windows.back().end_s));
      }
      for (auto& s : stills) {  // a detected stretch inside this touch's hold is this touch's
        if (s.window.start_s <= w.end_s && s.window.end_s >= w.start_s) s.used = true;
      }
      touch_windows.push_back(w);
      previous_end = w.end_s;
    }

    // --- bias at every sample
    Eigen::MatrixXd bias(n, static_cast<Eigen::Index>(ng));
    std::vector<BiasWindow> bias_windows;  // what the bias was taken from (for the angle-noise model)
    Eigen::MatrixXd window_means;          // rad/s, one row per window
    if (opt.bias == BiasMode::kNone) {
      bias.setZero();
    } else if (opt.bias == BiasMode::kZeroWindow) {
      bias.rowwise() = bias0;
      bias_windows.push_back({static_cast<long>(z0), static_cast<long>(z1), session.zero_posture.centre()});
    } else {
      std::vector<TimeWindow> windows = {session.zero_posture};
      for (const auto& w : touch_windows) windows.push_back(w);
      for (const auto& w : session.zero_returns) windows.push_back(w);
      for (const auto& s : stills) {
        bool overlaps = false;
        for (const auto& w : windows) overlaps = overlaps || (s.window.start_s <= w.end_s && s.window.end_s >= w.start_s);
        if (!overlaps) windows.push_back(s.window);
      }
      std::sort(windows.begin(), windows.end(), [](const TimeWindow& a, const TimeWindow& b) { return a.centre() < b.centre(); });
      std::vector<double> centres;
      std::vector<Eigen::RowVectorXd> values;
      for (const auto& w : windows) {
        const auto [a, b] = rowsIn(t, w);
        if (b - a < 2) continue;
        bool clean = true;
        for (Eigen::Index i = a; i < b; ++i) clean = clean && still[static_cast<std::size_t>(i)];
        if (!clean) continue;  // a saturated or moving window says nothing about the bias
        centres.push_back(w.centre());
        values.push_back(rate_dps.middleRows(a, b - a).colwise().mean());
        bias_windows.push_back({static_cast<long>(a), static_cast<long>(b), w.centre()});
      }
      window_means.resize(static_cast<Eigen::Index>(values.size()), static_cast<Eigen::Index>(ng));
      for (std::size_t k = 0; k < values.size(); ++k) window_means.row(static_cast<Eigen::Index>(k)) = values[k] * kRadPerDeg;
      std::size_t seg = 0;
      for (Eigen::Index i = 0; i < n; ++i) {
        if (t[i] <= centres.front()) {
          bias.row(i) = values.front();
        } else if (t[i] >= centres.back()) {
          bias.row(i) = values.back();
        } else {
          while (seg + 1 < centres.size() && centres[seg + 1] < t[i]) ++seg;
          const double f = (t[i] - centres[seg]) / (centres[seg + 1] - centres[seg]);
          bias.row(i) = (1.0 - f) * values[seg] + f * values[seg + 1];
        }
      }
    }

    // --- absolute segment rates → joint angles
    // Integrated from the zero posture (the zero window's first row) forwards and backwards, so
    // motion before the zero window does not shift the angles; the stream is kept in the recording
    // so that calibrate can estimate the sensors' own parameters and integrate again.
    GyroStream stream;
    stream.t_s = t;
    stream.omega = (rate_dps - bias) * kRadPerDeg;
    stream.zero_index = static_cast<long>(z0);
    stream.zero_end = static_cast<long>(z1);
    stream.saturated = saturated;
    stream.saturated_by_gyro = std::move(saturated_by_gyro);
    stream.rate_noise.resize(static_cast<Eigen::Index>(ng));
    stream.limit.resize(static_cast<Eigen::Index>(ng));
    for (std::size_t g = 0; g < ng; ++g) {
      const auto gi = static_cast<Eigen::Index>(g);
      const Eigen::VectorXd w = stream.omega.col(gi).segment(z0, z1 - z0);
      stream.rate_noise[gi] = std::sqrt((w.array() - w.mean()).square().sum() / static_cast<double>(w.size()));
      stream.limit[gi] = by_gyro[g]->range_dps * kRadPerDeg;
    }
    stream.bias_windows = std::move(bias_windows);
    stream.bias_interpolated = opt.bias == BiasMode::kStillWindows;
    stream.bias_walk = biasWalkFromWindows(stream.bias_windows, window_means, stream.rate_noise);
    for (std::size_t k = 0; k < session.zero_returns.size(); ++k) {
      const TimeWindow& w = session.zero_returns[k];
      const TimeWindow trimmed{w.start_s + st.margin_s, w.end_s - st.margin_s};
      const auto [a, b] = rowsIn(t, trimmed.end_s > trimmed.start_s ? trimmed : w);
      if (b - a < 2) {
        throw InputError(sname + format(": /zero_returns/%zu: the window %.6g..%.6g s holds %ld samples; expected at "
                                        "least 2",
                                        k, w.start_s, w.end_s, static_cast<long>(b - a)));
      }
      stream.zero_returns.emplace_back(static_cast<long>(a), static_cast<long>(b));
    }
    Chain chain(model);
    const PostureIntegrator integrator(chain, model.gyros, sname + ": mount model of " + model.name);
    IntegrationRequest plain;
    plain.sensitivities = false;
    IntegrationResult integrated =
        integrator.integrate(stream, SensorParameters::zero(model.dof(), static_cast<int>(ng)), plain);
    const Eigen::MatrixXd& q = integrated.q;
    const Eigen::VectorXd& rcond = integrated.rcond;
    std::vector<unsigned char> ill(static_cast<std::size_t>(n), 0);
    {
      long count = 0;
      Eigen::Index first_ill = -1, last_ill = -1;
      for (Eigen::Index i = 0; i < n; ++i) {
        if (rcond[i] < opt.min_rcond) {
          ill[static_cast<std::size_t>(i)] = 1;
          ++count;
          if (first_ill < 0) first_ill = i;
          last_ill = i;
        }
      }
      if (count > 0) {
        rec.flags.push_back(format("ill_conditioned: the mount model is near-singular (reciprocal condition < %g) in %ld "
                                   "samples between t = %.6g s and %.6g s (worst %.3g); the joint angles from there on are "
                                   "unreliable (hint: keep the posture away from the gyro set's singular postures)",
                                   opt.min_rcond, count, t[first_ill], t[last_ill], rcond.minCoeff()));
      }
    }

    // --- touches
    // A window is still when its angles move less than the tolerance, or than what the gyros' own
    // noise explains over it (kStillNoiseFactor σ of each joint: every gyro's angle noise between
    // the window's ends under the bias model, kincal/angle_noise.hpp, through the mount model at
    // the window's posture), whichever is larger: long holds with noisy gyros drift by their noise.
    constexpr double kStillNoiseFactor = 4.0;
    MountSolver mount_solver(chain, model.gyros, sname + ": mount model of " + model.name);
    auto stillTolerance = [&](const Eigen::VectorXd& posture, Eigen::Index a, Eigen::Index b) {
      Eigen::VectorXd var = Eigen::VectorXd::Zero(model.dof());
      const AngleNoiseWeights weights = angleNoiseWeights(stream, static_cast<long>(a), static_cast<long>(b - 1));
      for (std::size_t g = 0; g < ng; ++g) {
        const auto gi = static_cast<Eigen::Index>(g);
        const double v = angleVariance(stream, static_cast<int>(g), weights).total();
        if (!(v > 0)) continue;
        const Eigen::VectorXd unit = Eigen::VectorXd::Unit(static_cast<Eigen::Index>(ng), gi);
        try {
          const Eigen::VectorXd dq = mount_solver.solve(posture, unit);
          if (dq.allFinite()) var += v * dq.cwiseAbs2();
        } catch (const InputError&) {
          // a singular posture: no noise-based allowance (the window is flagged ill_conditioned)
        }
      }
      return (kStillNoiseFactor * var.cwiseSqrt()).cwiseMax(opt.still_tolerance_rad).eval();
    };
    for (std::size_t k = 0; k < session.touches.size(); ++k) {
      const TouchSpec& ts = session.touches[k];
      const TimeWindow& w = touch_windows[k];
      const auto [a, b] = rowsIn(t, w);
      if (b - a < 2) {
        throw InputError(sname + format(": /touches/%zu: touch \"%s\": its window %.6g..%.6g s holds %ld samples; expected "
                                        "at least 2",
                                        k, ts.id.c_str(), w.start_s, w.end_s, static_cast<long>(b - a)));
      }
      Touch touch;
      touch.id = ts.id;
      touch.point = ts.point;
      touch.target_mm = ts.position_mm;
      touch.t_start_s = w.start_s;
      touch.t_end_s = w.end_s;
      touch.t_s = w.centre();
      touch.position_sigma_mm = ts.position_sigma_mm;
      touch.wrist_at_home = ts.wrist_at_home;
      touch.first_sample = static_cast<long>(a);
      touch.last_sample = static_cast<long>(b);
      const Eigen::MatrixXd block = q.middleRows(a, b - a);
      touch.q = block.colwise().mean().transpose();
      touch.q_spread = ((block.rowwise() - touch.q.transpose()).array().square().colwise().sum() / static_cast<double>(b - a))
                           .sqrt()
                           .transpose();
      long sat = 0;
      for (Eigen::Index i = a; i < b; ++i) sat += saturated[static_cast<std::size_t>(i)];
      if (sat > 0) {
        touch.flags.push_back("saturated");
        rec.flags.push_back(format("touch \"%s\": %ld of %ld samples in its window %.6g..%.6g s are saturated; its angles "
                                   "are not trustworthy",
                                   ts.id.c_str(), sat, static_cast<long>(b - a), w.start_s, w.end_s));
      }
      // On the integration path from the zero row to (and through) its window: a near-singular
      // sample there corrupts its angles, one before the zero window (integrated backwards) not.
      long ill_count = 0;
      const Eigen::Index from = std::min<Eigen::Index>(a, z0), to = std::max<Eigen::Index>(b, z0);
      for (Eigen::Index i = from; i < to; ++i) ill_count += ill[static_cast<std::size_t>(i)];
      if (ill_count > 0) touch.flags.push_back("ill_conditioned");
      const Eigen::VectorXd range = block.colwise().maxCoeff() - block.colwise().minCoeff();
      // The noise allowance only where the fixed tolerance is exceeded (it costs a pass over the
      // stream per gyro).
      const Eigen::VectorXd tolerance = range.maxCoeff() > opt.still_tolerance_rad
                                            ? stillTolerance(touch.q, a, b)
                                            : Eigen::VectorXd::Constant(model.dof(), opt.still_tolerance_rad);
      Eigen::Index worst = 0;
      (range.array() / tolerance.array()).maxCoeff(&worst);
      const double moved = range[worst];
      double peak_dps = 0;
      for (Eigen::Index i = a; i < b; ++i) {
        if (!saturated[static_cast<std::size_t>(i)]) peak_dps = std::max(peak_dps, motion_dps[static_cast<std::size_t>(i)]);
      }
      if (moved > tolerance[worst]) {
        touch.flags.push_back("not_still");
        rec.flags.push_back(format("touch \"%s\": the window %.6g..%.6g s is not still: joint %ld (%s) moves %.4g rad; "
                                   "expected < %.4g rad%s",
                                   ts.id.c_str(), w.start_s, w.end_s, static_cast<long>(worst + 1),
                                   model.joints[static_cast<std::size_t>(worst)].name.c_str(), moved, tolerance[worst],
                                   tolerance[worst] > opt.still_tolerance_rad ? " (4σ of the gyros' own noise over the window)" : ""));
      } else if (peak_dps >= st.threshold_dps) {
        touch.flags.push_back("not_still");
        rec.flags.push_back(format("touch \"%s\": the window %.6g..%.6g s is not still: the gyro rates reach %.4g deg/s; "
                                   "expected < %g deg/s",
                                   ts.id.c_str(), w.start_s, w.end_s, peak_dps, st.threshold_dps));
      }
      rec.touches.push_back(touch);
    }

    // --- swings
    for (const auto& sw : session.swings) {
      const auto [a, b] = rowsIn(t, sw.window);
      if (b - a < 2) {
        throw InputError(sname + format(": swing \"%s\": the window %.6g..%.6g s holds %ld samples; expected at least 2",
                                        sw.id.c_str(), sw.window.start_s, sw.window.end_s, static_cast<long>(b - a)));
      }
      Swing s;
      s.id = sw.id;
      s.t_s = t.segment(a, b - a);
      s.q = q.middleRows(a, b - a);
      s.saturated.assign(saturated.begin() + a, saturated.begin() + b);
      s.first_sample = static_cast<long>(a);
      s.ill_conditioned.assign(ill.begin() + a, ill.begin() + b);
      long sat = 0;
      for (const auto v : s.saturated) sat += v;
      if (sat > 0) rec.flags.push_back(format("swing \"%s\": %ld of %ld samples saturated", sw.id.c_str(), sat, static_cast<long>(b - a)));
      rec.swings.push_back(s);
    }

    rec.gyro = std::move(stream);

    // --- truth of simulated sessions
    if (!session.truth.empty()) {
      const std::string truth_file = (folder / session.truth).string();
      if (!fs::exists(truth_file)) {
        throw InputError(sname + ": /truth: the truth file \"" + session.truth + "\" is missing (" + truth_file +
                         "); expected it beside the session (hint: leave /truth out for a recording without truth)");
      }
      {
        const std::string truth_bytes = readFileBytes(truth_file);
        const json tj = parseJsonText(truth_bytes, truth_file);
        rec.truth = truthFromJson(tj, truth_file);
        rec.files.push_back({truth_file, sha256Hex(truth_bytes)});
      }
    }
    return rec;
  }
};

}  // namespace
}  // namespace kincal::sensors

KINCAL_PLUGIN(kincal::sensors::GyroAdc, "sensor", "gyro_adc", "1.0.0",
              "single-axis gyro ADC recordings (.lvm, CSV) to joint angles by the mount model")
