/// @file
/// The session format (docs/dataset-format.md): `session.json` describes one recording session —
/// subject, sensor files, channel map with per-channel ADC calibration, sample rate, zero-posture
/// window, touch sequence, swings, ball — and `truth.json` holds the truth of a simulated one.
/// Parsing checks every field; every error starts with `<file>: <JSON pointer>: `.
#pragma once

#include <Eigen/Core>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "kincal/recording.hpp"

namespace kincal {

/// The schema_version this kincal reads and writes.
inline constexpr int kSessionSchemaVersion = 1;

/// A closed time interval, s.
struct TimeWindow {
  double start_s = 0.0;
  double end_s = 0.0;
  double centre() const { return 0.5 * (start_s + end_s); }
  bool contains(double t) const { return t >= start_s && t <= end_s; }
};

/// One gyro channel of the sensor file and how to turn its values into a rate:
/// `volts = counts · vref / 2^bits` (or the value itself when `values` is "volts"),
/// `rate (°/s) = sign · (volts − v_zero) / (sensitivity / 1000)`.
struct ChannelSpec {
  std::string name;                     ///< column name in the sensor file
  std::string gyro;                     ///< the model GyroMount it carries (by name)
  std::string values = "counts";        ///< "counts" (ADC counts) or "volts"
  int adc_bits = 16;                    ///< ADC resolution
  double vref_V = 3.3;                  ///< ADC reference voltage: counts 0..2^bits−1 span 0..vref
  double v_zero_V = 1.65;               ///< zero-rate output voltage (nominal; the bias is re-estimated)
  double sensitivity_mV_per_dps = 1.0;  ///< mV per °/s
  int sign = 1;                         ///< +1 or −1: the gyro's positive sense against its axis
  double range_dps = 0.0;               ///< the gyro's full-scale rate (saturation), °/s; 0 = ADC limits only
};

/// How a touch's still window is found.
enum class TouchTiming { kMarker, kWindow, kStillness };
/// "marker", "window", "stillness".
const char* toString(TouchTiming timing);
/// Parses "marker", "window", "stillness"; throws InputError naming the known values otherwise.
TouchTiming touchTimingFromString(const std::string& text);

/// One touch of the sequence.
struct TouchSpec {
  std::string id;                                     ///< e.g. "I1", "C3"
  std::string point;                                  ///< rig point id
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();  ///< rig point in the base frame, mm
  TouchTiming timing = TouchTiming::kStillness;       ///< how the still window is found
  TimeWindow window;                                  ///< kWindow: the still window
  int marker_value = 0;                               ///< kMarker: the marker channel's value during the hold
  bool wrist_at_home = false;                         ///< made with the wrist held at home
  double position_sigma_mm = 0.0;                     ///< touch imprecision, 1σ per axis, mm (0 unknown)
};

/// One swing: a time window of the recording.
struct SwingSpec {
  std::string id;
  TimeWindow window;
};

/// Stillness detection: a stretch is still when every channel's bias-corrected rate, averaged over
/// `smoothing_s`, stays below `threshold_dps` for at least `min_duration_s`; `margin_s` is cut from
/// both ends of every still window (detected or given) before it is used.
struct StillnessSpec {
  double threshold_dps = 3.0;
  double min_duration_s = 0.5;
  double smoothing_s = 0.1;
  double margin_s = 0.2;
};

/// A sensor file of the session.
struct SessionFileRef {
  std::string path;    ///< relative to the session folder
  std::string format;  ///< "lvm" or "csv"
  std::string sha256;  ///< hex digest; checked when not empty
};

/// A joint-angle table for `file_replay`: a CSV (time + one column per joint, rad) and the still
/// window of each touch in it.
struct ReplaySpec {
  std::string file;                               ///< relative to the session folder
  std::map<std::string, TimeWindow> touch_windows;  ///< by touch id
};

/// Everything `session.json` says.
struct Session {
  int schema_version = kSessionSchemaVersion;
  std::string subject;
  std::string model;                      ///< the model the channel map's gyros belong to
  std::string profile;                    ///< sensor profile, informational ("analog_rate_gyro", …)
  std::vector<SessionFileRef> files;      ///< exactly one sensor file in this version
  double sample_rate_hz = 0.0;
  std::vector<ChannelSpec> channels;      ///< in the order of the model's gyros
  std::string marker_channel;             ///< "" when none
  std::vector<std::string> ignore_channels;  ///< file channels that are neither gyros nor the marker
  TimeWindow zero_posture;
  std::vector<TouchSpec> touches;
  std::vector<SwingSpec> swings;
  std::optional<Eigen::Vector3d> ball_mm;
  StillnessSpec stillness;
  std::optional<ReplaySpec> replay;
  std::string truth;                      ///< truth file ("truth.json"), "" for real recordings
  /// Drift-control protocol: still windows in which the subject is back in the zero posture (the
  /// same q0 as the zero window, up to their repeatability), after the zero window, increasing and
  /// non-overlapping. Empty when the session has none (the key is then not written).
  std::vector<TimeWindow> zero_returns;
  /// The subject's stature, body mass, handedness and club length; absent when not given.
  std::optional<SubjectInfo> subject_info;
};

/// Parses and checks a session document. `where` (the file name) prefixes every error, followed by
/// the JSON pointer: `s01/session.json: /touches/2/position_mm: expected 3 numbers (mm), got 2`.
/// Unknown keys are errors. Throws ConfigError.
Session sessionFromJson(const nlohmann::json& j, const std::string& where);
/// The document `sessionFromJson` reads (keys sorted; numbers shortest round-trip).
nlohmann::json sessionToJson(const Session& session);
/// Reads and parses `path`. Throws IoError when unreadable, ConfigError on bad JSON or content.
Session readSession(const std::string& path);

/// The ranges `subject_info` accepts (the stature's and the club's are those of the
/// anthropometric prior, kincal/anthropometry.hpp).
inline constexpr double kMinStatureMm = 1000.0, kMaxStatureMm = 2500.0;
inline constexpr double kMinBodyMassKg = 20.0, kMaxBodyMassKg = 300.0;
inline constexpr double kMinClubLengthMm = 300.0, kMaxClubLengthMm = 1400.0;

/// The prior's stature when the config asks for the session's (`"stature_mm": "session"`): the
/// recording's `subject_info.stature_mm`. Throws ConfigError `<session>: /subject_info/stature_mm:
/// missing (<pointer> takes the stature from the session)` when the session gives none; `pointer`
/// is the config key that asked (e.g. "/identify/prior/stature_mm").
double sessionStature(const Recording& recording, const std::string& pointer);

/// Checks the session's windows that must lie inside the recording — the zero posture and every
/// `zero_returns` window — against the recording's time span [first_t_s, last_t_s] (what only a
/// reader of the sensor file knows). Throws ConfigError `<where>: /zero_returns/<k>: …` naming
/// the window and the span.
void checkWindowsInRecording(const Session& session, double first_t_s, double last_t_s, const std::string& where);

/// The truth of a simulated session as `truth.json` holds it.
/// Parses truth.json (see docs/dataset-format.md). Throws ConfigError naming `where` and the pointer.
Truth truthFromJson(const nlohmann::json& j, const std::string& where);

/// Reads a whole file as bytes through readInputFile (regular files only, within the input size
/// limit; kincal/input_file.hpp). Throws IoError naming the file.
std::string readFileBytes(const std::string& path);

}  // namespace kincal
