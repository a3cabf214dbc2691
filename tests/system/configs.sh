#!/usr/bin/env bash
# Every shipped config (configs/*.yaml), alone and with every variant of configs/variants/*.sets
# on top (as `lane train` / `lane bench-learning` pass them), passes --check-config of every binary
# a run starts with it; a typo in a config key fails here, not an hour into a run.
set -uo pipefail
bin=${LANE_BIN:?}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0 n=0
for config in configs/*.yaml; do
  task=$(basename "$config" .yaml)
  for variant in none configs/variants/*.sets; do
    sets=()
    if [ "$variant" != none ]; then
      list=$(scripts/lane variant-sets "$variant" 1000) || { echo "FAIL lane variant-sets $variant"; fail=1; }
      [ -z "$list" ] || mapfile -t sets <<<"$list"
    fi
    for b in lane-replay lane-embedder lane-learner lane-actor lane-env; do
      n=$((n + 1))
      if ! out=$("$bin/$b" --config "$config" "${sets[@]}" --check-config 2>&1); then
        echo "FAIL $b --config $config ($(basename "$variant")): $out"
        fail=1
      fi
    done
  done
  [ "$task" = smoke ] || grep -q "^  task: $task\$" "$config" || { echo "FAIL $config: env.task is not $task"; fail=1; }
done
# A bad key is caught by --check-config: exit 2, the key named.
printf 'learner:\n  utdd: 1\n' >"$tmp/bad.yaml"
out=$("$bin/lane-learner" --config "$tmp/bad.yaml" --check-config 2>&1)
rc=$?
[ $rc = 2 ] && [[ "$out" == *"unknown key 'learner.utdd'"* ]] || { echo "FAIL bad key: exit $rc: $out"; fail=1; }
echo "$n config checks"
exit $fail
