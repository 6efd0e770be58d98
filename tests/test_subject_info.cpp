// A session's subject_info (parsed, written back, written by the simulator, carried into the
// recording), DH rows that name body parameters, and a model's own simulation defaults.
#include <doctest/doctest.h>

#include <cmath>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/session.hpp"
#include "sensor_test_support.hpp"

using namespace kincal;
using nlohmann::json;

namespace {

const std::string& sessionJson(const SimulatedSession& s) {
  REQUIRE(s.files.front().name == "session.json");
  return s.files.front().bytes;
}

}  // namespace

TEST_CASE("subject_info is parsed, written back and left out when absent") {
  const SimulatedSession sim = test::sensor("virtual_subject")->simulate(builtin::dh6(), test::subject("s1", "ideal"), "t");
  json doc = json::parse(sessionJson(sim));
  doc["subject_info"] = {{"stature_mm", 1712.5}, {"body_mass_kg", 64.25}, {"handedness", "left"}, {"club_length_mm", 905}};
  const Session s = sessionFromJson(doc, "s1/session.json");
  REQUIRE(s.subject_info);
  CHECK(*s.subject_info->stature_mm == 1712.5);
  CHECK(*s.subject_info->body_mass_kg == 64.25);
  CHECK(s.subject_info->handedness == "left");
  CHECK(*s.subject_info->club_length_mm == 905.0);
  CHECK(sessionToJson(s)["subject_info"] == doc["subject_info"]);
  doc["subject_info"] = {{"handedness", "right"}};
  const Session partial = sessionFromJson(doc, "s1/session.json");
  CHECK(!partial.subject_info->stature_mm);
  CHECK(sessionToJson(partial)["subject_info"] == json{{"handedness", "right"}});
  doc.erase("subject_info");
  const Session none = sessionFromJson(doc, "s1/session.json");
  CHECK(!none.subject_info);
  CHECK(!sessionToJson(none).contains("subject_info"));
  doc["subject_info"] = {{"stature_mm", 2600}};
  CHECK_THROWS_WITH_AS(sessionFromJson(doc, "s1/session.json"),
                       "s1/session.json: /subject_info/stature_mm: expected a finite number in 1000..2500 mm, got 2600",
                       ConfigError);
}

TEST_CASE("the simulator writes the body's stature and true club length, and the readers carry them") {
  const SimulatedSession sim = test::sensor("virtual_subject")->simulate(builtin::dh6(), test::subject("s1", "ideal"), "t");
  const json info = json::parse(sessionJson(sim))["subject_info"];
  double club = 0;
  for (const auto& f : sim.files) {
    if (f.name == "truth.json") club = json::parse(f.bytes)["lengths_mm"]["club"].get<double>();
  }
  CHECK(club > 600);
  CHECK(info == json{{"stature_mm", 1780.0}, {"club_length_mm", club}});
  const std::string path = test::simulateToFolder(builtin::dh6(), test::subject("s1", "ideal"), "subject_info_gyro");
  const Recording rec = test::readGyro(builtin::dh6(), path);
  REQUIRE(rec.subject_info);
  CHECK(*rec.subject_info->stature_mm == 1780.0);
  CHECK(*rec.subject_info->club_length_mm == club);
  CHECK(sessionStature(rec, "/identify/prior/stature_mm") == 1780.0);
  Recording bare = rec;
  bare.subject_info.reset();
  CHECK_THROWS_WITH_AS(sessionStature(bare, "/calibrate/prior/stature_mm"),
                       (path + ": /subject_info/stature_mm: missing (the prior's stature comes from the session: "
                               "/calibrate/prior/stature_mm is \"session\" or not given; hint: add \"subject_info\": "
                               "{\"stature_mm\": ...} to the session, or give the stature in mm in the config)")
                           .c_str(),
                       ConfigError);
  // A body given by its lengths alone has no stature: only the club is written.
  json cfg = test::subject("s2", "ideal");
  cfg["body"] = {{"lengths_mm", {{"club", 850}}}};
  const SimulatedSession lengths = test::sensor("virtual_subject")->simulate(builtin::dh6(), cfg, "t");
  CHECK(json::parse(sessionJson(lengths))["subject_info"] == json{{"club_length_mm", 850.0}});
}

TEST_CASE("DH rows name body parameters; an unknown name is an error naming the known ones") {
  ModelDescription m = builtin::dh6();
  const LinearLength one = m.length("a4");  // alias of forearm
  REQUIRE(one.terms.size() == 1);
  CHECK(one.terms[0] == std::pair<int, double>{m.parameterIndex("forearm"), 1.0});
  const LinearLength sum = m.length({{"forearm", 1.0}, {"club", 0.5}}, 20.0);
  CHECK(sum.constant_mm == 20.0);
  CHECK(sum.terms == std::vector<std::pair<int, double>>{{m.parameterIndex("forearm"), 1.0}, {m.parameterIndex("club"), 0.5}});
  const double p[] = {1000, 200, 300, 400, 800};
  CHECK(sum.evaluate(p) == 20.0 + 400.0 + 400.0);
  CHECK_THROWS_WITH_AS(m.length("forarm"),
                       "model \"dh6\": a length names the unknown parameter \"forarm\"; known: shoulder_height (d1), "
                       "shoulder_offset (a1), upper_arm (a3), forearm (a4), club (d6)",
                       ConfigError);
}

TEST_CASE("a dh_table reads and writes simulation defaults, one per joint") {
  json table = {{"name", "arm2"},
                {"parameters", {{{"name", "upper"}, {"default", 300}, {"min", 100}, {"max", 500}}}},
                {"joints", {{{"name", "shoulder"}, {"a", "upper"}, {"alpha", 0}},
                            {{"name", "elbow"}, {"a", 250}, {"alpha", 0}, {"min", 0}, {"max", 2.5}}}},
                {"simulation", {{"backswing_rad", {0.5, "30deg"}}, {"address_rad", {0.1, 0.2}}}}};
  const ModelDescription m = modelDescriptionFromJson(table, "m.json");
  CHECK(m.simulation.backswing_rad == std::vector<double>{0.5, 30 * 3.141592653589793 / 180});
  CHECK(m.simulation.address_rad == std::vector<double>{0.1, 0.2});
  CHECK(m.simulation.follow_through_rad.empty());
  CHECK(modelDescriptionToJson(m)["simulation"] ==
        json{{"backswing_rad", m.simulation.backswing_rad}, {"address_rad", {0.1, 0.2}}});
  table["simulation"] = {{"backswing_rad", {0.5}}, {"top_rad", {1, 2}}};
  CHECK_THROWS_WITH_AS(modelDescriptionFromJson(table, "m.json"),
                       "m.json: invalid model description (2 problems):\n  /simulation/top_rad: unknown key; allowed: backswing_rad, address_rad, "
                       "follow_through_rad\n  /simulation/backswing_rad: expected 2 values (one per joint, rad), got 1",
                       ConfigError);
}

TEST_CASE("the simulator uses the model's own address posture and backswing") {
  ModelDescription m = builtin::dh12();
  json cfg = test::subject("s12", "ideal");
  cfg["model"] = "dh12";
  cfg["touches"] = json::array();
  cfg.erase("body");
  CHECK_THROWS_AS(test::sensor("virtual_subject")->simulate(m, cfg, "c"), ConfigError);  // dh12 has none of its own
  m.simulation.address_rad = {0.0, 0.0, 0.0, 0.0, 0.0, 0.4, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0};
  m.simulation.backswing_rad = {-1.2, 0.0, 0.0, 0.3, 0.3, 0.3, 0.3, 0.0, 0.0, 0.0, 0.5, 0.0};
  const SimulatedSession s = test::sensor("virtual_subject")->simulate(m, cfg, "c");
  // The ball is where the club head is at the model's address posture.
  Chain chain(m);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::Map<const Eigen::VectorXd>(m.simulation.address_rad.data(), 12));
  const json ball = json::parse(sessionJson(s))["ball_mm"];
  for (int k = 0; k < 3; ++k) CHECK(ball[static_cast<std::size_t>(k)].get<double>() == doctest::Approx(data.endPosition()[k]).epsilon(1e-12));
  CHECK(s.summary["impact_speed_mps"].get<double>() == doctest::Approx(40.0).epsilon(1e-9));
}
