#!/usr/bin/env bash
# The demo: what `make demo` runs once the build is done — the pipeline on a shipped sample session
# (configs/demo.json: dh6, gyro_adc, ceres_lm; identify → calibrate → trajectory) into HDF5, then a
# look at the result file. --force, so a second `make demo` works.
set -euo pipefail
build=${1:-build}
kincal="$(cd "$build" && pwd)/kincal"
cd "$(dirname "$0")/.."
mkdir -p results
echo "\$ kincal run configs/demo.json -o results/demo.h5 --force"
"$kincal" run configs/demo.json -o results/demo.h5 --force
echo
echo "\$ kincal inspect results/demo.h5"
"$kincal" inspect results/demo.h5
echo
echo "\$ kincal report results/demo.h5 -o results/demo_report.html --force"
"$kincal" report results/demo.h5 -o results/demo_report.html --force
echo "the demo's report: $(pwd)/results/demo_report.html"
