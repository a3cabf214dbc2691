#include "replay/options.h"

namespace lane::replay {

void ReplayOptions::add_to(Config& c) {
  c.add("replay.db", &db_path, "SQLite database of the store (the run's lane.db)");
  c.add("replay.capacity", &capacity, 1, int64_t(1) << 40, "online tuples kept, FIFO (demos never evicted)");
  c.add("replay.commit_records", &commit_records, 1, 1 << 20, "commit (then ack) when this many records are queued");
  c.add("replay.commit_ms", &commit_ms, 0.0, 10000.0, "... or when the oldest queued record waited this long");
  c.add("replay.n_cameras", &n_cameras, -1, 16, "cameras per record (-1: from the first record)");
  // The image side is a fact of the run (env.image_size); records of another size are rejected.
  c.set_borrowing(true);
  c.add("env.image_size", &height, 8, 4096, "camera image side (pixels)");
  c.set_borrowing(false);
  c.add("replay.action_dim", &action_dim, -1, 1024, "action size (-1: from the first record)");
  c.add("replay.proprio_dim", &proprio_dim, -1, 1024, "proprio size (-1: from the first record)");
  c.add("replay.demo_fraction", &demo_fraction, 0.0, 1.0, "demo fraction p_d of a batch (final value when annealed)");
  c.add("replay.anneal_from", &anneal_from, 0.0, 1.0, "annealed p_d starts here (MoDem)");
  c.add("replay.anneal_steps", &anneal_steps, 0, int64_t(1) << 40,
        "anneal p_d linearly over this many online tuples ingested (0: no annealing)");
  c.add("replay.per_alpha", &per_alpha, 0.0, 10.0, "PER priority exponent alpha");
  c.add("replay.per_beta", &per_beta, 0.0, 10.0, "PER importance-weight exponent beta");
  c.add("replay.per_eps", &per_eps, 0.0, 1.0, "PER priority offset eps (p = |delta| + eps)");
  c.add("replay.seed", &seed, 0, INT64_MAX, "seed of the batch sampler");
  c.add("replay.chunk_size", &chunk_size, 1024, 1 << 20, "bytes per LANE_BATCH chunk");
  c.add("replay.sent_cache", &sent_cache, 1, 1024, "served batches kept per client for chunk re-requests");
  c.add("replay.max_batch", &max_batch, 1, 1 << 20, "largest batch / scan page");
  c.add("replay.ack_period_ms", &ack_period_ms, 1.0, 60000.0, "LANE_ACK re-published at least this often");
  c.add("replay.stats_period_s", &stats_period_s, 0.01, 3600.0, "LANE_STATS period");
  c.add("replay.wal_autocheckpoint", &wal_autocheckpoint_pages, 0, 1 << 24,
        "SQLite WAL auto-checkpoint in pages (0 = never; larger = fewer syncs, bigger WAL)");
  c.add("replay.page_size", &page_size, 0, 65536, "SQLite page size of a new database file (0: default 4096)");
  c.add("replay.sqlite_cache_mb", &sqlite_cache_mb, 1, 1 << 16, "SQLite page cache (MB)");
  c.add("replay.mmap_mb", &mmap_mb, 0, 1 << 20,
        "SQLite reads the first MB of the file through a memory map (0: through read(); use 0 on a network file system)");
  c.add("replay.min_free_mb", &min_free_mb, 0, 1 << 30,
        "after a disk-full or read-only outage, storing resumes once this much space is free");
  c.add("replay.retry_s", &retry_s, 0.1, 3600.0, "how often storage is tried again during an outage");
  c.add("replay.max_pending_bonus", &max_pending_bonus, 0, 1 << 30, "bonuses kept for records not stored yet");
}

}  // namespace lane::replay
