// gyro_adc against the virtual subject's known truth: the ideal profile, each error term alone,
// and bad data.
#include <doctest/doctest.h>

#include "approx.hpp"

#include <cmath>
#include <regex>
#include <set>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/sha256.hpp"
#include "sensor_test_support.hpp"

using namespace kincal;
using nlohmann::json;

namespace {

struct Errors {
  double touch_max = 0;    // max |q − truth| over touches and joints, rad
  double swing_rms = 0;    // RMS over the swing's samples and joints, rad
};

Errors compare(const Recording& r, const Eigen::VectorXd& offset = {}) {
  REQUIRE(r.truth.has_value());
  Errors e;
  for (const auto& t : r.touches) {
    Eigen::VectorXd q = t.q;
    if (offset.size()) q += offset;
    e.touch_max = std::max(e.touch_max, (q - r.truth->touch_q.at(t.id)).cwiseAbs().maxCoeff());
  }
  REQUIRE(r.swings.size() == 1);
  const Eigen::MatrixXd& truth = r.truth->swing_q.at(r.swings[0].id);
  REQUIRE(truth.rows() == r.swings[0].q.rows());
  Eigen::MatrixXd q = r.swings[0].q;
  if (offset.size()) q.rowwise() += offset.transpose();
  e.swing_rms = std::sqrt((q - truth).array().square().mean());
  return e;
}

/// An ideal subject with only the listed error terms on.
json only(const json& terms) {
  json cfg = test::subject("e", "ideal");
  cfg["sensor_errors"] = terms;
  return cfg;
}

}  // namespace

TEST_CASE("ideal profile: touch angles equal the truth to 1e-4 rad, the swing to 1e-3 rad RMS") {
  const ModelDescription model = builtin::dh6();
  const std::string path = test::simulateToFolder(model, test::subject("s_ideal", "ideal"), "ideal");
  const Recording r = test::readGyro(model, path);
  REQUIRE(r.touches.size() == 6);
  CHECK(r.flags.empty());
  const Errors e = compare(r);
  MESSAGE("ideal: touch max error " << e.touch_max << " rad, swing RMS " << e.swing_rms << " rad");
  CHECK(e.touch_max < 1e-4);
  CHECK(e.swing_rms < 1e-3);
  for (const auto& t : r.touches) {
    CHECK(t.flags.empty());
    CHECK(t.q_spread.maxCoeff() < 1e-5);
    CHECK(t.t_end_s > t.t_start_s);
  }
  CHECK(r.touches[0].wrist_at_home);
  CHECK_FALSE(r.touches[2].wrist_at_home);
  REQUIRE(r.files.size() == 3);  // session.json, recording.lvm, truth.json
  CHECK(r.files[1].sha256 == sha256Hex(test::readText(r.files[1].path)));
  CHECK(r.ball_mm.has_value());
}

TEST_CASE("other models: dh4 reads back to the truth; dh12 needs its backswing spelled out") {
  const ModelDescription dh4 = builtin::dh4();
  json cfg = test::subject("s_dh4", "ideal");
  cfg["model"] = "dh4";
  for (auto& t : cfg["touches"]) t.erase("wrist_at_home");
  const Recording r = test::readGyro(dh4, test::simulateToFolder(dh4, cfg, "dh4"));
  const Errors e = compare(r);
  MESSAGE("dh4 ideal: touch max " << e.touch_max << " rad, swing RMS " << e.swing_rms);
  CHECK(e.touch_max < 1e-4);
  CHECK(e.swing_rms < 1e-3);
  const ModelDescription dh12 = builtin::dh12();
  cfg["model"] = "dh12";
  CHECK_THROWS_WITH_AS(test::sensor("virtual_subject")->simulate(dh12, cfg, "c: /subjects/0"),
                       "c: /subjects/0/swing/backswing_rad: missing: model \"dh12\" has no default backswing (defaults "
                       "exist for dh6 and dh4, and for a model that supplies simulation.backswing_rad); give one "
                       "displacement per joint (rad)",
                       ConfigError);
}

TEST_CASE("a 3 % scale error alone gives 3 % angle error before calibration") {
  const ModelDescription model = builtin::dh6();
  const Recording r = test::readGyro(model, test::simulateToFolder(model, only({{"scale_factor", json(std::vector<double>(6, 0.03))}}), "scale"));
  double plain = 0, scaled = 0;
  for (const auto& t : r.touches) {
    const Eigen::VectorXd truth = r.truth->touch_q.at(t.id);
    plain = std::max(plain, (t.q - truth).cwiseAbs().maxCoeff());
    scaled = std::max(scaled, (t.q - 1.03 * truth).cwiseAbs().maxCoeff());
    // The waist gyro measures joint 1's rate alone: its angle is exactly 3 % too large.
    CAPTURE(t.id);
    CHECK(t.q[0] == test::relative(1.03 * truth[0], 1e-4));
  }
  MESSAGE("scale 3 %: max |q - truth| " << plain << " rad, max |q - 1.03 truth| " << scaled << " rad");
  CHECK(plain > 0.03);            // the touches reach 1 rad and more: 3 % of that is visible
  CHECK(scaled < 0.5 * plain);    // and most of it is the predicted 3 % (the rest: M(q) depends on q)
}

TEST_CASE("a constant bias: without re-estimation the predicted drift b*t, with the zero window none") {
  const ModelDescription model = builtin::dh6();
  const double b_dps = 0.5;
  // g1 sits on the waist about the vertical: it alone measures joint 1's rate.
  const std::string path = test::simulateToFolder(model, only({{"bias_dps", {b_dps, 0, 0, 0, 0, 0}}}), "bias");
  const Recording none = test::readGyro(model, path, {{"bias", "none"}});
  for (const auto& t : none.touches) {
    const double drift = none.truth ? t.q[0] - none.truth->touch_q.at(t.id)[0] : 0.0;
    const double predicted = b_dps / 57.29577951308232 * t.t_s;  // integrated from t = 0
    CAPTURE(t.id);
    CHECK(drift == test::relative(predicted, 1e-3));
    CHECK(predicted > 0.03);
  }
  const Errors e = compare(test::readGyro(model, path, {{"bias", "zero_window"}}));
  CHECK(e.touch_max < 1e-4);
  const Errors all = compare(test::readGyro(
      model, test::simulateToFolder(model, only({{"bias_dps", {0.5, -1.0, 2.0, 0.7, -3.0, 1.5}}}), "bias6"), {{"bias", "zero_window"}}));
  MESSAGE("bias on every gyro, zero-window estimate: touch max " << all.touch_max << " rad, swing RMS " << all.swing_rms);
  CHECK(all.touch_max < 1e-4);
  CHECK(all.swing_rms < 1e-3);
}

TEST_CASE("bias random walk: re-estimating at every still window beats the zero window alone") {
  const ModelDescription model = builtin::dh6();
  const std::string path = test::simulateToFolder(model, only({{"bias_walk_dps_per_sqrt_s", 0.05}}), "walk");
  const Errors zero = compare(test::readGyro(model, path, {{"bias", "zero_window"}}));
  const Recording read = test::readGyro(model, path);
  const Errors still = compare(read);
  // The walk the stream reports, from how its still windows' means wander: the walk that made it.
  REQUIRE(read.gyro.has_value());
  REQUIRE(read.gyro->bias_walk.size() == static_cast<Eigen::Index>(model.gyros.size()));
  CHECK(read.gyro->bias_interpolated);
  CHECK(read.gyro->bias_windows.size() >= 8);
  // Each gyro's figure rests on a handful of differences (q within ±50 % at 1σ for 8 of them);
  // pooled over the six gyros (48 differences, ±20 % in q, ±10 % in the walk) within 2σ.
  const double pooled = std::sqrt(read.gyro->bias_walk.squaredNorm() / static_cast<double>(read.gyro->bias_walk.size()));
  MESSAGE("walk per gyro " << read.gyro->bias_walk.transpose() / (builtin::kPi / 180) << " deg/s/sqrt(s), pooled "
                           << pooled / (builtin::kPi / 180) << ", from " << read.gyro->bias_windows.size() << " windows");
  CHECK(pooled / (builtin::kPi / 180) == doctest::Approx(0.05).epsilon(0.2).scale(0.0));
  MESSAGE("bias walk 0.05 deg/s/sqrt(s): touch max " << zero.touch_max << " rad (zero window) vs " << still.touch_max
                                                      << " rad (every still window)");
  CHECK(zero.touch_max > 0.05);
  CHECK(still.touch_max < 0.01);
  CHECK(still.touch_max * 10 < zero.touch_max);
}

TEST_CASE("white noise, misalignment, touch imprecision and mounting offsets each move the result as predicted") {
  const ModelDescription model = builtin::dh6();
  SUBCASE("white noise: an angle random walk of N*sqrt(t)") {
    const double n_dps = 0.005;
    const Recording r = test::readGyro(model, test::simulateToFolder(model, only({{"noise_dps_per_sqrt_hz", n_dps}}), "noise"));
    const Errors e = compare(r);
    const double t_end = r.touches.back().t_s;
    const double arw = n_dps / 57.29577951308232 * std::sqrt(t_end);  // 1 sigma per gyro at the last touch
    MESSAGE("noise: touch max " << e.touch_max << " rad; ARW 1 sigma at " << t_end << " s = " << arw << " rad");
    CHECK(e.touch_max > 0.05 * arw);
    CHECK(e.touch_max < 10 * arw);
    for (const auto& t : r.touches) CHECK(t.q_spread.maxCoeff() > 0);
  }
  SUBCASE("axis misalignment: cross-coupling of the order of the tilt times the motion") {
    const Errors e = compare(test::readGyro(model, test::simulateToFolder(model, only({{"misalignment_rad", 0.02}}), "tilt")));
    MESSAGE("misalignment 0.02 rad: touch max " << e.touch_max);
    CHECK(e.touch_max > 1e-3);
    CHECK(e.touch_max < 0.1);
  }
  SUBCASE("touch imprecision: the posture is the true one, the contact point misses the rig point by <= r") {
    const double radius = 5.0;
    const Recording r = test::readGyro(model, test::simulateToFolder(model, only({{"touch_radius_mm", radius}}), "radius"));
    CHECK(compare(r).touch_max < 1e-4);
    Chain chain(model);
    for (const auto& [name, value] : r.truth->lengths_mm) chain.setParameter(name, value);
    ChainData data(chain);
    double worst = 0;
    for (const auto& t : r.touches) {
      forwardKinematics(chain, data, t.q);
      const double miss = (data.endPosition() - t.target_mm).norm();
      worst = std::max(worst, miss);
      CHECK(miss <= radius + 1e-2);
      CHECK(t.position_sigma_mm == doctest::Approx(radius / std::sqrt(5.0)));
    }
    CHECK(worst > 0.2);
  }
  SUBCASE("mounting offsets: the zero posture is off home by the offsets, which the angles then lack") {
    const Recording r = test::readGyro(model, test::simulateToFolder(model, only({{"mount_offset_rad", 0.02}}), "offset"));
    const Errors raw = compare(r);
    const Eigen::VectorXd& offset = r.truth->joint_offsets_rad;
    MESSAGE("mount offsets 0.02 rad: touch max " << raw.touch_max << " rad; offsets " << offset.transpose());
    CHECK(raw.touch_max > 0.01);
    // Joint 1's gyro sees joint 1 alone: its angle lacks exactly the offset of the zero posture.
    for (const auto& t : r.touches) CHECK(t.q[0] + offset[0] == test::relative(r.truth->touch_q.at(t.id)[0], 1e-6));
    CHECK(std::abs(offset[0]) > 1e-3);
  }
}

TEST_CASE("the shipped profiles read back with errors of their class") {
  const ModelDescription model = builtin::dh6();
  const Recording analog = test::readGyro(model, test::simulateToFolder(model, test::subject("a", "analog_rate_gyro"), "analog"));
  const Recording mems = test::readGyro(model, test::simulateToFolder(model, test::subject("m", "mems_consumer"), "mems"));
  const Errors ea = compare(analog, analog.truth->joint_offsets_rad), em = compare(mems, mems.truth->joint_offsets_rad);
  MESSAGE("analog_rate_gyro: touch max " << ea.touch_max << " rad; mems_consumer: touch max " << em.touch_max << " rad");
  CHECK(ea.touch_max < 0.15);
  CHECK(em.touch_max < 0.15);
  // The analog gyros (±300 °/s) saturate in the swing, and say so per sample.
  REQUIRE(analog.swings.size() == 1);
  long saturated = 0;
  for (auto v : analog.swings[0].saturated) saturated += v;
  CHECK(saturated > 0);
  bool flagged = false;
  for (const auto& f : analog.flags) flagged = flagged || f.rfind("swing \"swing1\": ", 0) == 0;
  CHECK(flagged);
}

// ---------------------------------------------------------------------------------------------
// Bad data
// ---------------------------------------------------------------------------------------------

namespace {

std::vector<std::string> lines(const std::string& text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    out.push_back(text.substr(start, end == std::string::npos ? std::string::npos : end - start));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  return out;
}

std::string joinLines(const std::vector<std::string>& ls) {
  std::string out;
  for (const auto& l : ls) out += l + "\n";
  return out;
}

/// Splits a tab-separated line into cells.
std::vector<std::string> cells(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t tab = line.find('\t', start);
    out.push_back(line.substr(start, tab == std::string::npos ? std::string::npos : tab - start));
    if (tab == std::string::npos) break;
    start = tab + 1;
  }
  return out;
}

std::string joinCells(const std::vector<std::string>& cs) {
  std::string out;
  for (std::size_t k = 0; k < cs.size(); ++k) out += (k ? "\t" : "") + cs[k];
  return out;
}

constexpr std::size_t kFirstDataLine = 25;  // 1-based line of the first data row the simulator writes

struct BadSession {
  ModelDescription model = builtin::dh6();
  std::string session;
  std::string lvm;
  std::vector<std::string> text;
  BadSession() {
    json cfg = test::subject("bad", "ideal");
    cfg["timing"] = {{"hold_s", 1.0}, {"move_s", 1.0}};
    session = test::simulateToFolder(model, cfg, "bad");
    lvm = (std::filesystem::path(session).parent_path() / "recording.lvm").string();
    text = lines(test::readText(lvm));
    REQUIRE(text[kFirstDataLine - 2].rfind("X_Value\t", 0) == 0);
  }
  void write(bool reseal = true) {
    test::writeText(lvm, joinLines(text));
    if (reseal) test::resealSession(session);
  }
  Recording read(const json& extra = json::object()) { return test::readGyro(model, session, extra); }
};

}  // namespace

TEST_CASE("bad data: NaN, empty cells, truncated rows, time backwards are refused naming the line or row") {
  BadSession b;
  SUBCASE("nan text") {
    auto cs = cells(b.text[kFirstDataLine + 9]);
    cs[2] = "nan";
    b.text[kFirstDataLine + 9] = joinCells(cs);
    b.write();
    CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ":35: column 3 \"ai1\": not a finite number; expected a finite number, got \"nan\" "
                                            "(hint: set LvmOptions::allow_non_finite to accept NaN and Inf)").c_str(),
                         InputError);
  }
  SUBCASE("an empty cell") {
    auto cs = cells(b.text[kFirstDataLine + 9]);
    cs[3] = "";
    b.text[kFirstDataLine + 9] = joinCells(cs);
    b.write();
    CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ": channel \"ai2\", data row 11 (t = 0.01 s): no value (empty or not a number); "
                                            "expected a reading").c_str(),
                         InputError);
  }
  SUBCASE("a row cut short in the middle of the file") {
    auto cs = cells(b.text[kFirstDataLine + 99]);
    cs.resize(4);
    b.text[kFirstDataLine + 99] = joinCells(cs);
    b.write();
    CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ": channel \"ai3\", data row 101 (t = 0.1 s): no value (empty or not a number); "
                                            "expected a reading").c_str(),
                         InputError);
  }
  SUBCASE("a truncated last row") {
    std::string bytes = joinLines(b.text);
    bytes.resize(bytes.size() - 6);
    test::writeText(b.lvm, bytes);
    test::resealSession(b.session);
    CHECK_THROWS_AS(b.read(), InputError);
    try {
      b.read();
    } catch (const InputError& e) {
      CHECK(std::regex_search(e.what(), std::regex("recording\\.lvm:[0-9]+: truncated last row")));
    }
  }
  SUBCASE("time going backwards") {
    auto cs = cells(b.text[kFirstDataLine + 19]);
    cs[0] = "0.005000";
    b.text[kFirstDataLine + 19] = joinCells(cs);
    b.write();
    CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ":45: column 1 \"X_Value\": time goes backwards within segment 1; expected at least "
                                            "0.019 (line 44), got 0.005 (hint: sort the rows, or split the file where the time "
                                            "restarts)").c_str(),
                         InputError);
  }
  SUBCASE("a changed file no longer matches the session's sha256") {
    auto cs = cells(b.text[kFirstDataLine + 5]);
    cs[1] = "8388000";
    b.text[kFirstDataLine + 5] = joinCells(cs);
    b.write(false);
    CHECK_THROWS_AS(b.read(), InputError);
    try {
      b.read();
    } catch (const InputError& e) {
      CHECK(std::string(e.what()).find(": sha256 does not match the session; expected ") != std::string::npos);
    }
  }
}

TEST_CASE("bad data: an unknown or missing channel, a touch window that is not still, a saturated touch") {
  BadSession b;
  SUBCASE("unknown channel") {
    auto cs = cells(b.text[kFirstDataLine - 2]);
    cs[7] = "trigger";
    b.text[kFirstDataLine - 2] = joinCells(cs);
    b.write();
    CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ": unknown channel \"trigger\"; expected one of the session's channels (hint: map it "
                                            "in /channels, name it /marker_channel or list it in /ignore_channels of " +
                                    b.session + ")").c_str(),
                         InputError);
  }
  SUBCASE("a gyro channel missing") {
    auto cs = cells(b.text[kFirstDataLine - 2]);
    cs[3] = "ai9";
    b.text[kFirstDataLine - 2] = joinCells(cs);
    b.write();
    test::resealSession(b.session, {{"ignore_channels", {"ai9"}}});
    CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ": channel \"ai2\" of " + b.session + " is missing from the file").c_str(), InputError);
  }
  SUBCASE("a touch window that overlaps the move is flagged not_still") {
    json j = json::parse(test::readText(b.session));
    REQUIRE(j["touches"][2]["time"]["method"] == "window");
    j["touches"][2]["time"]["start_s"] = j["touches"][2]["time"]["start_s"].get<double>() - 0.8;
    test::writeText(b.session, j.dump());
    const Recording r = b.read();
    const Touch* c1 = r.findTouch("C1");
    REQUIRE(c1);
    CHECK(c1->flags == std::vector<std::string>{"not_still"});
    REQUIRE(r.flags.size() == 1);
    CHECK(r.flags[0].rfind("touch \"C1\": the window ", 0) == 0);
    CHECK(r.flags[0].find(" is not still: joint ") != std::string::npos);
    CHECK(r.findTouch("C2")->flags.empty());
  }
  SUBCASE("a touch with saturated samples is flagged saturated") {
    const Recording clean = b.read();
    const Touch* c2 = clean.findTouch("C2");
    REQUIRE(c2);
    long rows = 0;
    for (std::size_t l = kFirstDataLine - 1; l < b.text.size(); ++l) {
      auto cs = cells(b.text[l]);
      const double t = std::stod(cs[0]);
      if (t >= c2->t_start_s + 0.2 && t <= c2->t_start_s + 0.3) {
        cs[2] = "16777215";  // 2^24 − 1: the ADC's top
        b.text[l] = joinCells(cs);
        ++rows;
      }
    }
    REQUIRE(rows > 50);
    b.write();
    const Recording r = b.read();
    // The clipped rate integrates into a wild motion: every consequence is flagged, none is silent.
    CHECK(r.findTouch("C2")->flags == std::vector<std::string>{"saturated", "ill_conditioned", "not_still"});
    CHECK(r.findTouch("C1")->flags.empty());
    bool found = false;
    for (const auto& f : r.flags) {
      found = found || f == format("touch \"C2\": %ld of %ld samples in its window %.6g..%.6g s are saturated; its angles are "
                                   "not trustworthy",
                                   rows, static_cast<long>(std::llround((c2->t_end_s - c2->t_start_s) * 1000)) + 1,
                                   c2->t_start_s, c2->t_end_s);
    }
    CHECK(found);
    CHECK(r.flags.front().rfind("saturated: channel \"ai1\" (gyro g2_upper_arm_x1) at its limit in ", 0) == 0);
  }
}

TEST_CASE("bad data: no still window for a stillness touch, a marker value that never appears") {
  BadSession b;
  json j = json::parse(test::readText(b.session));
  j["stillness"]["min_duration_s"] = 100;
  test::writeText(b.session, j.dump());
  CHECK_THROWS_WITH_AS(b.read(), (b.session + ": /touches/4/time: touch \"C3\": no still window found after t = 9.75 s; expected "
                                              "the subject to hold still >= 100 s below 3 deg/s (hint: give the touch an "
                                              "explicit window or a marker)").c_str(),
                       InputError);
  j = json::parse(test::readText(b.session));
  j["stillness"]["min_duration_s"] = 0.5;
  j["touches"][1]["time"]["value"] = 7;
  test::writeText(b.session, j.dump());
  CHECK_THROWS_WITH_AS(b.read(), (b.lvm + ": marker channel \"marker\": touch \"I2\" (/touches/1): value 7 never appears; "
                                          "expected the marker during the touch's hold").c_str(),
                       InputError);
}

TEST_CASE("session.json errors name the file and the JSON pointer") {
  BadSession b;
  json j = json::parse(test::readText(b.session));
  auto expect = [&](const json& doc, const std::string& message) {
    test::writeText(b.session, doc.dump());
    CHECK_THROWS_WITH_AS(b.read(), (b.session + ": " + message).c_str(), ConfigError);
  };
  json d = j;
  d["touches"][1]["positon_mm"] = {1, 2, 3};
  expect(d, "/touches/1/positon_mm: unknown key; known: id, point, position_mm, time, wrist_at_home, position_sigma_mm");
  d = j;
  d["schema_version"] = 2;
  expect(d, "/schema_version: unsupported schema version; expected 1, got 2 (hint: this kincal reads schema version 1 sessions)");
  d = j;
  d["touches"][0]["position_mm"] = {1, 2};
  expect(d, "/touches/0/position_mm: expected 3 numbers (mm), got 2");
  d = j;
  d["channels"]["ai3"]["sign"] = 2;
  expect(d, "/channels/ai3/sign: expected 1 or -1, got 2");
  d = j;
  d["touches"][3]["time"]["method"] = "button";
  expect(d, "/touches/3/time/method: unknown method \"button\"; expected marker, window or stillness");
  d = j;
  d["channels"]["ai1"]["gyro"] = "g9";
  test::writeText(b.session, d.dump());
  CHECK_THROWS_WITH_AS(b.read(), (b.session + ": /channels/ai1/gyro: unknown gyro \"g9\" for model dh6; known: g1_waist, "
                                                "g2_upper_arm_x1, g3_upper_arm_z1, g4_forearm, g5_club_axis, g6_club_z4").c_str(),
                       InputError);
  CHECK_THROWS_WITH_AS(test::sensor("gyro_adc")->read(b.model, {{"session", b.session}, {"bias", "some"}}, "/sensor"),
                       "/sensor/bias: unknown bias mode \"some\"; expected still_windows, zero_window or none", ConfigError);
}

TEST_CASE("the shipped sample dataset reads back with gyro_adc and file_replay") {
  const ModelDescription model = builtin::dh6();
  const std::string samples = std::string(KINCAL_SOURCE_DIR) + "/data/samples";
  const json manifest = json::parse(test::readText(samples + "/dataset.json"));
  REQUIRE(manifest["sessions"].size() >= 3);
  std::set<std::string> profiles;
  for (const auto& entry : manifest["sessions"]) {
    const std::string path = samples + "/" + entry.get<std::string>();
    CAPTURE(path);
    const Session session = readSession(path);
    profiles.insert(session.profile);
    const Recording gyro = test::readGyro(model, path);
    const Recording replay = test::sensor("file_replay")->read(model, {{"session", path}}, "/sensor");
    REQUIRE(gyro.touches.size() == 14);
    REQUIRE(replay.touches.size() == 14);
    const Errors e = compare(gyro, gyro.truth->joint_offsets_rad);
    MESSAGE(session.subject << " (" << session.profile << "): gyro_adc touch max error " << e.touch_max << " rad (offsets added)");
    CHECK(e.touch_max < 0.15);
    for (const auto& t : replay.touches) CHECK((t.q - replay.truth->touch_q.at(t.id)).cwiseAbs().maxCoeff() < 1e-9);
    for (const auto& t : gyro.touches) CHECK(std::find(t.flags.begin(), t.flags.end(), "not_still") == t.flags.end());
  }
  CHECK(profiles.count("analog_rate_gyro") == 1);
  CHECK(profiles.count("mems_consumer") == 1);
}
