// Identification of the five dh6 lengths from 2, 4 and 8 touches with each solver plugin, and
// calibration with joint offsets from 8 touches, through the stages as a user calls them. The same
// problems are written to JSON (KINCAL_BENCH_PROBLEMS=path) for bench/reference/identify_scipy.py.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "builtin_models.hpp"
#include "kincal/chain.hpp"
#include "kincal/problem.hpp"
#include "kincal/registry.hpp"
#include "kincal/solver_plugin.hpp"
#include "kincal/stages.hpp"

using namespace kincal;

namespace {

/// The subject: every length 10 % off the defaults (the start), alternately up and down.
Eigen::VectorXd truthLengths(const ModelDescription& model) {
  Eigen::VectorXd truth = model.defaults();
  for (Eigen::Index i = 0; i < truth.size(); ++i) truth[i] *= (i % 2 == 0) ? 1.1 : 0.9;
  return truth;
}

/// `count` touches at postures in the middle half of each range of motion, 0.5 mm touch noise;
/// with `offsets`, the gyros carry mounting offsets of a few degrees on joints 1–5.
std::vector<Touch> touches(int count, const std::string& prefix, unsigned seed, bool offsets) {
  const ModelDescription model = builtin::dh6();
  Chain chain(model);
  chain.setParameters(truthLengths(model));
  if (offsets) {
    Eigen::VectorXd o(6);
    o << 0.03, -0.05, 0.04, -0.02, 0.06, 0.0;
    chain.setJointOffsets(o);
  }
  ChainData data(chain);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.5);
  std::vector<Touch> out;
  for (int i = 0; i < count; ++i) {
    Touch t;
    t.id = prefix + std::to_string(i + 1);
    t.point = "P" + std::to_string(i + 1);
    t.q.resize(6);
    for (int k = 0; k < 6; ++k) {
      const double lo = chain.lowerLimits()[k], hi = chain.upperLimits()[k];
      t.q[k] =
          std::uniform_real_distribution<double>(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo))(rng);
    }
    forwardKinematics(chain, data, t.q);
    t.target_mm = data.endPosition() + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    out.push_back(t);
  }
  return out;
}

const PluginRegistry& registry() {
  static PluginRegistry* r = [] {
    auto* reg = new PluginRegistry;  // lives for the whole run, like the CLI's
    reg->scanDefault();
    return reg;
  }();
  return *r;
}

std::shared_ptr<SolverPlugin> solver(const std::string& name) {
  return registry().createAs<SolverPlugin>(PluginKind::kSolver, name);
}

void identifyBench(benchmark::State& state, const char* solver_name, int count) {
  const ModelDescription model = builtin::dh6();
  const auto t = touches(count, "I", 100u + static_cast<unsigned>(count), false);
  const auto s = solver(solver_name);
  IdentifyOptions options;  // direct, all five lengths, from the defaults
  Estimate e = identify(model, t, options, *s);
  if (!e.report.converged) state.SkipWithError(("not converged: " + e.report.termination).c_str());
  for (auto _ : state) {
    e = identify(model, t, options, *s);
    benchmark::DoNotOptimize(e.values.data());
  }
  state.counters["iterations_solver"] = e.report.iterations;
}

void calibrateBench(benchmark::State& state, const char* solver_name) {
  const ModelDescription model = builtin::dh6();
  auto all = touches(4, "I", 200u, true);
  const auto c = touches(8, "C", 201u, true);
  all.insert(all.end(), c.begin(), c.end());
  const auto qr = solver("linear_qr");
  IdentifyOptions io;
  io.touches = {"I1", "I2", "I3", "I4"};
  const Estimate identified = identify(model, all, io, *qr);
  CalibrateOptions options;
  options.joint_offsets = {1, 2, 3, 4, 5};
  const auto s = solver(solver_name);
  Estimate e = calibrate(model, all, identified, options, *s);
  if (!e.report.converged) state.SkipWithError(("not converged: " + e.report.termination).c_str());
  for (auto _ : state) {
    e = calibrate(model, all, identified, options, *s);
    benchmark::DoNotOptimize(e.values.data());
  }
  state.counters["iterations_solver"] = e.report.iterations;
}

/// The solve alone: the TouchProblem built once, then only the solver plugin's `solve` from the
/// same start — what the stage costs without its set-up and diagnostics (covariance, SVDs).
void solveBench(benchmark::State& state, const char* solver_name, int count) {
  const ModelDescription model = builtin::dh6();
  const auto t = touches(count, "I", 100u + static_cast<unsigned>(count), false);
  const auto s = solver(solver_name);
  Chain chain(model);
  ProblemSpec spec;
  for (const auto& p : model.parameters) spec.free.push_back(p.name);
  const TouchProblem problem(chain, t, spec, "bench");
  const nlohmann::json options = nlohmann::json::object();
  Eigen::VectorXd x = problem.initial();
  SolveReport report = s->solve(problem, options, "/solver/options", x);
  if (!report.converged) state.SkipWithError(("not converged: " + report.termination).c_str());
  for (auto _ : state) {
    problem.forgetEvaluations();  // a cold solve: no evaluation cached from the last iteration
    x = problem.initial();
    report = s->solve(problem, options, "/solver/options", x);
    benchmark::DoNotOptimize(x.data());
  }
}

/// The problems as JSON for the scipy reference: DH rows, start, touches.
void writeProblems(const char* path) {
  const ModelDescription model = builtin::dh6();
  nlohmann::json doc;
  doc["model"] = "dh6";
  const Eigen::VectorXd defaults = model.defaults();
  doc["start_mm"] = std::vector<double>(defaults.data(), defaults.data() + defaults.size());
  auto touchJson = [](const std::vector<Touch>& ts) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& t : ts) {
      a.push_back({{"q", std::vector<double>(t.q.data(), t.q.data() + t.q.size())},
                   {"target_mm", {t.target_mm.x(), t.target_mm.y(), t.target_mm.z()}}});
    }
    return a;
  };
  for (int count : {2, 4, 8}) {
    doc["problems"].push_back(
        {{"name", "identify/" + std::to_string(count)},
         {"offsets", false},
         {"touches", touchJson(touches(count, "I", 100u + static_cast<unsigned>(count), false))}});
  }
  // Calibration: from the linear identification of I1–I4, the eight C touches, offsets 1–5.
  auto all = touches(4, "I", 200u, true);
  const auto c = touches(8, "C", 201u, true);
  all.insert(all.end(), c.begin(), c.end());
  IdentifyOptions io;
  io.touches = {"I1", "I2", "I3", "I4"};
  const Estimate identified = identify(model, all, io, *solver("linear_qr"));
  std::vector<double> start;
  for (const auto& p : model.parameters) start.push_back(identified.lengths_mm.at(p.name));
  doc["problems"].push_back(
      {{"name", "calibrate/8"}, {"offsets", true}, {"start_mm", start}, {"touches", touchJson(c)}});
  std::ofstream(path) << doc.dump(1) << "\n";
}

}  // namespace

BENCHMARK_CAPTURE(identifyBench, linear_qr_2, "linear_qr", 2);
BENCHMARK_CAPTURE(identifyBench, linear_qr_4, "linear_qr", 4);
BENCHMARK_CAPTURE(identifyBench, linear_qr_8, "linear_qr", 8);
BENCHMARK_CAPTURE(identifyBench, ceres_lm_2, "ceres_lm", 2);
BENCHMARK_CAPTURE(identifyBench, ceres_lm_4, "ceres_lm", 4);
BENCHMARK_CAPTURE(identifyBench, ceres_lm_8, "ceres_lm", 8);
BENCHMARK_CAPTURE(identifyBench, nlopt_simplex_2, "nlopt_simplex", 2);
BENCHMARK_CAPTURE(identifyBench, nlopt_simplex_4, "nlopt_simplex", 4);
BENCHMARK_CAPTURE(identifyBench, nlopt_simplex_8, "nlopt_simplex", 8);
BENCHMARK_CAPTURE(solveBench, linear_qr_2, "linear_qr", 2);
BENCHMARK_CAPTURE(solveBench, linear_qr_4, "linear_qr", 4);
BENCHMARK_CAPTURE(solveBench, linear_qr_8, "linear_qr", 8);
BENCHMARK_CAPTURE(solveBench, ceres_lm_2, "ceres_lm", 2);
BENCHMARK_CAPTURE(solveBench, ceres_lm_4, "ceres_lm", 4);
BENCHMARK_CAPTURE(solveBench, ceres_lm_8, "ceres_lm", 8);
BENCHMARK_CAPTURE(solveBench, nlopt_simplex_4, "nlopt_simplex", 4);
BENCHMARK_CAPTURE(calibrateBench, ceres_lm_8, "ceres_lm");
BENCHMARK_CAPTURE(calibrateBench, nlopt_simplex_8, "nlopt_simplex");

int main(int argc, char** argv) {
  if (const char* path = std::getenv("KINCAL_BENCH_PROBLEMS")) writeProblems(path);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
