# Shared by scripts/lane and its subcommand scripts (sourced): where things are, one-line errors,
# the run directory's layout and what a run directory holds.
#
# A run directory, runs/<name>/ (docs/RUNS.md): config.yaml (the config file's copy),
# overrides.txt (every --set, one per line; env.task, run.seed, actor.count, run.steps,
# security.run_id first), train.args (the other arguments of lane train), provenance.jsonl (one
# line per start and resume), lane.db, lane.key, logs/, tb/, videos/, curves.png, summary.jsonl.
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${LANE_BIN:-$root/build/bin}

die() { echo "lane: $*" >&2; exit 2; }
log() {
  local line="[lane $(date +%H:%M:%S)] $*"
  echo "$line" >&2
  if [ -n "${RUN:-}" ]; then echo "$line" >>"$RUN/logs/orchestrator.log"; fi
}
usage() { awk 'NR > 1 && !/^#/ { exit } NR > 1 { sub(/^# ?/, ""); print }' "$0"; }

# A run directory's config as arguments: --config config.yaml and every --set of overrides.txt.
run_config_args() {  # run -> RUN_ARGS
  local run=$1 line
  [ -f "$run/config.yaml" ] || die "$run/config.yaml not found (not a run directory?)"
  RUN_ARGS=(--config "$run/config.yaml")
  if [ -f "$run/overrides.txt" ]; then
    while IFS= read -r line; do [ -n "$line" ] && RUN_ARGS+=(--set "$line"); done <"$run/overrides.txt"
  fi
}

online_steps() {  # db: online env steps the replay stored over the whole run
  sqlite3 -readonly "$1" "SELECT value FROM replay_meta WHERE key='online_ingested'" 2>/dev/null | grep . || echo 0
}

run_ended() {  # db: the last segment of the run ended with its budget spent and evaluated
  [ "$(sqlite3 -readonly "$1" "SELECT event FROM run_events WHERE event IN ('start','resume','end')
        ORDER BY utime DESC LIMIT 1" 2>/dev/null)" = end ]
}

budget_of() {  # overrides.txt: the last run.steps= value
  grep '^run\.steps=' "$1" | tail -n 1 | cut -d= -f2
}

