// Output files: input identity, non-regular targets, unique temporaries, writers racing in one
// process (the folder lock between threads, as in `kincal batch -j N`).
#include <doctest/doctest.h>
#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/output_file.hpp"
#include "kincal/results.hpp"

using namespace kincal;
namespace fs = std::filesystem;

namespace {

fs::path freshFolder(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("kincal_test_output_file_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string contents(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void put(const fs::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

std::vector<std::string> names(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("an output that is an input of the run is refused, whatever its name") {
  const fs::path dir = freshFolder("input");
  put(dir / "in.json", "{}");
  fs::create_hard_link(dir / "in.json", dir / "link.json");
  noteInput((dir / "in.json").string());
  const std::string input = (dir / "in.json").string();
  for (const fs::path& out : {dir / "in.json", dir / "." / "in.json", dir / "link.json"}) {
    CHECK_THROWS_WITH_AS(OutputFile(out.string(), true),
                         (out.string() + ": is the same file as the input " + input +
                          " of this run; refused (an output never replaces an input; hint: choose another output)")
                             .c_str(),
                         IoError);
  }
  CHECK(contents(dir / "in.json") == "{}");
  // An input removed since is no input any more (its inode may be reused by a new file).
  put(dir / "gone.json", "{}");
  noteInput((dir / "gone.json").string());
  fs::remove(dir / "gone.json");
  put(dir / "later.json", "{}");
  writeOutputFile((dir / "later.json").string(), "replaced", true);
  CHECK(contents(dir / "later.json") == "replaced");
  // A missing path noted as an input is ignored.
  noteInput((dir / "missing.json").string());
  writeOutputFile((dir / "missing.json").string(), "new", false);
  CHECK(contents(dir / "missing.json") == "new");
  fs::remove_all(dir);
}

TEST_CASE("only a regular file is replaced; the path names a file in a folder") {
  const fs::path dir = freshFolder("kinds");
  REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);
  fs::create_symlink("target", dir / "link");
  fs::create_directories(dir / "sub");
  put(dir / "afile", "x");
  const std::string d = dir.string();
  CHECK_THROWS_WITH_AS(OutputFile(d + "/fifo", true),
                       (d + "/fifo: is a FIFO; refused (an output replaces only a regular file; hint: name a regular file)").c_str(),
                       IoError);
  CHECK_THROWS_WITH_AS(OutputFile(d + "/link", true),
                       (d + "/link: is a symbolic link; refused (an output replaces only a regular file; hint: name a "
                            "regular file)")
                           .c_str(),
                       IoError);
  CHECK_THROWS_WITH_AS(OutputFile(d + "/sub", true),
                       (d + "/sub: is a folder; expected a file name (e.g. " + d + "/sub/result.h5)").c_str(), IoError);
  CHECK_THROWS_WITH_AS(OutputFile(d + "/new/", true),
                       (d + "/new/: names a folder; expected a file name (e.g. " + d + "/new/result.h5)").c_str(),
                       IoError);
  CHECK_THROWS_WITH_AS(OutputFile(d + "/afile/x/y.h5", true),
                       (d + "/afile/x/y.h5: " + d + "/afile is a file, not a folder; expected the folder to write in").c_str(),
                       IoError);
  CHECK_THROWS_WITH_AS(prepareOutputFolder(d + "/afile"),
                       (d + "/afile: is a file, not a folder; expected the folder to write the results in").c_str(), IoError);
  CHECK_THROWS_WITH_AS(OutputFile(d + "/afile", false),
                       (d + "/afile: exists already; expected a new file (hint: --force to overwrite)").c_str(), IoError);
  CHECK(names(dir) == std::vector<std::string>{"afile", "fifo", "link", "sub"});
  fs::remove_all(dir);
}

TEST_CASE("the temporary is this writer's own, in the target's folder, and gone unless committed") {
  const fs::path dir = freshFolder("temporary");
  const std::string path = (dir / "out.h5").string();
  put(dir / "out.h5.tmp", "someone else's");
  {
    OutputFile out(path, false);
    CHECK(out.temporary().empty());
    out.write("abc", 3);
    const std::string tmp = out.temporary();
    CHECK(tmp.rfind(path + ".", 0) == 0);
    CHECK(tmp.size() > path.size() + 4);
    CHECK(tmp.substr(tmp.size() - 4) == ".tmp");
    CHECK(contents(tmp) == "abc");
    CHECK(!fs::exists(path));
  }
  CHECK(names(dir) == std::vector<std::string>{"out.h5.tmp"});
  writeOutputFile(path, "new", false);
  CHECK(contents(path) == "new");
  CHECK(contents(dir / "out.h5.tmp") == "someone else's");
  // The new file's mode follows the umask, as a file created by open(2) would.
  const mode_t mask = ::umask(0);
  ::umask(mask);
  struct stat st {};
  REQUIRE(::stat(path.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == (0666 & ~mask));
  // Missing folders are created.
  writeOutputFile((dir / "a" / "b" / "c.txt").string(), "deep", false);
  CHECK(contents(dir / "a" / "b" / "c.txt") == "deep");
  fs::remove_all(dir);
}

TEST_CASE("writers racing to one output end with one complete file and an error for each other") {
  const fs::path dir = freshFolder("race");
  const std::string path = (dir / "out.bin").string();
  for (const bool force : {true, false}) {
    fs::remove(path);
    constexpr int kWriters = 8;
    std::vector<std::unique_ptr<OutputFile>> outs;
    for (int i = 0; i < kWriters; ++i) outs.push_back(std::make_unique<OutputFile>(path, force));
    std::vector<std::string> errors(kWriters);
    std::atomic<int> ready{0}, wins{0};
    std::vector<std::thread> threads;
    for (int i = 0; i < kWriters; ++i) {
      threads.emplace_back([&, i] {
        const std::string bytes(200000, static_cast<char>('a' + i));
        ++ready;
        while (ready.load() < kWriters) std::this_thread::yield();
        try {
          outs[static_cast<std::size_t>(i)]->write(bytes.data(), bytes.size());
          outs[static_cast<std::size_t>(i)]->commit();
          ++wins;
        } catch (const IoError& e) {
          errors[static_cast<std::size_t>(i)] = e.what();
        }
      });
    }
    for (auto& t : threads) t.join();
    outs.clear();
    CHECK(wins.load() == 1);
    const std::string have = contents(path);
    REQUIRE(have.size() == 200000);
    CHECK(have == std::string(200000, have[0]));
    int refused = 0;
    for (const auto& e : errors) {
      if (e.empty()) continue;
      ++refused;
      CHECK(e == path + ": another process wrote it while this one ran; left as it is, this result was not written (hint: " +
                     (force ? "one writer per output file)" : "--force to overwrite)"));
    }
    CHECK(refused == kWriters - 1);
    CHECK(names(dir) == std::vector<std::string>{"out.bin"});
  }
  fs::remove_all(dir);
}

TEST_CASE("an HDF5 failure while the result is built closes every handle and leaves no file") {
  const fs::path dir = freshFolder("hdf5");
  const std::string path = (dir / "r.h5").string();
  ResultGroup root;
  root.attributes["n"] = ResultValue::integer(1);
  root.groups["g"].datasets["ok"] = ResultValue::vector(Eigen::Vector3d(1, 2, 3), "mm");
  // A dataset name with a '/' into a group that does not exist: H5Dcreate2 fails mid-file.
  root.groups["g"].groups["h"].datasets["missing/x"] = ResultValue::vector(Eigen::Vector3d(4, 5, 6), "mm");
  try {
    writeResultFile(path, root, false);
    FAIL("expected an IoError");
  } catch (const IoError& e) {
    const std::string what = e.what();
    CHECK(what.rfind(path + ": ", 0) == 0);
    CHECK(what.find("/g/h/missing/x: cannot create the dataset (HDF5: #0 H5Dcreate2()") != std::string::npos);
  }
  CHECK(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) == 0);
  CHECK(names(dir).empty());
  // The library is in order: the same tree without the bad name writes and reads back.
  root.groups["g"].groups.clear();
  writeResultFile(path, root, false);
  CHECK(readResultFile(path).dataset("/g/ok")->numbers == std::vector<double>{1, 2, 3});
  CHECK(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) == 0);
  fs::remove_all(dir);
}
