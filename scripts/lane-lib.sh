# Shared by scripts/lane and its subcommand scripts (sourced): where things are, one-line errors,
# and the readers of a run directory.
#
# A run directory, runs/<name>/, is defined in scripts/rundir.py (and docs/RUNS.md); these read it.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${LANE_BIN:-$root/build/bin}

die() { echo "lane: $*" >&2; exit 2; }
log() {
  local line="[lane $(date +%H:%M:%S)] $*"
  echo "$line" >&2
  if [ -n "${RUN:-}" ]; then echo "$line" >>"$RUN/logs/orchestrator.log"; fi
}
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }

rundir() { /usr/bin/python3 "$root/scripts/rundir.py" "$@"; }

run_config_args() {  # run -> RUN_ARGS: --config config.yaml and every --set of overrides.txt
  local out
  out=$(rundir args "$1") || exit 2
  mapfile -t RUN_ARGS <<<"$out"
}

online_steps() { rundir steps "$(dirname "$1")"; }  # lane.db: online env steps stored over the whole run
run_ended() { rundir ended "$(dirname "$1")"; }     # lane.db: the last segment ended with its budget spent
