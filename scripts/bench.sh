#!/usr/bin/env bash
# Runs the benchmarks of bench/ and prints one table: kincal's figure, the peer's figure measured
# in the same run, and the ratio. Usage: scripts/bench.sh BUILD_DIR
set -euo pipefail
build=${1:-build-bench}
here=$(cd "$(dirname "$0")" && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
export KINCAL_PLUGIN_PATH=  # only the build's own plugins
"$build/bench/bench_kinematics" --benchmark_repetitions=5 --benchmark_enable_random_interleaving=true --benchmark_report_aggregates_only=true \
  --benchmark_format=json --benchmark_out="$out/kinematics.json" --benchmark_out_format=json >/dev/null
# The identification problems are written by bench_identify and solved again by scipy, in this run.
KINCAL_BENCH_PROBLEMS="$out/problems.json" "$build/bench/bench_identify" --benchmark_repetitions=3 --benchmark_enable_random_interleaving=true \
  --benchmark_min_time=0.2 --benchmark_report_aggregates_only=true \
  --benchmark_format=json --benchmark_out="$out/identify.json" --benchmark_out_format=json >/dev/null
/usr/bin/python3 "$here/../bench/reference/identify_scipy.py" "$out/problems.json" "$out/scipy.json"
# gyro_adc ingest: a 60 s, 6-channel, 1 kHz session simulated for this run.
"$build/kincal" simulate "$here/../bench/ingest_simulate.json" -o "$out/ingest" >/dev/null
KINCAL_BENCH_SESSION="$out/ingest/ingest60/session.json" "$build/bench/bench_ingest" --benchmark_repetitions=3 \
  --benchmark_report_aggregates_only=true \
  --benchmark_format=json --benchmark_out="$out/ingest.json" --benchmark_out_format=json >/dev/null
# The same session read with glibc's allocator at its defaults (before the command line kept its
# freed heap): the session read's baseline in the same run.
KINCAL_BENCH_MALLOC=default KINCAL_BENCH_SESSION="$out/ingest/ingest60/session.json" "$build/bench/bench_ingest" \
  --benchmark_filter=gyroAdcSession --benchmark_repetitions=3 --benchmark_report_aggregates_only=true \
  --benchmark_format=json --benchmark_out="$out/ingest_default_malloc.json" --benchmark_out_format=json >/dev/null
# The hand-written SVD and the old mount-model QR beside Eigen's decompositions.
"$build/bench/bench_linalg" --benchmark_repetitions=3 --benchmark_enable_random_interleaving=true --benchmark_min_time=0.2 \
  --benchmark_report_aggregates_only=true \
  --benchmark_format=json --benchmark_out="$out/linalg.json" --benchmark_out_format=json >/dev/null
# Whole-process CPU time of fk and identify (and the baseline: every plugin, HDF5 and matio loaded;
# the machine's floor: a C++ program that prints one line).
/usr/bin/python3 "$here/../bench/bench_startup.py" "$build/kincal" "$out/startup" "$out/startup.json" 30 "$build/bench/bench_cxx_floor"
# kincal batch end to end (200 generated sessions, -j 1 and -j 2), when the command exists.
if "$build/kincal" batch --help >/dev/null 2>&1; then
  mkdir -p "$out/batch"
  "$here/../bench/bench_batch.sh" "$build" "$out/batch" "$out/batch.json" 2>/dev/null
  rm -rf "$out/batch"
fi
/usr/bin/python3 "$here/bench_table.py" "$out"/*.json
