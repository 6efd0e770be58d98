// gyro_adc ingest of a 60 s, 6-channel, 1 kHz .lvm session (bench/ingest_simulate.json, written by
// `kincal simulate` in scripts/bench.sh; KINCAL_BENCH_SESSION=path/to/session.json): the .lvm parse
// alone from memory (MB/s), and the whole gyro_adc read — file, parse, counts → volts → rates,
// bias, mount-model solve, integration, absolute → relative, touches — per session (ms, and MB/s of
// .lvm); SHA-256 of the session's .lvm file (2.86 MB) by kincal's sha256Hex (OpenSSL EVP) and by
// the hand-written code it replaced (bench/reference/sha256_own.cpp), both checked equal first;
// the mount-model integration alone (MountSolver::integrate, dh6, 60 001 samples of a smooth
// motion of all six joints: the profile's harness; every step takes the full scheme, where the
// read's integration takes one solve on the steps where the gyros are quiet, kQuietStepRad).
// The process's allocator is set as the command line sets it (kincal::keepFreedHeap), so the read
// is timed as `kincal` runs it; with KINCAL_BENCH_MALLOC=default glibc's defaults stay and the
// session read is reported as gyroAdcSessionDefaultMalloc (what the read cost before the command
// line kept its freed heap: the baseline beside it in scripts/bench.sh's table).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string_view>

#include "builtin_models.hpp"
#include "kincal/heap.hpp"
#include "kincal/lvm.hpp"
#include "kincal/mount_model.hpp"
#include "kincal/registry.hpp"
#include "kincal/sensor_plugin.hpp"
#include "kincal/sha256.hpp"

namespace bench {
std::string ownSha256Hex(std::string_view bytes);
}

using namespace kincal;

namespace {

std::filesystem::path sessionPath() {
  const char* path = std::getenv("KINCAL_BENCH_SESSION");
  return path ? std::filesystem::path(path) : std::filesystem::path();
}

std::filesystem::path lvmPath() { return sessionPath().parent_path() / "recording.lvm"; }

std::string lvmText() {
  std::ifstream in(lvmPath(), std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

template <std::string (*Hash)(std::string_view)>
void sha256Bench(benchmark::State& state) {
  if (sessionPath().empty()) return state.SkipWithError("KINCAL_BENCH_SESSION is not set");
  const std::string text = lvmText();
  if (sha256Hex(text) != bench::ownSha256Hex(text)) return state.SkipWithError("the two SHA-256 disagree");
  for (auto _ : state) {
    std::string digest = Hash(text);
    benchmark::DoNotOptimize(digest.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(text.size()));
}

void sha256Evp(benchmark::State& state) { sha256Bench<sha256Hex>(state); }
void sha256Own(benchmark::State& state) { sha256Bench<bench::ownSha256Hex>(state); }

void lvmParse(benchmark::State& state) {
  if (sessionPath().empty()) return state.SkipWithError("KINCAL_BENCH_SESSION is not set");
  std::ifstream in(lvmPath(), std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  for (auto _ : state) {
    LvmTable table = parseLvm(text, "recording.lvm");
    benchmark::DoNotOptimize(table.columns.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(text.size()));
}

void gyroAdcSession(benchmark::State& state) {
  if (sessionPath().empty()) return state.SkipWithError("KINCAL_BENCH_SESSION is not set");
  static PluginRegistry* registry = [] {
    auto* r = new PluginRegistry;  // lives for the whole run, like the CLI's
    r->scanDefault();
    return r;
  }();
  const auto sensor = registry->createAs<SensorPlugin>(PluginKind::kSensor, "gyro_adc");
  const ModelDescription model = builtin::dh6();
  const nlohmann::json options = {{"session", sessionPath().string()}};
  const auto bytes = static_cast<std::int64_t>(std::filesystem::file_size(lvmPath()));
  for (auto _ : state) {
    Recording recording = sensor->read(model, options, "/sensor");
    benchmark::DoNotOptimize(recording.swings.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * bytes);
}

/// dh6's gyro rates for q_k(t) = a_k (sin(f_k t + k) − sin k), 1 kHz for 60 s; with the
/// condition estimate of every sample (as the read) or without (as calibrate's passes).
void mountIntegrateHarness(benchmark::State& state, bool condition) {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  MountSolver solver(chain, model.gyros, "bench");
  const Eigen::Index n = 60001;
  Eigen::VectorXd t(n);
  Eigen::MatrixXd omega(n, 6);
  Eigen::VectorXd q(6), dq(6);
  for (Eigen::Index i = 0; i < n; ++i) {
    t[i] = static_cast<double>(i) * 1e-3;
    for (int k = 0; k < 6; ++k) {
      const double f = 0.3 + 0.17 * k, a = 0.6 + 0.1 * k;
      q[k] = a * std::sin(f * t[i] + k) - a * std::sin(static_cast<double>(k));
      dq[k] = a * f * std::cos(f * t[i] + k);
    }
    omega.row(i) = solver.forward(q, dq).transpose();
  }
  const Eigen::VectorXd q0 = Eigen::VectorXd::Zero(6);
  Eigen::VectorXd rcond;
  for (auto _ : state) {
    Eigen::MatrixXd angles = solver.integrate(t, omega, q0, condition ? &rcond : nullptr);
    benchmark::DoNotOptimize(angles.data());
  }
  state.counters["shortcut_solves"] = static_cast<double>(solver.shortcutSolves());
  state.counters["qr_solves"] = static_cast<double>(solver.qrSolves());
}
void mountIntegrate(benchmark::State& state) { mountIntegrateHarness(state, true); }
void mountIntegrateNoRcond(benchmark::State& state) { mountIntegrateHarness(state, false); }

}  // namespace

BENCHMARK(lvmParse)->Unit(benchmark::kMillisecond);
BENCHMARK(sha256Evp)->Unit(benchmark::kMillisecond);
BENCHMARK(sha256Own)->Unit(benchmark::kMillisecond);
BENCHMARK(mountIntegrate)->Unit(benchmark::kMillisecond);
BENCHMARK(mountIntegrateNoRcond)->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  const char* malloc_setting = std::getenv("KINCAL_BENCH_MALLOC");
  const bool glibc_default = malloc_setting && std::string_view(malloc_setting) == "default";
  if (!glibc_default) keepFreedHeap();
  benchmark::RegisterBenchmark(glibc_default ? "gyroAdcSessionDefaultMalloc" : "gyroAdcSession", gyroAdcSession)
      ->Unit(benchmark::kMillisecond);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
