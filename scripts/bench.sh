#!/usr/bin/env bash
# Runs the benchmarks of bench/ and prints one table: kincal's figure, the peer's figure measured
# in the same run, and the ratio. Usage: scripts/bench.sh BUILD_DIR
set -euo pipefail
build=${1:-build-bench}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$build/bench/bench_kinematics" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
  --benchmark_format=json --benchmark_out="$out/kinematics.json" --benchmark_out_format=json >/dev/null
/usr/bin/python3 "$(dirname "$0")/bench_table.py" "$out"/*.json
