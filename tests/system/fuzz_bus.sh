#!/usr/bin/env bash
# No packet crashes a service, no peer forges what matters (issue 24): during a whole-system run
# (configs/smoke.yaml, authenticated: lane train makes the run's key), a hostile peer
# (lane-bus-fuzz) publishes altered copies of real messages recorded from both buses of this
# very run, on every channel they came from, for 40 s at 300 per second: broken ones (sealed
# with the run's key when they do not decode, so that they reach every decoder), forged ones
# (acks far ahead, transitions of a newer epoch marked as demos, policies of version INT64_MAX,
# newer bonuses, stats) and replayed ones. Checks: no process exits or is restarted, the run
# finishes its exact budget, every acked record is stored, no demo was added, no policy version
# was forged, and the rejects are counted per channel and per reason in LANE_STATS (recorded by
# the monitor in `metrics`).
# Beside it, below LCM (issue 48), lane-frame-fuzz writes raw hostile UDP framing to both buses
# for the same 40 s (truncated and out-of-range fragments, channels without NUL, random channel
# names, fragment storms that never complete, max-size floods on the system's channels): no
# process exits, the peak RSS of every service stays under 1 GiB, and the framing rejects are
# counted in LANE_STATS.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
if [ "${LANE_IN_NETNS:-}" != 1 ]; then exec "$root/scripts/netns" "$0" "$@"; fi
. "$root/tests/system/run_checks.sh"
bin=${LANE_BIN:-$root/build/bin}
steps=2400
name=fuzz-$$
run=$root/runs/$name
db=$run/lane.db
fail() { echo "FUZZ FAIL: $*" >&2; tail -n 5 "$run"/logs/*.log >&2 2>/dev/null || true; exit 1; }
q() { sqlite3 -readonly "$db" "$1" 2>/dev/null || true; }
mkdir -p "$root/runs"
"$root/scripts/lane" train --task reach --demos 1 --actors 2 --steps $steps --config "$root/configs/smoke.yaml" \
  --name $name --log >"$root/runs/$name.out" 2>&1 &
pid=$!
bulk_url=${LCM_DEFAULT_URL/:7667/:7668}
for _ in $(seq 1 240); do [ -f "$run/lcm.log" ] && break; sleep 0.5; done
"$bin/lcm-logger" -f "$run/bulk.log" --lcm-url="$bulk_url" >/dev/null 2>&1 &
bulk_logger=$!
# Record real traffic until the learner trains and the embedder published bonuses.
for _ in $(seq 1 240); do
  sleep 0.5
  [ "$(stored_steps "$db")" -ge 400 ] 2>/dev/null || continue
  [ "$(q "SELECT COUNT(*) FROM replay_bonuses")" -ge 1 ] 2>/dev/null && break
done
kill -TERM $bulk_logger; wait $bulk_logger 2>/dev/null || true
cp "$run/lcm.log" "$run/real-main.log"
[ -f "$run/lane.key" ] || fail "lane train made no bus key"
# Run files holding bus content or the key are the user's alone (umask 077 in lane train).
for f in "$run/lane.key" "$run/lcm.log" "$run/lane.db" "$run/logs/replay.log"; do
  [ "$(stat -c %a "$f")" = 600 ] || fail "$f has mode $(stat -c %a "$f"), want 600"
done
[ "$(stat -c %a "$run")" = 700 ] || fail "$run has mode $(stat -c %a "$run"), want 700"
demo_records=$(q "SELECT COUNT(*) FROM records WHERE is_demo=1")
"$bin/lane-frame-fuzz" --rate 2000 --seconds 40 --seed $$ >"$run/frame-fuzz.jsonl" 2>"$run/logs/frame-fuzz.log" &
frame_fuzz=$!
"$bin/lane-bus-fuzz" --log "$run/real-main.log" --log "$run/bulk.log" --rate 300 --seconds 40 --seed $$ \
  --key-file "$run/lane.key" \
  >"$run/fuzz.jsonl" 2>"$run/logs/fuzz.log" || fail "lane-bus-fuzz: $(tail -1 "$run/logs/fuzz.log")"
echo "fuzz: $(cat "$run/fuzz.jsonl")"
wait $frame_fuzz || fail "lane-frame-fuzz: $(tail -1 "$run/logs/frame-fuzz.log")"
echo "frame fuzz: $(cat "$run/frame-fuzz.jsonl")"
# Peak RSS of every service still running (they keep training after the fuzzers stop).
peak_kb=0
for p in $(pgrep -x 'lane-(replay|learner|embedder|actor)' || true); do
  hwm=$(awk '/^VmHWM:/ { print $2 }' /proc/$p/status 2>/dev/null || echo 0)
  echo "  peak RSS $(cat /proc/$p/comm 2>/dev/null) ${hwm:-0} kB"
  [ "${hwm:-0}" -gt "$peak_kb" ] && peak_kb=$hwm
done
[ "$peak_kb" -gt 0 ] || fail "no service was running when the fuzzers stopped"
[ "$peak_kb" -lt 1048576 ] || fail "a service's peak RSS is $peak_kb kB (>= 1 GiB) under fuzzing"
grep -o "[0-9]* real messages of [0-9]* channels: .*" "$run/logs/fuzz.log" || true
rc=0
wait $pid || rc=$?
[ $rc = 0 ] || fail "lane train exited with $rc"

if grep -E "exited with code|restart #|hung" "$run/logs/orchestrator.log"; then fail "a process exited under fuzzing"; fi
online=$(stored_steps "$db")
[ "$online" = $steps ] || fail "$online online steps stored, want $steps"
gaps=$(acked_missing "$db")
[ "$gaps" = 0 ] || fail "$gaps actor epochs with acked records missing"
[ "$(q "SELECT COUNT(*) FROM records WHERE is_demo=1")" = "$demo_records" ] || fail "forged demo records were stored"
[ "$(q "SELECT COUNT(*) FROM episodes WHERE policy_version > 1000000")" = 0 ] || fail "an actor took a forged policy version"
# Rejects per channel, per process: every fuzzed channel a process listens to shows up.
q "SELECT source, name, MAX(value) FROM metrics WHERE name LIKE 'rejected_%' GROUP BY source, name" >"$run/rejects.txt"
sed 's/^/  /' "$run/rejects.txt"
for want in "replay|rejected_LANE_TRANSITION" "embedder|rejected_LANE_TRANSITION" "actor-0|rejected_LANE_ACK" \
            "actor-1|rejected_LANE_POLICY" "learner|rejected_LANE_BATCH" "replay|rejected_LANE_BATCH_REQ" \
            "monitor|rejected_LANE_HEARTBEAT" "monitor|rejected_LANE_EPISODE"; do
  grep -q "^$want|" "$run/rejects.txt" || fail "no $want count in LANE_STATS"
done
for want in "replay|rejected_bad_mac" "replay|rejected_replayed" "replay|rejected_undecodable" \
            "actor-0|rejected_bad_mac" "learner|rejected_undecodable" \
            "replay|rejected_framing" "learner|rejected_framing" "embedder|rejected_framing"; do
  grep -Eq "^$want\|[1-9]" "$run/rejects.txt" || fail "no $want count in LANE_STATS"
done
echo "fuzz ok ($name): $online/$steps steps, no process exited, $(wc -l <"$run/rejects.txt") reject counters"
rm -rf "$run" "$root/runs/$name.out"
