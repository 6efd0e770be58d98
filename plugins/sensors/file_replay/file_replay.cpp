// file_replay: recorded joint angles into a Recording — CSV joint-angle tables (a session's
// `replay` table, or any table with a time column and one column per joint, rad) and HDF5 files in
// kincal's layout (/trajectory/t, /trajectory/q, /input/touches/{ids, targets, q, q_spread, t}),
// kincal's own result files included. The HDF5 C API is linked into this plugin alone.
#include <hdf5.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../common/sensor_common.hpp"
#include "kincal/checked.hpp"
#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/hdf5_strings.hpp"
#include "kincal/input_file.hpp"
#include "kincal/isolated.hpp"
#include "kincal/lvm.hpp"
#include "kincal/results.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/session.hpp"
#include "kincal/sha256.hpp"

using nlohmann::json;
namespace fs = std::filesystem;

namespace kincal::sensors {
namespace {

// ---------------------------------------------------------------------------------------------
// HDF5 (C API): move-only handles, every call checked, errors with the file, object and stack
// ---------------------------------------------------------------------------------------------

herr_t collectError(unsigned n, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::string*>(data);
  *out += format("%s#%u %s(): %s", out->empty() ? "" : "; ", n, e->func_name ? e->func_name : "?", e->desc ? e->desc : "?");
  return 0;
}

std::string errorStack() {
  std::string out;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_DOWNWARD, collectError, &out);
  H5Eclear2(H5E_DEFAULT);
  return out.empty() ? "no HDF5 error stack" : out;
}

class Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  Handle() = default;
  Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  Handle(Handle&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = -1;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  ~Handle() { reset(); }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  void reset() {
    if (id_ >= 0 && closer_) closer_(id_);
    id_ = -1;
  }
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

/// How many values a dataset may declare: they must fit in the file (unless compressed) and in
/// memory within the input size limit (kincal/input_file.hpp); checked before anything is allocated.
void checkDeclaredSize(const std::string& path, const std::string& object, hid_t ds, hid_t type, const hsize_t* dims,
                       int rank, std::uint64_t file_bytes) {
  double count = 1;
  std::string shape;
  for (int k = 0; k < rank; ++k) {
    count *= static_cast<double>(dims[k]);
    shape += (shape.empty() ? "" : " x ") + std::to_string(dims[k]);
  }
  const double element = static_cast<double>(std::max<std::size_t>(H5Tget_size(type), 1));
  bool filtered = false;
  const hid_t plist = H5Dget_create_plist(ds);
  if (plist >= 0) {
    filtered = H5Pget_nfilters(plist) > 0;
    H5Pclose(plist);
  }
  if (!filtered && count * element > static_cast<double>(file_bytes)) {
    throw InputError(path + ": " + object + format(": declares %s values (%.0f bytes), more than the whole file holds "
                                                   "(%llu bytes); expected a dataset the file contains (a damaged or "
                                                   "forged file?)",
                                                   shape.c_str(), count * element,
                                                   static_cast<unsigned long long>(file_bytes)));
  }
  const std::uint64_t limit = maxInputBytes();
  if (count * std::max(element, 8.0) > static_cast<double>(limit)) {
    throw InputError(path + ": " + object + format(": declares %s values, more than the input size limit of %llu bytes "
                                                   "(hint: set KINCAL_MAX_INPUT_BYTES to raise it)",
                                                   shape.c_str(), static_cast<unsigned long long>(limit)));
  }
}

class H5File {
 public:
  explicit H5File(const std::string& path) : path_(path), bytes_(inputFileSize(path, "an HDF5 file")) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    if (H5Fis_hdf5(path.c_str()) <= 0) {
      H5Eclear2(H5E_DEFAULT);
      throw IoError(path + ": not an HDF5 file or not readable");
    }
    file_ = Handle(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!file_.valid()) throw IoError(path + ": cannot open: " + errorStack());
  }

  bool exists(const std::string& object) const {
    // Check every prefix: H5Lexists fails on a missing intermediate group.
    std::size_t pos = 0;
    while ((pos = object.find('/', pos + 1)) != std::string::npos) {
      if (H5Lexists(file_.get(), object.substr(0, pos).c_str(), H5P_DEFAULT) <= 0) return false;
    }
    return H5Lexists(file_.get(), object.c_str(), H5P_DEFAULT) > 0;
  }

  /// A 1-D or 2-D double dataset as rows × cols (1-D: n × 1).
  Eigen::MatrixXd matrix(const std::string& object) const {
    Handle ds(H5Dopen2(file_.get(), object.c_str(), H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) throw IoError(path_ + ": " + object + ": cannot open dataset: " + errorStack());
    Handle space(H5Dget_space(ds.get()), H5Sclose);
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 1 || rank > 2) throw InputError(path_ + ": " + object + format(": expected a 1-D or 2-D dataset, got rank %d", rank));
    hsize_t dims[2] = {0, 1};
    H5Sget_simple_extent_dims(space.get(), dims, nullptr);
    Handle type(H5Dget_type(ds.get()), H5Tclose);
    checkDeclaredSize(path_, object, ds.get(), type.get(), dims, rank, bytes_);
    // Read row-major into a row-major buffer, then copy.
    std::vector<double> buffer(static_cast<std::size_t>(dims[0] * dims[1]));
    if (!buffer.empty() && H5Dread(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) {
      throw IoError(path_ + ": " + object + ": cannot read as doubles: " + errorStack());
    }
    Eigen::MatrixXd m(static_cast<Eigen::Index>(dims[0]), static_cast<Eigen::Index>(dims[1]));
    for (hsize_t r = 0; r < dims[0]; ++r) {
      for (hsize_t c = 0; c < dims[1]; ++c) m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(c)) = buffer[r * dims[1] + c];
    }
    return m;
  }

  /// A 1-D string dataset (variable- or fixed-length).
  std::vector<std::string> strings(const std::string& object) const {
    Handle ds(H5Dopen2(file_.get(), object.c_str(), H5P_DEFAULT), H5Dclose);
    if (!ds.valid()) throw IoError(path_ + ": " + object + ": cannot open dataset: " + errorStack());
    Handle type(H5Dget_type(ds.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_STRING) throw InputError(path_ + ": " + object + ": expected strings");
    Handle space(H5Dget_space(ds.get()), H5Sclose);
    if (H5Sget_simple_extent_ndims(space.get()) != 1) throw InputError(path_ + ": " + object + ": expected a 1-D dataset of strings");
    hsize_t n = 0;
    H5Sget_simple_extent_dims(space.get(), &n, nullptr);
    checkDeclaredSize(path_, object, ds.get(), type.get(), &n, 1, bytes_);
    std::vector<std::string> out;
    if (H5Tis_variable_str(type.get()) > 0) {
      out = readVariableLengthStrings(path_, ds.get(), false, static_cast<std::size_t>(n), object);
    } else {
      const std::size_t size = H5Tget_size(type.get());
      std::vector<char> raw(static_cast<std::size_t>(n) * size);
      if (n > 0 && H5Dread(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()) < 0) {
        throw IoError(path_ + ": " + object + ": cannot read strings: " + errorStack());
      }
      for (hsize_t k = 0; k < n; ++k) {
        std::string s(raw.data() + k * size, size);
        s.resize(s.find('\0') == std::string::npos ? s.size() : s.find('\0'));
        while (!s.empty() && s.back() == ' ') s.pop_back();
        out.push_back(s);
      }
    }
    return out;
  }

 private:
  std::string path_;
  std::uint64_t bytes_;
  Handle file_;
};

/// The objects file_replay reads, read by H5File in a child process (kincal/isolated.hpp: a file
/// that crashes libhdf5 becomes an error naming it) and handed over as a tree.
class Hdf5Objects {
 public:
  explicit Hdf5Objects(const std::string& path) {
    const std::string bytes = runInChild(
        [&] {
          const H5File h5(path);
          ResultGroup tree;
          for (const char* object : {"/input/touches/q", "/input/touches/ids", "/input/touches/targets",
                                     "/input/touches/q_spread", "/input/touches/t", "/trajectory/t", "/trajectory/q"}) {
            const std::string name(object);
            if (!h5.exists(name)) continue;
            ResultGroup* g = &tree;
            for (std::size_t at = 1, next; (next = name.find('/', at)) != std::string::npos; at = next + 1) {
              g = &g->groups[name.substr(at, next - at)];
            }
            ResultValue& v = g->datasets[name.substr(name.rfind('/') + 1)];
            if (name == "/input/touches/ids") {
              v = ResultValue::stringList(h5.strings(name));
            } else {
              v = ResultValue::matrix(h5.matrix(name), "");
            }
          }
          return encodeResultTree(tree);
        },
        defaultChildLimits(), {path + ": not a readable HDF5 recording", "libhdf5"});
    tree_ = decodeResultTree(bytes);
  }
  bool exists(const std::string& object) const { return tree_.dataset(object) != nullptr; }
  /// rows × cols as H5File::matrix read it (1-D: n × 1).
  Eigen::MatrixXd matrix(const std::string& object) const {
    const ResultValue& v = *tree_.dataset(object);
    const auto rows = static_cast<Eigen::Index>(v.dims.at(0)), cols = static_cast<Eigen::Index>(v.dims.at(1));
    Eigen::MatrixXd m(rows, cols);
    for (Eigen::Index r = 0; r < rows; ++r) {
      for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = v.numbers[static_cast<std::size_t>(r * cols + c)];
    }
    return m;
  }
  std::vector<std::string> strings(const std::string& object) const { return tree_.dataset(object)->strings; }

 private:
  ResultGroup tree_;
};

// ---------------------------------------------------------------------------------------------
// Readers
// ---------------------------------------------------------------------------------------------

/// Maps the CSV's columns to the model's joints (by joint name, or q1..qn).
Eigen::MatrixXd jointTable(const LvmTable& table, const ModelDescription& model, const std::string& file, Eigen::VectorXd& t) {
  if (table.x_columns != "One" || table.columns.empty()) {
    throw InputError(file + ": expected a time column first (named t, time, time_s or X_Value), then one column per joint");
  }
  const auto n = static_cast<Eigen::Index>(table.rows);
  t = Eigen::Map<const Eigen::VectorXd>(table.columns[0].data(), n);
  Eigen::MatrixXd q(n, model.dof());
  std::vector<char> seen(static_cast<std::size_t>(model.dof()), 0);
  for (const auto& ch : table.channels) {
    int joint = -1;
    for (int k = 0; k < model.dof(); ++k) {
      if (ch.name == model.joints[static_cast<std::size_t>(k)].name || ch.name == format("q%d", k + 1)) joint = k;
    }
    if (joint < 0) {
      std::string known;
      for (const auto& j : model.joints) known += (known.empty() ? "" : ", ") + j.name;
      throw InputError(file + ": unknown column \"" + ch.name + "\" for model " + model.name + "; expected the joints " + known +
                       " (or q1..q" + std::to_string(model.dof()) + ")");
    }
    seen[static_cast<std::size_t>(joint)] = 1;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double v = ch.values[static_cast<std::size_t>(i)];
      if (!std::isfinite(v)) {
        throw InputError(file + format(": column \"%s\", data row %ld: no value; expected a joint angle (rad)", ch.name.c_str(),
                                       static_cast<long>(i + 1)));
      }
      q(i, joint) = v;
    }
  }
  for (int k = 0; k < model.dof(); ++k) {
    if (!seen[static_cast<std::size_t>(k)]) {
      throw InputError(file + ": no column for joint " + std::to_string(k + 1) + " (" + model.joints[static_cast<std::size_t>(k)].name + ")");
    }
  }
  for (Eigen::Index i = 1; i < n; ++i) {
    if (!(t[i] > t[i - 1])) {
      throw InputError(file + format(": data row %ld: time goes backwards or repeats; expected > %.17g s, got %.17g s",
                                     static_cast<long>(i + 1), t[i - 1], t[i]));
    }
  }
  return q;
}

Touch touchFromWindow(const std::string& id, const std::string& point, const Eigen::Vector3d& target, const TimeWindow& w,
                      const Eigen::VectorXd& t, const Eigen::MatrixXd& q, const std::string& where) {
  Eigen::Index a = 0;
  while (a < t.size() && t[a] < w.start_s) ++a;
  Eigen::Index b = a;
  while (b < t.size() && t[b] <= w.end_s) ++b;
  if (b - a < 1) {
    throw InputError(where + format(": touch \"%s\": the window %.6g..%.6g s holds no sample of the table", id.c_str(), w.start_s, w.end_s));
  }
  Touch touch;
  touch.id = id;
  touch.point = point;
  touch.target_mm = target;
  touch.t_start_s = w.start_s;
  touch.t_end_s = w.end_s;
  touch.t_s = w.centre();
  const Eigen::MatrixXd block = q.middleRows(a, b - a);
  touch.q = block.colwise().mean().transpose();
  touch.q_spread =
      ((block.rowwise() - touch.q.transpose()).array().square().colwise().sum() / static_cast<double>(b - a)).sqrt().transpose();
  return touch;
}

Swing swingFromWindow(const std::string& id, const TimeWindow* w, const Eigen::VectorXd& t, const Eigen::MatrixXd& q) {
  Swing s;
  s.id = id;
  Eigen::Index a = 0, b = t.size();
  if (w) {
    while (a < t.size() && t[a] < w->start_s) ++a;
    b = a;
    while (b < t.size() && t[b] <= w->end_s) ++b;
  }
  s.t_s = t.segment(a, b - a);
  s.q = q.middleRows(a, b - a);
  return s;
}

class FileReplay final : public SensorPlugin {
 public:
  Recording read(const ModelDescription& model, const json& options, const std::string& where) const override {
    const JsonChecker c(where);
    c.object(options, "", {"session", "file", "touches", "swing_id"});
    const bool has_session = options.contains("session"), has_file = options.contains("file");
    if (has_session == has_file) c.fail("", "expected exactly one of \"session\" (a session.json with a replay table) or \"file\" (.csv, .h5)");
    Recording rec;
    rec.model = model.name;
    for (const auto& j : model.joints) rec.joint_names.push_back(j.name);
    if (has_session) {
      readSessionReplay(model, c.string(options, "", "session", ""), rec);
      return rec;
    }
    const std::string file = c.string(options, "", "file", "");
    rec.session = file;
    std::string ext = fs::path(file).extension().string();
    for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (ext == ".h5" || ext == ".hdf5") {
      readHdf5(model, file, rec);
      if (options.contains("touches")) c.fail("/touches", "an HDF5 file carries its own touches (/input/touches)");
      return rec;
    }
    const std::string bytes = readFileBytes(file);
    rec.files.push_back({file, sha256Hex(bytes)});
    Eigen::VectorXd t;
    const Eigen::MatrixXd q = jointTable(parseCsv(bytes, file), model, file, t);
    if (options.contains("touches")) {
      const json& ts = options["touches"];
      if (!ts.is_array()) c.fail("/touches", "expected an array of {id, point, target_mm, start_s, end_s}");
      for (std::size_t k = 0; k < ts.size(); ++k) {
        const std::string p = "/touches/" + std::to_string(k);
        c.object(ts[k], p, {"id", "point", "target_mm", "start_s", "end_s"});
        const std::string id = c.string(ts[k], p, "id", "");
        if (id.empty()) c.fail(p + "/id", "missing");
        if (!ts[k].contains("target_mm")) c.fail(p + "/target_mm", "missing (the rig point, mm)");
        const Eigen::Vector3d target = c.vector(ts[k]["target_mm"], p + "/target_mm", 3);
        for (std::size_t i = 0; i < 3; ++i) {
          double v = 0;
          const std::string problem = numberProblem(ts[k]["target_mm"][i], kPositionMm, v);
          if (!problem.empty()) c.fail(p + "/target_mm/" + std::to_string(i), problem);
        }
        const TimeWindow w{c.number(ts[k], p, "start_s", 0.0), c.number(ts[k], p, "end_s", 0.0)};
        if (!(w.end_s > w.start_s)) c.fail(p, "expected start_s < end_s");
        if (!rec.touches.empty() && !(w.start_s > rec.touches.back().t_end_s)) {
          c.fail(p + "/start_s", format("expected the touches in time order, their windows not overlapping: start_s > "
                                        "%.17g (the end of touch \"%s\"), got %.17g",
                                        rec.touches.back().t_end_s, rec.touches.back().id.c_str(), w.start_s));
        }
        for (const auto& other : rec.touches) {
          if (other.id == id) c.fail(p + "/id", "duplicate touch id \"" + id + "\"");
        }
        rec.touches.push_back(touchFromWindow(id, c.string(ts[k], p, "point", id), target, w, t, q, where + p));
      }
    }
    rec.swings.push_back(swingFromWindow(c.string(options, "", "swing_id", "swing1"), nullptr, t, q));
    return rec;
  }

 private:
  static void readSessionReplay(const ModelDescription& model, const std::string& path, Recording& rec) {
    const Session session = readSession(path);
    if (!session.replay) {
      throw InputError(path + ": /replay: missing; file_replay reads a session's joint-angle table (hint: use gyro_adc for "
                              "the raw gyro files)");
    }
    const fs::path folder = fs::path(path).parent_path();
    const std::string file = (folder / session.replay->file).string();
    const std::string bytes = readFileBytes(file);
    rec.session = path;
    rec.subject = session.subject;
    rec.subject_info = session.subject_info;
    rec.ball_mm = session.ball_mm;
    rec.files.push_back({file, sha256Hex(bytes)});
    Eigen::VectorXd t;
    const Eigen::MatrixXd q = jointTable(parseCsv(bytes, file), model, file, t);
    for (std::size_t k = 0; k < session.touches.size(); ++k) {
      const TouchSpec& ts = session.touches[k];
      const auto it = session.replay->touch_windows.find(ts.id);
      if (it == session.replay->touch_windows.end()) {
        throw InputError(path + ": /replay/touch_windows: no window for touch \"" + ts.id + "\"");
      }
      Touch touch = touchFromWindow(ts.id, ts.point, ts.position_mm, it->second, t, q, path + format(": /touches/%zu", k));
      touch.wrist_at_home = ts.wrist_at_home;
      touch.position_sigma_mm = ts.position_sigma_mm;
      rec.touches.push_back(touch);
    }
    for (const auto& sw : session.swings) rec.swings.push_back(swingFromWindow(sw.id, &sw.window, t, q));
    if (!session.truth.empty()) {
      const std::string truth_file = (folder / session.truth).string();
      if (!fs::exists(truth_file)) {
        throw InputError(path + ": /truth: the truth file \"" + session.truth + "\" is missing (" + truth_file +
                         "); expected it beside the session (hint: leave /truth out for a recording without truth)");
      }
      const std::string truth_bytes = readFileBytes(truth_file);
      const json tj = parseJsonText(truth_bytes, truth_file);
      rec.truth = truthFromJson(tj, truth_file);
      rec.files.push_back({truth_file, sha256Hex(truth_bytes)});
    }
  }

  static void readHdf5(const ModelDescription& model, const std::string& path, Recording& rec) {
    rec.files.push_back({path, sha256Hex(readFileBytes(path))});
    const Hdf5Objects h5(path);
    const int dof = model.dof();
    if (h5.exists("/input/touches/q")) {
      const Eigen::MatrixXd q = h5.matrix("/input/touches/q");
      if (q.cols() != dof) {
        throw InputError(path + format(": /input/touches/q: expected n x %d (the joints of %s), got %ld x %ld", dof,
                                       model.name.c_str(), static_cast<long>(q.rows()), static_cast<long>(q.cols())));
      }
      const auto n = q.rows();
      const std::vector<std::string> ids = h5.strings("/input/touches/ids");
      const Eigen::MatrixXd targets = h5.matrix("/input/touches/targets");
      if (static_cast<Eigen::Index>(ids.size()) != n || targets.rows() != n || targets.cols() != 3) {
        throw InputError(path + format(": /input/touches: expected ids (%ld) and targets (%ld x 3) to match q, got %zu and %ld x %ld",
                                       static_cast<long>(n), static_cast<long>(n), ids.size(), static_cast<long>(targets.rows()),
                                       static_cast<long>(targets.cols())));
      }
      Eigen::MatrixXd spread, times;
      if (h5.exists("/input/touches/q_spread")) spread = h5.matrix("/input/touches/q_spread");
      if (h5.exists("/input/touches/t")) times = h5.matrix("/input/touches/t");
      for (Eigen::Index k = 0; k < n; ++k) {
        Touch t;
        t.id = ids[static_cast<std::size_t>(k)];
        t.point = t.id;
        t.target_mm = targets.row(k).transpose();
        t.q = q.row(k).transpose();
        if (spread.rows() == n && spread.cols() == dof) t.q_spread = spread.row(k).transpose();
        if (times.rows() == n) t.t_s = t.t_start_s = t.t_end_s = times(k, 0);
        if (!t.q.allFinite()) throw InputError(path + format(": /input/touches/q: row %ld is not finite", static_cast<long>(k)));
        rec.touches.push_back(t);
      }
    }
    if (h5.exists("/trajectory/q")) {
      Swing s;
      s.id = "trajectory";
      const Eigen::MatrixXd t = h5.matrix("/trajectory/t");
      s.q = h5.matrix("/trajectory/q");
      if (s.q.cols() != dof || t.rows() != s.q.rows() || t.cols() != 1) {
        throw InputError(path + format(": /trajectory: expected t (N) and q (N x %d), got t %ld x %ld and q %ld x %ld", dof,
                                       static_cast<long>(t.rows()), static_cast<long>(t.cols()), static_cast<long>(s.q.rows()),
                                       static_cast<long>(s.q.cols())));
      }
      s.t_s = t.col(0);
      for (Eigen::Index i = 1; i < s.t_s.size(); ++i) {
        if (!(s.t_s[i] > s.t_s[i - 1])) throw InputError(path + format(": /trajectory/t: sample %ld: time does not increase", static_cast<long>(i)));
      }
      rec.swings.push_back(s);
    }
    if (rec.touches.empty() && rec.swings.empty()) {
      throw InputError(path + ": neither /input/touches/q nor /trajectory/q; expected kincal's layout (see docs/dataset-format.md)");
    }
  }
};

}  // namespace
}  // namespace kincal::sensors

KINCAL_PLUGIN(kincal::sensors::FileReplay, "sensor", "file_replay", "1.0.0",
              "recorded joint angles from CSV tables and HDF5 files (kincal's own results included)")
