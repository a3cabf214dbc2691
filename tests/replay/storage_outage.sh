#!/usr/bin/env bash
# Storage outages lose nothing (inside scripts/netns, in a private mount namespace): lane-replay
# on a 256 MB tmpfs while a synthetic actor streams 24 KB records. (1) The disk fills mid-run: the
# replay stops acking, says why once, stays up; space returns: it stores and acks again and the
# actor finishes with every record stored exactly once. (2) It starts in a read-only directory:
# it waits, heartbeating; the directory becomes writable: it creates the store and serves.
set -euo pipefail
B=${LANE_BIN:?}
[ "${LANE_IN_NETNS:-}" = 1 ] || { echo "run inside scripts/netns" >&2; exit 1; }
if [ "${LANE_IN_MOUNTNS:-}" != 1 ]; then exec unshare -m --propagation private env LANE_IN_MOUNTNS=1 "$0" "$@"; fi
D=$(mktemp -d)
mount -t tmpfs -o size=256m tmpfs "$D"
R= A=
trap 'kill -9 $R $A 2>/dev/null || true; umount -l "$D" 2>/dev/null || true; rmdir "$D" 2>/dev/null || true' EXIT
fail() { echo "STORAGE FAIL: $*" >&2; tail -n 8 "$D"/*.log >&2 2>/dev/null || true; exit 1; }
acked() { [ -s "$1" ] && tail -n1 "$1" | cut -d' ' -f2 || echo -1; }
replay_opts=(--set security.auth=false --set env.image_size=64 --set replay.min_free_mb=8 --set replay.retry_s=0.5 --set replay.commit_ms=50)
actor_opts=(--steps 50 --height 64 --width 64 --cameras 2 --resend-ms 300 --timeout-s 150)

# (1) Disk full mid-run.
mkdir "$D/run"
$B/lane-replay --db "$D/run/lane.db" "${replay_opts[@]}" >"$D/replay.log" 2>&1 &
R=$!
$B/lane-replay-testactor --actor-id 3 --episodes 40 --rate 300 --ack-log "$D/acks3" "${actor_opts[@]}" \
  >"$D/actor3.json" 2>"$D/actor3.log" &
A=$!
for _ in $(seq 300); do [ "$(acked "$D/acks3")" -ge 300 ] && break; sleep 0.1; done
[ "$(acked "$D/acks3")" -ge 300 ] || fail "never reached 300 acked records"
dd if=/dev/zero of="$D/fill" bs=1M status=none 2>/dev/null || true   # until the tmpfs is full
for _ in $(seq 300); do grep -q "cannot take writes" "$D/replay.log" && break; sleep 0.1; done
grep -q "cannot take writes" "$D/replay.log" || fail "the replay never reported the full disk"
a1=$(acked "$D/acks3"); sleep 3; a2=$(acked "$D/acks3")
[ "$a1" = "$a2" ] || fail "acks advanced from $a1 to $a2 with the disk full"
kill -0 $R 2>/dev/null || fail "the replay exited on a full disk"
echo "disk full: acks held at $a2, replay up: $(grep -c "cannot take writes" "$D/replay.log") outage line(s)"
rm -f "$D/fill"
wait $A || fail "the actor did not finish after space returned"
grep -q "takes writes again" "$D/replay.log" || fail "no resume line"
[ "$(grep -c "cannot take writes" "$D/replay.log")" = 1 ] || fail "the outage was reported more than once"
kill -TERM $R; wait $R || fail "the replay did not stop cleanly"
read -r n distinct < <(sqlite3 -separator ' ' "$D/run/lane.db" \
  "SELECT COUNT(*), COUNT(DISTINCT record_seq) FROM records WHERE actor_id=3")
[ "$n" = 2000 ] && [ "$distinct" = 2000 ] || fail "$n records ($distinct distinct) stored, want 2000"
echo "after the outage: 2000 of 2000 records stored once; $(cat "$D/actor3.json")"

# (2) A read-only run directory at start.
rm -rf "$D/run"; mkdir "$D/ro"
mount -t tmpfs -o size=32m,ro tmpfs "$D/ro"
$B/lane-replay --db "$D/ro/lane.db" "${replay_opts[@]}" >"$D/replay-ro.log" 2>&1 &
R=$!
for _ in $(seq 100); do grep -q "cannot take writes" "$D/replay-ro.log" && break; sleep 0.1; done
grep -q "cannot take writes" "$D/replay-ro.log" || fail "no outage line for a read-only directory"
$B/lane-replay-testactor --actor-id 4 --episodes 4 --rate 200 --ack-log "$D/acks4" "${actor_opts[@]}" \
  >"$D/actor4.json" 2>"$D/actor4.log" &
A=$!
sleep 2
[ "$(acked "$D/acks4")" = -1 ] || fail "records acked while the directory was read-only"
kill -0 $R 2>/dev/null || fail "the replay exited on a read-only directory"
mount -o remount,rw "$D/ro"
wait $A || fail "the actor did not finish once the directory was writable"
kill -TERM $R; wait $R || true
n=$(sqlite3 "$D/ro/lane.db" "SELECT COUNT(DISTINCT record_seq) FROM records WHERE actor_id=4")
[ "$n" = 200 ] || fail "$n of 200 records stored after the read-only start"
umount "$D/ro"
echo "read-only start: waited, then 200 of 200 records stored"
