#include "kincal/session.hpp"

#include <cmath>
#include <initializer_list>
#include <limits>

#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/output_file.hpp"
#include "kincal/input_file.hpp"

using nlohmann::json;

namespace kincal {

namespace {

/// Marker values are compared with the marker channel's readings: within ±2^31 - 1.
constexpr long long kMaxMarker = 2147483647;
/// The highest sample rate a session may declare (1 MHz).
constexpr double kMaxSampleRateHz = 1e6;

struct TimingName {
  TouchTiming value;
  const char* name;
};
constexpr TimingName kTimingNames[] = {
    {TouchTiming::kMarker, "marker"}, {TouchTiming::kWindow, "window"}, {TouchTiming::kStillness, "stillness"}};

std::string typeName(const json& j) { return j.type_name(); }

std::string shortText(const json& j) {
  std::string s = j.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

/// Reads one document, naming `where` and the JSON pointer in every error.
class Reader {
 public:
  explicit Reader(std::string where) : where_(std::move(where)) {}

  [[noreturn]] void fail(const std::string& ptr, const std::string& what) const {
    throw ConfigError(where_ + ": " + (ptr.empty() ? std::string("/") : ptr) + ": " + what);
  }

  /// Checks `j` is an object (any keys).
  void anyObject(const json& j, const std::string& ptr) const {
    if (!j.is_object()) fail(ptr, "expected an object, got " + typeName(j));
  }
  /// Checks `j` is an object with only `allowed` keys and every `required` key.
  void object(const json& j, const std::string& ptr, std::initializer_list<const char*> allowed,
              std::initializer_list<const char*> required) const {
    if (!j.is_object()) fail(ptr, "expected an object, got " + typeName(j));
    for (const auto& item : j.items()) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || item.key() == a;
      if (!ok) {
        std::string known;
        for (const char* a : allowed) known += (known.empty() ? "" : ", ") + std::string(a);
        fail(ptr + "/" + item.key(), "unknown key; known: " + known);
      }
    }
    for (const char* r : required) {
      if (!j.contains(r)) fail(ptr + "/" + r, "missing (required)");
    }
  }

  double number(const json& j, const std::string& ptr) const {
    if (!j.is_number()) fail(ptr, "expected a number, got " + typeName(j) + " " + shortText(j));
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(ptr, "expected a finite number");
    return v;
  }
  double number(const json& parent, const std::string& ptr, const char* key, double fallback) const {
    return parent.contains(key) ? number(parent[key], ptr + "/" + key) : fallback;
  }
  double positive(const json& parent, const std::string& ptr, const char* key, double fallback) const {
    const double v = number(parent, ptr, key, fallback);
    if (!(v > 0)) fail(ptr + "/" + key, format("expected a positive number, got %.17g", v));
    return v;
  }
  /// A physical quantity in its documented range (kincal/checked.hpp).
  double quantity(const json& j, const std::string& ptr, const Quantity& q) const {
    double v = 0;
    const std::string problem = numberProblem(j, q, v);
    if (!problem.empty()) fail(ptr, problem);
    return v;
  }
  double quantity(const json& parent, const std::string& ptr, const char* key, const Quantity& q, double fallback) const {
    return parent.contains(key) ? quantity(parent[key], ptr + "/" + key, q) : fallback;
  }
  /// An integer in [min, max], checked before it is narrowed.
  long long integer(const json& j, const std::string& ptr, long long min, long long max) const {
    long long v = 0;
    const std::string problem = integerProblem(j, min, max, v);
    if (!problem.empty()) fail(ptr, problem);
    return v;
  }
  std::string string(const json& j, const std::string& ptr) const {
    if (!j.is_string()) fail(ptr, "expected a string, got " + typeName(j) + " " + shortText(j));
    return j.get<std::string>();
  }
  std::string nonEmpty(const json& j, const std::string& ptr) const {
    std::string s = string(j, ptr);
    if (s.empty()) fail(ptr, "expected a non-empty string");
    return s;
  }
  bool boolean(const json& parent, const std::string& ptr, const char* key, bool fallback) const {
    if (!parent.contains(key)) return fallback;
    if (!parent[key].is_boolean()) fail(ptr + "/" + key, "expected true or false, got " + shortText(parent[key]));
    return parent[key].get<bool>();
  }
  Eigen::Vector3d vector3(const json& j, const std::string& ptr) const {
    if (!j.is_array() || j.size() != 3) {
      fail(ptr, "expected 3 numbers (mm), got " + (j.is_array() ? std::to_string(j.size()) : typeName(j)));
    }
    return {quantity(j[0], ptr + "/0", kPositionMm), quantity(j[1], ptr + "/1", kPositionMm),
            quantity(j[2], ptr + "/2", kPositionMm)};
  }
  TimeWindow window(const json& j, const std::string& ptr) const {
    TimeWindow w;
    if (j.is_array()) {
      if (j.size() != 2) fail(ptr, format("expected [start_s, end_s], got %zu numbers", j.size()));
      w = {quantity(j[0], ptr + "/0", kTimeS), quantity(j[1], ptr + "/1", kTimeS)};
    } else {
      object(j, ptr, {"start_s", "end_s", "method"}, {"start_s", "end_s"});
      w = {quantity(j["start_s"], ptr + "/start_s", kTimeS), quantity(j["end_s"], ptr + "/end_s", kTimeS)};
    }
    if (!(w.end_s > w.start_s) || w.start_s < 0) {
      fail(ptr, format("expected 0 <= start_s < end_s, got %.17g .. %.17g", w.start_s, w.end_s));
    }
    return w;
  }
  Eigen::VectorXd vector(const json& j, const std::string& ptr, Eigen::Index n) const {
    if (!j.is_array() || (n >= 0 && static_cast<Eigen::Index>(j.size()) != n)) {
      fail(ptr, format("expected an array of %ld numbers, got ", static_cast<long>(n)) +
                    (j.is_array() ? std::to_string(j.size()) : typeName(j)));
    }
    Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
    for (std::size_t k = 0; k < j.size(); ++k) v[static_cast<Eigen::Index>(k)] = number(j[k], ptr + "/" + std::to_string(k));
    return v;
  }
  Eigen::MatrixXd matrix(const json& j, const std::string& ptr, Eigen::Index cols) const {
    if (!j.is_array()) fail(ptr, "expected an array of rows, got " + typeName(j));
    Eigen::MatrixXd m(static_cast<Eigen::Index>(j.size()), cols);
    for (std::size_t r = 0; r < j.size(); ++r) m.row(static_cast<Eigen::Index>(r)) = vector(j[r], ptr + "/" + std::to_string(r), cols).transpose();
    return m;
  }

 private:
  std::string where_;
};

json windowJson(const TimeWindow& w) { return json{{"start_s", w.start_s}, {"end_s", w.end_s}}; }
json vec3Json(const Eigen::Vector3d& v) { return json::array({v[0], v[1], v[2]}); }

}  // namespace

const char* toString(TouchTiming timing) {
  for (const auto& t : kTimingNames) {
    if (t.value == timing) return t.name;
  }
  return "?";
}

TouchTiming touchTimingFromString(const std::string& text) {
  for (const auto& t : kTimingNames) {
    if (text == t.name) return t.value;
  }
  throw InputError("touch time method: unknown method \"" + text + "\"; expected marker, window or stillness");
}

Session sessionFromJson(const json& j, const std::string& where) {
  const Reader r(where);
  r.object(j, "",
           {"schema_version", "subject", "model", "profile", "files", "sample_rate_hz", "channels", "marker_channel",
            "ignore_channels", "zero_posture", "touches", "swings", "ball_mm", "stillness", "replay", "truth", "notes",
            "zero_returns", "subject_info"},
           {"schema_version", "subject", "model", "files", "sample_rate_hz", "channels", "zero_posture", "touches"});
  Session s;
  const long long version = r.integer(j["schema_version"], "/schema_version", std::numeric_limits<long long>::min(),
                                      std::numeric_limits<long long>::max());
  if (version != kSessionSchemaVersion) {
    r.fail("/schema_version", format("unsupported schema version; expected %d, got %lld (hint: this kincal reads "
                                     "schema version %d sessions)",
                                     kSessionSchemaVersion, version, kSessionSchemaVersion));
  }
  s.schema_version = static_cast<int>(version);
  s.subject = r.nonEmpty(j["subject"], "/subject");
  s.model = r.nonEmpty(j["model"], "/model");
  if (j.contains("profile")) s.profile = r.string(j["profile"], "/profile");
  const json& files = j["files"];
  if (!files.is_array() || files.size() != 1) {
    r.fail("/files", "expected an array of exactly one sensor file, got " +
                         (files.is_array() ? std::to_string(files.size()) + " entries" : typeName(files)));
  }
  for (std::size_t k = 0; k < files.size(); ++k) {
    const std::string p = "/files/" + std::to_string(k);
    r.object(files[k], p, {"path", "format", "sha256"}, {"path"});
    SessionFileRef f;
    f.path = r.nonEmpty(files[k]["path"], p + "/path");
    if (files[k].contains("format")) {
      f.format = r.string(files[k]["format"], p + "/format");
    } else {
      const auto dot = f.path.rfind('.');
      f.format = dot == std::string::npos ? "" : f.path.substr(dot + 1);
    }
    if (f.format != "lvm" && f.format != "csv") {
      r.fail(p + "/format", "unknown sensor file format \"" + f.format + "\"; expected lvm or csv");
    }
    if (files[k].contains("sha256")) f.sha256 = r.string(files[k]["sha256"], p + "/sha256");
    s.files.push_back(f);
  }
  s.sample_rate_hz = r.positive(j, "", "sample_rate_hz", 0);
  if (s.sample_rate_hz > kMaxSampleRateHz) {
    r.fail("/sample_rate_hz", format("expected a rate in (0, %.17g] Hz, got %.17g", kMaxSampleRateHz, s.sample_rate_hz));
  }
  const json& channels = j["channels"];
  r.anyObject(channels, "/channels");  // any key is a channel name
  if (channels.empty()) r.fail("/channels", "expected at least one channel");
  for (const auto& item : channels.items()) {
    const std::string p = "/channels/" + item.key();
    const json& c = item.value();
    r.object(c, p, {"gyro", "values", "adc_bits", "vref_V", "v_zero_V", "sensitivity_mV_per_dps", "sign", "range_dps"},
             {"gyro", "v_zero_V", "sensitivity_mV_per_dps"});
    ChannelSpec ch;
    ch.name = item.key();
    ch.gyro = r.nonEmpty(c["gyro"], p + "/gyro");
    if (c.contains("values")) ch.values = r.string(c["values"], p + "/values");
    if (ch.values != "counts" && ch.values != "volts") {
      r.fail(p + "/values", "expected \"counts\" or \"volts\", got \"" + ch.values + "\"");
    }
    if (ch.values == "counts") {
      if (!c.contains("adc_bits")) r.fail(p + "/adc_bits", "missing (required for counts)");
      if (!c.contains("vref_V")) r.fail(p + "/vref_V", "missing (required for counts)");
    }
    if (c.contains("adc_bits")) {
      ch.adc_bits = static_cast<int>(r.integer(c["adc_bits"], p + "/adc_bits", 1, 32));
    }
    ch.vref_V = r.positive(c, p, "vref_V", ch.vref_V);
    ch.v_zero_V = r.number(c["v_zero_V"], p + "/v_zero_V");
    ch.sensitivity_mV_per_dps = r.positive(c, p, "sensitivity_mV_per_dps", 1.0);
    if (c.contains("sign")) {
      ch.sign = static_cast<int>(r.integer(c["sign"], p + "/sign", std::numeric_limits<int>::min(),
                                           std::numeric_limits<int>::max()));
      if (ch.sign != 1 && ch.sign != -1) r.fail(p + "/sign", format("expected 1 or -1, got %d", ch.sign));
    }
    ch.range_dps = r.number(c, p, "range_dps", 0.0);
    if (ch.range_dps < 0) r.fail(p + "/range_dps", "expected a rate >= 0 (0: ADC limits only)");
    for (const auto& other : s.channels) {
      if (other.gyro == ch.gyro) r.fail(p + "/gyro", "gyro \"" + ch.gyro + "\" is carried by channel \"" + other.name + "\" already");
    }
    s.channels.push_back(ch);
  }
  if (j.contains("marker_channel")) {
    s.marker_channel = r.string(j["marker_channel"], "/marker_channel");
    if (channels.contains(s.marker_channel)) r.fail("/marker_channel", "\"" + s.marker_channel + "\" is a gyro channel");
  }
  if (j.contains("ignore_channels")) {
    const json& ig = j["ignore_channels"];
    if (!ig.is_array()) r.fail("/ignore_channels", "expected an array of channel names");
    for (std::size_t k = 0; k < ig.size(); ++k) s.ignore_channels.push_back(r.string(ig[k], "/ignore_channels/" + std::to_string(k)));
  }
  s.zero_posture = r.window(j["zero_posture"], "/zero_posture");

  const json& touches = j["touches"];
  if (!touches.is_array()) r.fail("/touches", "expected an array, got " + typeName(touches));
  for (std::size_t k = 0; k < touches.size(); ++k) {
    const std::string p = "/touches/" + std::to_string(k);
    const json& t = touches[k];
    r.object(t, p, {"id", "point", "position_mm", "time", "wrist_at_home", "position_sigma_mm"}, {"id", "position_mm", "time"});
    TouchSpec ts;
    ts.id = r.nonEmpty(t["id"], p + "/id");
    for (const auto& other : s.touches) {
      if (other.id == ts.id) r.fail(p + "/id", "duplicate touch id \"" + ts.id + "\"");
    }
    ts.point = t.contains("point") ? r.nonEmpty(t["point"], p + "/point") : ts.id;
    ts.position_mm = r.vector3(t["position_mm"], p + "/position_mm");
    const json& time = t["time"];
    const std::string tp = p + "/time";
    if (!time.is_object() || !time.contains("method")) r.fail(tp + "/method", "missing (marker, window or stillness)");
    const std::string method = r.string(time["method"], tp + "/method");
    try {
      ts.timing = touchTimingFromString(method);
    } catch (const InputError&) {
      r.fail(tp + "/method", "unknown method \"" + method + "\"; expected marker, window or stillness");
    }
    switch (ts.timing) {
      case TouchTiming::kMarker:
        r.object(time, tp, {"method", "value"}, {});
        if (s.marker_channel.empty()) r.fail(tp + "/method", "a marker touch needs /marker_channel");
        ts.marker_value = time.contains("value") ? static_cast<int>(r.integer(time["value"], tp + "/value", -kMaxMarker, kMaxMarker))
                                                 : static_cast<int>(k + 1);
        if (ts.marker_value == 0) r.fail(tp + "/value", "expected a non-zero marker value (0 means no touch)");
        for (std::size_t o = 0; o < s.touches.size(); ++o) {
          if (s.touches[o].timing == TouchTiming::kMarker && s.touches[o].marker_value == ts.marker_value) {
            r.fail(tp + "/value", format("marker value %d is touch \"%s\"'s (/touches/%zu) already; expected one value "
                                         "per touch", ts.marker_value, s.touches[o].id.c_str(), o));
          }
        }
        break;
      case TouchTiming::kWindow:
        ts.window = r.window(time, tp);
        for (std::size_t o = s.touches.size(); o-- > 0;) {
          if (s.touches[o].timing != TouchTiming::kWindow) continue;
          const TimeWindow& before = s.touches[o].window;
          if (ts.window.start_s <= before.end_s) {
            r.fail(tp + "/start_s", format("touch windows must follow each other in time and not overlap; expected "
                                           "start_s > %.17g (the end of touch \"%s\", /touches/%zu), got %.17g",
                                           before.end_s, s.touches[o].id.c_str(), o, ts.window.start_s));
          }
          break;
        }
        break;
      case TouchTiming::kStillness:
        r.object(time, tp, {"method"}, {});
        break;
    }
    ts.wrist_at_home = r.boolean(t, p, "wrist_at_home", false);
    ts.position_sigma_mm = r.quantity(t, p, "position_sigma_mm", kSigmaMm, 0.0);
    s.touches.push_back(ts);
  }
  if (j.contains("swings")) {
    const json& swings = j["swings"];
    if (!swings.is_array()) r.fail("/swings", "expected an array, got " + typeName(swings));
    for (std::size_t k = 0; k < swings.size(); ++k) {
      const std::string p = "/swings/" + std::to_string(k);
      r.object(swings[k], p, {"id", "start_s", "end_s"}, {"id", "start_s", "end_s"});
      SwingSpec sw;
      sw.id = r.nonEmpty(swings[k]["id"], p + "/id");
      for (std::size_t o = 0; o < s.swings.size(); ++o) {
        if (s.swings[o].id == sw.id) r.fail(p + "/id", format("duplicate swing id \"%s\" (/swings/%zu)", sw.id.c_str(), o));
      }
      sw.window = r.window(json{{"start_s", swings[k]["start_s"]}, {"end_s", swings[k]["end_s"]}}, p);
      s.swings.push_back(sw);
    }
  }
  if (j.contains("ball_mm")) s.ball_mm = r.vector3(j["ball_mm"], "/ball_mm");
  if (j.contains("stillness")) {
    const json& st = j["stillness"];
    r.object(st, "/stillness", {"threshold_dps", "min_duration_s", "smoothing_s", "margin_s"}, {});
    s.stillness.threshold_dps = r.positive(st, "/stillness", "threshold_dps", s.stillness.threshold_dps);
    s.stillness.min_duration_s = r.positive(st, "/stillness", "min_duration_s", s.stillness.min_duration_s);
    s.stillness.smoothing_s = r.positive(st, "/stillness", "smoothing_s", s.stillness.smoothing_s);
    s.stillness.margin_s = r.number(st, "/stillness", "margin_s", s.stillness.margin_s);
    if (s.stillness.margin_s < 0) r.fail("/stillness/margin_s", "expected a time >= 0");
  }
  if (j.contains("replay")) {
    const json& rp = j["replay"];
    r.object(rp, "/replay", {"file", "touch_windows"}, {"file"});
    ReplaySpec spec;
    spec.file = r.nonEmpty(rp["file"], "/replay/file");
    if (rp.contains("touch_windows")) {
      r.anyObject(rp["touch_windows"], "/replay/touch_windows");
      for (const auto& item : rp["touch_windows"].items()) {
        spec.touch_windows[item.key()] = r.window(item.value(), "/replay/touch_windows/" + item.key());
      }
    }
    s.replay = spec;
  }
  if (j.contains("truth")) s.truth = r.string(j["truth"], "/truth");
  if (j.contains("zero_returns")) {
    const json& zr = j["zero_returns"];
    if (!zr.is_array()) r.fail("/zero_returns", "expected an array of {\"start_s\", \"end_s\"}, got " + typeName(zr));
    for (std::size_t k = 0; k < zr.size(); ++k) {
      const std::string p = "/zero_returns/" + std::to_string(k);
      r.object(zr[k], p, {"start_s", "end_s"}, {"start_s", "end_s"});
      const TimeWindow w = r.window(zr[k], p);
      if (k == 0 && w.start_s < s.zero_posture.end_s) {
        r.fail(p, format("a return to the zero posture must come after the zero window; expected start_s >= %.17g, "
                         "got %.17g",
                         s.zero_posture.end_s, w.start_s));
      }
      if (k > 0 && w.start_s <= s.zero_returns.back().end_s) {
        r.fail(p, format("windows must increase and not overlap; expected start_s > %.17g (the end of "
                         "/zero_returns/%zu), got %.17g",
                         s.zero_returns.back().end_s, k - 1, w.start_s));
      }
      s.zero_returns.push_back(w);
    }
  }
  if (j.contains("subject_info")) {
    const json& si = j["subject_info"];
    const std::string p = "/subject_info";
    r.object(si, p, {"stature_mm", "body_mass_kg", "handedness", "club_length_mm"}, {});
    SubjectInfo info;
    if (si.contains("stature_mm")) {
      info.stature_mm = r.quantity(si["stature_mm"], p + "/stature_mm", Quantity{kMinStatureMm, kMaxStatureMm, "mm"});
    }
    if (si.contains("body_mass_kg")) {
      info.body_mass_kg = r.quantity(si["body_mass_kg"], p + "/body_mass_kg", Quantity{kMinBodyMassKg, kMaxBodyMassKg, "kg"});
    }
    if (si.contains("handedness")) {
      info.handedness = r.string(si["handedness"], p + "/handedness");
      if (info.handedness != "right" && info.handedness != "left") {
        r.fail(p + "/handedness", "expected \"right\" or \"left\", got \"" + info.handedness + "\"");
      }
    }
    if (si.contains("club_length_mm")) {
      info.club_length_mm =
          r.quantity(si["club_length_mm"], p + "/club_length_mm", Quantity{kMinClubLengthMm, kMaxClubLengthMm, "mm"});
    }
    s.subject_info = info;
  }
  return s;
}

double sessionStature(const Recording& recording, const std::string& pointer) {
  if (!recording.subject_info || !recording.subject_info->stature_mm) {
    throw ConfigError(recording.session + ": /subject_info/stature_mm: missing (the prior's stature comes from the "
                      "session: " + pointer + " is \"session\" or not given; hint: add \"subject_info\": "
                      "{\"stature_mm\": ...} to the session, or give the stature in mm in the config)");
  }
  return *recording.subject_info->stature_mm;
}

void checkWindowsInRecording(const Session& session, double first_t_s, double last_t_s, const std::string& where) {
  const Reader r(where);
  auto check = [&](const TimeWindow& w, const std::string& ptr) {
    if (w.start_s < first_t_s || w.end_s > last_t_s) {
      r.fail(ptr, format("the window %.17g..%.17g s lies outside the recording; expected inside %.17g..%.17g s",
                         w.start_s, w.end_s, first_t_s, last_t_s));
    }
  };
  check(session.zero_posture, "/zero_posture");
  for (std::size_t k = 0; k < session.zero_returns.size(); ++k) {
    check(session.zero_returns[k], "/zero_returns/" + std::to_string(k));
  }
}

json sessionToJson(const Session& s) {
  json j;
  j["schema_version"] = s.schema_version;
  j["subject"] = s.subject;
  j["model"] = s.model;
  if (!s.profile.empty()) j["profile"] = s.profile;
  j["files"] = json::array();
  for (const auto& f : s.files) {
    json fj = {{"path", f.path}, {"format", f.format}};
    if (!f.sha256.empty()) fj["sha256"] = f.sha256;
    j["files"].push_back(fj);
  }
  j["sample_rate_hz"] = s.sample_rate_hz;
  j["channels"] = json::object();
  for (const auto& c : s.channels) {
    json cj = {{"gyro", c.gyro}, {"values", c.values}, {"v_zero_V", c.v_zero_V},
               {"sensitivity_mV_per_dps", c.sensitivity_mV_per_dps}, {"sign", c.sign}, {"range_dps", c.range_dps}};
    if (c.values == "counts") {
      cj["adc_bits"] = c.adc_bits;
      cj["vref_V"] = c.vref_V;
    }
    j["channels"][c.name] = cj;
  }
  if (!s.marker_channel.empty()) j["marker_channel"] = s.marker_channel;
  if (!s.ignore_channels.empty()) j["ignore_channels"] = s.ignore_channels;
  j["zero_posture"] = windowJson(s.zero_posture);
  j["touches"] = json::array();
  for (const auto& t : s.touches) {
    json tj = {{"id", t.id}, {"point", t.point}, {"position_mm", vec3Json(t.position_mm)}};
    json time = {{"method", toString(t.timing)}};
    if (t.timing == TouchTiming::kMarker) time["value"] = t.marker_value;
    if (t.timing == TouchTiming::kWindow) {
      time["start_s"] = t.window.start_s;
      time["end_s"] = t.window.end_s;
    }
    tj["time"] = time;
    tj["wrist_at_home"] = t.wrist_at_home;
    if (t.position_sigma_mm > 0) tj["position_sigma_mm"] = t.position_sigma_mm;
    j["touches"].push_back(tj);
  }
  j["swings"] = json::array();
  for (const auto& sw : s.swings) j["swings"].push_back({{"id", sw.id}, {"start_s", sw.window.start_s}, {"end_s", sw.window.end_s}});
  if (s.ball_mm) j["ball_mm"] = vec3Json(*s.ball_mm);
  j["stillness"] = {{"threshold_dps", s.stillness.threshold_dps}, {"min_duration_s", s.stillness.min_duration_s},
                    {"smoothing_s", s.stillness.smoothing_s}, {"margin_s", s.stillness.margin_s}};
  if (s.replay) {
    json rp = {{"file", s.replay->file}, {"touch_windows", json::object()}};
    for (const auto& [id, w] : s.replay->touch_windows) rp["touch_windows"][id] = json::array({w.start_s, w.end_s});
    j["replay"] = rp;
  }
  if (!s.truth.empty()) j["truth"] = s.truth;
  if (!s.zero_returns.empty()) {
    j["zero_returns"] = json::array();
    for (const auto& w : s.zero_returns) j["zero_returns"].push_back(windowJson(w));
  }
  if (s.subject_info) {
    json si = json::object();
    if (s.subject_info->stature_mm) si["stature_mm"] = *s.subject_info->stature_mm;
    if (s.subject_info->body_mass_kg) si["body_mass_kg"] = *s.subject_info->body_mass_kg;
    if (!s.subject_info->handedness.empty()) si["handedness"] = s.subject_info->handedness;
    if (s.subject_info->club_length_mm) si["club_length_mm"] = *s.subject_info->club_length_mm;
    j["subject_info"] = si;
  }
  return j;
}

std::string readFileBytes(const std::string& path) { return readInputFile(path); }

Session readSession(const std::string& path) { return sessionFromJson(readJsonFile(path, "a session.json"), path); }

Truth truthFromJson(const json& j, const std::string& where) {
  const Reader r(where);
  r.object(j, "", {"schema_version", "subject", "model", "lengths_mm", "joint_offsets_rad", "joint_scales", "touches", "swings",
                   "sensor", "notes", "zero_returns"},
           {"schema_version", "lengths_mm"});
  Truth t;
  if (r.integer(j["schema_version"], "/schema_version", std::numeric_limits<long long>::min(),
                std::numeric_limits<long long>::max()) != kSessionSchemaVersion) {
    r.fail("/schema_version", format("unsupported schema version; expected %d", kSessionSchemaVersion));
  }
  r.anyObject(j["lengths_mm"], "/lengths_mm");
  for (const auto& item : j["lengths_mm"].items()) t.lengths_mm[item.key()] = r.number(item.value(), "/lengths_mm/" + item.key());
  if (j.contains("joint_offsets_rad")) t.joint_offsets_rad = r.vector(j["joint_offsets_rad"], "/joint_offsets_rad", -1);
  if (j.contains("joint_scales")) t.joint_scales = r.vector(j["joint_scales"], "/joint_scales", -1);
  if (j.contains("touches")) {
    const json& ts = j["touches"];
    if (!ts.is_array()) r.fail("/touches", "expected an array");
    for (std::size_t k = 0; k < ts.size(); ++k) {
      const std::string p = "/touches/" + std::to_string(k);
      if (!ts[k].is_object() || !ts[k].contains("id") || !ts[k].contains("q")) r.fail(p, "expected an object with id and q");
      t.touch_q[r.string(ts[k]["id"], p + "/id")] = r.vector(ts[k]["q"], p + "/q", -1);
    }
  }
  if (j.contains("swings")) {
    const json& sw = j["swings"];
    if (!sw.is_array()) r.fail("/swings", "expected an array");
    for (std::size_t k = 0; k < sw.size(); ++k) {
      const std::string p = "/swings/" + std::to_string(k);
      if (!sw[k].is_object() || !sw[k].contains("id") || !sw[k].contains("q")) r.fail(p, "expected an object with id, q");
      const std::string id = r.string(sw[k]["id"], p + "/id");
      const json& q = sw[k]["q"];
      const Eigen::Index dof = q.is_array() && !q.empty() && q[0].is_array() ? static_cast<Eigen::Index>(q[0].size()) : 0;
      t.swing_q[id] = r.matrix(q, p + "/q", dof);
      if (sw[k].contains("club_head_mm")) t.swing_club_head_mm[id] = r.matrix(sw[k]["club_head_mm"], p + "/club_head_mm", 3);
      if (sw[k].contains("impact")) {
        const json& im = sw[k]["impact"];
        r.anyObject(im, p + "/impact");
        if (im.contains("t_s")) t.swing_impact_t_s[id] = r.number(im["t_s"], p + "/impact/t_s");
        if (im.contains("speed_mps")) {
          const double v = r.number(im["speed_mps"], p + "/impact/speed_mps");
          if (v < 0) r.fail(p + "/impact/speed_mps", format("expected a speed >= 0 (m/s), got %.17g", v));
          t.swing_impact_speed_mps[id] = v;
        }
      }
    }
  }
  if (j.contains("sensor")) {
    const json& sensor = j["sensor"];
    r.anyObject(sensor, "/sensor");
    if (sensor.contains("channels")) {
      const json& chs = sensor["channels"];
      if (!chs.is_array()) r.fail("/sensor/channels", "expected an array, got " + typeName(chs));
      for (std::size_t k = 0; k < chs.size(); ++k) {
        const std::string p = "/sensor/channels/" + std::to_string(k);
        r.anyObject(chs[k], p);
        if (!chs[k].contains("scale_error")) continue;
        if (!chs[k].contains("gyro")) r.fail(p + "/gyro", "missing (the gyro the scale_error belongs to)");
        const std::string gyro = r.nonEmpty(chs[k]["gyro"], p + "/gyro");
        if (t.gyro_scales.count(gyro)) r.fail(p + "/gyro", "duplicate gyro \"" + gyro + "\"");
        const double e = r.number(chs[k]["scale_error"], p + "/scale_error");
        if (!(e > -1.0)) r.fail(p + "/scale_error", format("expected a relative gain error > -1, got %.17g", e));
        t.gyro_scales[gyro] = e;
      }
    }
  }
  if (j.contains("zero_returns")) {
    // Checked for shape; Truth has no field for them yet (their windows are in session.json).
    const json& zr = j["zero_returns"];
    if (!zr.is_array()) r.fail("/zero_returns", "expected an array, got " + typeName(zr));
    double previous_end = -1.0;
    for (std::size_t k = 0; k < zr.size(); ++k) {
      const std::string p = "/zero_returns/" + std::to_string(k);
      r.object(zr[k], p, {"start_s", "end_s", "q"}, {"start_s", "end_s", "q"});
      const TimeWindow w = r.window(json{{"start_s", zr[k]["start_s"]}, {"end_s", zr[k]["end_s"]}}, p);
      if (w.start_s <= previous_end) {
        r.fail(p + "/start_s", format("windows must increase and not overlap; expected > %.17g, got %.17g", previous_end,
                                      w.start_s));
      }
      previous_end = w.end_s;
      const Eigen::VectorXd q = r.vector(zr[k]["q"], p + "/q", -1);
      if (t.joint_offsets_rad.size() > 0 && q.size() != t.joint_offsets_rad.size()) {
        r.fail(p + "/q", format("expected %ld joint angles (as /joint_offsets_rad), got %ld",
                                static_cast<long>(t.joint_offsets_rad.size()), static_cast<long>(q.size())));
      }
    }
  }
  return t;
}

}  // namespace kincal
