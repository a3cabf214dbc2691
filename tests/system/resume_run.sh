#!/usr/bin/env bash
# A whole run survives kill -9 of the orchestrator and every child (issue 23): a small run
# (configs/smoke.yaml) is killed with SIGKILL to its whole process group after part of its step
# budget, then `lane train --resume` continues it; during the resumed part the learner is hung
# with SIGSTOP and must be killed and restarted by the orchestrator's heartbeat supervision;
# then the orchestrator alone is killed with SIGKILL (its children must stop with it) and a
# second resume finishes the run.
# Checks: the online steps stored equal the budget exactly (not budget + part), no acked record
# is missing, the learner resumed its checkpoint's update count (no reset), the embedder resumed
# its model version, the summary covers the whole run with wall_s counting running time only,
# provenance of both segments, the best policy kept and watchable; a resume of the finished run
# does nothing and one with another budget is refused.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
if [ "${LANE_IN_NETNS:-}" != 1 ]; then exec "$root/scripts/netns" "$0" "$@"; fi
. "$root/tests/system/run_checks.sh"
steps=1200
name=resume-$$
run=$root/runs/$name
db=$run/lane.db
fail() { echo "RESUME FAIL: $*" >&2; tail -n 5 "$run"/logs/*.log >&2 2>/dev/null || true; exit 1; }
q() { sqlite3 -readonly "$db" "$1" 2>/dev/null || true; }
lane_run() {  # args...: lane in its own process group (pgid = its pid), pid in $pid
  setsid "$root/scripts/lane" train "$@" --hang-timeout 15 >>"$root/runs/$name.out" 2>&1 &
  pid=$!
}
mkdir -p "$root/runs"
t0=$(date +%s)
lane_run --task reach --demos 1 --actors 2 --steps $steps --config "$root/configs/smoke.yaml" --name $name

# Part 1: until a third of the budget is stored, with a learner checkpoint and an embedder model.
ready=0
for _ in $(seq 1 600); do
  sleep 0.5
  n=$(stored_steps "$db")
  [ "${n:-0}" -ge $((steps / 3)) ] || continue
  [ "$(q "SELECT COUNT(*) FROM learner_checkpoints")" -ge 1 ] || continue
  [ "$(q "SELECT COUNT(*) FROM embedder_checkpoints")" -ge 1 ] || continue
  ready=1
  break
done
[ $ready = 1 ] || fail "part 1 never reached a third of the budget with a checkpoint and a model"
kill -KILL -- -"$pid"
for _ in $(seq 1 40); do pgrep -f "runs/$name/" >/dev/null || break; sleep 0.25; done
pgrep -f "runs/$name/" >/dev/null && fail "processes left after the group kill: $(pgrep -af "runs/$name/")"
part1=$(stored_steps "$db")
updates1=$(q "SELECT MAX(updates) FROM learner_checkpoints")
model1=$(q "SELECT MAX(model_version) FROM embedder_checkpoints")
q "SELECT actor_id, actor_epoch, acked_seq FROM replay_acks" >"$run/acks-before-kill.txt"
echo "resume test: killed at $part1/$steps steps, learner checkpoint at $updates1 updates, embedder model v$model1"
[ "$part1" -lt $steps ] || fail "part 1 already took the whole budget"
sleep 10  # the gap: not running time

# Part 2: resume; hang the learner once it runs again.
t1=$(date +%s)
lane_run --resume "$run"
hung=0
for _ in $(seq 1 240); do
  sleep 0.5
  [ "$(grep -c "resumed from checkpoint" "$run/logs/learner.log" 2>/dev/null)" -ge 1 ] || continue
  lp=$(pgrep -f "/bin/lane-learner .*runs/$name/" | head -1 || true)
  [ -n "$lp" ] || continue
  sleep 2
  kill -STOP "$lp" && hung=$lp
  break
done
[ -n "$hung" ] && [ "$hung" != 0 ] || fail "the resumed learner never started"
echo "resume test: SIGSTOP learner (pid $hung)"
for _ in $(seq 1 240); do
  sleep 0.5
  grep -q "learner exited with code 137; restart #1" "$run/logs/orchestrator.log" && break
done
grep -q "learner sent no heartbeat for .* (hung); killing it" "$run/logs/orchestrator.log" ||
  fail "the hung learner was not killed"
grep -q "learner exited with code 137; restart #1" "$run/logs/orchestrator.log" || fail "the hung learner was not restarted"

# Part 3: kill -9 of the orchestrator alone at two thirds: its children stop with it (no
# orphans), and a second resume finishes the run.
for _ in $(seq 1 600); do
  sleep 0.5
  n=$(stored_steps "$db")
  [ "${n:-0}" -ge $((2 * steps / 3)) ] && break
done
kill -KILL "$pid"
for _ in $(seq 1 80); do pgrep -f "runs/$name/" >/dev/null || break; sleep 0.25; done
pgrep -f "runs/$name/" >/dev/null && fail "orphans 20 s after kill -9 of the orchestrator: $(pgrep -af "runs/$name/")"
echo "resume test: kill -9 of the orchestrator at $(stored_steps "$db") steps left no process"
lane_run --resume "$run"
rc=0
wait "$pid" || rc=$?
t2=$(date +%s)
[ $rc = 0 ] || fail "the resumed run exited with $rc"
online=$(stored_steps "$db")
[ "$online" = $steps ] || fail "$online online steps stored, want exactly $steps (part 1: $part1)"
[ "$(q "SELECT COUNT(*) FROM records WHERE is_demo=0 AND step > 0")" = $steps ] || fail "the records table holds another count"
while IFS='|' read -r a e s; do
  have=$(q "SELECT COUNT(*) FROM records WHERE is_demo=0 AND actor_id=$a AND actor_epoch=$e AND record_seq <= $s")
  [ "$have" = $((s + 1)) ] || fail "actor $a epoch $e: $have of $((s + 1)) acked records stored"
done <"$run/acks-before-kill.txt"
gaps=$(acked_missing "$db")
[ "$gaps" = 0 ] || fail "$gaps actor epochs with acked records missing"
first_resume=$(grep -m1 -o "resumed from checkpoint [0-9]* (updates [0-9]*" "$run/logs/learner.log" | grep -o "[0-9]*$")
[ "$first_resume" = "$updates1" ] || fail "the learner resumed at $first_resume updates, the checkpoint had $updates1"
[ "$(q "SELECT MAX(updates) FROM learner_checkpoints")" -gt "$updates1" ] || fail "the learner did not train on after the resume"
grep -q "resumed model version $model1" "$run/logs/embedder.log" || fail "the embedder did not resume model v$model1"
# Each resume's start-up scan cached at least what was stored at the first kill (it used to give
# up after one unanswered request to a replay still opening its store).
scans=$(grep -o "replay scan: [0-9]* records cached in" "$run/logs/embedder.log" | grep -o "[0-9][0-9]*" | tail -n +2)
[ "$(echo "$scans" | wc -w)" = 2 ] || fail "the embedder logged $(echo "$scans" | wc -w) resume scans, not 2"
for n in $scans; do [ "$n" -ge "$part1" ] || fail "a resume's scan cached $n records, $part1 were stored"; done
[ "$(q "SELECT group_concat(event, ',') FROM (SELECT event FROM run_events WHERE event != 'alive' ORDER BY utime)")" = \
  "start,resume,resume,end" ] || fail "run events: $(q "SELECT group_concat(event) FROM run_events")"
[ "$(grep -c '"event": "start"' "$run/provenance.jsonl")" = 1 ] && [ "$(grep -c '"event": "resume"' "$run/provenance.jsonl")" = 2 ] ||
  fail "provenance.jsonl: $(cat "$run/provenance.jsonl")"
grep -q '"git_commit": ' "$run/provenance.jsonl" && grep -q '"cpu_model": ' "$run/provenance.jsonl" || fail "provenance lacks fields"

summary=$("$root/scripts/lane" summary "$run")
val() { echo "$summary" | /usr/bin/python3 -c "import json,sys; print({d['name']: d['value'] for d in map(json.loads, sys.stdin)}['$1'])"; }
[ "$(val env_steps)" = $steps ] || fail "summary env_steps $(val env_steps)"
# Running time: both segments, not the 10 s gap (nor the time before the first start event).
/usr/bin/python3 -c "import sys; w=float('$(val wall_s)'); sys.exit(0 if 0 < w <= $((t2 - t0 - 10)) + 2 else 1)" ||
  fail "wall_s $(val wall_s) with $((t2 - t0)) s elapsed and a 10 s gap"
/usr/bin/python3 -c "import sys; w=float('$(val wall_s)'); sys.exit(0 if w > $((t2 - t1)) - 5 else 1)" ||
  fail "wall_s $(val wall_s) does not cover the resumed part ($((t2 - t1)) s)"
[ "$(q "SELECT COUNT(*) FROM episodes WHERE eval=0 AND run_env_steps < $part1")" -ge 1 ] || fail "part 1's episodes are gone"
best=$(val best_policy_version)
[ "$best" -ge 0 ] && [ "$(q "SELECT COUNT(*) FROM policies WHERE policy_version=$best")" = 1 ] || fail "no stored best policy ($best)"
"$root/scripts/lane" watch "$run" --best --episodes 1 --video "$run/best.mp4" >"$run/watch.jsonl" 2>"$run/logs/watch.log" ||
  fail "lane watch --best: $(tail -1 "$run/logs/watch.log")"

# A resume with another budget is refused; one of the finished run does nothing.
rc=0; "$root/scripts/lane" train --resume "$run" --steps 999 2>"$run/refused.txt" || rc=$?
[ $rc = 2 ] && grep -q "differs" "$run/refused.txt" || fail "a resume with --steps 999 was not refused (exit $rc)"
cp "$run/overrides.txt" "$run/overrides.before"
rc=0; "$root/scripts/lane" train --resume "$run" --set replay.no_such_key=1 2>"$run/refused.txt" || rc=$?
[ $rc = 2 ] && grep -q "no_such_key" "$run/refused.txt" || fail "a resume with a bad --set was not refused (exit $rc)"
cmp -s "$run/overrides.txt" "$run/overrides.before" || fail "a refused --set was recorded in overrides.txt"
out=$("$root/scripts/lane" train --resume "$run" 2>&1) || fail "resuming the finished run failed: $out"
echo "$out" | grep -q "is finished" || fail "resuming the finished run: $out"
[ "$(q "SELECT COUNT(*) FROM run_events WHERE event='resume'")" = 2 ] || fail "the finished run was resumed again"
pgrep -f "runs/$name/" >/dev/null && fail "processes left: $(pgrep -af "runs/$name/")"
# The bonus's reach over the kept models (scripts/reach_by_phase.py): one line per model, each on
# the records of its own age; a rerun measures nothing new.
reach() { /usr/bin/python3 "$root/scripts/reach_by_phase.py" --run "$run" --max-states 500 --jsonl "$run/reach.jsonl" \
  --png "$run/reach.png" "$@"; }
reach >"$run/reach.out" 2>&1 || fail "reach_by_phase.py: $(tail -1 "$run/reach.out")"
models=$(q "SELECT COUNT(*) FROM embedder_checkpoints")
[ "$(wc -l <"$run/reach.jsonl")" = "$models" ] && [ -s "$run/reach.png" ] ||
  fail "reach_by_phase.py: $(wc -l <"$run/reach.jsonl") lines for $models models"
/usr/bin/python3 -c "
import json, sys
rows = [json.loads(l) for l in open('$run/reach.jsonl')]
sys.exit(0 if all(r['until_env_step'] == r['model_env_steps'] and r['states'] > 0 for r in rows) else 1)" ||
  fail "reach_by_phase.py: a measurement not on its model's records: $(head -c 300 "$run/reach.jsonl")"
reach >"$run/reach.out" 2>&1 && [ "$(wc -l <"$run/reach.jsonl")" = "$models" ] || fail "reach_by_phase.py rerun measured again"
echo "resume ok ($name): killed at $part1, resumed to $online/$steps, learner $updates1 -> $(q "SELECT MAX(updates) FROM learner_checkpoints") updates, wall_s $(val wall_s) of $((t2 - t0)) s"
rm -rf "$run" "$root/runs/$name.out"
