#!/usr/bin/env bash
# Installs the build into a temporary prefix, builds the examples (elbow_model, gauss_newton_solver,
# touch_file_sensor) out of tree against it with find_package(kincal), and checks that the installed
# kincal loads the shipped plugins and the example plugins, simulates a subject on the example model
# with the model's own simulation defaults, and runs configs through them. Usage: test_install.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=$1
build=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cmake --install "$build" --prefix "$work/prefix" >/dev/null
# Plugins must be built as the kincal that loads them: against a sanitizer build (make asan) Eigen
# allocates differently (no aligned malloc under ASan), so a plugin without ASan frees a matrix of
# libkincal's wrongly. The examples get the build's sanitizer flags then.
sanitize=()
if grep -q '^KINCAL_SANITIZE:BOOL=ON$' "$build/CMakeCache.txt"; then
  sanitize=(-DCMAKE_CXX_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
            -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" -DCMAKE_MODULE_LINKER_FLAGS="-fsanitize=address,undefined")
fi
cmake -S "$src/examples/elbow_model" -B "$work/example" -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release "${sanitize[@]}" >/dev/null
cmake --build "$work/example" >/dev/null
kincal="$work/prefix/bin/kincal"
listing=$(KINCAL_PLUGIN_PATH="$work/example" "$kincal" plugins --json)
fail=0
for name in dh12 dh11 dh6 dh4 dh_table elbow; do
  if ! grep -q "\"name\": \"$name\"" <<<"$listing"; then
    echo "FAIL: plugin $name not listed by the installed kincal"; fail=1
  fi
done
if ! grep -q "\"file\": \"$work/prefix/lib/kincal/plugins/libkincal_model_dh6.so\"" <<<"$listing"; then
  echo "FAIL: the installed kincal did not load its installed plugins"; echo "$listing"; fail=1
fi
# The example's forward kinematics: both links stretched along x at q = 0, folded at the elbow.
out=$(KINCAL_PLUGIN_PATH="$work/example" "$kincal" fk --model elbow --q 0,1.5707963267948966 --json)
if ! grep -q '"end":{"position":\[330.0,340.0,0.0\]' <<<"$out"; then
  echo "FAIL: elbow fk: $out"; fail=1
fi
test -f "$work/prefix/include/kincal/chain.hpp" || { echo "FAIL: headers not installed"; fail=1; }
# The example model supplies its simulation defaults (address posture, backswing), so a simulate
# config only names it; the simulated session is then read by the installed gyro_adc and the
# example's two lengths identified from four touches in its plane.
cat >"$work/simulate.json" <<JSON
{"sensor": {"plugin": "virtual_subject"},
 "subjects": [{"id": "e01", "model": "elbow", "seed": 7, "profile": "ideal", "touches": [
   {"id": "T1", "position_mm": [500, 300, 0], "time": "marker"}, {"id": "T2", "position_mm": [300, 450, 0], "time": "marker"},
   {"id": "T3", "position_mm": [600, 100, 0], "time": "marker"}, {"id": "T4", "position_mm": [150, 550, 0], "time": "marker"}],
   "swing": {"impact_speed_mps": 20}}]}
JSON
out=$(KINCAL_PLUGIN_PATH="$work/example" "$kincal" simulate "$work/simulate.json" -o "$work/elbow_data" 2>&1) || {
  echo "FAIL: simulate with the elbow model's defaults: $out"; fail=1; }
grep -q "^e01: profile ideal, .* 4 touches, impact 20.0 m/s" <<<"$out" || { echo "FAIL: elbow simulate: $out"; fail=1; }
cat >"$work/elbow_run.json" <<JSON
{"model": {"plugin": "elbow"}, "sensor": {"plugin": "gyro_adc", "session": "$work/elbow_data/e01/session.json"},
 "solver": {"plugin": "ceres_lm"}, "identify": {"touches": ["T1", "T2", "T3", "T4"]}}
JSON
out=$(KINCAL_PLUGIN_PATH="$work/example" "$kincal" run "$work/elbow_run.json" -o "$work/elbow.h5" 2>&1) || {
  echo "FAIL: run on the simulated elbow session: $out"; fail=1; }
grep -Eq "upper_arm +(329\.9|330\.0)[0-9]* ±" <<<"$out" && grep -Eq "forearm +(339\.9|340\.0)[0-9]* ±" <<<"$out" || {
  echo "FAIL: elbow lengths: $out"; fail=1; }
# A solver and a sensor plugin built out of tree the same way, then one run through both: the
# touch file's touches (made with the dh6 defaults) identified by the example Gauss-Newton solver.
for example in gauss_newton_solver touch_file_sensor; do
  cmake -S "$src/examples/$example" -B "$work/$example" -DCMAKE_PREFIX_PATH="$work/prefix" \
    -DCMAKE_BUILD_TYPE=Release "${sanitize[@]}" >/dev/null
  cmake --build "$work/$example" >/dev/null
done
path="$work/gauss_newton_solver:$work/touch_file_sensor"
listing=$(KINCAL_PLUGIN_PATH="$path" "$kincal" plugins)
for name in gauss_newton touch_file; do
  grep -q "  $name " <<<"$listing" || { echo "FAIL: plugin $name not listed: $listing"; fail=1; }
done
cat >"$work/run.json" <<JSON
{"model": {"plugin": "dh6"}, "sensor": {"plugin": "touch_file", "file": "$src/examples/touches/dh6_touches.json"},
 "solver": {"plugin": "gauss_newton", "options": {"max_iterations": 20}}, "identify": {}}
JSON
out=$(KINCAL_PLUGIN_PATH="$path" "$kincal" run "$work/run.json" -o "$work/run.h5" 2>&1) || { echo "FAIL: run: $out"; fail=1; }
grep -q "identify (gauss_newton, converged)" <<<"$out" || { echo "FAIL: gauss_newton did not converge: $out"; fail=1; }
grep -Eq "shoulder_height +1449\.99|shoulder_height +1450\.00" <<<"$out" || { echo "FAIL: lengths: $out"; fail=1; }
if [ $fail -eq 0 ]; then echo "9 passed, 0 failed"; else exit 1; fi
