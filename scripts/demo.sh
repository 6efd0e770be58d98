#!/usr/bin/env bash
# The demo: what `make demo` runs once the build is done. Until the pipeline exists (a later
# issue) it shows the plugins and the forward kinematics of the thesis home posture.
set -euo pipefail
build=${1:-build}
kincal="$build/kincal"
echo "\$ kincal plugins"
"$kincal" plugins
echo
echo "\$ kincal fk --model dh6 --q 0,0,0,0,0,0"
"$kincal" fk --model dh6 --q 0,0,0,0,0,0
