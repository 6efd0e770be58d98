// The HDF5 writer and reader: a round trip, units, strings, --force, no file after a failure.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>

#include "kincal/error.hpp"
#include "kincal/results.hpp"

using namespace kincal;
namespace fs = std::filesystem;

TEST_CASE("write and read back a result tree") {
  const fs::path dir = fs::temp_directory_path() / "kincal_test_results";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string path = (dir / "r.h5").string();
  ResultGroup root;
  root.attributes["config"] = ResultValue::text("{\"ünïcode\": 1}");
  root.attributes["n"] = ResultValue::integer(42);
  Eigen::MatrixXd m(2, 3);
  m << 1, 2, 3, 4, 5, 6;
  root.groups["g"].datasets["m"] = ResultValue::matrix(m, "mm");
  root.groups["g"].datasets["names"] = ResultValue::stringList({"a", "bé"});
  // More strings than the writer's conversion buffer holds (8192): written in strips.
  std::vector<std::string> many;
  for (int i = 0; i < 20000; ++i) {
    std::string item(1, 's');
    item.append(std::to_string(i * 7919 % 20011)).append(static_cast<std::size_t>(i % 37), 'x');
    many.push_back(item);
  }
  root.groups["g"].datasets["many"] = ResultValue::stringList(many);
  root.groups["g"].attributes["v"] = ResultValue::vector3(Eigen::Vector3d(1, 2, 3), "mm");
  writeResultFile(path, root, false);
  CHECK(!fs::exists(path + ".tmp"));
  const ResultGroup back = readResultFile(path);
  REQUIRE(back.dataset("/g/m") != nullptr);
  CHECK(back.dataset("/g/m")->asMatrix() == m);
  CHECK(back.dataset("/g/m")->units == "mm");
  CHECK(back.dataset("/g/names")->strings == std::vector<std::string>{"a", "bé"});
  CHECK(back.dataset("/g/many")->strings == many);
  CHECK(back.attribute("/", "config")->strings.front() == "{\"ünïcode\": 1}");
  CHECK(back.attribute("/", "n")->kind == ResultValue::Kind::kInteger);
  CHECK(compareResults(back, root, {}).empty());

  ResultGroup changed = root;
  changed.groups["g"].datasets["m"].numbers[4] = 5.5;
  const auto diffs = compareResults(changed, root, {});
  REQUIRE(diffs.size() == 1);
  CHECK(diffs[0] == "/g/m[1, 1]: 5.5 vs 5 (|diff| 0.5 > tol 6e-09)");

  // It was read back above, so it is now an input of this process: never replaced, even with force.
  CHECK_THROWS_WITH_AS(writeResultFile(path, root, true),
                       (path + ": is the same file as the input " + path +
                        " of this run; refused (an output never replaces an input; hint: choose another output)")
                           .c_str(),
                       IoError);
  const std::string other = (dir / "r2.h5").string();
  writeResultFile(other, root, false);
  CHECK_THROWS_WITH_AS(writeResultFile(other, root, false),
                       (other + ": exists already; expected a new file (hint: --force to overwrite)").c_str(), IoError);
  writeResultFile(other, changed, true);
  CHECK(readResultFile(other).dataset("/g/m")->numbers[4] == 5.5);

  // A failing write (under a file, not a folder) leaves nothing behind; missing folders are made.
  { std::ofstream((dir / "afile").string()) << "x"; }
  const std::string bad = (dir / "afile" / "r.h5").string();
  CHECK_THROWS_WITH_AS(writeResultFile(bad, root, false),
                       (bad + ": " + (dir / "afile").string() + " is a file, not a folder; expected the folder to write in").c_str(),
                       IoError);
  writeResultFile((dir / "new" / "sub" / "r.h5").string(), root, false);
  CHECK(readResultFile((dir / "new" / "sub" / "r.h5").string()).dataset("/g/m")->asMatrix() == m);
  for (const auto& entry : fs::recursive_directory_iterator(dir)) CHECK(entry.path().extension() != ".tmp");
  fs::remove_all(dir);
}
