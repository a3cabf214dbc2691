#!/usr/bin/env bash
# Two processes over real LCM in the private namespace (run via scripts/netns): a server sends
# 1 MB payloads in chunks, a client reassembles them and re-requests lost chunks. With
# LOSS=p, iptables drops a fraction p of the UDP packets on lo, so the re-request path is used.
set -euo pipefail
bin=${LANE_BIN:?}
[ "${LANE_IN_NETNS:-}" = 1 ] || { echo "run me through scripts/netns" >&2; exit 2; }
if [ -n "${LOSS:-}" ]; then
  iptables -A INPUT -p udp -m statistic --mode random --probability "$LOSS" -j DROP
fi
"$bin/lane-lcm-probe" serve --bytes 1048576 --max-seconds 120 --log-level warn &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
out=$("$bin/lane-lcm-probe" fetch --requests 20 --bytes 1048576 --timeout 20 --log-level warn)
echo "$out"
kill -TERM $server
wait $server
echo "$out" | grep -q '"value": 20,' || { echo "not every payload arrived intact" >&2; exit 1; }
if [ -n "${LOSS:-}" ]; then
  echo "$out" | grep -q '"rerequests": 0,' && { echo "loss was injected but nothing was re-requested" >&2; exit 1; }
fi
echo ok
