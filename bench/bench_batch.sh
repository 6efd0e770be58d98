#!/usr/bin/env bash
# `kincal batch` end to end over a generated dataset of 200 sessions (bench/batch_dataset.py),
# -j 1 and -j 2, -j 1 over the first 50 (does peak memory grow with the sessions?), and -j 1 without
# the gyros' self-calibration: wall time and peak memory from /usr/bin/time -v. Writes JSON for
# scripts/bench_table.py.
# Usage: bench/bench_batch.sh BUILD_DIR WORK_DIR OUT.json
set -euo pipefail
build=$1 work=$2 out=$3
here=$(cd "$(dirname "$0")" && pwd)
cli="$build/kincal"
config="$here/../configs/demo.json"  # gyro_adc, ceres_lm, identify + calibrate (the gyros self-calibrated) + trajectory
/usr/bin/python3 "$here/batch_dataset.py" "$work/simulate.json" 200
"$cli" simulate "$work/simulate.json" -o "$work/dataset" >/dev/null
/usr/bin/python3 - "$work/dataset/dataset.json" "$work/dataset/dataset50.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); d["sessions"] = d["sessions"][:50]; json.dump(d, open(sys.argv[2], "w"))
PY
# The same pipeline without the gyros' self-calibration (no calibrate/sensor): the workload the
# throughput target was set on, before calibrate re-integrated the session with its sensitivities.
/usr/bin/python3 - "$config" "$work/config_no_sensor.json" <<'PY'
import json, os, sys
c = json.load(open(sys.argv[1])); del c["calibrate"]["sensor"]
json.dump(c, open(sys.argv[2], "w"))
PY
run() {  # NAME DATASET JOBS [CONFIG]
  rm -rf "$work/results_$1"
  /usr/bin/time -v "$cli" batch "$2" -o "$work/results_$1" -j "$3" --config "${4:-$config}" \
    >"$work/$1.log" 2>"$work/$1.time"
  local wall rss
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {n = split($2, t, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + t[i]; print s}' "$work/$1.time")
  rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/$1.time")
  echo "\"$1\": {\"seconds\": $wall, \"peak_rss_kb\": $rss, \"jobs\": $3}"
}
{
  echo "{\"batch\": {"
  run j1_200 "$work/dataset/dataset.json" 1; echo ","
  run j2_200 "$work/dataset/dataset.json" 2; echo ","
  run j1_50 "$work/dataset/dataset50.json" 1; echo ","
  run j1_200_no_sensor "$work/dataset/dataset.json" 1 "$work/config_no_sensor.json"
  echo "}, \"benchmarks\": []}"
} >"$out"
tail -1 "$work/j1_200.log" >&2
