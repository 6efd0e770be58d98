// kincal export: a result file as CSV tables, one JSON document, a MATLAB .mat file (through
// matio, MAT 5), or the calibrated subject as a dh_table model file with the values' σ.
#include <dlfcn.h>
#include <matio.h>

#include <boost/program_options.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <type_traits>

#include "kincal/error.hpp"
#include "kincal/format.hpp"
#include "kincal/model.hpp"
#include "kincal/model_plugin.hpp"
#include "kincal/registry.hpp"
#include "kincal/results.hpp"
#include "kincal/status.hpp"
#include "quality_cli.hpp"
#include "batch_support.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

namespace kincal::cli {

namespace {

const char* const kUsage = "kincal export RESULT.h5 --format csv|json|mat|dh_table [-o OUT] [--force]";

/// One table of the export: named columns of numbers or strings.
struct Column {
  Column(std::string n, std::string u, bool is_text = false) : name(std::move(n)), units(std::move(u)), text(is_text) {}
  std::string name, units;
  std::vector<double> numbers;
  std::vector<std::string> strings;  ///< when `text`
  bool text = false;
};

/// Numbers of the CSV export with every digit a double holds.
std::string exactNumber(double v) { return csvNumber(v, 17); }

ojson jsonNumber(double v) { return std::isfinite(v) ? ojson(v) : ojson(nullptr); }

const ResultValue& need(const ResultGroup& root, const std::string& path, const std::string& file) {
  const ResultValue* v = root.dataset(path);
  if (!v) throw InputError(file + ": " + path + ": missing (expected a kincal result file)");
  return *v;
}

/// The matrix of a dataset as rows × cols (row-major in the file).
Eigen::MatrixXd matrixOf(const ResultValue& v) { return v.asMatrix(); }

/// The tables of a result: trajectory, estimates, touches (those the file has).
struct Tables {
  std::vector<std::pair<std::string, std::vector<Column>>> tables;
};

Tables tablesOf(const ResultGroup& root, const std::string& file) {
  Tables out;
  if (root.group("/trajectory")) {
    const Eigen::MatrixXd t = matrixOf(need(root, "/trajectory/t", file));
    const Eigen::MatrixXd p = matrixOf(need(root, "/trajectory/club_head", file));
    const Eigen::MatrixXd v = matrixOf(need(root, "/trajectory/speed", file));
    std::vector<Column> cols = {{"t", "s"}, {"x", "mm"}, {"y", "mm"}, {"z", "mm"}, {"speed", "m/s"}};
    for (Eigen::Index i = 0; i < t.rows(); ++i) {
      cols[0].numbers.push_back(t(i, 0));
      for (int k = 0; k < 3; ++k) cols[static_cast<std::size_t>(1 + k)].numbers.push_back(p(i, k));
      cols[4].numbers.push_back(v(i, 0));
    }
    if (const ResultValue* tp = root.dataset("/trajectory/truth_club_head")) {
      const Eigen::MatrixXd tm = matrixOf(*tp);
      for (int k = 0; k < 3; ++k) {
        Column c{std::string("truth_") + "xyz"[k], "mm"};
        for (Eigen::Index i = 0; i < tm.rows(); ++i) c.numbers.push_back(tm(i, k));
        cols.push_back(c);
      }
    }
    out.tables.emplace_back("trajectory", cols);
  }
  {
    std::vector<Column> cols = {{"stage", "", true}, {"name", "", true}, {"value", ""}, {"sigma", ""},
                                {"units", "", true}, {"truth", ""}, {"at_bound", "1"}};
    for (const char* stage : {"identify", "calibrate"}) {
      const std::string g = std::string("/") + stage;
      if (!root.group(g)) continue;
      const ResultValue& names = need(root, g + "/names", file);
      const ResultValue& values = need(root, g + "/values", file);
      const ResultValue& sigma = need(root, g + "/sigma", file);
      const ResultValue* truth = root.dataset(g + "/truth");
      const ResultValue* bound = root.dataset(g + "/at_bound");
      const ResultValue* lengths = root.dataset("/model/parameter_names");
      for (std::size_t i = 0; i < names.strings.size(); ++i) {
        const std::string& n = names.strings[i];
        bool length = false;
        if (lengths) {
          for (const auto& l : lengths->strings) length = length || l == n;
        }
        const std::string units = length ? "mm"
                                  : (n.rfind("gyro_scale_", 0) == 0 || n.rfind("scale_", 0) == 0) ? "1"
                                  : n.rfind("gyro_bias_", 0) == 0 ? "rad/s"
                                                                   : "rad";
        cols[0].strings.push_back(stage);
        cols[1].strings.push_back(n);
        cols[2].numbers.push_back(values.numbers[i]);
        cols[3].numbers.push_back(sigma.numbers[i]);
        cols[4].strings.push_back(units);
        cols[5].numbers.push_back(truth && i < truth->numbers.size() ? truth->numbers[i] : std::nan(""));
        cols[6].numbers.push_back(bound && i < bound->numbers.size() ? bound->numbers[i] : 0.0);
      }
    }
    if (!cols[0].strings.empty()) out.tables.emplace_back("estimates", cols);
  }
  if (root.group("/input/touches")) {
    const ResultValue& ids = need(root, "/input/touches/ids", file);
    const Eigen::MatrixXd targets = matrixOf(need(root, "/input/touches/targets", file));
    const Eigen::MatrixXd q = matrixOf(need(root, "/input/touches/q", file));
    const Eigen::MatrixXd t = matrixOf(need(root, "/input/touches/t", file));
    const ResultValue* joints = root.dataset("/input/joint_names");
    std::vector<Column> cols = {{"id", "", true}, {"t", "s"}, {"target_x", "mm"}, {"target_y", "mm"}, {"target_z", "mm"}};
    for (Eigen::Index k = 0; k < q.cols(); ++k) {
      const std::string j = joints && static_cast<std::size_t>(k) < joints->strings.size() ? joints->strings[static_cast<std::size_t>(k)]
                                                                                          : format("q%ld", static_cast<long>(k + 1));
      cols.push_back({"q_" + j, "rad"});
    }
    for (std::size_t i = 0; i < ids.strings.size(); ++i) {
      const auto r = static_cast<Eigen::Index>(i);
      cols[0].strings.push_back(ids.strings[i]);
      cols[1].numbers.push_back(t(r, 0));
      for (int k = 0; k < 3; ++k) cols[static_cast<std::size_t>(2 + k)].numbers.push_back(targets(r, k));
      for (Eigen::Index k = 0; k < q.cols(); ++k) cols[static_cast<std::size_t>(5 + k)].numbers.push_back(q(r, k));
    }
    out.tables.emplace_back("touches", cols);
  }
  return out;
}

std::size_t rowsOf(const std::vector<Column>& cols) {
  return cols.empty() ? 0 : cols[0].text ? cols[0].strings.size() : cols[0].numbers.size();
}

void writeText(const fs::path& path, const std::string& text, bool force) {
  if (fs::exists(path) && !force) throw IoError(path.string() + ": exists already; expected a new file (hint: --force to overwrite)");
  const std::string tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw IoError(tmp + ": cannot create");
    out << text;
    out.close();
    if (!out) {
      fs::remove(tmp);
      throw IoError(tmp + ": cannot write");
    }
  }
  fs::rename(tmp, path);
}

std::string statusOf(const ResultGroup& root) {
  const auto q = readStatus(root);
  return q ? toString(q->status) : "unknown";
}

// --- CSV: one file per table in a folder ---------------------------------------------------------

void exportCsv(const ResultGroup& root, const std::string& file, const fs::path& dir, bool force) {
  const Tables t = tablesOf(root, file);
  if (fs::exists(dir) && !fs::is_directory(dir)) throw IoError(dir.string() + ": exists and is not a folder");
  for (const auto& [name, cols] : t.tables) {
    if (fs::exists(dir / (name + ".csv")) && !force)
      throw IoError((dir / (name + ".csv")).string() + ": exists already; expected a new file (hint: --force to overwrite)");
  }
  fs::create_directories(dir);
  for (const auto& [name, cols] : t.tables) {
    std::string text;
    for (std::size_t c = 0; c < cols.size(); ++c) {
      text += (c ? "," : "") + cols[c].name + (cols[c].units.empty() || cols[c].units == "1" ? "" : "_" + cols[c].units);
    }
    text += "\n";
    const std::size_t n = rowsOf(cols);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t c = 0; c < cols.size(); ++c) {
        text += c ? "," : "";
        text += cols[c].text ? csvField(cols[c].strings[i]) : exactNumber(cols[c].numbers[i]);
      }
      text += "\n";
    }
    writeText(dir / (name + ".csv"), text, true);
  }
}

// --- JSON: one document ----------------------------------------------------------------------------

ojson exportJson(const ResultGroup& root, const std::string& file) {
  ojson out;
  out["format"] = "kincal export";
  out["source"] = fs::path(file).filename().string();
  for (const char* a : {"kincal_version", "schema_version", "created_utc"}) {
    if (const ResultValue* v = root.attribute("/", a)) {
      out[a] = v->kind == ResultValue::Kind::kString ? ojson(v->strings[0]) : ojson(v->numbers[0]);
    }
  }
  out["frame"] = "base frame: the foot/floor frame, z up, +y forward (towards the ball); mm";
  if (const auto q = readStatus(root)) {
    out["status"] = toString(q->status);
    out["reasons"] = q->reasonLines();
  }
  const Tables t = tablesOf(root, file);
  for (const auto& [name, cols] : t.tables) {
    ojson table = ojson::object();
    ojson units = ojson::object();
    for (const auto& c : cols) {
      if (c.text) {
        table[c.name] = c.strings;
      } else {
        ojson a = ojson::array();
        for (double v : c.numbers) a.push_back(jsonNumber(v));
        table[c.name] = a;
      }
      units[c.name] = c.units;
    }
    table["units"] = units;
    out[name] = table;
  }
  for (const char* stage : {"identify", "calibrate"}) {
    const std::string g = std::string("/") + stage;
    if (const ResultValue* corr = root.dataset(g + "/correlation")) {
      const Eigen::MatrixXd c = corr->asMatrix();
      ojson rows = ojson::array();
      for (Eigen::Index r = 0; r < c.rows(); ++r) {
        ojson row = ojson::array();
        for (Eigen::Index k = 0; k < c.cols(); ++k) row.push_back(jsonNumber(c(r, k)));
        rows.push_back(row);
      }
      out["correlation"][stage] = rows;
    }
  }
  if (root.group("/trajectory")) {
    ojson f;
    for (const char* a : {"impact_index", "miss_mm", "miss_at_impact_mm", "impact_speed_mps", "impact_speed_mph",
                          "swing_plane_deg", "truth_miss_mm", "truth_impact_speed_mps"}) {
      if (const ResultValue* v = root.attribute("/trajectory", a)) f[a] = jsonNumber(v->numbers[0]);
    }
    out["figures"] = f;
  }
  return out;
}

// --- MATLAB .mat (MAT 5, matio) -------------------------------------------------------------------

/// matio's functions, from the library opened at the first .mat export: linked, libmatio (and the
/// libhdf5 it links, with its ~30 libraries) would be loaded by every kincal process.
struct Matio {
  decltype(&Mat_VarFree) VarFree = nullptr;
  decltype(&Mat_VarCreate) VarCreate = nullptr;
  decltype(&Mat_VarSetCell) VarSetCell = nullptr;
  decltype(&Mat_VarCreateStruct) VarCreateStruct = nullptr;
  decltype(&Mat_VarSetStructFieldByName) VarSetStructFieldByName = nullptr;
  decltype(&Mat_CreateVer) CreateVer = nullptr;
  decltype(&Mat_VarWrite) VarWrite = nullptr;
  decltype(&Mat_Close) Close = nullptr;
};

const Matio& matio() {
  static const Matio m = [] {
    void* handle = dlopen(KINCAL_MATIO_SONAME, RTLD_NOW | RTLD_LOCAL);  // kept until exit
    if (handle == nullptr) {
      const char* why = dlerror();
      throw IoError(std::string(KINCAL_MATIO_SONAME) + ": cannot load matio for the .mat export: " + (why ? why : "?") +
                    " (hint: install matio's library, Debian's libmatio11)");
    }
    Matio out;
    bool found = true;
    auto get = [&](auto& fn, const char* name) {
      fn = reinterpret_cast<std::remove_reference_t<decltype(fn)>>(dlsym(handle, name));
      found = found && fn != nullptr;
    };
    get(out.VarFree, "Mat_VarFree");
    get(out.VarCreate, "Mat_VarCreate");
    get(out.VarSetCell, "Mat_VarSetCell");
    get(out.VarCreateStruct, "Mat_VarCreateStruct");
    get(out.VarSetStructFieldByName, "Mat_VarSetStructFieldByName");
    get(out.CreateVer, "Mat_CreateVer");
    get(out.VarWrite, "Mat_VarWrite");
    get(out.Close, "Mat_Close");
    if (!found) throw IoError(std::string(KINCAL_MATIO_SONAME) + ": a matio function is missing (expected matio 1.5)");
    return out;
  }();
  return m;
}

struct MatVarDeleter {
  void operator()(matvar_t* v) const { matio().VarFree(v); }
};
using MatVar = std::unique_ptr<matvar_t, MatVarDeleter>;

/// A rows × cols double matrix from row-major values: MATLAB is column-major, so the values are
/// laid out column by column here and MATLAB's `size` is rows × cols.
MatVar matDouble(const char* name, const Eigen::MatrixXd& m) {
  std::size_t dims[2] = {static_cast<std::size_t>(m.rows()), static_cast<std::size_t>(m.cols())};
  Eigen::MatrixXd colmajor = m;  // Eigen's default storage is column-major, as MATLAB's
  return MatVar(matio().VarCreate(name, MAT_C_DOUBLE, MAT_T_DOUBLE, 2, dims, colmajor.data(), 0));
}

MatVar matString(const char* name, const std::string& s) {
  // MAT 5 char arrays of UTF-8 bytes. A char array is 1 x (its characters): matio reads that many
  // UTF-8 characters from the bytes, so a status reason's "ρ" (two bytes) must count once.
  std::size_t characters = 0;
  for (const unsigned char c : s) characters += (c & 0xC0u) != 0x80u ? 1 : 0;
  std::size_t dims[2] = {1, characters};
  std::string copy = s;
  return MatVar(matio().VarCreate(name, MAT_C_CHAR, MAT_T_UTF8, 2, dims, copy.data(), 0));
}

MatVar matCell(const char* name, const std::vector<std::string>& items) {
  std::size_t dims[2] = {items.size(), 1};
  matvar_t* cell = matio().VarCreate(name, MAT_C_CELL, MAT_T_CELL, 2, dims, nullptr, 0);
  for (std::size_t i = 0; i < items.size(); ++i) matio().VarSetCell(cell, static_cast<int>(i), matString(nullptr, items[i]).release());
  return MatVar(cell);
}

/// A 1×1 struct with the given fields (each field variable's ownership passes to the struct).
MatVar matStruct(const char* name, std::vector<std::pair<std::string, MatVar>> fields) {
  std::vector<const char*> names;
  for (const auto& f : fields) names.push_back(f.first.c_str());
  std::size_t dims[2] = {1, 1};
  matvar_t* s = matio().VarCreateStruct(name, 2, dims, names.data(), static_cast<unsigned>(names.size()));
  for (auto& f : fields) matio().VarSetStructFieldByName(s, f.first.c_str(), 0, f.second.release());
  return MatVar(s);
}

void exportMat(const ResultGroup& root, const std::string& file, const fs::path& path, bool force) {
  if (fs::exists(path) && !force) throw IoError(path.string() + ": exists already; expected a new file (hint: --force to overwrite)");
  const std::string tmp = path.string() + ".tmp";
  fs::remove(tmp);
  mat_t* mat = matio().CreateVer(tmp.c_str(), "kincal export (MAT 5, matio)", MAT_FT_MAT5);
  if (!mat) throw IoError(tmp + ": cannot create the .mat file");
  bool ok = true;
  auto write = [&](MatVar v) {
    if (!v || matio().VarWrite(mat, v.get(), MAT_COMPRESSION_NONE) != 0) ok = false;
  };
  try {
    if (root.group("/trajectory")) {
      std::vector<std::pair<std::string, MatVar>> f;
      f.emplace_back("t", matDouble(nullptr, need(root, "/trajectory/t", file).asMatrix()));
      f.emplace_back("club_head", matDouble(nullptr, need(root, "/trajectory/club_head", file).asMatrix()));
      f.emplace_back("speed", matDouble(nullptr, need(root, "/trajectory/speed", file).asMatrix()));
      f.emplace_back("q", matDouble(nullptr, need(root, "/trajectory/q", file).asMatrix()));
      if (const ResultValue* tp = root.dataset("/trajectory/truth_club_head")) f.emplace_back("truth_club_head", matDouble(nullptr, tp->asMatrix()));
      if (const ResultValue* j = root.dataset("/input/joint_names")) f.emplace_back("q_columns", matCell(nullptr, j->strings));
      f.emplace_back("club_head_columns", matCell(nullptr, {"x", "y", "z"}));
      f.emplace_back("units", matString(nullptr, "t s, club_head mm, speed m/s, q rad"));
      for (const char* a : {"impact_index", "miss_mm", "impact_speed_mps", "swing_plane_deg"}) {
        if (const ResultValue* v = root.attribute("/trajectory", a)) {
          Eigen::MatrixXd one(1, 1);
          one(0, 0) = v->numbers[0] + (std::string(a) == "impact_index" ? 1.0 : 0.0);  // MATLAB counts from 1
          f.emplace_back(a, matDouble(nullptr, one));
        }
      }
      write(matStruct("trajectory", std::move(f)));
    }
    for (const char* stage : {"identify", "calibrate"}) {
      const std::string g = std::string("/") + stage;
      if (!root.group(g)) continue;
      std::vector<std::pair<std::string, MatVar>> f;
      f.emplace_back("names", matCell(nullptr, need(root, g + "/names", file).strings));
      for (const char* d : {"values", "sigma", "truth", "covariance", "correlation", "residuals"}) {
        if (const ResultValue* v = root.dataset(g + "/" + d)) f.emplace_back(d, matDouble(nullptr, v->asMatrix()));
      }
      write(matStruct(stage, std::move(f)));
    }
    if (root.group("/input/touches")) {
      std::vector<std::pair<std::string, MatVar>> f;
      f.emplace_back("ids", matCell(nullptr, need(root, "/input/touches/ids", file).strings));
      for (const char* d : {"targets", "q", "t"}) {
        f.emplace_back(d, matDouble(nullptr, need(root, std::string("/input/touches/") + d, file).asMatrix()));
      }
      write(matStruct("touches", std::move(f)));
    }
    write(matString("status", statusOf(root)));
    if (const auto q = readStatus(root)) write(matCell("status_reasons", q->reasonLines()));
    write(matString("frame", "base frame: the foot/floor frame, z up, +y forward (towards the ball); mm"));
  } catch (...) {
    matio().Close(mat);
    fs::remove(tmp);
    throw;
  }
  if (matio().Close(mat) != 0) ok = false;
  if (!ok) {
    fs::remove(tmp);
    throw IoError(path.string() + ": matio could not write a variable");
  }
  fs::rename(tmp, path);
}

// --- dh_table: the calibrated subject as a model file ---------------------------------------------

nlohmann::json exportDhTable(const ResultGroup& root, const std::string& file) {
  const ResultValue* description = root.attribute("/model", "description");
  ModelDescription model;
  if (description && !description->strings.empty()) {
    model = modelDescriptionFromJson(nlohmann::json::parse(description->strings[0]), file + ": /model@description");
  } else {
    const ResultValue* name = root.attribute("/model", "name");
    if (!name || name->strings.empty()) throw InputError(file + ": /model@name: missing (expected a kincal result file)");
    PluginRegistry registry;
    registry.scanDefault();
    model = registry.createModel(name->strings[0])->describe(nlohmann::json::object(), file + ": /model");
  }
  const char* stage = root.group("/calibrate") ? "/calibrate" : root.group("/identify") ? "/identify" : nullptr;
  if (!stage) throw InputError(file + ": no /calibrate or /identify: nothing was estimated to export");
  const std::string g = stage;
  const ResultValue& names = need(root, g + "/names", file);
  const ResultValue& values = need(root, g + "/values", file);
  const ResultValue& sigma = need(root, g + "/sigma", file);
  std::map<std::string, double> sig;
  for (std::size_t i = 0; i < names.strings.size(); ++i) {
    const int p = model.parameterIndex(names.strings[i]);
    if (p >= 0) {
      model.parameters[static_cast<std::size_t>(p)].default_mm = values.numbers[i];
      sig[names.strings[i]] = sigma.numbers[i];
    }
  }
  // The joint zero offsets of the DH model (not the gyros' zero posture, which only shifts the
  // integrated angles) move into each joint's home.
  if (const ResultValue* offsets = root.dataset(g + "/joint_offsets")) {
    for (std::size_t k = 0; k < model.joints.size() && k < offsets->numbers.size(); ++k) {
      model.joints[k].home += offsets->numbers[k];
    }
  }
  nlohmann::json j = modelDescriptionToJson(model);
  j["name"] = model.name + "_" + (root.attribute("/input", "subject") ? root.attribute("/input", "subject")->brief() : "subject");
  j["summary"] = format("%s calibrated by kincal (%s of %s); defaults are the estimates, sigma their 1σ (mm)",
                        model.name.c_str(), stage + 1, fs::path(file).filename().string().c_str());
  for (auto& p : j["parameters"]) {
    const auto it = sig.find(p["name"].get<std::string>());
    if (it != sig.end() && std::isfinite(it->second)) p["sigma"] = it->second;
  }
  return j;
}

}  // namespace

int exportCommand(const Args& args) {
  po::options_description desc("kincal export");
  desc.add_options()("result", po::value<std::string>(), "result file (HDF5)")(
      "format", po::value<std::string>(), "csv (a folder of tables), json, mat (MATLAB, MAT 5) or dh_table (model file)")(
      "output,o", po::value<std::string>(), "output file (csv: folder); default beside RESULT")(
      "force", "overwrite existing output");
  po::positional_options_description positional;
  positional.add("result", 1);
  bool help = false;
  const auto vm = parseArgs(args, desc, positional, help);
  if (help) {
    printCommandHelp(std::cout, kUsage,
                     "Writes a result file in another format: csv, a folder of trajectory.csv, estimates.csv and "
                     "touches.csv (units in the column heads); json, one document with the same tables, the "
                     "figures and the status; mat, a MATLAB MAT 5 file (matio) with every matrix the right way "
                     "round; dh_table, the calibrated subject as a model file (each length as its default, with "
                     "its sigma) that fk --table, simulate and a later run take.",
                     "kincal export results/demo.h5 --format mat -o results/demo.mat",
                     "0 written; 2 bad usage or input (not a kincal result, an output there already)", desc);
    return kExitOk;
  }
  if (!vm.count("result")) throw UsageError{"RESULT is required"};
  if (!vm.count("format")) throw UsageError{"--format is required (csv, json, mat or dh_table)"};
  const std::string fmt = vm["format"].as<std::string>();
  if (fmt != "csv" && fmt != "json" && fmt != "mat" && fmt != "dh_table") {
    throw UsageError{"--format: expected csv, json, mat or dh_table, got \"" + fmt + "\""};
  }
  const std::string file = vm["result"].as<std::string>();
  const bool force = vm.count("force") > 0;
  const fs::path stem = fs::path(file).parent_path() / fs::path(file).stem();
  fs::path output = vm.count("output") ? fs::path(vm["output"].as<std::string>())
                    : fmt == "csv"     ? fs::path(stem.string() + "_csv")
                    : fmt == "dh_table" ? fs::path(stem.string() + "_model.json")
                                        : fs::path(stem.string() + "." + fmt);
  // Refuse before reading.
  if (fmt != "csv" && fs::exists(output) && !force) {
    throw IoError(output.string() + ": exists already; expected a new file (hint: --force to overwrite)");
  }
  const ResultGroup root = readResultFile(file);
  if (fmt == "csv") {
    exportCsv(root, file, output, force);
  } else if (fmt == "json") {
    writeText(output, exportJson(root, file).dump(1) + "\n", force);
  } else if (fmt == "mat") {
    exportMat(root, file, output, force);
  } else {
    writeText(output, exportDhTable(root, file).dump(2) + "\n", force);
  }
  std::cout << "wrote " << output.string() << "\n";
  return kExitOk;
}

}  // namespace kincal::cli
