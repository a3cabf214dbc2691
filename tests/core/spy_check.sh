#!/usr/bin/env bash
# scripts/spy starts lcm-spy under Xvfb (inside the private namespace) and keeps running while
# lane messages flow, without a Java exception in its output.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
Xvfb :77 -nolisten tcp >/dev/null 2>&1 &
xvfb=$!
trap 'kill $xvfb $spy $probe 2>/dev/null || true; rm -rf "$tmp"' EXIT
sleep 1
DISPLAY=:77 "$root/scripts/spy" >"$tmp/spy.log" 2>&1 &
spy=$!
"${LANE_BIN:?}/lane-lcm-probe" serve --max-seconds 6 --log-level warn &   # publishes heartbeats
probe=$!
sleep 8
if ! kill -0 $spy 2>/dev/null; then echo "lcm-spy exited:"; cat "$tmp/spy.log"; exit 1; fi
if grep -qiE "exception|error" "$tmp/spy.log"; then echo "lcm-spy reported:"; cat "$tmp/spy.log"; exit 1; fi
n=$(ls "$root"/lcmtypes/*.lcm | wc -l)
grep -q "Found $n LCM types" "$tmp/spy.log" || { echo "lcm-spy did not find the $n lane types:"; cat "$tmp/spy.log"; exit 1; }
echo ok
