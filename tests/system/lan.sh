#!/usr/bin/env bash
# A LAN, simulated (issue 24): three network namespaces joined by a bridge stand for three hosts.
# Host A (this namespace) holds the bridge and runs lane train with no local actor (the
# services); hosts B and C each run one actor the way README's "Distributed use" says (ttl=1, the
# run's config, overrides and key). Mid-run host B is cut off for 20 s (its link down), then
# healed. Checks: the run completes its exact budget and final evaluation, no acked record is
# lost, both remote actors contributed, and host B's actor went on after the cut.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
if [ "${LANE_IN_NETNS:-}" != 1 ]; then exec "$root/scripts/netns" "$0" "$@"; fi
. "$root/tests/system/run_checks.sh"
bin=${LANE_BIN:-$root/build/bin}
steps=1600
name=lan-$$
run=$root/runs/$name
db=$run/lane.db
pids=()
cleanup() { kill "${pids[@]}" 2>/dev/null || true; }
trap cleanup EXIT
fail() { echo "LAN FAIL: $*" >&2; tail -n 5 "$run"/logs/*.log >&2 2>/dev/null || true; exit 1; }

. "$root/tests/system/hosts.sh"
make_bridge  # host A
add_host b 2
add_host c 3
pids+=("${HOST_PIDS[@]}")
export LCM_DEFAULT_URL='udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304'
nsenter -t "${host_pid[b]}" -n ip route get 10.77.0.1 >/dev/null || fail "host B has no route to host A"

mkdir -p "$root/runs"
"$root/scripts/lane" train --task reach --demos 1 --actors 0 --set actor.count=2 --steps $steps \
  --config "$root/configs/smoke.yaml" --name $name >"$root/runs/$name.out" 2>&1 &
train=$!
for _ in $(seq 240); do [ -f "$run/lane.key" ] && [ -f "$run/overrides.txt" ] && break; sleep 0.5; done
[ -f "$run/lane.key" ] || fail "no run key"
# Hosts B and C: README's remote actor, one each.
mapfile -t overrides <"$run/overrides.txt"
sets=()
for s in "${overrides[@]}"; do [ -n "$s" ] && sets+=(--set "$s"); done
i=0
for h in b c; do
  nsenter -t "${host_pid[$h]}" -n env LANE_KEY_FILE="$run/lane.key" \
    "$bin/lane-actor" --config "$run/config.yaml" "${sets[@]}" --id $i >"$run/logs/host-$h-actor-$i.log" 2>&1 &
  pids+=($!)
  i=$((i + 1))
done
for _ in $(seq 600); do
  [ "$(stored_steps "$db")" -ge 400 ] 2>/dev/null && break
  kill -0 $train 2>/dev/null || break
  sleep 0.2
done
[ "$(stored_steps "$db")" -ge 400 ] 2>/dev/null || fail "the remote actors never reached 400 stored steps"
ip link set veth-b down
cut_at=$(stored_steps "$db")
sleep 20
ip link set veth-b up
healed_us=$(($(date +%s%N) / 1000))
echo "host B cut off for 20 s at $cut_at stored steps; healed"
rc=0
wait $train || rc=$?
[ $rc = 0 ] || fail "lane train exited with $rc"
online=$(stored_steps "$db")
[ "$online" = $steps ] || fail "$online online steps stored, want $steps"
gaps=$(acked_missing "$db")
[ "$gaps" = 0 ] || fail "$gaps actor epochs with acked records missing"
for id in 0 1; do
  k=$(sqlite3 -readonly "$db" "SELECT COUNT(*) FROM records WHERE is_demo=0 AND actor_id=$id")
  [ "$k" -ge 100 ] || fail "actor $id (host $( [ $id = 0 ] && echo B || echo C)) stored only $k records"
done
after=$(sqlite3 -readonly "$db" "SELECT COUNT(*) FROM records WHERE is_demo=0 AND actor_id=0 AND utime > $healed_us")
[ "$after" -ge 1 ] || fail "host B's actor stored nothing after the link came back"
grep -q "final evaluation done" "$run/logs/orchestrator.log" ||
  fail "no final evaluation"
echo "lan ok ($name): $online/$steps steps over hosts B and C, $after records of host B after the cut, no acked record lost"
rm -rf "$run" "$root/runs/$name.out"
