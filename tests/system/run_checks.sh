# Checks of a run database shared by the whole-system tests (sourced by scripts/smoke and
# tests/system/*.sh).

# Actor epochs with acked records missing from the replay (0 = every acked record is stored).
acked_missing() {  # db
  sqlite3 -readonly "$1" "SELECT COUNT(*) FROM replay_acks a WHERE a.acked_seq + 1 !=
    (SELECT COUNT(*) FROM records r WHERE r.is_demo=0 AND r.actor_id=a.actor_id AND r.actor_epoch=a.actor_epoch
     AND r.record_seq <= a.acked_seq)"
}

# Online env steps the replay stored over the whole run.
stored_steps() {  # db
  sqlite3 -readonly "$1" "SELECT value FROM replay_meta WHERE key='online_ingested'" 2>/dev/null || true
}
