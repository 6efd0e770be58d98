// Model descriptions: the shipped tables, the dh_table JSON format and its errors.
#include <doctest/doctest.h>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>
#include <random>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/error.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/registry.hpp"
#include "test_support.hpp"

using namespace kincal;
using nlohmann::json;

TEST_CASE("the shipped models carry the thesis subject, names, aliases and gyro mounts") {
  for (const char* name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    const ModelDescription m = builtin::byName(name);
    REQUIRE(m.parameters.size() == 5);
    const double subject[5] = {1450, 230, 330, 340, 820};
    const char* names[5] = {"shoulder_height", "shoulder_offset", "upper_arm", "forearm", "club"};
    for (int i = 0; i < 5; ++i) {
      CHECK(m.parameters[static_cast<std::size_t>(i)].name == names[i]);
      CHECK(m.parameters[static_cast<std::size_t>(i)].default_mm == subject[i]);
    }
    CHECK(m.gyros.size() == static_cast<std::size_t>(m.dof()));
    CHECK(m.start_posture.size() == static_cast<std::size_t>(m.dof()));
  }
  CHECK(builtin::dh12().parameterIndex("a9") == builtin::kForearm);
  CHECK(builtin::dh6().parameterIndex("a3") == builtin::kUpperArm);  // a3 is the upper arm in dh6
  CHECK(builtin::dh12().parameterIndex("a3") == builtin::kShoulderOffset);  // ...and the offset in dh12
  CHECK(builtin::dh6().parameterIndex("elbow") == -1);
}

TEST_CASE("dh6 gyro mounts follow thesis 5.1 and resolve the joint rates at home") {
  const ModelDescription m = builtin::dh6();
  Chain chain(m);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
  auto base_axis = [&](int g) -> Eigen::Vector3d {
    const GyroMount& mount = m.gyros[static_cast<std::size_t>(g)];
    return data.base_T[static_cast<std::size_t>(mount.link)].leftCols<3>() * mount.axis;
  };
  CHECK((base_axis(0) - Eigen::Vector3d::UnitZ()).norm() < 1e-12);  // waist gyro: vertical
  CHECK((base_axis(1) - data.base_T[1].col(0)).norm() < 1e-12);      // along X1
  CHECK((base_axis(2) - data.base_T[1].col(2)).norm() < 1e-12);      // along Z1
  CHECK((base_axis(3) - data.base_T[3].col(2)).norm() < 1e-12);      // parallel to Z3
  CHECK((base_axis(4) - data.base_T[5].col(2)).norm() < 1e-12);      // along the club
  CHECK((base_axis(5) - data.base_T[4].col(2)).norm() < 1e-12);      // parallel to Z4
  // The mount matrix M (gyro rate = M · dq) is regular at home: each gyro sees its joints.
  Eigen::Matrix<double, 6, 6> M = Eigen::Matrix<double, 6, 6>::Zero();
  for (int g = 0; g < 6; ++g) {
    const GyroMount& mount = m.gyros[static_cast<std::size_t>(g)];
    for (int j = 0; j < mount.link; ++j) M(g, j) = base_axis(g).dot(data.base_T[static_cast<std::size_t>(j)].col(2));
  }
  Eigen::JacobiSVD<Eigen::Matrix<double, 6, 6>> svd(M);
  CHECK(svd.singularValues()(5) > 0.5);
}

TEST_CASE("a model description survives JSON both ways") {
  for (const char* name : {"dh12", "dh11", "dh6", "dh4"}) {
    CAPTURE(name);
    const ModelDescription original = builtin::byName(name);
    const ModelDescription copy = modelDescriptionFromJson(modelDescriptionToJson(original), "roundtrip");
    Chain a(original), b(copy);
    ChainData da(a), db(b);
    std::mt19937_64 rng(7);
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::VectorXd q = test::randomPosture(a, rng);
      forwardKinematics(a, da, q);
      forwardKinematics(b, db, q);
      CHECK((da.base_T.back() - db.base_T.back()).cwiseAbs().maxCoeff() == 0.0);
    }
    CHECK(copy.gyros.size() == original.gyros.size());
    CHECK(copy.parameterList() == original.parameterList());
  }
}

TEST_CASE("the dh_table format: lengths as names, numbers or combinations, angles as text") {
  const json table = json::parse(R"({
    "name": "arm2",
    "parameters": [{"name": "upper", "aliases": ["L1"], "default": 300, "min": 100, "max": 500},
                   {"name": "lower", "default": 250, "min": 100, "max": 500}],
    "joints": [{"name": "shoulder", "a": "upper", "alpha": 0, "min": "-90deg", "max": "90deg"},
               {"name": "elbow", "a": {"lower": 1, "constant": 50}, "alpha": "pi/2", "home": "-pi/4"}]
  })");
  const ModelDescription m = modelDescriptionFromJson(table, "test");
  CHECK(m.dof() == 2);
  CHECK(m.joints[0].q_max == doctest::Approx(builtin::kPi / 2));
  CHECK(m.joints[1].alpha == doctest::Approx(builtin::kPi / 2));
  CHECK(m.joints[1].home == doctest::Approx(-builtin::kPi / 4));
  CHECK(m.gyros.size() == 2);  // default: one per joint about its axis
  Chain chain(m);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(2));
  // Planar: 300 along x, then 300 (250 + 50) at -45 degrees.
  const double c = std::sqrt(0.5) * 300.0;
  CHECK((data.endPosition() - Eigen::Vector3d(300 + c, -c, 0)).norm() < 1e-9);
  chain.setParameter("L1", 400);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(2));
  CHECK(data.endPosition().x() == doctest::Approx(400 + c));
}

TEST_CASE("dh_table errors list every problem with its JSON pointer") {
  const json table = json::parse(R"({
    "name": "bad", "colour": "red",
    "parameters": [{"name": "upper", "default": 300}],
    "joints": [{"a": "uper", "alpha": "pi/x"}, {"d": [1], "alpha": 0, "min": 1, "max": -1}],
    "gyros": [{"link": 3, "axis": [0, 0, 1]}]
  })");
  CHECK_THROWS_WITH_AS(modelDescriptionFromJson(table, "model.json"),
                       "model.json: invalid model description (6 problems):\n"
                       "  /colour: unknown key; allowed: name, version, summary, parameters, joints, tool, gyros, "
                       "start_posture, simulation\n"
                       "  /joints/0/a: unknown parameter \"uper\"; known: upper\n"
                       "  /joints/0/alpha: expected an angle in rad, or a string like \"pi/2\" or \"90deg\", got "
                       "\"pi/x\"\n"
                       "  /joints/1/d: expected a length: a number (mm), a parameter name, or {\"name\": "
                       "coefficient, \"constant\": mm}, got [1]\n"
                       "  /joints/1: expected min <= max, got 1 > -1\n"
                       "  /gyros/0/link: expected 1..2, got 3",
                       ConfigError);
  CHECK_THROWS_WITH_AS(modelDescriptionFromJson(json::parse(R"({"name": "x"})"), "m"),
                       "m: invalid model description: /joints: missing or empty (expected an array of DH rows)", ConfigError);
}

TEST_CASE("model plugins through the registry: shipped tables and dh_table") {
  PluginRegistry registry;
  registry.scanDefault();
  CHECK(registry.names(PluginKind::kModel) == std::vector<std::string>{"dh11", "dh12", "dh4", "dh6", "dh_table"});
  auto dh6 = registry.createModel("dh6");
  const ModelDescription m = dh6->describe(json::object(), "/model/options");
  CHECK(m.name == "dh6");
  CHECK_THROWS_WITH_AS(dh6->describe(json{{"scale", 2}}, "/model/options"),
                       "/model/options: model \"dh6\" takes no options; got scale (hint: use the dh_table model to "
                       "change the table)",
                       ConfigError);
  auto table = registry.createModel("dh_table");
  const ModelDescription from_table =
      table->describe(json{{"table", modelDescriptionToJson(builtin::dh4())}}, "/model/options");
  CHECK(from_table.dof() == 4);
  CHECK_THROWS_WITH_AS(table->describe(json::object(), "/model/options"),
                       "/model/options: dh_table needs exactly one of \"table\" and \"file\"; got neither",
                       ConfigError);
  CHECK_THROWS_WITH_AS(table->describe(json{{"file", "/nonexistent/model.json"}}, "/model/options"),
                       "/nonexistent/model.json: cannot open the model description", IoError);
}
