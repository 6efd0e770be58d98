#!/usr/bin/env bash
# Runs the libFuzzer harnesses one after another, each for SECONDS, on one core at low priority.
# usage: fuzz/run.sh BUILD_DIR SECONDS [TARGET...]   (targets: lvm session config touches hdf5)
# Per target, under BUILD_DIR/fuzz/: corpus/T (the growing corpus; the seeds in seeds/T are read,
# never written), artifacts/T/ (crash-*, leak-*, timeout-*, oom-*: each one input that failed),
# logs/T.log. Prints a summary (time, executions, cov, ft, failing inputs) and writes it to
# summary.txt. Exit status 1 when any target left a failing input.
set -uo pipefail
build=${1:?usage: fuzz/run.sh BUILD_DIR SECONDS [TARGET...]}
seconds=${2:?usage: fuzz/run.sh BUILD_DIR SECONDS [TARGET...]}
shift 2
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(lvm session config touches hdf5)
here=$(cd "$(dirname "$0")" && pwd)
dir=$build/fuzz

export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

declare -A max_len=([lvm]=16384 [session]=16384 [config]=16384 [touches]=8192 [hdf5]=81920)
summary=$dir/summary.txt
printf '%-8s %8s %12s %8s %8s %6s\n' target seconds executions cov ft failed | tee "$summary"
status=0
for t in "${targets[@]}"; do
  bin=$dir/fuzz_$t
  if [ ! -x "$bin" ] || [ -z "${max_len[$t]:-}" ]; then
    echo "fuzz/run.sh: no harness $t (known: ${!max_len[*]})" >&2
    exit 2
  fi
  mkdir -p "$dir/corpus/$t" "$dir/artifacts/$t" "$dir/logs"
  dict=()
  [ "$t" = lvm ] || [ "$t" = hdf5 ] || dict=(-dict="$here/json.dict")
  log=$dir/logs/$t.log
  start=$(date +%s)
  nice -n "${FUZZ_NICE:-19}" "$bin" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len="${max_len[$t]}" -print_final_stats=1 -artifact_prefix="$dir/artifacts/$t/" "${dict[@]}" \
    "$dir/corpus/$t" "$dir/seeds/$t" >"$log" 2>&1
  code=$?
  elapsed=$(( $(date +%s) - start ))
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  last=$(grep -E '^#[0-9]+.*cov: ' "$log" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  failed=$(find "$dir/artifacts/$t" -type f | wc -l)
  printf '%-8s %8s %12s %8s %8s %6s\n' "$t" "$elapsed" "${runs:-?}" "${cov:-?}" "${ft:-?}" "$failed" | tee -a "$summary"
  if [ "$code" -ne 0 ] || [ "$failed" -ne 0 ]; then
    status=1
    echo "fuzz/run.sh: $t failed (exit $code); see $log and $dir/artifacts/$t/" >&2
  fi
done
exit $status
