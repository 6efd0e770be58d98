// The DH tables of the shipped body models (thesis Tables 2 and 6; the four-DOF model is ours,
// see the thesis digest). Header-only, shared by the model plugins (builtin_model.cpp beside it)
// and the tests and benchmarks (on their include path).
//
// Ranges of motion are ours (the thesis gives none): generous anatomical ranges of each q about
// the DH home, wide enough for an address posture, a backswing and a follow-through.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "kincal/chain.hpp"
#include "kincal/model.hpp"

namespace kincal::builtin {

inline constexpr double kPi = 3.141592653589793238462643383279502884;
inline constexpr double kDeg = kPi / 180.0;

/// Index of the anatomical parameters in every shipped model.
enum Parameter : int { kShoulderHeight = 0, kShoulderOffset = 1, kUpperArm = 2, kForearm = 3, kClub = 4 };

/// The five body parameters with the thesis subject as defaults; `aliases` are the model's
/// thesis symbols, in the order of `Parameter`.
inline std::vector<BodyParameter> bodyParameters(const std::vector<std::string>& aliases) {
  return {
      {"shoulder_height", {aliases[0]}, 1450.0, 900.0, 1900.0, "floor to the lead shoulder joint, vertical"},
      {"shoulder_offset", {aliases[1]}, 230.0, 80.0, 400.0, "body axis to the lead shoulder joint, horizontal"},
      {"upper_arm", {aliases[2]}, 330.0, 200.0, 500.0, "shoulder joint to elbow joint"},
      {"forearm", {aliases[3]}, 340.0, 180.0, 480.0, "elbow joint to wrist joint"},
      {"club", {aliases[4]}, 820.0, 400.0, 1300.0, "wrist joint to the club's contact point (hand + club)"},
  };
}

inline LinearLength param(int index) { return LinearLength{0.0, {{index, 1.0}}}; }
inline LinearLength fixed(double mm) { return LinearLength{mm, {}}; }
inline LinearLength sum(int i, int j) { return LinearLength{0.0, {{i, 1.0}, {j, 1.0}}}; }

/// One gyro per joint, on the link the joint moves, about the joint's own axis.
inline void gyroPerJoint(ModelDescription& m) {
  m.gyros.clear();
  for (int k = 1; k <= m.dof(); ++k) {
    // (std::string::append, not operator+: g++ 12 warns falsely on the latter, bug 105329)
    std::string name = "g";
    name.append(std::to_string(k)).append("_").append(m.joints[static_cast<std::size_t>(k - 1)].name);
    m.gyros.push_back({name, k, jointAxisInLink(m, k)});
  }
}

/// Twelve-DOF model, thesis Table 2. DOFs 1–2 waist, 3 shoulder dip, 4–6 shoulder, 7–9 elbow,
/// 10–12 wrist; DOF 12 rolls the club about its own axis. At home the end is at (a3, a6+a9+d12, a2).
inline ModelDescription dh12() {
  ModelDescription m;
  m.name = "dh12";
  m.version = "1.0.0";
  m.summary = "twelve-DOF golfer (thesis Table 2): waist 2, shoulder dip, shoulder 3, elbow 3, wrist 3";
  m.parameters = bodyParameters({"a2", "a3", "a6", "a9", "d12"});
  const double h = kPi / 2;
  m.joints = {
      {"waist_rotation", fixed(0), fixed(0), h, h, -100 * kDeg, 100 * kDeg},
      {"waist_bend", fixed(0), param(kShoulderHeight), h, h, -60 * kDeg, 60 * kDeg},
      {"shoulder_dip", fixed(0), param(kShoulderOffset), 0, h, -40 * kDeg, 40 * kDeg},
      {"shoulder_1", fixed(0), fixed(0), h, 0, -120 * kDeg, 120 * kDeg},
      {"shoulder_2", fixed(0), fixed(0), h, h, -120 * kDeg, 120 * kDeg},
      {"shoulder_3", fixed(0), param(kUpperArm), 0, 0, -120 * kDeg, 120 * kDeg},
      {"elbow_1", fixed(0), fixed(0), h, h, -90 * kDeg, 90 * kDeg},
      {"elbow_2", fixed(0), fixed(0), h, h, -90 * kDeg, 90 * kDeg},
      {"elbow_3", fixed(0), param(kForearm), 0, h, -90 * kDeg, 90 * kDeg},
      {"wrist_1", fixed(0), fixed(0), h, 0, -80 * kDeg, 80 * kDeg},
      {"wrist_2", fixed(0), fixed(0), h, h, -80 * kDeg, 80 * kDeg},
      {"club_roll", param(kClub), fixed(0), 0, 0, -kPi, kPi},
  };
  gyroPerJoint(m);
  m.start_posture.assign(static_cast<std::size_t>(m.dof()), 0.0);
  return m;
}

/// Eleven-DOF model (thesis 2.2): the twelve-DOF model without DOF 12. The club stays as a fixed
/// tool row (d = club, theta = 0): exactly the twelve-DOF chain with DOF 12 at home.
inline ModelDescription dh11() {
  ModelDescription m = dh12();
  m.name = "dh11";
  m.summary = "eleven-DOF golfer: dh12 without the club's roll (DOF 12)";
  m.tool = m.joints.back();
  m.tool->name = "club";
  m.joints.pop_back();
  gyroPerJoint(m);
  m.start_posture.assign(static_cast<std::size_t>(m.dof()), 0.0);
  return m;
}

/// Six-DOF model, thesis Table 6: waist (1), shoulder (2, 3), elbow (4), wrist (5, 6). At home the
/// arm and club hang straight down from the shoulder; +y is forward (towards the ball). Gyros as
/// thesis 5.1: g1 at the waist about the vertical; g2, g3 on the upper arm along X1 and Z1 (at
/// home); g4 on the forearm about Z3; g5 on the club along its axis; g6 on the club along Z4.
inline ModelDescription dh6() {
  ModelDescription m;
  m.name = "dh6";
  m.version = "1.0.0";
  m.summary = "six-DOF golfer (thesis Table 6): waist, shoulder 2, elbow, wrist 2";
  m.parameters = bodyParameters({"d1", "a1", "a3", "a4", "d6"});
  const double h = kPi / 2;
  m.joints = {
      {"waist_rotation", param(kShoulderHeight), param(kShoulderOffset), h, 0, -100 * kDeg, 100 * kDeg},
      {"shoulder_abduction", fixed(0), fixed(0), h, h, -120 * kDeg, 120 * kDeg},
      {"shoulder_flexion", fixed(0), param(kUpperArm), 0, kPi, -90 * kDeg, 170 * kDeg},
      {"elbow_flexion", fixed(0), param(kForearm), 0, 0, -10 * kDeg, 150 * kDeg},
      {"wrist_hinge", fixed(0), fixed(0), h, h, -90 * kDeg, 90 * kDeg},
      {"club_roll", param(kClub), fixed(0), 0, 0, -kPi, kPi},
  };
  // Gyro axes given in base directions at home, expressed in their link's frame at home.
  Chain chain(m);
  ChainData data(chain);
  forwardKinematics(chain, data, Eigen::VectorXd::Zero(6));
  auto inLink = [&](int link, const Eigen::Vector3d& base_axis) -> Eigen::Vector3d {
    Eigen::Vector3d u = data.base_T[static_cast<std::size_t>(link)].leftCols<3>().transpose() * base_axis;
    for (int i = 0; i < 3; ++i) {
      if (std::abs(u[i]) < 1e-15) u[i] = 0.0;
    }
    return u.normalized();
  };
  const auto& T = data.base_T;
  m.gyros = {
      {"g1_waist", 1, inLink(1, T[0].col(2))},
      {"g2_upper_arm_x1", 3, inLink(3, T[1].col(0))},
      {"g3_upper_arm_z1", 3, inLink(3, T[1].col(2))},
      {"g4_forearm", 4, inLink(4, T[3].col(2))},
      {"g5_club_axis", 6, inLink(6, T[5].col(2))},
      {"g6_club_z4", 6, inLink(6, T[4].col(2))},
  };
  m.start_posture = {0.0, 0.0, 20 * kDeg, 15 * kDeg, 20 * kDeg, 0.0};
  return m;
}

/// Four-DOF model (ours, thesis 3.3.2's plan): the six-DOF chain with the wrist held at home —
/// joints 1–4 and a last link of length forearm + club, so forearm and club are identifiable only
/// as their sum. Gyros g1–g4 of the six-DOF model.
inline ModelDescription dh4() {
  ModelDescription six = dh6();
  ModelDescription m = six;
  m.name = "dh4";
  m.summary = "four-DOF golfer: dh6 with the wrist held at home (last link = forearm + club)";
  m.joints.resize(4);
  m.joints[3].a = sum(kForearm, kClub);
  m.gyros.resize(4);
  m.start_posture.resize(4);
  return m;
}

/// Every shipped model by name; throws std::out_of_range on an unknown name.
inline ModelDescription byName(const std::string& name) {
  if (name == "dh12") return dh12();
  if (name == "dh11") return dh11();
  if (name == "dh6") return dh6();
  if (name == "dh4") return dh4();
  throw std::out_of_range("unknown shipped model " + name);
}

}  // namespace kincal::builtin
