#!/usr/bin/env bash
# Multi-process replay test over real LCM (run inside scripts/netns): lane-replay, two lossy
# test actors (own drops, duplicates, reordering) plus 5% real UDP packet loss (iptables), then a
# probe that fetches batches (re-requesting lost chunks), windows of consecutive tuples, and scans
# every tuple. Checks that every record is stored exactly once and every tuple is consistent.
set -euo pipefail
B=${LANE_BIN:?}
[ "${LANE_IN_NETNS:-}" = 1 ] || { echo "run inside scripts/netns" >&2; exit 1; }
D=$(mktemp -d)
trap 'kill $R 2>/dev/null || true; rm -rf "$D"' EXIT
iptables -A INPUT -p udp -m statistic --mode random --probability 0.05 -j DROP
$B/lane-replay --db "$D/lane.db" --log-level warn --set security.auth=false --set replay.commit_ms=5 &
R=$!
$B/lane-replay-testactor --actor-id 7 --demo --goal --episodes 3 --steps 20 --timeout-s 60 --resend-ms 200
$B/lane-replay-testactor --actor-id 1 --episodes 30 --steps 40 --drop 0.1 --dup 0.1 --reorder 0.1 --timeout-s 90 --resend-ms 200 --seed 1 &
A1=$!
$B/lane-replay-testactor --actor-id 2 --episodes 30 --steps 40 --drop 0.1 --dup 0.1 --reorder 0.1 --timeout-s 90 --resend-ms 200 --seed 2 &
A2=$!
wait $A1
wait $A2
# 3 demo episodes of 20 records -> 57 tuples; 2 x 30 episodes of 40 records -> 2340 tuples.
$B/lane-replay-probe --batches 20 --size 64 --demo-fraction 0.25 --expect-tuples $((57 + 2340)) --timeout-s 30
$B/lane-replay-probe --batches 10 --size 64 --demo-fraction 0.25 --prioritized --timeout-s 30
# Windows of 5 consecutive tuples (TD-MPC sequences): 16 x 5 tuples a batch, 4 demo windows.
$B/lane-replay-probe --batches 10 --size 16 --seq-len 5 --demo-fraction 0.25 --prioritized --timeout-s 30
kill -TERM $R
wait $R
read -r n distinct demos < <(sqlite3 -separator ' ' "$D/lane.db" \
  "SELECT COUNT(*), COUNT(DISTINCT actor_id || ':' || episode_id || ':' || step), SUM(is_demo) FROM records")
echo "records $n distinct $distinct demos $demos"
[ "$n" = $((60 + 2400)) ] && [ "$distinct" = "$n" ] && [ "$demos" = 60 ]
