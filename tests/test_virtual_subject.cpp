// The virtual subject: deterministic sessions, reachable touch postures inside the ranges of
// motion, a realistic swing, and clear errors for what the subject cannot do.
#include <doctest/doctest.h>

#include <cmath>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/lvm.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"
#include "sensor_test_support.hpp"

using namespace kincal;
using nlohmann::json;

namespace {

const SessionFile& fileNamed(const SimulatedSession& s, const std::string& name) {
  for (const auto& f : s.files) {
    if (f.name == name) return f;
  }
  FAIL("no file " << name);
  throw std::logic_error("unreachable");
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
  CHECK(table.channels[0].delta_x == doctest::Approx(0.01));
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
                       "mount_offset_rad, all",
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
