// Settings of lane-replay (config section `replay`), with their schema registration.
// Plain value type.
#pragma once

#include <cstdint>
#include <string>

#include "core/config.h"

namespace lane::replay {

struct ReplayOptions {
  std::string db_path = "lane.db";
  int64_t capacity = 100000;      // online tuples kept (FIFO); demos never evicted
  int commit_records = 256;       // commit when this many records are queued ...
  double commit_ms = 5;           // ... or the oldest queued one waited this long
  int n_cameras = 2, height = 64, width = 64, action_dim = 7;  // -1 = from the first record
  int proprio_dim = -1;
  double demo_fraction = 0.15;    // p_d when not annealed and the request says < 0
  double anneal_from = 0.75;      // MoDem annealing p_d: anneal_from -> demo_fraction ...
  int64_t anneal_steps = 0;       // ... over this many online tuples ingested (0 = off)
  double per_alpha = 0.6, per_beta = 0.4, per_eps = 1e-6;
  int64_t seed = 1;
  int chunk_size = 60000;         // bytes of batch payload per LANE_BATCH message
  int sent_cache = 8;             // served payloads kept per client for chunk re-requests
  int max_batch = 4096;
  double ack_period_ms = 50;      // re-publish LANE_ACK at least this often (acks can be lost)
  double stats_period_s = 1;
  int64_t min_free_mb = 64;      // storage resumes after an outage once this much is free
  double retry_s = 5;            // storage retried this often during an outage
  int max_pending_bonus = 1 << 20;  // bonuses for records not stored yet
  int wal_autocheckpoint_pages = 1000;  // SQLite default 1000 pages (4 MB)
  int sqlite_cache_mb = 64;
  int mmap_mb = 2048;  // SQLite reads the file through a mapping of this size (0: read(); docs/STORAGE.md)
  int page_size = 32768;              // for a new database file (0 = SQLite's 4096)

  void add_to(Config& cfg);
};

}  // namespace lane::replay
