#!/usr/bin/env bash
# kincal batch as a Slurm job array on a real single-node Slurm (Debian's slurm-wlm and munge) on
# loopback: this script starts its own munged, slurmctld and slurmd in a scratch folder (their own
# key, socket, ports, state and logs; nothing outside the scratch folder is changed), then
#   1. runs kincal batch in one process over a generated dataset of 40 sessions (the reference);
#   2. writes the sbatch scripts with kincal slurm-script (4 shards), submits the array and the
#      merge chained with --dependency=afterok, waits for both (with timeouts) and checks that the
#      merged summary.h5 and every result equal the reference value by value (kincal check, 0 tol);
#   3. breaks one session and lets one shard never run (submitted held, that task cancelled):
#      kincal merge names the missing sessions, --list-missing prints exactly the ones to rerun,
#      and resubmitting (the tasks run with --resume) reruns just those and completes the set,
#      equal to the reference again;
#   4. kills a task midway (its third session hangs on a FIFO for a recording; the task is
#      cancelled while it runs) and checks that rerunning it runs just the sessions left and gives
#      the shard the array gave.
# It stops every daemon it started, by pid, even on failure (a trap), and removes the scratch folder.
# Run as root: tests/slurm/test_slurm.sh BUILD_DIR (make test-slurm installs the packages first).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
build=$(cd "${1:-$src/build}" && pwd)
kincal="$build/kincal"
timeout_s=${KINCAL_SLURM_TIMEOUT:-300}

fail() { echo "test_slurm: FAIL: $*" >&2; exit 1; }
for tool in munged munge unmunge slurmctld slurmd sbatch scontrol scancel sinfo; do
  command -v "$tool" >/dev/null || fail "$tool not found (install slurm-wlm and munge: make test-slurm does)"
done
[ "$(id -u)" -eq 0 ] || fail "run as root (slurmd runs the jobs as root here)"
[ -x "$kincal" ] || fail "$kincal: not built"

scratch=$(mktemp -d /tmp/kincal-slurm.XXXXXX)
chmod 755 "$scratch"
pids=()
cleanup() {
  local rc=$?
  if [ "${#pids[@]}" -ge 3 ]; then  # jobs of this test's own cluster still running: cancelled first
    timeout 10 scancel --full --user "$(id -un)" 2>/dev/null || true
    sleep 1
  fi
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
  if [ "$rc" -ne 0 ] && [ -d "$scratch/log" ]; then
    for f in "$scratch"/log/*; do echo "--- $f (last lines)" >&2; tail -n 20 "$f" >&2 || true; done
  fi
  rm -rf "$scratch"
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# wait_for SECONDS WHAT COMMAND...: until COMMAND succeeds, or fail.
wait_for() {
  local limit=$1 what=$2
  shift 2
  local start=$SECONDS
  until "$@"; do
    [ $((SECONDS - start)) -lt "$limit" ] || fail "timed out after ${limit} s waiting for $what"
    sleep 0.5
  done
}
# Two free TCP ports on loopback (both held while they are picked, so they differ).
free_ports() {
  /usr/bin/python3 -c 'import socket
a, b = socket.socket(), socket.socket()
a.bind(("127.0.0.1", 0)); b.bind(("127.0.0.1", 0))
print(a.getsockname()[1], b.getsockname()[1])'
}
# The pid a daemon wrote into its pid file.
pid_from() {
  local file=$1
  wait_for 30 "$file" test -s "$file"
  cat "$file"
}

# --- munged with its own key and socket
mkdir -p "$scratch/munge" "$scratch/log" "$scratch/state" "$scratch/spool"
chmod 755 "$scratch/munge"
head -c 1024 /dev/urandom >"$scratch/munge.key"
chmod 600 "$scratch/munge.key"
socket="$scratch/munge/munge.socket"
munged --force --socket="$socket" --key-file="$scratch/munge.key" --pid-file="$scratch/munged.pid" \
  --log-file="$scratch/log/munged.log" --seed-file="$scratch/munged.seed"
pids+=("$(pid_from "$scratch/munged.pid")")
munge -S "$socket" -n | unmunge -S "$socket" | grep -q "Success" || fail "munge -n | unmunge did not say Success"

# --- slurmctld and slurmd (in the foreground of their own, so $! is the daemon)
read -r port_ctld port_d < <(free_ports)
sed -e "s|HOSTNAME|$(hostname -s)|g" -e "s|SCRATCH|$scratch|g" -e "s|MUNGE_SOCKET|$socket|g" \
  -e "s|PORT_CTLD|$port_ctld|" -e "s|PORT_D|$port_d|" "$here/slurm.conf.in" >"$scratch/slurm.conf"
export SLURM_CONF="$scratch/slurm.conf"
slurmctld -D -f "$SLURM_CONF" >"$scratch/log/slurmctld.out" 2>&1 &
pids+=("$!")
wait_for 30 "slurmctld to answer" scontrol ping
slurmd -D -f "$SLURM_CONF" >"$scratch/log/slurmd.out" 2>&1 &
pids+=("$!")
node_idle() { [ "$(sinfo -h -o %T 2>/dev/null)" = "idle" ]; }
wait_for 60 "the node to be idle" node_idle
echo "test_slurm: munged, slurmctld and slurmd up (pids ${pids[*]})"

job_state() { scontrol show job "$1" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p'; }
# every_job_ended JOBID: every task of the job (or the job) is in a final state.
every_job_ended() {
  local states
  states=$(job_state "$1")
  [ -n "$states" ] && ! echo "$states" | grep -qvE '^(COMPLETED|FAILED|CANCELLED|TIMEOUT|OUT_OF_MEMORY|NODE_FAIL)$'
}
expect_states() {  # JOBID STATE: every task ended in STATE
  local got
  got=$(job_state "$1" | sort -u | tr '\n' ' ')
  [ "$got" = "$2 " ] || fail "job $1: states $got, expected $2"
}

# sessions_of_shard I: the sessions of shard I of 4, in the order the shard runs them (the
# dataset's sorted ids; the shard of an id is FNV-1a 64 of it modulo 4).
sessions_of_shard() {
  /usr/bin/python3 - "$1" <<'PY'
import sys
ids = sorted(f"g{g}/s{i:03d}" for g in range(4) for i in range(1, 11))
def shard(s, n):
    h = 0xcbf29ce484222325
    for b in s.encode():
        h = ((h ^ b) * 0x100000001b3) % (1 << 64)
    return h % n
print(" ".join(s for s in ids if shard(s, 4) == int(sys.argv[1])))
PY
}
# submit_task0 SCRIPT: the 4-task array with only task 0 let run (submitted held, 1-3 cancelled).
submit_task0() {
  local job
  job=$(sbatch --parsable --hold "$1")
  job=${job%%;*}
  scancel "${job}_1" "${job}_2" "${job}_3"
  scontrol release "$job"
  echo "$job"
}

# --- the dataset: 40 sessions, g0..g3/s001..s010 (folder names shared between the groups)
ds="$scratch/ds"
/usr/bin/python3 "$here/make_dataset.py" "$scratch/sim" 40 4
for g in 0 1 2 3; do "$kincal" simulate "$scratch/sim/simulate_g$g.json" -o "$ds/g$g" >/dev/null; done
config="$src/configs/batch.json"

# --- 1. the reference: one process
"$kincal" batch "$ds" --config "$config" -o "$scratch/ref" -j 2 >"$scratch/log/ref.out" 2>&1 \
  || fail "one-process batch: $(tail -3 "$scratch/log/ref.out")"
grep -q "batch: 40 sessions, 40 ok" "$scratch/log/ref.out" || fail "reference: $(tail -1 "$scratch/log/ref.out")"

# results equal the reference, value by value: summary.h5 and every session's result
same_as_ref() {
  local out=$1 g
  "$kincal" check "$out/summary.h5" --against "$scratch/ref/summary.h5" --rtol 0 --atol 0 | tail -1 \
    | grep -q "1 compared, 0 differ" || fail "$out/summary.h5 differs from the one-process summary"
  for g in 0 1 2 3; do
    "$kincal" check "$out/g$g" --against "$scratch/ref/g$g" --rtol 0 --atol 0 | tail -1 \
      | grep -q "10 compared, 0 differ" || fail "$out/g$g differs from the one-process results"
  done
}

# --- 2. the job array and the merge, chained
out="$scratch/out"
"$kincal" slurm-script "$ds" --config "$config" --array 4 -o "$out" --partition debug --time 00:10:00 -j 1 \
  >"$scratch/log/script.out"
submitted=$(bash "$out/slurm/submit.sh")
array=$(echo "$submitted" | sed -n 's/.*job array \([0-9]*\).*/\1/p')
merge=$(echo "$submitted" | sed -n 's/.*merge \([0-9]*\) after.*/\1/p')
[ -n "$array" ] && [ -n "$merge" ] || fail "submit.sh said: $submitted"
echo "test_slurm: $submitted"
wait_for "$timeout_s" "job array $array" every_job_ended "$array"
wait_for "$timeout_s" "merge job $merge" every_job_ended "$merge"
expect_states "$array" COMPLETED
expect_states "$merge" COMPLETED
[ "$(job_state "$array" | wc -l)" -eq 4 ] || fail "job array $array: expected 4 tasks"
for i in 0 1 2 3; do
  grep -q "batch shard $i/4 (" "$out/slurm/logs/batch-${array}_$i.out" || fail "task $i's log: $(cat "$out/slurm/logs/batch-${array}_$i.out")"
done
grep -q "merge of 4 shards: 40 sessions, 40 ok" "$out/slurm/logs/merge-$merge.out" \
  || fail "merge log: $(cat "$out/slurm/logs/merge-$merge.out")"
same_as_ref "$out"
echo "test_slurm: 4 shards + merge: the merged summary equals the one-process batch"

# --- 3. one session fails, one shard never runs; merge names them; a rerun completes the set
out2="$scratch/out2"
"$kincal" slurm-script "$ds" --config "$config" --array 4 -o "$out2" -j 1 >/dev/null
broken="g1/s003"
mv "$ds/$broken/joint_angles.csv" "$scratch/joint_angles.csv.saved"
held=$(sbatch --parsable --hold "$out2/slurm/batch.sbatch")
held=${held%%;*}
scancel "${held}_3"
scontrol release "$held"
wait_for "$timeout_s" "job array $held" every_job_ended "$held"
# (a task cancelled while held never starts; scontrol may list it as CANCELLED or not at all)
[ "$(job_state "$held" | grep -c COMPLETED)" -eq 3 ] && ! job_state "$held" | grep -qvE '^(COMPLETED|CANCELLED)$' \
  || fail "array $held: $(job_state "$held" | tr '\n' ' '), expected 3 tasks completed and task 3 cancelled"
[ ! -e "$out2/shards/3-of-4.json" ] || fail "the cancelled task 3 started"
mv "$scratch/joint_angles.csv.saved" "$ds/$broken/joint_angles.csv"

# what was missed: shard 3's sessions (it never started) and the broken one (failed)
shard3=$(sessions_of_shard 3)
n3=$(echo "$shard3" | wc -w)
[ "$n3" -ge 1 ] || fail "shard 3 has no sessions"
set +e
"$kincal" merge "$out2" >"$scratch/log/merge2.out" 2>"$scratch/log/merge2.err"
rc=$?
set -e
[ "$rc" -eq 2 ] || fail "merge with a shard missing: exit $rc, expected 2"
grep -q "$n3 of 40 sessions missing" "$scratch/log/merge2.err" || fail "merge: $(cat "$scratch/log/merge2.err")"
for s in $shard3; do
  grep -q "$s (shard 3/4: its shard never started)" "$scratch/log/merge2.err" || fail "merge does not name $s"
done
grep -q -- "--shard 3/4 --resume ($n3 sessions)" "$scratch/log/merge2.err" || fail "merge gives no rerun command"
[ ! -e "$out2/summary.csv" ] || fail "merge wrote a summary with sessions missing"
"$kincal" merge "$out2" --list-missing >"$scratch/log/missing.out" 2>/dev/null
want=$(printf '%s\n' $shard3 "$broken" | sort)
got=$(sort "$scratch/log/missing.out")
[ "$got" = "$want" ] || fail "--list-missing printed: $(echo $got), expected $(echo $want)"
echo "test_slurm: merge names the $n3 missing sessions of shard 3; --list-missing adds the failed $broken"

# the rows that are complete stay as they are
stamp() { stat -c '%n %Y.%y' "$out2"/rows/g*/*.json | sort; }
before=$(stamp | grep -v "$broken.json" | grep -v -F -f <(printf '%s.json\n' $shard3))
submitted=$(bash "$out2/slurm/submit.sh")
array=$(echo "$submitted" | sed -n 's/.*job array \([0-9]*\).*/\1/p')
merge=$(echo "$submitted" | sed -n 's/.*merge \([0-9]*\) after.*/\1/p')
wait_for "$timeout_s" "job array $array" every_job_ended "$array"
wait_for "$timeout_s" "merge job $merge" every_job_ended "$merge"
expect_states "$array" COMPLETED
expect_states "$merge" COMPLETED
after=$(stamp | grep -v "$broken.json" | grep -v -F -f <(printf '%s.json\n' $shard3))
[ "$before" = "$after" ] || fail "the rerun touched rows that were complete"
ran=0
for i in 0 1 2 3; do
  n=$(sed -n 's/.*complete already (--resume), \([0-9]*\) run.*/\1/p' "$out2/slurm/logs/batch-${array}_$i.out")
  [ -n "$n" ] || fail "task $i: $(cat "$out2/slurm/logs/batch-${array}_$i.out")"
  ran=$((ran + n))
done
[ "$ran" -eq $((n3 + 1)) ] || fail "the rerun ran $ran sessions, expected $((n3 + 1))"
same_as_ref "$out2"
echo "test_slurm: the rerun ran just the $((n3 + 1)) sessions; the set is complete and equals the one-process batch"
# --- 4. a task killed midway: its third session never ends (the recording a FIFO nobody writes)
out3="$scratch/out3"
"$kincal" slurm-script "$ds" --config "$config" --array 4 -o "$out3" -j 1 >/dev/null
read -r -a order0 <<<"$(sessions_of_shard 0)"
[ "${#order0[@]}" -ge 4 ] || fail "shard 0 has ${#order0[@]} sessions; expected at least 4"
hang=${order0[2]}
mv "$ds/$hang/joint_angles.csv" "$scratch/joint_angles.csv.saved"
mkfifo "$ds/$hang/joint_angles.csv"
job=$(submit_task0 "$out3/slurm/batch.sbatch")
two_rows() { [ -f "$out3/rows/${order0[0]}.json" ] && [ -f "$out3/rows/${order0[1]}.json" ]; }
wait_for "$timeout_s" "the first two rows of shard 0" two_rows
sleep 2
killed=0
if [ "$(job_state "${job}_0")" = "RUNNING" ]; then
  scancel "${job}_0"
  killed=1
fi
wait_for "$timeout_s" "task 0 of $job to end" every_job_ended "${job}_0"
rm "$ds/$hang/joint_angles.csv"
mv "$scratch/joint_angles.csv.saved" "$ds/$hang/joint_angles.csv"
if [ "$killed" -eq 1 ]; then
  expect_states "${job}_0" CANCELLED
  for s in "${order0[@]:2}"; do
    [ ! -e "$out3/rows/$s.json" ] || fail "$s has a row, but its task was killed before it"
  done
  done_before=2
  echo "test_slurm: task 0 killed midway (2 of ${#order0[@]} sessions done, $hang hanging)"
else  # a reader that refuses a FIFO: the session failed instead, and the task ended
  grep -q '"status": "error"' "$out3/rows/$hang.json" || fail "task 0 ended but $hang has no error row"
  done_before=$((${#order0[@]} - 1))
  echo "test_slurm: task 0 ended by itself ($hang refused); it is rerun as a failed session"
fi
job=$(submit_task0 "$out3/slurm/batch.sbatch")
wait_for "$timeout_s" "task 0 of $job" every_job_ended "${job}_0"
expect_states "${job}_0" COMPLETED
grep -q "$done_before complete already (--resume), $((${#order0[@]} - done_before)) run" \
  "$out3/slurm/logs/batch-${job}_0.out" || fail "the rerun of task 0: $(cat "$out3/slurm/logs/batch-${job}_0.out")"
"$kincal" check "$out3/shards/0-of-4.h5" --against "$out/shards/0-of-4.h5" --rtol 0 --atol 0 | tail -1 \
  | grep -q "1 compared, 0 differ" || fail "shard 0 after the kill and the rerun differs from shard 0 of the array"
echo "test_slurm: the rerun of task 0 ran the $((${#order0[@]} - done_before)) sessions left; shard 0 equals the array's"
echo "test_slurm: all passed"
