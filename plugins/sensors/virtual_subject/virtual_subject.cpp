// virtual_subject: a simulated golfer with known truth. It produces the files of a session
// (recording.lvm or recording.csv, session.json, truth.json, joint_angles.csv) in memory, and as
// a sensor it delivers the true Recording of the same simulation (a perfect sensor).
//
// The motion: still in the zero posture; minimum-jerk moves (Flash & Hogan 1985) to each touch
// posture, found by the core's inverse kinematics from the model's start posture inside the ranges
// of motion; a still hold at each touch; then a swing q(t) = q_address + D·phi(t): a minimum-jerk
// backswing to phi = 1, a pause at the top, a quintic downswing through phi = 0 (the address
// posture: the club's contact point at the ball) with the rate that gives the asked club-head
// speed, and a quintic follow-through to phi = -f (optionally plus a minimum-jerk displacement from
// rest at impact: "follow_through": "full" or {"scale", "extra_rad", "duration_s"}). Gyro signals
// come from the mount model, then the sensor error model of docs/sensors.md.
//
// Options for harder sessions (docs/sensors.md), all off by default so that the defaults keep
// their bytes: Gaussian scale errors / uniform zero-posture offsets, motion before the zero window
// (timing.pre_motion_s), padding to a session length (timing.session_s: longer touch holds and an
// idle hold after the swing), and returns to the zero posture after every touch
// (timing.zero_returns, listed in session.json's zero_returns, their true postures in truth.json).
#include "simulation.hpp"
#include "kincal/sha256.hpp"

namespace kincal::sensors {
namespace {

using namespace virtual_subject;

class VirtualSubject final : public SensorPlugin {
 public:
  bool canSimulate() const override { return true; }

  SimulatedSession simulate(const ModelDescription& model, const json& subject, const std::string& where) const override {
    Generated g = generate(model, subject, where);
    SimulatedSession out;
    out.name = g.sim.id;
    const std::string data_name = g.sim.file_format == "lvm" ? "recording.lvm" : "recording.csv";
    const std::string data = g.sim.file_format == "lvm" ? lvmText(g) : csvText(g);
    g.session.files = {{data_name, g.sim.file_format, sha256Hex(data)}};
    std::vector<SessionFile> files;
    files.push_back({"session.json", sessionToJson(g.session).dump(2) + "\n"});
    files.push_back({data_name, data});
    files.push_back({"truth.json", truthJson(model, g).dump() + "\n"});
    if (g.sim.replay_csv) files.push_back({"joint_angles.csv", replayCsv(model, g)});
    out.files = files;
    out.summary = {{"subject", g.sim.id}, {"profile", g.sim.profile.name}, {"samples", g.t.size()},
                   {"duration_s", g.t.size() ? g.t[g.t.size() - 1] : 0.0}, {"touches", g.sim.touches.size()},
                   {"impact_speed_mps", g.sim.impact_speed_mps}, {"lengths_mm", g.sim.lengths}};
    return out;
  }

  /// The perfect sensor: the true joint angles of the simulation described by `options`.
  Recording read(const ModelDescription& model, const json& options, const std::string& where) const override {
    const Generated g = generate(model, options, where);
    Recording r;
    r.session = g.sim.id;
    r.subject = g.sim.id;
    if (g.sim.subject_info.stature_mm || g.sim.subject_info.club_length_mm) r.subject_info = g.sim.subject_info;
    if (g.sim.subject_info.stature_mm || g.sim.subject_info.club_length_mm) r.subject_info = g.sim.subject_info;
    r.model = model.name;
    for (const auto& joint : model.joints) r.joint_names.push_back(joint.name);
    for (const auto& tp : g.sim.touches) {
      Touch t;
      t.id = tp.spec.id;
      t.point = tp.spec.point;
      t.target_mm = tp.spec.position_mm;
      t.q = tp.q;
      t.q_spread = Eigen::VectorXd::Zero(model.dof());
      t.t_start_s = tp.used.start_s;
      t.t_end_s = tp.used.end_s;
      t.t_s = tp.used.centre();
      t.position_sigma_mm = tp.spec.position_sigma_mm;
      t.wrist_at_home = tp.spec.wrist_at_home;
      r.touches.push_back(t);
    }
    Truth truth;
    truth.lengths_mm = g.sim.lengths;
    truth.joint_offsets_rad = g.sim.q_zero;
    for (const auto& tp : g.sim.touches) truth.touch_q[tp.spec.id] = tp.q;
    if (g.sim.has_swing) {
      Swing s;
      s.id = g.sim.swing_id;
      std::vector<Eigen::Index> rows;
      for (Eigen::Index i = 0; i < g.t.size(); ++i) {
        if (g.sim.swing_window.contains(g.t[i])) rows.push_back(i);
      }
      s.t_s.resize(static_cast<Eigen::Index>(rows.size()));
      s.q.resize(static_cast<Eigen::Index>(rows.size()), model.dof());
      for (std::size_t k = 0; k < rows.size(); ++k) {
        s.t_s[static_cast<Eigen::Index>(k)] = g.t[rows[k]];
        s.q.row(static_cast<Eigen::Index>(k)) = g.q.row(rows[k]);
      }
      truth.swing_q[s.id] = s.q;
      truth.swing_impact_t_s[s.id] = g.sim.impact_t;
      truth.swing_impact_speed_mps[s.id] = g.sim.impact_speed_mps;
      r.swings.push_back(s);
    }
    for (const auto& ch : g.channels) truth.gyro_scales[ch.nominal.name] = ch.scale;
    r.ball_mm = g.sim.ball;
    r.truth = truth;
    return r;
  }
};

}  // namespace
}  // namespace kincal::sensors

KINCAL_PLUGIN(kincal::sensors::VirtualSubject, "sensor", "virtual_subject", "1.0.0",
              "simulated golfer with known truth: writes sessions (kincal simulate) or reads as a perfect sensor")
