#!/usr/bin/env bash
# Runs the libFuzzer harnesses one after another, each for SECONDS, on one core at low priority.
# usage: fuzz/run.sh BUILD_DIR SECONDS [TARGET...]   (targets: lvm session config touches hdf5)
# Per target, under BUILD_DIR/fuzz/: corpus/T (the growing corpus; the seeds in seeds/T are read,
# never written), artifacts/T/ (crash-*, leak-*, timeout-*, oom-*: each one input that failed),
# logs/T.log. A harness runs in libFuzzer's fork mode (one child at a time) and goes on after a
# failing input, so one defect (or one in a library, such as libhdf5's) does not end the run.
# Prints a summary (wall and CPU seconds, executions, cov, ft, failing inputs) and writes it to summary.txt.
# Exit status 1 when any target left a failing input. FUZZ_NICE (19) and FUZZ_TIMEOUT (60 s per
# input: generous, since at nice 19 on a loaded machine an input waits for the CPU) override.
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
printf '%-8s %8s %8s %12s %8s %8s %6s\n' target seconds cpu_s executions cov ft failed | tee "$summary"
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
  /usr/bin/time -o "$dir/logs/$t.time" -f '%U %S' nice -n "${FUZZ_NICE:-19}" "$bin" -max_total_time="$seconds" -timeout="${FUZZ_TIMEOUT:-60}" -rss_limit_mb=2048 \
    -max_len="${max_len[$t]}" -print_final_stats=1 -fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1 -artifact_prefix="$dir/artifacts/$t/" "${dict[@]}" \
    "$dir/corpus/$t" "$dir/seeds/$t" >"$log" 2>&1
  code=$?
  elapsed=$(( $(date +%s) - start ))
  last=$(grep -E '^#[0-9]+.*cov: ' "$log" | tail -1)
  runs=$(sed -n 's/^#\([0-9]*\).*/\1/p' <<<"$last")
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")
  failed=$(find "$dir/artifacts/$t" -type f | wc -l)
  cpu=$(awk '{printf "%.0f", $1 + $2}' "$dir/logs/$t.time" 2>/dev/null)
  printf '%-8s %8s %8s %12s %8s %8s %6s\n' "$t" "$elapsed" "${cpu:-?}" "${runs:-?}" "${cov:-?}" "${ft:-?}" "$failed" | tee -a "$summary"
  if [ "$code" -ne 0 ] || [ "$failed" -ne 0 ]; then
    status=1
    echo "fuzz/run.sh: $t failed (exit $code); see $log and $dir/artifacts/$t/" >&2
  fi
done
exit $status
