/// @file
/// What a sensor delivers: touches (known points touched with the club's contact point, with the
/// joint angles measured there) and swings (joint angles over time), in the model's joints.
#pragma once

#include <Eigen/Core>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace kincal {

/// One touch: the subject holds the club's contact point still on a known rig point.
struct Touch {
  std::string id;                    ///< touch id in the session, e.g. "I1", "C3"
  std::string point;                 ///< rig point id, e.g. "P2"
  Eigen::Vector3d target_mm = Eigen::Vector3d::Zero();  ///< the point's position in the base frame, mm
  Eigen::VectorXd q;                 ///< joint angles (rad): the mean over the still window, size dof
  Eigen::VectorXd q_spread;          ///< their standard deviation over the window (rad); empty when unknown
  double t_s = 0.0;                  ///< centre of the still window, s
  double t_start_s = 0.0;            ///< still window start, s
  double t_end_s = 0.0;              ///< still window end, s
  double position_sigma_mm = 0.0;    ///< touch imprecision (1σ per axis, mm); 0 when unknown
  bool wrist_at_home = false;        ///< made with the wrist held at home (the four-DOF model's assumption)
  std::vector<std::string> flags;    ///< quality flags, e.g. "saturated"
  /// The still window as rows [first_sample, last_sample) of `Recording::gyro` (-1 when the
  /// recording has no gyro stream): where the integrator averages this touch's posture.
  long first_sample = -1;
  long last_sample = -1;
};

/// One swing: joint angles sampled over time.
struct Swing {
  std::string id;                    ///< e.g. "swing1"
  Eigen::VectorXd t_s;               ///< sample times, s (N)
  Eigen::MatrixXd q;                 ///< joint angles, rad (N × dof), row-major meaning: one row per sample
  std::vector<unsigned char> saturated;  ///< per sample: 1 when any channel saturated (N or empty)
  /// Per sample: 1 where the mount model was near-singular (the gyros hardly see some joint-rate
  /// combination, so the integrated angles from there on are unreliable); N or empty.
  std::vector<unsigned char> ill_conditioned;
  std::optional<int> impact_marker;  ///< sample index of an impact marker, when the recording has one
  /// Row of `Recording::gyro` of the swing's first sample (-1 when the recording has no gyro
  /// stream): the swing is rows [first_sample, first_sample + N) of the stream.
  long first_sample = -1;
};

/// The gyro rates of a whole session before integration, as a gyro sensor delivers them: what it
/// knows without the body's lengths (calibrated units, bias from the still windows, saturation).
/// The core's PostureIntegrator turns them into joint angles for given sensor parameters, so that
/// calibrate can estimate the sensors' own errors and the swing is read with the calibrated ones.
/// A still window a gyro stream's bias was taken from: its rows [first, last) and the time its
/// mean stands for (the window's centre).
struct BiasWindow {
  long first = 0;
  long last = 0;
  double centre_s = 0.0;
};

struct GyroStream {
  Eigen::VectorXd t_s;        ///< sample times, s (N, increasing)
  Eigen::MatrixXd omega;      ///< bias-corrected rate of each gyro about its mount's axis, rad/s (N × gyros)
  long zero_index = 0;        ///< the row at which the body is in the zero posture (the zero window's first)
  long zero_end = 0;          ///< one past the zero window's last row
  std::vector<unsigned char> saturated;  ///< per row: 1 when any gyro is at its limit (N)
  /// Per row and gyro, row-major (N × gyros): 1 where that gyro is at its limit; empty when the
  /// sensor does not say which (then `saturated` alone is known).
  std::vector<unsigned char> saturated_by_gyro;
  /// Per gyro: the white-noise 1σ of one sample's rate, rad/s, measured over the zero window
  /// (empty when unknown).
  Eigen::VectorXd rate_noise;
  /// The still windows the bias was estimated in, in time order (empty when the sensor does not
  /// say: then the zero window alone is assumed). With `bias_interpolated` the bias subtracted is
  /// linear in time between the windows' centres and constant before the first and after the last;
  /// otherwise the first window's mean holds throughout.
  std::vector<BiasWindow> bias_windows;
  bool bias_interpolated = false;
  /// Per gyro: the bias random walk, rad/s/√s, measured from how the window means wander beyond
  /// their own noise (empty or 0 when unknown).
  Eigen::VectorXd bias_walk;
  /// Per gyro: the full-scale rate, rad/s (0 = none known).
  Eigen::VectorXd limit;
  /// Returns to the zero posture between touches, as row ranges [first, last) (still windows in
  /// which the body is known to be in the zero posture again, up to the subject's repeatability).
  std::vector<std::pair<long, long>> zero_returns;
};

/// The known truth of a simulated session (absent for real recordings).
struct Truth {
  std::map<std::string, double> lengths_mm;   ///< body parameters by name
  Eigen::VectorXd joint_offsets_rad;          ///< gyro mounting offsets as joint zero offsets (may be empty)
  Eigen::VectorXd joint_scales;               ///< effective angle scale factors (may be empty)
  std::map<std::string, Eigen::VectorXd> touch_q;  ///< true posture at each touch, by touch id
  std::map<std::string, Eigen::MatrixXd> swing_q;  ///< true joint angles of each swing (N × dof)
  std::map<std::string, Eigen::MatrixXd> swing_club_head_mm;  ///< true club-head path (N × 3)
  /// True relative gain error of each gyro by gyro name: measured rate = (1 + e) · true rate.
  std::map<std::string, double> gyro_scales;
  /// True impact of each swing by swing id: time (s) and club-head speed (m/s) at impact.
  std::map<std::string, double> swing_impact_t_s;
  std::map<std::string, double> swing_impact_speed_mps;
};

/// A source file a recording was read from, for provenance.
struct SourceFile {
  std::string path;
  std::string sha256;  ///< hex digest of the file's bytes
};

/// Everything a sensor plugin delivers for one session.
/// What a session says about its subject (session.json `subject_info`, every field optional): the
/// stature the anthropometric prior can take (`"stature_mm": "session"`), the body mass, the
/// handedness and the club's grip-to-contact length. Informational apart from the stature.
struct SubjectInfo {
  std::optional<double> stature_mm;      ///< standing height, mm (1000..2500)
  std::optional<double> body_mass_kg;    ///< kg (20..300)
  std::string handedness;                ///< "right", "left", or "" when not given
  std::optional<double> club_length_mm;  ///< grip to contact point, mm (300..1400)
};

struct Recording {
  std::string session;                   ///< session name or path
  std::string subject;                   ///< subject id
  std::string model;                     ///< the model whose joints `q` refers to, e.g. "dh6"
  std::vector<std::string> joint_names;  ///< size dof
  std::vector<Touch> touches;
  std::vector<Swing> swings;
  std::optional<Eigen::Vector3d> ball_mm;  ///< ball position in the base frame, mm
  std::vector<std::string> flags;          ///< session-level quality flags
  std::vector<SourceFile> files;           ///< files read
  std::optional<Truth> truth;              ///< known truth, for simulated sessions
  std::optional<SubjectInfo> subject_info;  ///< the session's subject_info block, when it has one
  /// The gyro rates before integration (gyro sensors only): lets calibrate estimate the sensors'
  /// parameters and re-read the touches and the swing with them.
  std::optional<GyroStream> gyro;

  /// The touch with this id, or nullptr.
  const Touch* findTouch(const std::string& id) const {
    for (const auto& t : touches) {
      if (t.id == id) return &t;
    }
    return nullptr;
  }
};

}  // namespace kincal
