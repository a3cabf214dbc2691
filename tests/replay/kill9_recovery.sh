#!/usr/bin/env bash
# Durability test (inside scripts/netns): kill -9 lane-replay in the middle of ingest, check that
# every record the actor saw acked is in the database, restart the replay on the same file and
# check the actor completes with every record stored exactly once.
set -euo pipefail
B=${LANE_BIN:?}
[ "${LANE_IN_NETNS:-}" = 1 ] || { echo "run inside scripts/netns" >&2; exit 1; }
D=$(mktemp -d)
trap 'kill -9 $R $A 2>/dev/null || true; rm -rf "$D"' EXIT
EPISODES=60 STEPS=50
$B/lane-replay --db "$D/lane.db" --log-level warn --set security.auth=false &
R=$!
$B/lane-replay-testactor --actor-id 3 --episodes $EPISODES --steps $STEPS --rate 1500 --ack-log "$D/acks" \
  --timeout-s 120 --resend-ms 200 > "$D/actor.json" &
A=$!
# Wait (up to 60 s) until at least 1000 records are acked, then kill -9 mid-ingest.
for _ in $(seq 600); do
  if [ -s "$D/acks" ] && [ "$(tail -n1 "$D/acks" | cut -d' ' -f2)" -ge 1000 ]; then break; fi
  sleep 0.1
done
kill -9 $R
wait $R 2>/dev/null || true
read -r epoch acked < <(tail -n1 "$D/acks")
[ "$acked" -ge 1000 ] || { echo "never reached 1000 acked records" >&2; exit 1; }
stored=$(sqlite3 "$D/lane.db" "SELECT COUNT(*) FROM records WHERE actor_id=3 AND actor_epoch=$epoch AND record_seq<=$acked")
echo "killed with acked seq $acked; stored records with seq <= acked: $stored"
[ "$stored" = $((acked + 1)) ] || { echo "LOST acked records" >&2; exit 1; }
# Restart on the same file: the actor's resends fill the rest.
$B/lane-replay --db "$D/lane.db" --log-level warn --set security.auth=false &
R=$!
wait $A
cat "$D/actor.json"
kill -TERM $R
wait $R
read -r n distinct < <(sqlite3 -separator ' ' "$D/lane.db" \
  "SELECT COUNT(*), COUNT(DISTINCT record_seq) FROM records WHERE actor_id=3")
echo "records $n distinct seqs $distinct"
[ "$n" = $((EPISODES * STEPS)) ] && [ "$distinct" = "$n" ]
