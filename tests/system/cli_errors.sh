#!/usr/bin/env bash
# Every binary in build/bin: --help works (exit 0), and a bad argument or bad config prints one
# line naming the problem and exits 2.
set -uo pipefail
bin=${LANE_BIN:?}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
printf 'replay:\n  no_such_key: 1\n' >"$tmp/bad.yaml"
fail=0
check() {  # name, expected exit, args...
  local name=$1 want=$2; shift 2
  "$bin/$name" "$@" >"$tmp/out" 2>"$tmp/err"
  local rc=$?
  local lines
  lines=$(wc -l <"$tmp/err")
  if [ "$rc" != "$want" ]; then
    echo "FAIL $name $*: exit $rc, want $want"; cat "$tmp/err"; fail=1
  elif [ "$want" = 2 ] && [ "$lines" != 1 ]; then
    echo "FAIL $name $*: $lines lines on stderr, want 1"; cat "$tmp/err"; fail=1
  fi
}
n=0
for b in "$bin"/lane-*; do
  name=$(basename "$b")
  n=$((n + 1))
  check "$name" 0 --help
  check "$name" 2 --no-such-option
  if "$b" --help | grep -q -- '--set'; then
    check "$name" 2 --set nosection=1
    check "$name" 2 --config "$tmp/missing.yaml"
  fi
done
# The services and env tools list the keys they read, with the values --set gave them.
for pair in lane-replay:replay.capacity lane-learner:learner.publish_every lane-embedder:embedder.embed_every \
            lane-actor:actor.eval_every lane-env:env.image_size lane-bench-env:env.image_size; do
  name=${pair%%:*} key=${pair#*:}
  check "$name" 0 --config configs/lift.yaml --set "$key=48" --print-config
  grep -q "^$key: 48  # " "$tmp/out" || { echo "FAIL $name --print-config: no '$key: 48' line"; fail=1; }
done
[ $n -gt 0 ] || { echo "no binaries found in $bin"; exit 1; }
# run.* and security.* are read by every service and checked by the learner: a typo there stops it.
check lane-learner 2 --set run.sede=1
check lane-learner 2 --set security.keyfile=x
# The embedder's offline tools name a missing model or records file and never create one.
check lane-embedder 2 distance --model "$tmp/none.db" --maze 1.5,1.5 --maze 2.5,1.5
check lane-embedder 2 near --model "$tmp/none.db" --records "$tmp/none.db"
check lane-embedder 2 project --model "$tmp/none.db" --records "$tmp/none.db"
check lane-embedder 2 maze --layout nowhere
check lane-embedder 2 maze --seeds 0
# After a tool's subcommand too, --print-config prints and starts nothing (no maze trained, no file).
abs_bin=$(cd "$bin" && pwd)
(cd "$tmp" && "$abs_bin/lane-embedder" maze --steps 1 --print-config >"$tmp/out" 2>"$tmp/err")
rc=$?
{ [ "$rc" = 0 ] && grep -q "^embedder.embed_every: " "$tmp/out" && ! grep -q maze_table2 "$tmp/out" \
  && [ ! -e "$tmp/maze_distance.png" ]; } || { echo "FAIL lane-embedder maze --print-config: exit $rc"; cat "$tmp/err"; fail=1; }
check lane-data 1 import "$tmp/bad.yaml" --out "$tmp/x.db"  # not HDF5: refused, nothing created
[ -e "$tmp/x.db" ] && { echo "FAIL lane-data created $tmp/x.db"; fail=1; }
check lane-export-policy 2 --db "$tmp/none.db" --out "$tmp/p.onnx"
if [ -e "$tmp/none.db" ]; then echo "FAIL lane-embedder created $tmp/none.db"; fail=1; fi
# Fail closed (issue 48): with security.auth on and no key, every process of a run refuses to
# start with one line, before it opens the bus or a database.
unset LANE_KEY_FILE LANE_RUN_ID
check lane-replay 2 --db "$tmp/k.db"
check lane-learner 2 --db "$tmp/k.db"
check lane-embedder 2 --db "$tmp/k.db"
check lane-actor 2 --id 0
check lane-monitor 2 watch --db "$tmp/k.db"
grep -q "refusing to run unauthenticated" "$tmp/err" || { echo "FAIL lane-monitor: $(cat "$tmp/err")"; fail=1; }
[ -e "$tmp/k.db" ] && { echo "FAIL a service created $tmp/k.db without a key"; fail=1; }
echo "checked $n binaries"
exit $fail
