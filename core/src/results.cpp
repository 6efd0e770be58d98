// Result trees in memory and their comparison; the HDF5 writer and reader are the HDF5 module's
// (core/src/hdf5/result_file.cpp, opened by core/src/hdf5_module.cpp).
#include "kincal/results.hpp"

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <nlohmann/json.hpp>

#include "kincal/error.hpp"
#include "kincal/format.hpp"

namespace kincal {

// ---------------------------------------------------------------------------------------------
// ResultValue / ResultGroup
// ---------------------------------------------------------------------------------------------

std::size_t ResultValue::size() const {
  std::size_t n = 1;
  for (const std::size_t d : dims) n *= d;
  return n;
}

ResultValue ResultValue::number(double v) {
  ResultValue r;
  r.numbers = {v};
  return r;
}

ResultValue ResultValue::integer(long long v) {
  ResultValue r;
  r.kind = Kind::kInteger;
  r.numbers = {static_cast<double>(v)};
  return r;
}

ResultValue ResultValue::text(const std::string& s) {
  ResultValue r;
  r.kind = Kind::kString;
  r.strings = {s};
  return r;
}

ResultValue ResultValue::vector(const Eigen::VectorXd& v, const std::string& units) {
  ResultValue r;
  r.dims = {static_cast<std::size_t>(v.size())};
  r.numbers.assign(v.data(), v.data() + v.size());
  r.units = units;
  return r;
}

ResultValue ResultValue::vector3(const Eigen::Vector3d& v, const std::string& units) {
  return vector(Eigen::VectorXd(v), units);
}

ResultValue ResultValue::matrix(const Eigen::MatrixXd& m, const std::string& units) {
  ResultValue r;
  r.dims = {static_cast<std::size_t>(m.rows()), static_cast<std::size_t>(m.cols())};
  r.numbers.reserve(static_cast<std::size_t>(m.size()));
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) r.numbers.push_back(m(i, j));
  }
  r.units = units;
  return r;
}

ResultValue ResultValue::stringList(const std::vector<std::string>& s) {
  ResultValue r;
  r.kind = Kind::kString;
  r.dims = {s.size()};
  r.strings = s;
  r.units = std::string(1, '1');  // not = "1": GCC 12's -Wrestrict false positive (PR 105329) here
  return r;
}

ResultValue ResultValue::integers(const std::vector<long long>& v, const std::string& units) {
  ResultValue r;
  r.kind = Kind::kInteger;
  r.dims = {v.size()};
  for (const long long x : v) r.numbers.push_back(static_cast<double>(x));
  r.units = units;
  return r;
}

Eigen::MatrixXd ResultValue::asMatrix() const {
  if (kind == Kind::kString) throw InputError("result value: expected numbers, got strings");
  const Eigen::Index rows = dims.empty() ? 1 : static_cast<Eigen::Index>(dims[0]);
  const Eigen::Index cols = dims.size() < 2 ? 1 : static_cast<Eigen::Index>(size() / std::max<std::size_t>(dims[0], 1));
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i) {
    for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = numbers[static_cast<std::size_t>(i * cols + j)];
  }
  return m;
}

std::string ResultValue::brief() const {
  if (dims.empty()) {
    if (kind == Kind::kString) return strings.empty() ? "" : strings.front();
    if (kind == Kind::kInteger) return format("%lld", static_cast<long long>(numbers.front()));
    return format("%.10g", numbers.front());
  }
  std::string shape;
  for (const std::size_t d : dims) shape += (shape.empty() ? "" : " x ") + std::to_string(d);
  return "[" + shape + "]";
}

namespace {

std::vector<std::string> splitPath(const std::string& path) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start < path.size()) {
    const std::size_t slash = path.find('/', start);
    const std::string part = path.substr(start, slash == std::string::npos ? std::string::npos : slash - start);
    if (!part.empty()) out.push_back(part);
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return out;
}

}  // namespace

const ResultGroup* ResultGroup::group(const std::string& path) const {
  const ResultGroup* g = this;
  for (const auto& part : splitPath(path)) {
    const auto it = g->groups.find(part);
    if (it == g->groups.end()) return nullptr;
    g = &it->second;
  }
  return g;
}

const ResultValue* ResultGroup::dataset(const std::string& path) const {
  const std::size_t slash = path.rfind('/');
  const ResultGroup* g = slash == std::string::npos ? this : group(path.substr(0, slash));
  if (!g) return nullptr;
  const auto it = g->datasets.find(slash == std::string::npos ? path : path.substr(slash + 1));
  return it == g->datasets.end() ? nullptr : &it->second;
}

const ResultValue* ResultGroup::attribute(const std::string& path, const std::string& name) const {
  const ResultGroup* g = group(path);
  if (!g) return nullptr;
  const auto it = g->attributes.find(name);
  return it == g->attributes.end() ? nullptr : &it->second;
}

// ---------------------------------------------------------------------------------------------
// comparison
// ---------------------------------------------------------------------------------------------

namespace {

bool ignored(const CompareOptions& o, const std::string& name) {
  for (const auto& i : o.ignore) {
    if (i == name) return true;
  }
  return false;
}

bool isMetadata(const CompareOptions& o, const std::string& name) {
  return std::find(o.metadata.begin(), o.metadata.end(), name) != o.metadata.end();
}

bool anyMatch(const std::vector<std::string>& patterns, const std::string& path) {
  for (const auto& p : patterns) {
    if (globMatch(p, path)) return true;
  }
  return false;
}

/// Whether the object at `path` (a dataset or `/group/@attribute`) is compared.
bool selected(const CompareOptions& o, const std::string& path) {
  if (anyMatch(o.skip, path)) return false;
  return o.only.empty() || anyMatch(o.only, path);
}

/// The labels of one axis of a dataset: the strings, and the word that says what they are.
struct AxisLabels {
  std::string kind;
  std::vector<std::string> names;
};

/// How the elements of the dataset `name` of the group at `group` are named (rows, columns), from
/// the file's own name lists; empty where the file has none.
std::pair<AxisLabels, AxisLabels> elementLabels(const ResultGroup& root, const std::string& group,
                                                const std::string& name) {
  auto strings = [&](const std::string& path) {
    const ResultValue* v = root.dataset(path);
    return v && v->kind == ResultValue::Kind::kString ? v->strings : std::vector<std::string>{};
  };
  const AxisLabels axis{"axis", {"x", "y", "z"}};
  auto leaf = [](const std::string& path) { return path.substr(path.rfind('/') + 1); };
  const std::string g = leaf(group);
  AxisLabels rows, cols;
  if (name == "values" || name == "sigma" || name == "initial" || name == "truth" || name == "at_bound") {
    rows = {"", strings(group + "/names")};
  } else if (name == "covariance" || name == "correlation") {
    rows = cols = {"", strings(group + "/names")};
  } else if (name == "residuals") {
    rows = {"touch", strings(group + "/touch_ids")};
    cols = axis;
  } else if (g == "touches") {
    rows = {"touch", strings(group + "/ids")};
    if (name == "targets") cols = axis;
    if (name == "q" || name == "q_spread") cols = {"joint", strings("/input/joint_names")};
  } else if (group == "/model") {
    rows = {"", strings(name == "dh" ? "/model/joint_names" : "/model/parameter_names")};
    if (name == "dh") cols = {"", {"d", "a", "alpha", "home", "joint"}};
  } else if (name == "lengths" && (g == "identify" || g == "calibrate")) {
    rows = {"", strings("/model/parameter_names")};
  } else if (name == "joint_offsets" || name == "joint_scales") {
    rows = {"joint", strings("/model/joint_names")};
  } else if (g == "trajectory") {
    rows.kind = "sample";
    if (name == "club_head" || name == "truth_club_head") cols = axis;
    if (name == "q") cols = {"joint", strings("/input/joint_names")};
  } else if (g == "summary") {
    rows = {"session", strings(group + "/sessions")};
    if (name == "lengths" || name == "length_errors") cols = {"", strings(group + "/length_names")};
  }
  return {rows, cols};
}

std::string labelOf(const AxisLabels& a, std::size_t i, std::size_t count) {
  std::string item = a.names.size() == count && i < a.names.size() ? a.names[i] : std::to_string(i);
  return a.kind.empty() || (a.names.size() != count && a.kind != "sample") ? item : a.kind + " " + item;
}

/// The known unit of one element: the dataset's `units` when it is one unit ("mm", "1 (...)"),
/// by name for datasets of mixed units, by suffix for attributes; "" when unknown.
std::string unitOf(const ResultValue& v, bool dataset, const std::string& name, const std::string& element) {
  auto byName = [](const std::string& n) -> std::string {
    auto starts = [&](const char* p) { return n.rfind(p, 0) == 0; };
    if (starts("offset_") || starts("zero_") || starts("gyro_tilt")) return "rad";
    if (starts("gyro_bias_")) return "rad/s";
    if (starts("scale_") || starts("gyro_scale_")) return "1";
    return "mm";
  };
  if (!dataset) {
    auto ends = [&](const char* suffix) {
      const std::string s = suffix;
      return name.size() > s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0;
    };
    if (ends("_mm")) return "mm";
    if (ends("_mps")) return "m/s";
    if (ends("_mph")) return "mph";
    if (ends("_deg")) return "deg";
    if (ends("_rad")) return "rad";
    return "";
  }
  const std::string& u = v.units;
  if (u.find("by name") != std::string::npos || u.find("per name") != std::string::npos) {
    return element.empty() ? "" : byName(element);
  }
  if (u.find(' ') == std::string::npos) return u;
  if (u.find(" (") == u.find(' ')) return u.substr(0, u.find(' '));
  return "";
}

/// The tolerance of one element: the first rule that matches its object or element path.
struct Tol {
  double atol, rtol;
  std::string unit;
};

Tol toleranceOf(const CompareOptions& o, const std::string& object, const std::string& element_path,
                const std::string& unit, const std::string& shown) {
  for (const auto& t : o.tolerances) {
    if (!globMatch(t.pattern, object) && !globMatch(t.pattern, element_path)) continue;
    if (!unit.empty() && !t.unit.empty() && unit != t.unit) {
      throw InputError(format("%s: the tolerance is in %s, but %s is in %s", t.where.c_str(), t.unit.c_str(),
                              shown.c_str(), unit.c_str()));
    }
    return {t.atol, t.rtol, t.unit};
  }
  return {o.atol, o.rtol, ""};
}

std::string shortText(std::string s) {
  if (s.size() > 80) s = s.substr(0, 77) + "...";
  return s;
}

/// A JSON pointer reference token (RFC 6901: "~" as "~0", "/" as "~1").
std::string pointerToken(const std::string& key) {
  std::string out;
  for (const char c : key) out += c == '~' ? std::string("~0") : c == '/' ? std::string("~1") : std::string(1, c);
  return out;
}

/// Two JSON documents compared key by key; one line per differing JSON pointer.
void compareJson(const std::string& object, const nlohmann::json& a, const nlohmann::json& b, const std::string& ptr,
                 std::vector<std::string>& out) {
  const std::string where = object + " " + (ptr.empty() ? "/" : ptr);
  if (a.is_object() && b.is_object()) {
    for (const auto& [key, value] : b.items()) {
      const std::string child = ptr + "/" + pointerToken(key);
      if (!a.contains(key)) {
        out.push_back(object + " " + child + ": missing (the golden has " + shortText(value.dump()) + ")");
      } else {
        compareJson(object, a[key], value, child, out);
      }
    }
    for (const auto& [key, value] : a.items()) {
      if (!b.contains(key)) {
        out.push_back(object + " " + ptr + "/" + pointerToken(key) + ": " +
                      shortText(value.dump()) + " not in the golden");
      }
    }
    return;
  }
  if (a.is_array() && b.is_array() && a.size() == b.size()) {
    for (std::size_t i = 0; i < a.size(); ++i) compareJson(object, a[i], b[i], ptr + "/" + std::to_string(i), out);
    return;
  }
  if (a != b) out.push_back(where + ": " + shortText(a.dump()) + " vs " + shortText(b.dump()));
}

}  // namespace

bool globMatch(const std::string& pattern, const std::string& text) {
  std::size_t p = 0, t = 0, star = std::string::npos, mark = 0;
  while (t < text.size()) {
    if (p < pattern.size() && (pattern[p] == '?' || pattern[p] == text[t])) {
      ++p;
      ++t;
    } else if (p < pattern.size() && pattern[p] == '*') {
      star = p++;
      mark = t;
    } else if (star != std::string::npos) {
      p = star + 1;
      t = ++mark;
    } else {
      return false;
    }
  }
  while (p < pattern.size() && pattern[p] == '*') ++p;
  return p == pattern.size();
}

namespace {

void compareValue(const std::string& object, const ResultValue& a, const ResultValue& b, const CompareOptions& o,
                  std::vector<std::string>& out, bool dataset, const ResultGroup& root, const std::string& group,
                  const std::string& name) {
  const bool a_text = a.kind == ResultValue::Kind::kString;
  const bool b_text = b.kind == ResultValue::Kind::kString;
  if (a_text != b_text) {
    out.push_back(object + ": " + (a_text ? "strings" : "numbers") + " vs " + (b_text ? "strings" : "numbers"));
    return;
  }
  if (a.dims != b.dims) {
    out.push_back(object + ": shape " + a.brief() + " vs " + b.brief());
    return;
  }
  if (dataset && a.units != b.units) out.push_back(object + ": units \"" + a.units + "\" vs \"" + b.units + "\"");
  // A JSON document (the @config of a run) is compared by JSON pointer.
  if (a_text && a.dims.empty() && !a.strings.empty() && !b.strings.empty() && a.strings[0] != b.strings[0] &&
      !a.strings[0].empty() && (a.strings[0][0] == '{' || a.strings[0][0] == '[')) {
    const auto ja = nlohmann::json::parse(a.strings[0], nullptr, false);
    const auto jb = nlohmann::json::parse(b.strings[0], nullptr, false);
    if (!ja.is_discarded() && !jb.is_discarded()) {
      compareJson(object, ja, jb, "", out);
      return;
    }
  }
  const auto [row_labels, col_labels] = dataset ? elementLabels(root, group, name) : std::pair<AxisLabels, AxisLabels>{};
  const std::size_t rows = a.dims.empty() ? 1 : a.dims[0];
  const std::size_t cols = a.dims.size() >= 2 ? a.size() / std::max<std::size_t>(1, rows) : 1;
  const std::size_t n = a.size();
  int shown = 0, differing = 0;
  for (std::size_t i = 0; i < n; ++i) {
    // The element's name: "[upper_arm]", "[touch C3, axis y]", "[sample 12, axis x]".
    std::string element, label;
    if (!a.dims.empty()) {
      const std::size_t r = i / cols, c = i % cols;
      label = labelOf(row_labels, r, rows);
      if (a.dims.size() == 1 && row_labels.names.size() == rows) element = row_labels.names[r];
      if (a.dims.size() >= 2) label += ", " + labelOf(col_labels, c, cols);
      if (a.dims.size() == 2 && col_labels.kind.empty() && col_labels.names.size() == cols &&
          row_labels.names.size() != rows)
        element = col_labels.names[c];
    }
    const std::string at = a.dims.empty() ? object : object + "[" + label + "]";
    std::string line;
    if (a_text) {
      if (a.strings[i] != b.strings[i]) line = "\"" + shortText(a.strings[i]) + "\" vs \"" + shortText(b.strings[i]) + "\"";
    } else {
      const double x = a.numbers[i], y = b.numbers[i];
      const Tol t = toleranceOf(o, object, at, unitOf(a, dataset, name, element), at);
      const double tol = t.atol + t.rtol * std::abs(y);
      const bool same = (std::isnan(x) && std::isnan(y)) || x == y ||
                        (std::isfinite(x) && std::isfinite(y) && std::abs(x - y) <= tol);
      if (!same) {
        const std::string unit = t.unit.empty() ? "" : " " + t.unit;
        line = format("%.12g vs %.12g (|diff| %.3g%s > tol %.3g%s)", x, y, std::abs(x - y), unit.c_str(), tol,
                      unit.c_str());
      }
    }
    if (line.empty()) continue;
    ++differing;
    if (shown < 5) {
      out.push_back(at + ": " + line);
      ++shown;
    }
  }
  if (differing > shown) out.push_back(format("%s: ... %d more differing values", object.c_str(), differing - shown));
}

void compareGroup(const std::string& path, const ResultGroup& a, const ResultGroup& b, const CompareOptions& o,
                  CompareReport& out, const ResultGroup& root) {
  if (!path.empty() && anyMatch(o.skip, path)) return;
  auto sink = [&](const std::string& name) -> std::vector<std::string>& {
    return isMetadata(o, name) ? out.metadata : out.values;
  };
  for (const auto& [name, value] : b.attributes) {
    const std::string object = path + "/@" + name;
    if (ignored(o, name) || !selected(o, object)) continue;
    const auto it = a.attributes.find(name);
    if (it == a.attributes.end()) {
      sink(name).push_back(object + ": missing (the golden has it)");
    } else {
      compareValue(object, it->second, value, o, sink(name), false, root, path, name);
    }
  }
  for (const auto& [name, value] : a.attributes) {
    const std::string object = path + "/@" + name;
    if (!ignored(o, name) && selected(o, object) && !b.attributes.count(name)) {
      sink(name).push_back(object + ": not in the golden");
    }
  }
  for (const auto& [name, value] : b.datasets) {
    const std::string object = path + "/" + name;
    if (ignored(o, name) || !selected(o, object)) continue;
    const auto it = a.datasets.find(name);
    if (it == a.datasets.end()) {
      out.values.push_back(object + ": missing (the golden has it)");
    } else {
      compareValue(object, it->second, value, o, out.values, true, root, path, name);
    }
  }
  for (const auto& [name, value] : a.datasets) {
    const std::string object = path + "/" + name;
    if (!ignored(o, name) && selected(o, object) && !b.datasets.count(name)) {
      out.values.push_back(object + ": not in the golden");
    }
  }
  for (const auto& [name, sub] : b.groups) {
    const std::string object = path + "/" + name;
    if (anyMatch(o.skip, object)) continue;
    const auto it = a.groups.find(name);
    if (it == a.groups.end()) {
      if (o.only.empty() || anyMatch(o.only, object) || anyMatch(o.only, object + "/")) {
        out.values.push_back(object + "/: group missing (the golden has it)");
      }
    } else {
      compareGroup(object, it->second, sub, o, out, root);
    }
  }
  for (const auto& [name, sub] : a.groups) {
    const std::string object = path + "/" + name;
    if (!b.groups.count(name) && !anyMatch(o.skip, object) &&
        (o.only.empty() || anyMatch(o.only, object) || anyMatch(o.only, object + "/"))) {
      out.values.push_back(object + "/: group not in the golden");
    }
  }
}

}  // namespace

CompareReport compareResultTrees(const ResultGroup& result, const ResultGroup& golden, const CompareOptions& options) {
  CompareReport out;
  compareGroup("", result, golden, options, out, golden);
  return out;
}

std::vector<std::string> compareResults(const ResultGroup& result, const ResultGroup& golden,
                                        const CompareOptions& options) {
  CompareReport report = compareResultTrees(result, golden, options);
  std::vector<std::string> out = std::move(report.values);
  out.insert(out.end(), report.metadata.begin(), report.metadata.end());
  return out;
}

}  // namespace kincal
