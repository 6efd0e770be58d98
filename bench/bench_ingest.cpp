// gyro_adc ingest of a 60 s, 6-channel, 1 kHz .lvm session (bench/ingest_simulate.json, written by
// `kincal simulate` in scripts/bench.sh; KINCAL_BENCH_SESSION=path/to/session.json): the .lvm parse
// alone from memory (MB/s), and the whole gyro_adc read — file, parse, counts → volts → rates,
// bias, mount-model solve, integration, absolute → relative, touches — per session (ms, and MB/s of
// .lvm).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "builtin_models.hpp"
#include "kincal/lvm.hpp"
#include "kincal/registry.hpp"
#include "kincal/sensor_plugin.hpp"

using namespace kincal;

namespace {

std::filesystem::path sessionPath() {
  const char* path = std::getenv("KINCAL_BENCH_SESSION");
  return path ? std::filesystem::path(path) : std::filesystem::path();
}

std::filesystem::path lvmPath() { return sessionPath().parent_path() / "recording.lvm"; }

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

}  // namespace

BENCHMARK(lvmParse)->Unit(benchmark::kMillisecond);
BENCHMARK(gyroAdcSession)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
