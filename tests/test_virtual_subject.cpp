// The virtual subject: deterministic sessions, reachable touch postures inside the ranges of
// motion, a realistic swing, and clear errors for what the subject cannot do.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/lvm.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"
#include "sensor_test_support.hpp"

using namespace kincal;
using nlohmann::json;

namespace {

constexpr double kPi = 3.141592653589793238462643383279502884;

const SessionFile& fileNamed(const SimulatedSession& s, const std::string& name) {
  for (const auto& f : s.files) {
    if (f.name == name) return f;
  }
  FAIL("no file " << name);
  throw std::logic_error("unreachable");
}

/// joint_angles.csv as rows of [t, q1..qn].
std::vector<std::vector<double>> replayRows(const SimulatedSession& s) {
  std::vector<std::vector<double>> rows;
  std::istringstream in(fileNamed(s, "joint_angles.csv").bytes);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::istringstream cells(line);
    std::string cell;
    while (std::getline(cells, cell, ',')) row.push_back(std::stod(cell));
    rows.push_back(row);
  }
  return rows;
}

Eigen::VectorXd jsonVector(const json& a) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(a.size()));
  for (std::size_t k = 0; k < a.size(); ++k) v[static_cast<Eigen::Index>(k)] = a[k].get<double>();
  return v;
}

/// A short session for statistics over many subjects: one touch, no swing, 50 Hz.
json tinySubject(int seed) {
  return {{"id", "t"}, {"model", "dh6"}, {"seed", seed}, {"profile", "ideal"}, {"sensor", {{"sample_rate_hz", 50}}},
          {"touches", json::array({test::demoTouches()[0]})}, {"swing", false}};
}

double sampleSigma(const std::vector<double>& v) {
  double m = 0, s2 = 0;
  for (double x : v) m += x;
  m /= static_cast<double>(v.size());
  for (double x : v) s2 += (x - m) * (x - m);
  return std::sqrt(s2 / static_cast<double>(v.size() - 1));
}

double maxAbs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

/// What an ideal reader does: counts → rad/s with the session's calibration, integrated through
/// the nominal mount model from the zero window's first sample (q0 = home), never from row 0.
Eigen::MatrixXd idealRead(const ModelDescription& model, const SimulatedSession& s, const Session& session,
                          Eigen::VectorXd& t_out) {
  const LvmTable table = parseLvm(fileNamed(s, "recording.lvm").bytes, "recording.lvm");
  const auto n = static_cast<Eigen::Index>(table.rows);
  const std::vector<double>& t = table.columns[0];
  Eigen::Index z = 0;
  while (z < n && t[static_cast<std::size_t>(z)] < session.zero_posture.start_s) ++z;
  Eigen::MatrixXd omega(n - z, static_cast<Eigen::Index>(model.gyros.size()));
  t_out.resize(n - z);
  for (Eigen::Index i = z; i < n; ++i) t_out[i - z] = t[static_cast<std::size_t>(i)];
  for (std::size_t g = 0; g < model.gyros.size(); ++g) {
    const ChannelSpec& ch = session.channels[g];
    REQUIRE(table.column_names[g + 1] == ch.name);
    for (Eigen::Index i = z; i < n; ++i) {
      const double volts = table.columns[g + 1][static_cast<std::size_t>(i)] * ch.vref_V / std::ldexp(1.0, ch.adc_bits);
      omega(i - z, static_cast<Eigen::Index>(g)) = (volts - ch.v_zero_V) / (ch.sensitivity_mV_per_dps / 1000.0) * kPi / 180.0;
    }
  }
  Chain chain(model);
  MountSolver solver(chain, model.gyros, "ideal reader");
  return solver.integrate(t_out, omega, Eigen::VectorXd::Zero(model.dof()));
}

/// Mean of the rows of `q` whose time lies in `w`.
Eigen::VectorXd meanIn(const Eigen::VectorXd& t, const Eigen::MatrixXd& q, const TimeWindow& w) {
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(q.cols());
  int count = 0;
  for (Eigen::Index i = 0; i < t.size(); ++i) {
    if (w.contains(t[i])) {
      sum += q.row(i).transpose();
      ++count;
    }
  }
  REQUIRE(count > 1);
  return sum / count;
}

}  // namespace

TEST_CASE("the same seed gives the same bytes; another seed other bytes") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  REQUIRE(sim->canSimulate());
  const json cfg = test::subject("s01", "mems_consumer", 5);
  const SimulatedSession a = sim->simulate(model, cfg, "cfg"), b = sim->simulate(model, cfg, "cfg");
  json other = cfg;
  other["seed"] = 6;
  const SimulatedSession c = sim->simulate(model, other, "cfg");
  REQUIRE(a.files.size() == 4);
  CHECK(a.files[0].name == "session.json");
  for (std::size_t k = 0; k < a.files.size(); ++k) {
    CAPTURE(a.files[k].name);
    CHECK(a.files[k].name == b.files[k].name);
    CHECK(a.files[k].bytes == b.files[k].bytes);
  }
  CHECK(fileNamed(a, "recording.lvm").bytes != fileNamed(c, "recording.lvm").bytes);
  CHECK(fileNamed(a, "truth.json").bytes != fileNamed(c, "truth.json").bytes);
}

TEST_CASE("a simulated session is a valid session whose file matches its sha256 and reads as LabVIEW") {
  const ModelDescription model = builtin::dh6();
  const SimulatedSession s = test::sensor("virtual_subject")->simulate(model, test::subject("s02", "analog_rate_gyro"), "cfg");
  const Session session = sessionFromJson(json::parse(fileNamed(s, "session.json").bytes), "session.json");
  CHECK(session.schema_version == 1);
  CHECK(session.subject == "s02");
  CHECK(session.model == "dh6");
  CHECK(session.sample_rate_hz == 100.0);
  REQUIRE(session.channels.size() == 6);
  CHECK(session.channels[0].adc_bits == 10);
  CHECK(session.channels[0].sensitivity_mV_per_dps == 0.67);
  CHECK(session.channels[0].range_dps == 300.0);
  REQUIRE(session.touches.size() == 6);
  CHECK_UNARY(session.touches[0].timing == TouchTiming::kMarker);
  CHECK_UNARY(session.touches[2].timing == TouchTiming::kWindow);
  CHECK_UNARY(session.touches[4].timing == TouchTiming::kStillness);
  CHECK(session.touches[0].wrist_at_home);
  CHECK(session.zero_posture.end_s - session.zero_posture.start_s >= 1.8);
  const std::string& lvm = fileNamed(s, "recording.lvm").bytes;
  CHECK(session.files[0].sha256 == sha256Hex(lvm));
  const LvmTable table = parseLvm(lvm, "recording.lvm");
  CHECK(table.x_columns == "One");
  REQUIRE(table.channels.size() == 7);
  CHECK(table.channels[6].name == "marker");
  CHECK(table.channels[0].delta_x == test::relative(0.01, 1e-12));
  // Round trip of the session document.
  CHECK(sessionToJson(sessionFromJson(sessionToJson(session), "x")).dump() == sessionToJson(session).dump());
}

TEST_CASE("touch postures are inside the ranges of motion and put the contact point on the rig point") {
  const ModelDescription model = builtin::dh6();
  const Recording r = test::sensor("virtual_subject")->read(model, test::subject("s03", "ideal"), "cfg");
  REQUIRE(r.truth.has_value());
  Chain chain(model);
  for (const auto& [name, value] : r.truth->lengths_mm) chain.setParameter(name, value);
  ChainData data(chain);
  REQUIRE(r.touches.size() == 6);
  for (const auto& t : r.touches) {
    CAPTURE(t.id);
    for (int k = 0; k < chain.dof(); ++k) {
      CHECK(t.q[k] >= chain.lowerLimits()[k]);
      CHECK(t.q[k] <= chain.upperLimits()[k]);
    }
    forwardKinematics(chain, data, t.q);
    CHECK((data.endPosition() - t.target_mm).norm() < 1e-6);
    CHECK(t.q[5] == 0.0);  // the club's roll stays at home (thesis 3.2.1)
    if (t.wrist_at_home) CHECK(t.q[4] == 0.0);
  }
  CHECK(r.touches[0].wrist_at_home);
  CHECK_FALSE(r.touches[3].wrist_at_home);
}

TEST_CASE("the swing passes the ball at the asked club-head speed") {
  const ModelDescription model = builtin::dh6();
  for (double speed : {30.0, 40.0, 50.0}) {
    CAPTURE(speed);
    json cfg = test::subject("s04", "ideal");
    cfg["swing"]["impact_speed_mps"] = speed;
    const SimulatedSession s = test::sensor("virtual_subject")->simulate(model, cfg, "cfg");
    const json truth = json::parse(fileNamed(s, "truth.json").bytes);
    const json& sw = truth["swings"][0];
    const auto i = sw["impact"]["index"].get<std::size_t>();
    const auto& head = sw["club_head_mm"];
    const auto& t = sw["t_s"];
    // Central difference at the impact sample (1 kHz).
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = head[i + 1][static_cast<std::size_t>(k)].get<double>() - head[i - 1][static_cast<std::size_t>(k)].get<double>();
      d2 += d * d;
    }
    const double v = std::sqrt(d2) / (t[i + 1].get<double>() - t[i - 1].get<double>()) / 1000.0;
    CHECK(v == doctest::Approx(speed).epsilon(0.01));
    double miss2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = head[i][static_cast<std::size_t>(k)].get<double>() - sw["impact"]["ball_mm"][static_cast<std::size_t>(k)].get<double>();
      miss2 += d * d;
    }
    CHECK(std::sqrt(miss2) < speed * 1.0 * 0.5 + 1e-6);  // within half a sample's travel (mm at 1 kHz)
  }
}

TEST_CASE("what the subject cannot do is a clear error") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  json cfg = test::subject("s05", "ideal");
  cfg["touches"][1]["position_mm"] = {3000, 0, 0};
  CHECK_THROWS_AS(sim->simulate(model, cfg, "demo.json: /subjects/0"), UnreachableError);
  try {
    sim->simulate(model, cfg, "demo.json: /subjects/0");
  } catch (const UnreachableError& e) {
    const std::string m = e.what();
    CHECK(m.rfind("demo.json: /subjects/0/touches/1: touch \"I2\" at rig point \"P2\" cannot be made by this subject: ", 0) == 0);
    CHECK(m.find("(hint: move the point closer, or use a taller subject)") != std::string::npos);
  }
  cfg = test::subject("s05", "ideal");
  cfg["profile"] = "fancy";
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/profile: unknown profile \"fancy\"; known: ideal, analog_rate_gyro, mems_consumer",
                       ConfigError);
  cfg = test::subject("s05", "ideal");
  cfg["sensor_errors"] = {{"scale", 0.1}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/sensor_errors/scale: unknown key; known: scale_factor, misalignment_rad, bias_dps, "
                       "bias_walk_dps_per_sqrt_s, noise_dps_per_sqrt_hz, quantization, saturation, touch_radius_mm, "
                       "mount_offset_rad, all, scale_distribution, mount_offset_distribution, instruction_sigma_rad",
                       ConfigError);
  cfg = test::subject("s05", "ideal");
  cfg["swing"]["backswing_rad"] = {-1.4, 0.5, 0.6, 0.3, 2.0, 0.0};
  CHECK_THROWS_AS(sim->simulate(model, cfg, "c: /subjects/0"), InputError);
  try {
    sim->simulate(model, cfg, "c: /subjects/0");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).rfind("c: /subjects/0/swing: the top of the backswing puts joint 5 (wrist_hinge) outside its "
                                      "range of motion; expected -1.5708..1.5708 rad, got ",
                                      0) == 0);
  }
  cfg = test::subject("s05", "ideal");
  cfg["timing"] = {{"hold_s", 0.5}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/timing/hold_s: expected a still hold >= 1 s at each touch, got 0.5", ConfigError);
}

TEST_CASE("a stature gives segment lengths by the Drillis & Contini proportions, varied per seed") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  json cfg = test::subject("s06", "ideal");
  cfg["body"] = {{"stature_mm", 1800}, {"variation", false}, {"club_mm", 720}};
  const Recording fixed = sim->read(model, cfg, "c");
  CHECK(fixed.truth->lengths_mm.at("shoulder_height") == doctest::Approx(0.818 * 1800));
  CHECK(fixed.truth->lengths_mm.at("upper_arm") == doctest::Approx(0.186 * 1800));
  cfg["body"]["variation"] = true;
  const Recording varied = sim->read(model, cfg, "c");
  CHECK(varied.truth->lengths_mm.at("upper_arm") != doctest::Approx(0.186 * 1800));
  CHECK(std::abs(varied.truth->lengths_mm.at("upper_arm") - 0.186 * 1800) < 4 * 0.04 * 0.186 * 1800);
  cfg["body"] = {{"lengths_mm", {{"forearm", 300}}}};
  CHECK(sim->read(model, cfg, "c").truth->lengths_mm.at("forearm") == 300.0);
}

TEST_CASE("sha256 of known vectors (FIPS 180-4 examples)") {
  CHECK(sha256Hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(sha256Hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  CHECK(sha256Hex(std::string(1000000, 'a')) == "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
  // The one- and two-block padding edges (values from Python's hashlib).
  CHECK(sha256Hex(std::string(55, 'x')) == "d5e285683cd4efc02d021a5c62014694958901005d6f71e89e0989fac77e4072");
  CHECK(sha256Hex(std::string(56, 'x')) == "04c26261370ee7541549d16dee320c723e3fd14671e66a099afe0a377c16888e");
}

TEST_CASE("scale errors and zero-posture offsets: uniform or Gaussian, as asked") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  const double a = 0.02;
  auto draws = [&](const std::string& scale_distribution, const std::string& offset_distribution,
                   std::vector<double>& scales, std::vector<double>& offsets) {
    for (int seed = 1; seed <= 150; ++seed) {
      json cfg = tinySubject(seed);
      cfg["sensor_errors"] = {{"scale_factor", a}, {"mount_offset_rad", a}};
      if (!scale_distribution.empty()) cfg["sensor_errors"]["scale_distribution"] = scale_distribution;
      if (!offset_distribution.empty()) cfg["sensor_errors"]["mount_offset_distribution"] = offset_distribution;
      const Recording r = sim->read(model, cfg, "c");
      REQUIRE(r.truth->gyro_scales.size() == 6);
      for (const auto& [gyro, e] : r.truth->gyro_scales) scales.push_back(e);
      for (Eigen::Index k = 0; k < r.truth->joint_offsets_rad.size(); ++k) offsets.push_back(r.truth->joint_offsets_rad[k]);
    }
  };
  std::vector<double> scales, offsets;
  draws("", "", scales, offsets);  // the defaults: uniform scales, Gaussian offsets
  CHECK(maxAbs(scales) <= a);
  CHECK(sampleSigma(scales) == test::relative(a / std::sqrt(3.0), 0.1));
  CHECK(sampleSigma(offsets) == test::relative(a, 0.1));
  CHECK(maxAbs(offsets) > a);
  std::vector<double> scales_g, offsets_u;
  draws("gaussian", "uniform", scales_g, offsets_u);
  CHECK(sampleSigma(scales_g) == test::relative(a, 0.1));
  CHECK(maxAbs(scales_g) > 2 * a);  // 900 normal draws: some beyond 2σ, none of a uniform's
  CHECK(maxAbs(offsets_u) <= a);
  CHECK(sampleSigma(offsets_u) == test::relative(a / std::sqrt(3.0), 0.1));
  // The default names give the default bytes; an unknown name is an error naming the pointer.
  json cfg = test::subject("s07", "mems_consumer");
  const std::string plain = fileNamed(sim->simulate(model, cfg, "c"), "recording.lvm").bytes;
  cfg["sensor_errors"] = {{"scale_distribution", "uniform"}, {"mount_offset_distribution", "gaussian"}};
  CHECK(fileNamed(sim->simulate(model, cfg, "c"), "recording.lvm").bytes == plain);
  cfg["sensor_errors"] = {{"scale_distribution", "normal"}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/sensor_errors/scale_distribution: expected \"uniform\" or \"gaussian\", got \"normal\"",
                       ConfigError);
}

TEST_CASE("pre-motion: the recording starts moving and reaches the zero posture exactly at the zero window") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  json cfg = test::subject("s08", "ideal");
  const SimulatedSession plain = sim->simulate(model, cfg, "c");
  cfg["timing"] = {{"pre_motion_s", 4.5}, {"pre_motion_rad", 0.4}};
  const SimulatedSession moved = sim->simulate(model, cfg, "c");
  const Session session = sessionFromJson(json::parse(fileNamed(moved, "session.json").bytes), "session.json");
  const json truth = json::parse(fileNamed(moved, "truth.json").bytes), truth0 = json::parse(fileNamed(plain, "truth.json").bytes);
  const Eigen::VectorXd q0 = jsonVector(truth["joint_offsets_rad"]);
  CHECK(session.zero_posture.start_s == doctest::Approx(4.5));
  CHECK(session.zero_posture.end_s == doctest::Approx(4.5 + 1.9));
  const auto rows = replayRows(moved);
  Eigen::VectorXd lo = Eigen::VectorXd::Constant(6, 1e9), hi = Eigen::VectorXd::Constant(6, -1e9);
  for (const auto& row : rows) {
    const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(row.data() + 1, 6);
    if (row[0] < 4.5) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    } else if (session.zero_posture.contains(row[0])) {
      CHECK((q - q0).cwiseAbs().maxCoeff() < 1e-11);  // the zero window is the zero posture
    }
  }
  CHECK((Eigen::Map<const Eigen::VectorXd>(rows[0].data() + 1, 6) - q0).cwiseAbs().minCoeff() > 0.05);  // every joint off
  CHECK((hi - lo).minCoeff() > 0.1);      // every joint moves
  CHECK((hi - lo).maxCoeff() < 2 * 0.4 + 1e-9);
  // Touches and swing are those of the session without pre-motion, later by the pre-motion.
  for (std::size_t k = 0; k < truth["touches"].size(); ++k) {
    CHECK(truth["touches"][k]["q"] == truth0["touches"][k]["q"]);
    CHECK(truth["touches"][k]["hold_s"][0].get<double>() == doctest::Approx(truth0["touches"][k]["hold_s"][0].get<double>() + 4.5));
  }
  const json &sw = truth["swings"][0], &sw0 = truth0["swings"][0];
  CHECK(sw["impact"]["t_s"].get<double>() == doctest::Approx(sw0["impact"]["t_s"].get<double>() + 4.5).epsilon(1e-12));
  const auto i = sw["impact"]["index"].get<std::size_t>(), i0 = sw0["impact"]["index"].get<std::size_t>();
  CHECK((jsonVector(sw["q"][i]) - jsonVector(sw0["q"][i0])).cwiseAbs().maxCoeff() < 1e-9);
  CHECK((jsonVector(sw["q"].back()) - jsonVector(sw0["q"].back())).cwiseAbs().maxCoeff() < 1e-9);
  // An ideal reader integrating from the zero window gets the true touches.
  Eigen::VectorXd t;
  const Eigen::MatrixXd q = idealRead(model, moved, session, t);
  for (std::size_t k = 0; k < session.touches.size(); ++k) {
    CAPTURE(k);
    const Eigen::VectorXd want = jsonVector(truth["touches"][k]["q"]);
    const TimeWindow hold{truth["touches"][k]["hold_s"][0].get<double>() + 0.25, truth["touches"][k]["hold_s"][1].get<double>() - 0.25};
    CHECK((meanIn(t, q, hold) - want).cwiseAbs().maxCoeff() < 1e-5);
  }
  cfg["timing"] = {{"pre_motion_rad", 0.4}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/timing/pre_motion_rad: has no effect without /timing/pre_motion_s > 0", ConfigError);
  cfg["timing"] = {{"pre_motion_s", 3}, {"pre_motion_rad", 1.5}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/timing/pre_motion_rad: expected 0 < amplitude <= 1 rad, got 1.5", ConfigError);
}

TEST_CASE("a full follow-through ends farther from the ball than the top of the backswing") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  for (const json& follow : {json("full"), json{{"scale", 1.0}, {"extra_rad", {0.3, -0.8, 0.6, 0.5, 0.2, 0.0}}, {"duration_s", 0.8}}}) {
    CAPTURE(follow.dump());
    json cfg = test::subject("s09", "ideal");
    const json plain_truth = json::parse(fileNamed(sim->simulate(model, cfg, "c"), "truth.json").bytes);
    cfg["swing"]["follow_through"] = follow;
    const json truth = json::parse(fileNamed(sim->simulate(model, cfg, "c"), "truth.json").bytes);
    const json& sw = truth["swings"][0];
    const Eigen::Vector3d ball = jsonVector(sw["impact"]["ball_mm"]);
    const auto i = sw["impact"]["index"].get<std::size_t>();
    double top = 0;
    for (std::size_t k = 0; k < i; ++k) top = std::max(top, (jsonVector(sw["club_head_mm"][k]) - ball).norm());
    const double end = (jsonVector(sw["club_head_mm"].back()) - ball).norm();
    CHECK(end > top + 100.0);
    // Up to impact the swing is the plain one; the follow-through takes longer.
    for (std::size_t k = 0; k < i; ++k) CHECK(sw["q"][k] == plain_truth["swings"][0]["q"][k]);  // row i is after impact
    const double plain_finish = plain_truth["swings"][0]["t_s"].back().get<double>() - plain_truth["swings"][0]["impact"]["t_s"].get<double>();
    CHECK(sw["t_s"].back().get<double>() - sw["impact"]["t_s"].get<double>() > plain_finish + 0.4);
    CHECK(sw["impact"]["speed_mps"] == 40.0);
  }
  json cfg = test::subject("s09", "ideal");
  cfg["swing"]["follow_through"] = {{"scale", 0.6}, {"duration_s", 0.01}};
  CHECK_THROWS_AS(sim->simulate(model, cfg, "c"), ConfigError);
  try {
    sim->simulate(model, cfg, "c: /subjects/0");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).rfind("c: /subjects/0/swing/follow_through/duration_s: expected ", 0) == 0);
  }
  cfg["swing"]["follow_through"] = "long";
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/swing/follow_through: expected a number (phi at the finish), \"full\" or an object "
                       "{\"scale\", \"extra_rad\", \"duration_s\"}, got \"long\"",
                       ConfigError);
  cfg["swing"]["follow_through"] = {{"scale", 1.0}, {"extra_rad", {0, 0, 0, 0, -0.8, 0}}};
  CHECK_THROWS_AS(sim->simulate(model, cfg, "c"), InputError);  // the wrist past its range
}

TEST_CASE("session_s pads the session; its still windows are still found") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  json cfg = test::subject("s10", "mems_consumer");
  cfg["sensor"] = {{"sample_rate_hz", 200}};
  for (double length : {60.0, 120.0}) {
    CAPTURE(length);
    cfg["timing"] = {{"session_s", length}};
    const SimulatedSession s = sim->simulate(model, cfg, "c");
    CHECK(s.summary["duration_s"].get<double>() == doctest::Approx(length).epsilon(1.0 / length));
    const auto dir = test::freshFolder("pad");
    for (const auto& f : s.files) test::writeText(dir / f.name, f.bytes);
    const Recording r = test::readGyro(model, (dir / "session.json").string());
    const json truth = json::parse(fileNamed(s, "truth.json").bytes);
    REQUIRE(r.touches.size() == 6);
    for (std::size_t k = 0; k < r.touches.size(); ++k) {
      CAPTURE(r.touches[k].id);
      const double h0 = truth["touches"][k]["hold_s"][0].get<double>(), h1 = truth["touches"][k]["hold_s"][1].get<double>();
      CHECK(h1 - h0 > 1.5 + (length - 30.0) / 7.0 - 1.0);  // the holds got longer
      CHECK(r.touches[k].t_start_s >= h0);                   // every window is its own touch's hold
      CHECK(r.touches[k].t_end_s <= h1);
      CHECK(std::find(r.touches[k].flags.begin(), r.touches[k].flags.end(), "not_still") == r.touches[k].flags.end());
    }
  }
  cfg["timing"] = {{"session_s", 10}};
  CHECK_THROWS_AS(sim->simulate(model, cfg, "c"), ConfigError);
  try {
    sim->simulate(model, cfg, "c: /subjects/0");
  } catch (const ConfigError& e) {
    CHECK(std::string(e.what()).rfind("c: /subjects/0/timing/session_s: the session needs ", 0) == 0);
  }
}

TEST_CASE("zero returns: listed windows, the true q0 there up to the repeatability") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  json cfg = test::subject("s11", "mems_consumer");
  cfg["timing"] = {{"zero_returns", true}, {"zero_return_hold_s", 1.2}, {"zero_return_sigma_rad", 0.005}};
  const SimulatedSession s = sim->simulate(model, cfg, "c");
  const Session session = sessionFromJson(json::parse(fileNamed(s, "session.json").bytes), "session.json");
  const json truth = json::parse(fileNamed(s, "truth.json").bytes);
  const Eigen::VectorXd q0 = jsonVector(truth["joint_offsets_rad"]);
  REQUIRE(session.zero_returns.size() == 6);
  REQUIRE(truth["zero_returns"].size() == 6);
  const auto rows = replayRows(s);
  double spread = 0;
  for (std::size_t k = 0; k < 6; ++k) {
    CAPTURE(k);
    const TimeWindow& w = session.zero_returns[k];
    CHECK(w.end_s - w.start_s == doctest::Approx(1.0));
    CHECK(w.start_s > truth["touches"][k]["hold_s"][1].get<double>());  // after its touch
    if (k + 1 < 6) CHECK(w.end_s < truth["touches"][k + 1]["hold_s"][0].get<double>());
    CHECK(truth["zero_returns"][k]["start_s"].get<double>() == w.start_s);
    const Eigen::VectorXd q = jsonVector(truth["zero_returns"][k]["q"]);
    CHECK((q - q0).cwiseAbs().maxCoeff() < 5 * 0.005);
    spread = std::max(spread, (q - q0).cwiseAbs().maxCoeff());
    int inside = 0;
    for (const auto& row : rows) {
      if (!w.contains(row[0])) continue;
      ++inside;
      CHECK((Eigen::Map<const Eigen::VectorXd>(row.data() + 1, 6) - q).cwiseAbs().maxCoeff() < 1e-11);  // still, there
    }
    CHECK(inside > 50);
  }
  CHECK(spread > 0.001);  // repeatable, not exact
  // The truth parses, and a zero repeatability returns to q0 exactly.
  CHECK_NOTHROW(truthFromJson(truth, "truth.json"));
  cfg["timing"]["zero_return_sigma_rad"] = 0.0;
  const json exact = json::parse(fileNamed(sim->simulate(model, cfg, "c"), "truth.json").bytes);
  for (const auto& zr : exact["zero_returns"]) CHECK(zr["q"] == truth["joint_offsets_rad"]);
  cfg["timing"] = {{"zero_return_hold_s", 2}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/timing/zero_return_hold_s: has no effect without /timing/zero_returns or /timing/return_after_swing: true",
                       ConfigError);
}

TEST_CASE("a return after the swing: the last zero return, after the finish, the swing itself unchanged") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  json cfg = test::subject("s12", "analog_rate_gyro");
  const json plain_truth = json::parse(fileNamed(sim->simulate(model, cfg, "c"), "truth.json").bytes);
  cfg["timing"] = {{"return_after_swing", true}};
  const SimulatedSession s = sim->simulate(model, cfg, "c");
  const Session session = sessionFromJson(json::parse(fileNamed(s, "session.json").bytes), "session.json");
  const json truth = json::parse(fileNamed(s, "truth.json").bytes);
  REQUIRE(session.zero_returns.size() == 1);
  REQUIRE(session.swings.size() == 1);
  const TimeWindow& w = session.zero_returns[0];
  CHECK(w.start_s > session.swings[0].window.end_s + 0.5);  // after the finish's hold
  CHECK(w.end_s - w.start_s == doctest::Approx(0.8));  // the 1 s hold less 0.1 s at both ends
  const Eigen::VectorXd q0 = jsonVector(truth["joint_offsets_rad"]);
  const Eigen::VectorXd q = jsonVector(truth["zero_returns"][0]["q"]);
  CHECK((q - q0).cwiseAbs().maxCoeff() < 5 * 0.005);
  CHECK((q - q0).cwiseAbs().maxCoeff() > 0.0);
  int inside = 0;
  for (const auto& row : replayRows(s)) {
    if (!w.contains(row[0])) continue;
    ++inside;
    CHECK((Eigen::Map<const Eigen::VectorXd>(row.data() + 1, 6) - q).cwiseAbs().maxCoeff() < 1e-11);
  }
  CHECK(inside > 50);
  // Up to the finish the session is the one without the return: the same impact.
  REQUIRE(truth["swings"].size() == 1);
  CHECK(truth["swings"][0]["impact"] == plain_truth["swings"][0]["impact"]);
  CHECK(truth["swings"][0]["impact"]["t_s"].is_number());
}

TEST_CASE("the new options' bad values are errors naming their JSON pointer") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  const std::pair<json, std::string> cases[] = {
      {{{"sensor_errors", {{"mount_offset_distribution", 2}}}},
       "c: /subjects/0/sensor_errors/mount_offset_distribution: expected \"uniform\" or \"gaussian\", got 2"},
      {{{"timing", {{"pre_motion_s", 700}}}}, "c: /subjects/0/timing/pre_motion_s: expected 0..600 s, got 700"},
      {{{"timing", {{"pre_motion_s", -1}}}}, "c: /subjects/0/timing/pre_motion_s: expected a value >= 0, got -1"},
      {{{"timing", {{"session_s", 4000}}}}, "c: /subjects/0/timing/session_s: expected 0 (no padding) .. 3600 s, got 4000"},
      {{{"timing", {{"zero_returns", "yes"}}}}, "c: /subjects/0/timing/zero_returns: expected true or false, got \"yes\""},
      {{{"timing", {{"zero_returns", true}, {"zero_return_hold_s", 0.5}}}},
       "c: /subjects/0/timing/zero_return_hold_s: expected a still hold >= 0.8 s in the zero posture, got 0.5"},
      {{{"timing", {{"zero_returns", true}, {"zero_return_sigma_rad", 0.2}}}},
       "c: /subjects/0/timing/zero_return_sigma_rad: expected a repeatability 0..0.1 rad, got 0.2"},
      {{{"timing", {{"zero_return_sigma_rad", 0.01}}}},
       "c: /subjects/0/timing/zero_return_sigma_rad: has no effect without /timing/zero_returns or /timing/return_after_swing: true"},
      {{{"swing", {{"follow_through", {{"scale", 1.0}, {"extra_rad", {0, 0}}}}}}},
       "c: /subjects/0/swing/follow_through/extra_rad: expected an array of 6 numbers, got [0,0]"},
      {{{"swing", {{"follow_through", {{"speed", 1.0}}}}}},
       "c: /subjects/0/swing/follow_through/speed: unknown key; known: scale, extra_rad, duration_s"},
  };
  for (const auto& [patch, message] : cases) {
    CAPTURE(patch.dump());
    json cfg = test::subject("s15", "ideal");
    cfg.merge_patch(patch);
    CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"), message.c_str(), ConfigError);
  }
  json cfg = test::subject("s15", "ideal");
  cfg["model"] = "dh12";
  cfg["touches"] = json::array();
  cfg["swing"] = {{"follow_through", "full"}};
  CHECK_THROWS_WITH_AS(sim->simulate(builtin::dh12(), cfg, "c: /subjects/0"),
                       "c: /subjects/0/swing/follow_through: \"full\" is defined for dh6 and dh4 and for a model that "
                       "supplies simulation.follow_through_rad; give {\"scale\", \"extra_rad\", \"duration_s\"} for "
                       "model \"dh12\"",
                       ConfigError);
}

TEST_CASE("session.json's zero_returns: parsed, written back, checked") {
  json j = json::parse(fileNamed(test::sensor("virtual_subject")->simulate(builtin::dh6(), test::subject("s12", "ideal"), "c"),
                                 "session.json")
                           .bytes);
  CHECK_FALSE(j.contains("zero_returns"));
  CHECK(sessionFromJson(j, "s.json").zero_returns.empty());
  j["zero_returns"] = json::parse(R"([{"start_s": 5, "end_s": 6}, {"start_s": 9.5, "end_s": 10.5}])");
  const Session s = sessionFromJson(j, "s.json");
  REQUIRE(s.zero_returns.size() == 2);
  CHECK(s.zero_returns[1].start_s == 9.5);
  CHECK(sessionToJson(s)["zero_returns"] == j["zero_returns"]);
  CHECK_NOTHROW(checkWindowsInRecording(s, 0.0, 30.0, "s.json"));
  CHECK_THROWS_WITH_AS(checkWindowsInRecording(s, 0.0, 10.0, "s.json"),
                       "s.json: /zero_returns/1: the window 9.5..10.5 s lies outside the recording; expected inside 0..10 s",
                       ConfigError);
  json bad = j;
  bad["zero_returns"][1]["start_s"] = 5.5;
  CHECK_THROWS_WITH_AS(sessionFromJson(bad, "s.json"),
                       "s.json: /zero_returns/1: windows must increase and not overlap; expected start_s > 6 (the end of "
                       "/zero_returns/0), got 5.5",
                       ConfigError);
  bad = j;
  bad["zero_returns"][0]["start_s"] = 1.0;
  CHECK_THROWS_WITH_AS(sessionFromJson(bad, "s.json"),
                       "s.json: /zero_returns/0: a return to the zero posture must come after the zero window; expected "
                       "start_s >= 1.8999999999999999, got 1",
                       ConfigError);
  bad = j;
  bad["zero_returns"][0] = {{"start_s", 5}, {"end_s", 4}};
  CHECK_THROWS_WITH_AS(sessionFromJson(bad, "s.json"), "s.json: /zero_returns/0: expected 0 <= start_s < end_s, got 5 .. 4",
                       ConfigError);
  bad["zero_returns"] = {{"start_s", 5}};
  CHECK_THROWS_WITH_AS(sessionFromJson(bad, "s.json"), "s.json: /zero_returns: expected an array of {\"start_s\", \"end_s\"}, got object",
                       ConfigError);
  bad["zero_returns"] = json::parse(R"([{"start_s": 5, "end_s": 6, "q": [0]}])");
  CHECK_THROWS_WITH_AS(sessionFromJson(bad, "s.json"), "s.json: /zero_returns/0/q: unknown key; known: start_s, end_s", ConfigError);
}

TEST_CASE("truth.json gives the gyro scales and the impacts the estimator is judged by") {
  const std::string root = KINCAL_SOURCE_DIR;
  const json j = json::parse(test::readText(root + "/data/samples/s02/truth.json"));
  const Truth t = truthFromJson(j, "s02/truth.json");
  REQUIRE(t.gyro_scales.size() == 6);
  for (const auto& ch : j["sensor"]["channels"]) {
    CHECK(t.gyro_scales.at(ch["gyro"].get<std::string>()) == ch["scale_error"].get<double>());
  }
  CHECK(t.gyro_scales.at("g1_waist") == j["sensor"]["channels"][0]["scale_error"].get<double>());
  CHECK(t.swing_impact_t_s.at("swing1") == j["swings"][0]["impact"]["t_s"].get<double>());
  CHECK(t.swing_impact_t_s.at("swing1") > 40.0);
  CHECK(t.swing_impact_speed_mps.at("swing1") == 34.0);
  // The perfect sensor says the same.
  json cfg = test::subject("s13", "mems_consumer");
  const SimulatedSession s = test::sensor("virtual_subject")->simulate(builtin::dh6(), cfg, "c");
  const Truth parsed = truthFromJson(json::parse(fileNamed(s, "truth.json").bytes), "truth.json");
  const Recording r = test::sensor("virtual_subject")->read(builtin::dh6(), cfg, "c");
  CHECK(parsed.gyro_scales == r.truth->gyro_scales);
  CHECK(parsed.swing_impact_t_s == r.truth->swing_impact_t_s);
  CHECK(parsed.swing_impact_speed_mps.at("swing1") == 40.0);
  // Checked, with the pointer.
  json bad = j;
  bad["sensor"]["channels"][2]["scale_error"] = "big";
  CHECK_THROWS_WITH_AS(truthFromJson(bad, "t.json"), "t.json: /sensor/channels/2/scale_error: expected a number, got string \"big\"",
                       ConfigError);
  bad = j;
  bad["sensor"]["channels"][3]["gyro"] = "g1_waist";
  CHECK_THROWS_WITH_AS(truthFromJson(bad, "t.json"), "t.json: /sensor/channels/3/gyro: duplicate gyro \"g1_waist\"", ConfigError);
  bad = j;
  bad["swings"][0]["impact"]["speed_mps"] = -3;
  CHECK_THROWS_WITH_AS(truthFromJson(bad, "t.json"), "t.json: /swings/0/impact/speed_mps: expected a speed >= 0 (m/s), got -3",
                       ConfigError);
  bad = j;
  bad["zero_returns"] = json::parse(R"([{"start_s": 5, "end_s": 6, "q": [0, 0, 0, 0, 0, 0]}, {"start_s": 5.5, "end_s": 7, "q": [0, 0, 0, 0, 0, 0]}])");
  CHECK_THROWS_WITH_AS(truthFromJson(bad, "t.json"),
                       "t.json: /zero_returns/1/start_s: windows must increase and not overlap; expected > 6, got 5.5", ConfigError);
  bad["zero_returns"][1] = {{"start_s", 8}, {"end_s", 9}, {"q", {0, 0}}};
  CHECK_THROWS_WITH_AS(truthFromJson(bad, "t.json"), "t.json: /zero_returns/1/q: expected 6 joint angles (as /joint_offsets_rad), got 2",
                       ConfigError);
}

TEST_CASE("ADC variants read back with gyro_adc: 10 bit over 5 V, and level-shifted over 3.3 V") {
  const ModelDescription model = builtin::dh6();
  auto sim = test::sensor("virtual_subject");
  struct Case {
    double vref_V, v_zero_V;
  };
  for (const Case& adc : {Case{5.0, 2.5}, Case{3.3, 1.23}}) {
    CAPTURE(adc.v_zero_V);
    for (const std::string profile : {"ideal", "analog_rate_gyro"}) {
      CAPTURE(profile);
      json cfg = test::subject("s14", profile);
      cfg["sensor"] = {{"adc_bits", 10}, {"vref_V", adc.vref_V}, {"v_zero_V", adc.v_zero_V}, {"sensitivity_mV_per_dps", 0.67}};
      // ideal: exact counts (no quantisation), so the conversion itself is checked to the truth.
      if (profile == "ideal") cfg["sensor_errors"] = {{"quantization", false}};
      const std::string path = test::simulateToFolder(model, cfg, "adc");
      const Session session = readSession(path);
      CHECK(session.channels[0].adc_bits == 10);
      CHECK(session.channels[0].vref_V == adc.vref_V);
      CHECK(session.channels[0].v_zero_V == adc.v_zero_V);
      const Recording r = test::readGyro(model, path);
      const json truth = json::parse(test::readText(std::filesystem::path(path).parent_path() / "truth.json"));
      REQUIRE(r.touches.size() == 6);
      double worst = 0;
      for (std::size_t k = 0; k < r.touches.size(); ++k) {
        const Touch& t = r.touches[k];
        CAPTURE(t.id);
        worst = std::max(worst, (t.q - r.truth->touch_q.at(t.id)).cwiseAbs().maxCoeff());
        // Every window lies in its own touch's hold (the stillness ones too, at the coarse
        // ADC's higher stillness threshold).
        CHECK(t.t_start_s >= truth["touches"][k]["hold_s"][0].get<double>());
        CHECK(t.t_end_s <= truth["touches"][k]["hold_s"][1].get<double>());
      }
      CAPTURE(worst);
      // Exact counts read back to the truth. Counted, 1 LSB is 7.3 or 4.8 °/s (the shipped
      // level-shifted ADC's is 0.59) and the gyro noise, 0.5 °/s per sample, is too small to
      // dither it: rates below ½ LSB are lost at the ends of every move, and the touches come
      // back 0.4-0.5 rad off (0.05-0.07 with the shipped ADC). Read, flagged, not refused.
      CHECK(worst < (profile == "ideal" ? 1e-5 : 1.0));
    }
  }
  json cfg = test::subject("s14", "ideal");
  cfg["sensor"] = {{"vref_V", 3.3}, {"v_zero_V", 3.3}};
  CHECK_THROWS_WITH_AS(sim->simulate(model, cfg, "c: /subjects/0"),
                       "c: /subjects/0/sensor/v_zero_V: the zero-rate voltage must lie inside the ADC's span; expected "
                       "v_zero_V < vref_V, got v_zero_V 3.3 V, vref_V 3.3 V",
                       ConfigError);
}
