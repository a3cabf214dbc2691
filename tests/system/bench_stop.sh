#!/usr/bin/env bash
# `lane bench-learning` stops when its run is stopped: SIGTERM to the run's `lane train` (what
# stopping a campaign by hand does, and what Ctrl-C gives each process of the group) made the bench
# go on to the next variant's run. Here a reach bench of two variants on a seed no real bench uses
# is started, its first run's `lane train` gets SIGTERM once the run has services, and the bench
# must exit 130 without starting the second variant; the same command then resumes the first run.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
if [ "${LANE_IN_NETNS:-}" != 1 ]; then exec "$root/scripts/netns" "$0" "$@"; fi
seed=$((900000 + $$ % 100000))
first=$root/runs/bench-reach-lane-s$seed second=$root/runs/bench-reach-no_bonus-s$seed
out=$root/runs/bench-stop-$$.out
cleanup() {  # a failed check may leave the bench running: stop it and its runs first
  pkill -TERM -f "lane-bench bench-learning --task reach .*--first-seed $seed" 2>/dev/null || true
  pkill -TERM -f "scripts/lane train .*bench-reach-[a-z_]*-s$seed" 2>/dev/null || true
  for _ in $(seq 1 40); do pgrep -f "bench-reach-[a-z_]*-s$seed" >/dev/null || break; sleep 0.25; done
  rm -rf "$first" "$second" "$out"
}
trap cleanup EXIT
trap 'exit 143' TERM INT  # a ctest timeout: clean up too
fail() { echo "BENCH STOP FAIL: $*" >&2; tail -n 20 "$out" >&2 || true; exit 1; }
mkdir -p "$root/runs"
# Once the first run's learner runs (lane train has its signal handler by then), SIGTERM to its
# lane train: the bench ($pid) must exit 130 within 60 s, without starting the second variant.
stop_run() {
  for _ in $(seq 1 240); do
    sleep 0.5
    pgrep -f "lane-learner.*runs/bench-reach-lane-s$seed/" >/dev/null && break
  done
  local train
  train=$(pgrep -f "scripts/lane train .*bench-reach-lane-s$seed" | head -1) || fail "the first run never started"
  kill -TERM "$train"
  for _ in $(seq 1 120); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
  kill -0 "$pid" 2>/dev/null && fail "the bench still runs 60 s after its run was stopped"
  local rc=0
  wait "$pid" || rc=$?
  [ $rc = 130 ] || fail "the bench exited $rc after its run was stopped, not 130"
  [ -e "$second" ] && fail "the bench went on to the second variant's run"
  return 0
}
bench() { "$root/scripts/lane" bench-learning --task reach --demos 1 --steps 100000 --seeds 1 --first-seed $seed \
  --variants lane,no_bonus >>"$out" 2>&1; }

bench & pid=$!
stop_run
grep -q "stopped by a signal; the bench stops" "$out" || fail "no line saying why the bench stopped"
pgrep -f "runs/bench-reach-lane-s$seed/" >/dev/null && fail "processes left: $(pgrep -af "runs/bench-reach-lane-s$seed/")"

# The same command resumes the first run (stopped again at once: the resume is what is checked).
bench & pid=$!
for _ in $(seq 1 240); do
  sleep 0.5
  grep -q "bench-reach-lane-s$seed stopped at .* env steps; resuming" "$out" && break
done
grep -q "bench-reach-lane-s$seed stopped at .* env steps; resuming" "$out" || fail "the rerun did not resume the run"
stop_run
echo "bench stop ok: stopped, exit 130, second variant never started; resumed and stopped again"
