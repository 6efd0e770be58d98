// Work run in a child process with limits (kincal/isolated.hpp): an answer comes back whole, a
// kincal::Error keeps its class and message, a crash, a limit passed or a silent exit becomes an
// InputError naming what happened; and the result reader on files that crash libhdf5.
#include <doctest/doctest.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "kincal/error.hpp"
#include "kincal/isolated.hpp"
#include "kincal/results.hpp"

using namespace kincal;
namespace fs = std::filesystem;

namespace {

const ChildDescription kWho{"f.h5: not a readable kincal result", "libhdf5"};

ChildLimits small() {
  ChildLimits l;
  l.memory_bytes = std::uint64_t{256} << 20;
  l.cpu_seconds = 2;
  l.wall_seconds = 60;
  return l;
}

std::string failure(const std::function<std::string()>& work, const ChildLimits& limits) {
  try {
    (void)runInChild(work, limits, kWho);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("a child's answer comes back whole, larger than a pipe holds") {
  std::string big(3'000'000, '\0');
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<char>(i * 7 + i / 251);
  CHECK(runInChild([&] { return big; }, small(), kWho) == big);
  CHECK(runInChild([] { return std::string(); }, small(), kWho).empty());
}

TEST_CASE("a kincal::Error in the child is thrown again in the parent, same class and message") {
  CHECK_THROWS_WITH_AS(runInChild([]() -> std::string { throw IoError("f.h5: /g: cannot open (HDF5: #0 H5Gopen2())"); },
                                  small(), kWho),
                       "f.h5: /g: cannot open (HDF5: #0 H5Gopen2())", IoError);
  CHECK_THROWS_WITH_AS(runInChild([]() -> std::string { throw ConfigError("c.json: /a: bad"); }, small(), kWho),
                       "c.json: /a: bad", ConfigError);
  CHECK_THROWS_WITH_AS(runInChild([]() -> std::string { throw InputError("f.h5: /x: expected numbers"); }, small(), kWho),
                       "f.h5: /x: expected numbers", InputError);
  CHECK_THROWS_WITH_AS(runInChild([]() -> std::string { throw std::logic_error("a defect"); }, small(), kWho),
                       "a defect", std::runtime_error);
}

TEST_CASE("a child that segfaults is an InputError naming the signal") {
  CHECK(failure(
            [] {
              // A sanitizer build's SIGSEGV handler (and UBSan's null check) would report and exit 1
              // instead: the child dies by the signal's default action, as without a sanitizer.
              std::signal(SIGSEGV, SIG_DFL);
              volatile int* volatile p = nullptr;
              if (!childMemoryLimited()) std::raise(SIGSEGV);
              *p = 1;
              return std::string("not reached");
            },
            small()) == "f.h5: not a readable kincal result (libhdf5 crashed while reading it: SIGSEGV)");
  CHECK(failure(
            [] {
              std::abort();
              return std::string();
            },
            small()) == "f.h5: not a readable kincal result (libhdf5 crashed while reading it: SIGABRT)");
}

TEST_CASE("a child that needs more memory than its limit") {
  if (!childMemoryLimited()) {
    MESSAGE("a sanitizer build: the child's address space is not limited");
    return;
  }
  const ChildLimits l = small();
  CHECK(failure(
            [&] {
              std::vector<char> v(static_cast<std::size_t>(l.memory_bytes) * 2, 1);
              return std::string(1, v[v.size() / 2]);
            },
            l) == "f.h5: not a readable kincal result (libhdf5 needed more than 256 MB of memory while reading it "
                  "(hint: KINCAL_CHILD_MEMORY_MB raises the limit))");
  // Within the limit, the same work succeeds.
  CHECK(runInChild(
            [&] {
              std::vector<char> v(static_cast<std::size_t>(l.memory_bytes) / 4, 1);
              return std::string(1, v[v.size() / 2]);
            },
            l, kWho) == std::string(1, '\1'));
}

TEST_CASE("a child past its CPU or wall-clock limit is stopped") {
  ChildLimits l = small();
  l.cpu_seconds = 1;
  CHECK(failure(
            [] {
              volatile unsigned long n = 0;
              for (;;) n = n + 1;
              return std::string();
            },
            l) == "f.h5: not a readable kincal result (libhdf5 used more than 1 s of CPU while reading it (hint: "
                  "KINCAL_CHILD_CPU_SECONDS raises the limit))");
  l = small();
  l.wall_seconds = 1;
  const auto start = std::chrono::steady_clock::now();
  CHECK(failure(
            [] {
              ::sleep(30);
              return std::string();
            },
            l) == "f.h5: not a readable kincal result (libhdf5 did not finish reading it within 1 s (hint: "
                  "KINCAL_CHILD_WALL_SECONDS raises the limit))");
  CHECK(std::chrono::steady_clock::now() - start < std::chrono::seconds(20));
}

TEST_CASE("a child that exits without an answer") {
  CHECK(failure(
            [] {
              ::_exit(3);
              return std::string();
            },
            small()) == "f.h5: not a readable kincal result (libhdf5 ended while reading it with exit status 3 and no answer)");
}

TEST_CASE("children from several threads at once") {
  std::vector<std::thread> threads;
  std::vector<std::string> answers(4);
  for (std::size_t k = 0; k < answers.size(); ++k) {
    threads.emplace_back([&, k] { answers[k] = runInChild([k] { return std::string(100'000 + k, 'a' + static_cast<char>(k)); }, small(), kWho); });
  }
  for (auto& t : threads) t.join();
  for (std::size_t k = 0; k < answers.size(); ++k) CHECK(answers[k] == std::string(100'000 + k, 'a' + static_cast<char>(k)));
}

TEST_CASE("a result file that crashes libhdf5 is an error naming it, the parent goes on") {
  const std::string path = std::string(KINCAL_SOURCE_DIR) + "/fuzz/known/libhdf5-H5A__attr_release_table-segv.h5";
  CHECK_THROWS_WITH_AS(readResultFile(path),
                       (path + ": not a readable kincal result (libhdf5 crashed while reading it: SIGSEGV)").c_str(),
                       InputError);
  // The tree comes back through the child unchanged.
  const std::string golden = std::string(KINCAL_SOURCE_DIR) + "/tests/golden/gyro_adc_ceres_lm/s01.h5";
  {
    const ResultGroup a = readResultFile(golden), b = readResultFileInProcess(golden);
    CHECK(compareResults(a, b, CompareOptions{0, 0, {}, {}, {}, {}, {}}).empty());
    CHECK(decodeResultTree(encodeResultTree(b)).groups.size() == b.groups.size());
  }
}
