// file_replay: joint-angle tables from CSV (a simulated session's replay table) and HDF5 files in
// kincal's layout, against the truth they were written from.
#include <doctest/doctest.h>

#include "approx.hpp"
#include <hdf5.h>

#include <cmath>

#include "builtin_models.hpp"
#include "kincal/error.hpp"
#include "sensor_test_support.hpp"

using namespace kincal;
using nlohmann::json;

namespace {

void writeDataset(hid_t file, const char* name, const Eigen::MatrixXd& m, int rank) {
  const hsize_t dims[2] = {static_cast<hsize_t>(m.rows()), static_cast<hsize_t>(m.cols())};
  const hid_t space = H5Screate_simple(rank, dims, nullptr);
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hid_t ds = H5Dcreate2(file, name, H5T_NATIVE_DOUBLE, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  REQUIRE(ds >= 0);
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_major = m;
  REQUIRE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, row_major.data()) >= 0);
  H5Dclose(ds);
  H5Pclose(lcpl);
  H5Sclose(space);
}

void writeStrings(hid_t file, const char* name, const std::vector<std::string>& values) {
  const hsize_t n = values.size();
  const hid_t space = H5Screate_simple(1, &n, nullptr);
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, H5T_VARIABLE);
  H5Tset_cset(type, H5T_CSET_UTF8);
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hid_t ds = H5Dcreate2(file, name, type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  std::vector<const char*> raw;
  for (const auto& v : values) raw.push_back(v.c_str());
  REQUIRE(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data()) >= 0);
  H5Dclose(ds);
  H5Pclose(lcpl);
  H5Tclose(type);
  H5Sclose(space);
}

}  // namespace

TEST_CASE("a simulated session's joint-angle table replays to the truth") {
  const ModelDescription model = builtin::dh6();
  const std::string path = test::simulateToFolder(model, test::subject("r1", "mems_consumer"), "replay");
  const Recording r = test::sensor("file_replay")->read(model, {{"session", path}}, "/sensor");
  REQUIRE(r.truth.has_value());
  REQUIRE(r.touches.size() == 6);
  for (const auto& t : r.touches) {
    CAPTURE(t.id);
    CHECK((t.q - r.truth->touch_q.at(t.id)).cwiseAbs().maxCoeff() < 1e-9);
    CHECK(t.q_spread.maxCoeff() < 1e-9);
  }
  CHECK(r.touches[0].wrist_at_home);
  REQUIRE(r.swings.size() == 1);
  const Swing& s = r.swings[0];
  const Eigen::MatrixXd& truth = r.truth->swing_q.at(s.id);
  REQUIRE(s.t_s.size() > 100);
  // The table is at 100 Hz, the truth at the sensor's 1 kHz: compare at the table's times.
  const json tj = json::parse(test::readText(std::filesystem::path(path).parent_path() / "truth.json"));
  const double t0 = tj["swings"][0]["t_s"][0].get<double>();
  double worst = 0;
  for (Eigen::Index i = 0; i < s.t_s.size(); ++i) {
    const auto k = static_cast<Eigen::Index>(std::llround((s.t_s[i] - t0) * 1000.0));
    REQUIRE(k < truth.rows());
    worst = std::max(worst, (s.q.row(i) - truth.row(k)).cwiseAbs().maxCoeff());
  }
  CHECK(worst < 1e-9);
}

TEST_CASE("an HDF5 file in kincal's layout replays touches and trajectory") {
  const ModelDescription model = builtin::dh6();
  const auto dir = test::freshFolder("h5");
  const std::string file = (dir / "result.h5").string();
  Eigen::VectorXd t = Eigen::VectorXd::LinSpaced(50, 0.0, 0.49);
  Eigen::MatrixXd q(50, 6);
  for (Eigen::Index i = 0; i < 50; ++i) {
    for (int k = 0; k < 6; ++k) q(i, k) = 0.01 * static_cast<double>(i) * (k + 1);
  }
  Eigen::MatrixXd targets(2, 3), tq(2, 6);
  targets << 300, 800, 700, -200, 700, 900;
  tq << 0.1, 0.2, 0.3, 0.4, 0.0, 0.0, -0.1, -0.2, -0.3, 0.5, 0.0, 0.0;
  {
    const hid_t f = H5Fcreate(file.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    REQUIRE(f >= 0);
    writeDataset(f, "/trajectory/t", t, 1);
    writeDataset(f, "/trajectory/q", q, 2);
    writeDataset(f, "/input/touches/targets", targets, 2);
    writeDataset(f, "/input/touches/q", tq, 2);
    writeStrings(f, "/input/touches/ids", {"I1", "I2"});
    H5Fclose(f);
  }
  const Recording r = test::sensor("file_replay")->read(model, {{"file", file}}, "/sensor");
  REQUIRE(r.touches.size() == 2);
  CHECK(r.touches[1].id == "I2");
  CHECK((r.touches[1].target_mm - targets.row(1).transpose()).norm() == 0.0);
  CHECK((r.touches[0].q - tq.row(0).transpose()).norm() == 0.0);
  REQUIRE(r.swings.size() == 1);
  CHECK((r.swings[0].q - q).norm() == 0.0);
  CHECK((r.swings[0].t_s - t).norm() == 0.0);
  // The wrong model's joints are refused.
  CHECK_THROWS_WITH_AS(test::sensor("file_replay")->read(builtin::dh4(), {{"file", file}}, "/sensor"),
                       (file + ": /input/touches/q: expected n x 4 (the joints of dh4), got 2 x 6").c_str(), InputError);
  const std::string not_h5 = (dir / "plain.h5").string();
  test::writeText(not_h5, "hello");
  CHECK_THROWS_WITH_AS(test::sensor("file_replay")->read(model, {{"file", not_h5}}, "/sensor"),
                       (not_h5 + ": not an HDF5 file or not readable").c_str(), IoError);
}

TEST_CASE("CSV joint tables: columns by joint name, touches by window, bad tables refused") {
  const ModelDescription model = builtin::dh4();
  const auto dir = test::freshFolder("csv");
  const std::string file = (dir / "q.csv").string();
  test::writeText(file, "time_s,waist_rotation,shoulder_abduction,shoulder_flexion,elbow_flexion\n"
                        "0.0,0.1,0.2,0.3,0.4\n0.1,0.1,0.2,0.3,0.4\n0.2,0.3,0.2,0.3,0.4\n");
  const Recording r = test::sensor("file_replay")->read(
      model, {{"file", file}, {"touches", {{{"id", "I1"}, {"target_mm", {1, 2, 3}}, {"start_s", 0.0}, {"end_s", 0.15}}}}}, "/sensor");
  REQUIRE(r.touches.size() == 1);
  CHECK(r.touches[0].q[0] == test::relative(0.1, 1e-12));
  CHECK(r.touches[0].q[3] == test::relative(0.4, 1e-12));
  CHECK(r.swings[0].q(2, 0) == test::relative(0.3, 1e-12));
  test::writeText(file, "time_s,waist_rotation,shoulder_abduction,shoulder_flexion,elbow\n0,0,0,0,0\n");
  CHECK_THROWS_WITH_AS(test::sensor("file_replay")->read(model, {{"file", file}}, "/sensor"),
                       (file + ": unknown column \"elbow\" for model dh4; expected the joints waist_rotation, "
                               "shoulder_abduction, shoulder_flexion, elbow_flexion (or q1..q4)").c_str(),
                       InputError);
  test::writeText(file, "t,q1,q2,q3,q4\n0,0,0,0,0\n0.1,0,0,0,0\n0.05,0,0,0,0\n");
  CHECK_THROWS_WITH_AS(test::sensor("file_replay")->read(model, {{"file", file}}, "/sensor"),
                       (file + ":4: column 1 \"t\": time goes backwards within segment 1; expected at least 0.1 (line 3), "
                               "got 0.05 (hint: sort the rows, or split the file where the time restarts)").c_str(),
                       InputError);
  CHECK_THROWS_WITH_AS(test::sensor("file_replay")->read(model, {{"file", file}, {"session", "x"}}, "/sensor"),
                       "/sensor: expected exactly one of \"session\" (a session.json with a replay table) or \"file\" (.csv, .h5)",
                       ConfigError);
}
