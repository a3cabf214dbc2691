#include "replay/replay_store.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/clock.h"
#include "replay/per_math.h"
#include "replay/sampler.h"

namespace lane::replay {

ReplayStore::ReplayStore(const ReplayOptions& o)
    : o_(o),
      // A fresh file gets larger pages: a 24 KB image blob then spans 1 page, not 6 overflow pages.
      rdb_(o.db_path, o.page_size),
      index_([alpha = o.per_alpha](double p) { return std::pow(p, alpha); }),
      rng_(static_cast<uint64_t>(o.seed)) {
  shape_.n_cameras = o.n_cameras;
  shape_.height = o.height;
  shape_.width = o.width;
  shape_.action_dim = o.action_dim;
  shape_.proprio_dim = o.proprio_dim;
  create_tables();
  load();
}

void ReplayStore::create_tables() {
  Db& db = rdb_.db();
  // Fewer, larger WAL checkpoints: each checkpoint syncs the main file (docs/STORAGE.md).
  db.exec("PRAGMA wal_autocheckpoint=" + std::to_string(o_.wal_autocheckpoint_pages));
  db.exec("PRAGMA cache_size=-" + std::to_string(o_.sqlite_cache_mb * 1024));
  // Batch building reads pages through the map: no read() call and no copy into the page cache
  // per image (docs/STORAGE.md; SQLite caps the size at its build's SQLITE_MAX_MMAP_SIZE).
  db.exec("PRAGMA mmap_size=" + std::to_string(int64_t(o_.mmap_mb) << 20));
  db.exec(
      "CREATE TABLE IF NOT EXISTS replay_acks(actor_id INTEGER NOT NULL, actor_epoch INTEGER NOT NULL,"
      " acked_seq INTEGER NOT NULL, PRIMARY KEY(actor_id, actor_epoch))");
  db.exec(
      "CREATE TABLE IF NOT EXISTS replay_bonuses(record_id INTEGER PRIMARY KEY, bonus REAL NOT NULL,"
      " model_version INTEGER NOT NULL)");
  db.exec("CREATE TABLE IF NOT EXISTS replay_priorities(tuple_id INTEGER PRIMARY KEY, priority REAL NOT NULL)");
  db.exec("CREATE TABLE IF NOT EXISTS replay_meta(key TEXT PRIMARY KEY, value INTEGER NOT NULL)");
  check_schema_version(db, "replay", kSchemaVersion);
  del_record_ = std::make_unique<Stmt>(db.prepare("DELETE FROM records WHERE id=?"));
  del_bonus_ = std::make_unique<Stmt>(db.prepare("DELETE FROM replay_bonuses WHERE record_id=?"));
  del_prio_ = std::make_unique<Stmt>(db.prepare("DELETE FROM replay_priorities WHERE tuple_id=?"));
  put_bonus_ = std::make_unique<Stmt>(
      db.prepare("INSERT OR REPLACE INTO replay_bonuses(record_id, bonus, model_version) VALUES(?,?,?)"));
  put_prio_ = std::make_unique<Stmt>(
      db.prepare("INSERT OR REPLACE INTO replay_priorities(tuple_id, priority) VALUES(?,?)"));
  put_ack_ = std::make_unique<Stmt>(
      db.prepare("INSERT OR REPLACE INTO replay_acks(actor_id, actor_epoch, acked_seq) VALUES(?,?,?)"));
  put_meta_ = std::make_unique<Stmt>(db.prepare("INSERT OR REPLACE INTO replay_meta(key, value) VALUES(?,?)"));
}

RecordMeta ReplayStore::meta_of(const transition_t& r) {
  RecordMeta m;
  m.key = RecordKey{r.actor_id, r.episode_id, r.step};
  m.is_demo = r.is_demo;
  m.terminal = r.terminal;
  m.truncated = r.truncated;
  m.reward = r.reward;
  m.action = r.action;
  return m;
}

void ReplayStore::index_record(int64_t id, RecordMeta meta, std::vector<int64_t>* created) {
  auto pb = pending_bonus_.find(meta.key);
  if (pb != pending_bonus_.end()) {
    meta.bonus = pb->second.first;
    meta.bonus_version = pb->second.second;
    pending_bonus_.erase(pb);
    dirty_bonus_.insert(id);
    ++c_.bonuses_applied;
  }
  index_.add_record(id, std::move(meta), index_.max_priority(), created);
}

void ReplayStore::load() {
  Db& db = rdb_.db();
  {
    Stmt s = db.prepare("SELECT n_cameras, height, width, length(action), length(proprio) FROM records ORDER BY id LIMIT 1");
    if (s.step()) {
      shape_.n_cameras = static_cast<int>(s.col_int(0));
      shape_.height = static_cast<int>(s.col_int(1));
      shape_.width = static_cast<int>(s.col_int(2));
      shape_.action_dim = static_cast<int>(s.col_int(3) / 4);
      shape_.proprio_dim = static_cast<int>(s.col_int(4) / 4);
    }
  }
  Stmt s = db.prepare(
      "SELECT id, actor_id, episode_id, step, is_demo, terminal, truncated, reward, action FROM records ORDER BY id");
  while (s.step()) {
    RecordMeta m;
    m.key = RecordKey{static_cast<int32_t>(s.col_int(1)), s.col_int(2), static_cast<int32_t>(s.col_int(3))};
    m.is_demo = s.col_int(4) != 0;
    m.terminal = s.col_int(5) != 0;
    m.truncated = s.col_int(6) != 0;
    m.reward = static_cast<float>(s.col_double(7));
    size_t n = 0;
    const uint8_t* p = s.col_blob_ptr(8, &n);
    m.action.resize(n / sizeof(float));
    if (n) std::memcpy(m.action.data(), p, m.action.size() * sizeof(float));
    index_.add_record(s.col_int(0), std::move(m), 1.0, nullptr);
  }
  Stmt b = db.prepare("SELECT record_id, bonus, model_version FROM replay_bonuses");
  while (b.step()) {
    if (RecordMeta* m = index_.record(b.col_int(0))) {
      m->bonus = static_cast<float>(b.col_double(1));
      m->bonus_version = b.col_int(2);
    }
  }
  Stmt p = db.prepare("SELECT tuple_id, priority FROM replay_priorities");
  while (p.step()) index_.set_priority(p.col_int(0), p.col_double(1));
  Stmt a = db.prepare("SELECT actor_id, actor_epoch, acked_seq FROM replay_acks");
  while (a.step()) tracker_.restore(static_cast<int32_t>(a.col_int(0)), a.col_int(1), a.col_int(2));
  Stmt m = db.prepare("SELECT value FROM replay_meta WHERE key='online_ingested'");
  if (m.step()) online_ingested_ = m.col_int(0);
  m.reset();  // no row held when the eviction below writes (see Transaction)
  Stmt per = db.prepare("SELECT key, value FROM replay_meta WHERE key LIKE 'online_steps_actor_%'");
  while (per.step()) {
    const std::string key = per.col_text(0);
    online_by_actor_[static_cast<int32_t>(std::stol(key.substr(std::string("online_steps_actor_").size())))] =
        per.col_int(1);
  }
  c_.committed = static_cast<uint64_t>(index_.records());
  if (index_.online_set().size() > static_cast<size_t>(o_.capacity)) {
    Transaction tx(db);
    evict_and_delete();
    tx.commit();
  }
}

ReplayStore::Submit ReplayStore::submit(transition_t r) {
  ++c_.received;
  if (tracker_.check_epoch(r.actor_id, r.actor_epoch) == SeqTracker::EpochCheck::kStale) {
    ++c_.rejected_stale_epoch;  // an older process of this actor: never stored, never acked
    return Submit::kStale;
  }
  Reject why = validate_record(r, shape_);
  if (why != Reject::kNone) {
    switch (why) {
      case Reject::kImageSize: ++c_.rejected_image; break;
      case Reject::kNonFinite: ++c_.rejected_non_finite; break;
      case Reject::kActionDim: ++c_.rejected_action; break;
      case Reject::kProprioDim: ++c_.rejected_proprio; break;
      default: ++c_.rejected_key; break;
    }
    // Acked as handled (rejected for good) so the actor does not resend it forever.
    if (queue_.empty() && marks_.empty()) queue_since_s_ = mono_s();
    marks_.push_back(Mark{r.actor_id, r.actor_epoch, r.record_seq});
    return Submit::kRejected;
  }
  if (tracker_.handled(r.actor_id, r.actor_epoch, r.record_seq)) {
    ++c_.duplicates;
    return Submit::kDuplicate;
  }
  RecordKey k{r.actor_id, r.episode_id, r.step};
  if (index_.find(k) >= 0 || queued_keys_.count(k)) {
    ++c_.duplicates;
    marks_.push_back(Mark{r.actor_id, r.actor_epoch, r.record_seq});
    return Submit::kDuplicate;
  }
  adopt_shape(shape_, r);
  if (queue_.empty() && marks_.empty()) queue_since_s_ = mono_s();
  queued_keys_.insert(k);
  queue_.push_back(std::move(r));
  return Submit::kQueued;
}

bool ReplayStore::should_commit(double now_s) const {
  if (queue_.size() >= static_cast<size_t>(o_.commit_records)) return true;
  if ((!queue_.empty() || !marks_.empty()) && (now_s - queue_since_s_) * 1e3 >= o_.commit_ms) return true;
  return dirty_since_s_ >= 0 && (now_s - dirty_since_s_) * 1e3 >= std::max(o_.commit_ms, 50.0);
}

void ReplayStore::evict_and_delete() {
  std::vector<int64_t> evicted, dead;
  index_.enforce_capacity(static_cast<size_t>(o_.capacity), &evicted, &dead);
  for (int64_t t : evicted) {
    del_prio_->bind(1, t).run();
    dirty_prio_.erase(t);
  }
  for (int64_t r : dead) {
    del_record_->bind(1, r).run();
    del_bonus_->bind(1, r).run();
    dirty_bonus_.erase(r);
  }
  c_.evicted_tuples += evicted.size();
  c_.deleted_records += dead.size();
}

void ReplayStore::flush_dirty() {
  for (int64_t id : dirty_bonus_) {
    const RecordMeta* m = index_.record(id);
    if (!m) continue;
    put_bonus_->bind(1, id).bind(2, double(m->bonus)).bind(3, m->bonus_version).run();
  }
  dirty_bonus_.clear();
  for (int64_t id : dirty_prio_) {
    const TupleIndex::Tuple* t = index_.tuple(id);
    if (!t) continue;
    put_prio_->bind(1, id).bind(2, t->priority).run();
  }
  dirty_prio_.clear();
  dirty_since_s_ = -1;
}

void ReplayStore::commit() {
  if (queue_.empty() && marks_.empty() && dirty_since_s_ < 0) return;
  Transaction tx(rdb_.db());
  std::vector<int64_t> created;
  int64_t new_online = 0;
  for (transition_t& r : queue_) {
    int64_t id = rdb_.insert(r);
    tracker_.mark(r.actor_id, r.actor_epoch, r.record_seq);
    if (id < 0) {
      ++c_.duplicates;
      continue;
    }
    ++c_.committed;
    created.clear();
    index_record(id, meta_of(r), &created);
    int64_t online = 0;
    for (int64_t t : created) online += !index_.tuple(t)->demo;
    if (online > 0) {
      new_online += online;
      online_by_actor_[r.actor_id] += online;
      dirty_actor_counts_.insert(r.actor_id);
    }
  }
  for (const Mark& m : marks_) tracker_.mark(m.actor, m.epoch, m.seq);
  online_ingested_ += new_online;
  evict_and_delete();
  flush_dirty();
  for (const SeqTracker::Ack& a : tracker_.take_changed())
    put_ack_->bind(1, a.actor_id).bind(2, a.actor_epoch).bind(3, a.acked_seq).run();
  put_meta_->bind(1, std::string("online_ingested")).bind(2, online_ingested_).run();
  for (int32_t a : dirty_actor_counts_)
    put_meta_->bind(1, "online_steps_actor_" + std::to_string(a)).bind(2, online_by_actor_[a]).run();
  dirty_actor_counts_.clear();
  tx.commit();
  ++c_.commits;
  queue_.clear();
  queued_keys_.clear();
  marks_.clear();
}

int64_t ReplayStore::import_demos(const std::string& path) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw StorageError("demo file '" + path + "' does not exist");
  commit();
  RecordDb src(path);
  int64_t imported = 0;
  std::vector<transition_t> chunk;
  auto flush = [&] {
    Transaction tx(rdb_.db());
    for (transition_t& r : chunk) {
      int64_t id = rdb_.insert(r);
      if (id < 0) {
        ++c_.duplicates;
        continue;
      }
      ++imported;
      ++c_.committed;
      index_record(id, meta_of(r), nullptr);
    }
    flush_dirty();
    tx.commit();
    chunk.clear();
  };
  src.for_each([&](int64_t, const transition_t& rec) {
    transition_t r = rec;
    r.is_demo = true;  // everything in a demo file is a demonstration
    Reject why = validate_record(r, shape_);
    if (why != Reject::kNone) {
      ++(why == Reject::kImageSize ? c_.rejected_image : why == Reject::kNonFinite ? c_.rejected_non_finite
                                                                                   : c_.rejected_key);
      return true;
    }
    adopt_shape(shape_, r);
    chunk.push_back(std::move(r));
    if (chunk.size() >= 256) flush();
    return true;
  });
  if (!chunk.empty()) flush();
  c_.demos_imported += imported;
  return imported;
}

void ReplayStore::apply_bonus(const bonus_t& m) {
  const size_t n = std::min({size_t(std::max(0, m.n)), m.actor_id.size(), m.episode_id.size(), m.step.size(),
                             m.bonus.size()});
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(m.bonus[i])) {
      ++c_.bonuses_dropped;
      continue;
    }
    RecordKey k{m.actor_id[i], m.episode_id[i], m.step[i]};
    int64_t id = index_.find(k);
    if (id < 0) {
      auto it = pending_bonus_.find(k);
      if (it != pending_bonus_.end()) {
        if (m.model_version >= it->second.second) it->second = {m.bonus[i], m.model_version};
      } else if (pending_bonus_.size() < static_cast<size_t>(o_.max_pending_bonus)) {
        pending_bonus_.emplace(k, std::make_pair(m.bonus[i], m.model_version));
      } else {
        ++c_.bonuses_dropped;
      }
      continue;
    }
    RecordMeta* r = index_.record(id);
    if (m.model_version < r->bonus_version) {
      ++c_.bonuses_stale;  // an older model's bonus arriving late
      continue;
    }
    r->bonus = m.bonus[i];
    r->bonus_version = m.model_version;
    dirty_bonus_.insert(id);
    ++c_.bonuses_applied;
  }
  if (!dirty_bonus_.empty() && dirty_since_s_ < 0) dirty_since_s_ = mono_s();
}

void ReplayStore::apply_priorities(const priority_update_t& m) {
  const size_t n = std::min({size_t(std::max(0, m.n)), m.tuple_id.size(), m.priority.size()});
  for (size_t i = 0; i < n; ++i) {
    if (!std::isfinite(m.priority[i])) continue;
    double p = std::fabs(double(m.priority[i])) + o_.per_eps;  // p_i = |delta_i| + eps
    if (index_.set_priority(m.tuple_id[i], p)) {
      dirty_prio_.insert(m.tuple_id[i]);
      ++c_.priority_updates;
    } else {
      ++c_.priority_unknown;
    }
  }
  if (!dirty_prio_.empty() && dirty_since_s_ < 0) dirty_since_s_ = mono_s();
}

double ReplayStore::current_demo_fraction() const {
  if (o_.anneal_steps <= 0) return o_.demo_fraction;
  return annealed_fraction(o_.anneal_from, o_.demo_fraction, online_ingested_, o_.anneal_steps);
}

void ReplayStore::load_obs(ObsReaders& r, int64_t id, uint8_t* images, float* proprio) {
  // A missing row or a blob of another size reads as zeros (the index only holds stored rows).
  const size_t ib = shape_.image_bytes();
  const size_t pb = size_t(std::max(0, shape_.proprio_dim)) * sizeof(float);
  if (r.images.seek(id) == int64_t(ib)) r.images.read(images, ib);
  else std::memset(images, 0, ib);
  if (!pb) return;
  if (r.proprio.seek(id) == int64_t(pb)) r.proprio.read(proprio, pb);
  else std::memset(proprio, 0, pb);
}

bool ReplayStore::build_batch(const batch_request_t& q, Batch* b, std::string* err) {
  if (q.size <= 0 || q.size > o_.max_batch) {
    *err = "batch size " + std::to_string(q.size) + " outside [1, " + std::to_string(o_.max_batch) + "]";
    return false;
  }
  if (q.mode != batch_request_t::MODE_UNIFORM && q.mode != batch_request_t::MODE_PRIORITIZED &&
      q.mode != batch_request_t::MODE_SCAN && q.mode != batch_request_t::MODE_SCAN_STALE) {
    *err = "unknown mode " + std::to_string(q.mode);
    return false;
  }
  const bool sampled = q.mode == batch_request_t::MODE_UNIFORM || q.mode == batch_request_t::MODE_PRIORITIZED;
  if (q.seq_len < 0 || q.seq_len > batch_request_t::MAX_SEQ_LEN) {
    *err = "seq_len " + std::to_string(q.seq_len) + " outside [0, " +
           std::to_string(int(batch_request_t::MAX_SEQ_LEN)) + "]";
    return false;
  }
  const int L = std::max(1, q.seq_len);
  if (L > 1 && !sampled) {
    *err = "seq_len " + std::to_string(q.seq_len) + " in scan mode " + std::to_string(q.mode);
    return false;
  }
  if (int64_t(q.size) * L > o_.max_batch) {
    *err = std::to_string(q.size) + " windows of " + std::to_string(L) + " tuples exceed " +
           std::to_string(o_.max_batch) + " tuples";
    return false;
  }
  {  // a fresh header, but keep the image buffers (no page faults for every batch)
    std::vector<uint8_t> obs = std::move(b->obs), next_obs = std::move(b->next_obs);
    *b = Batch();
    b->obs = std::move(obs);
    b->next_obs = std::move(next_obs);
  }
  b->request_id = q.request_id;
  b->mode = q.mode;
  b->seq_len = L;
  b->n_cameras = std::max(0, shape_.n_cameras);
  b->height = std::max(0, shape_.height);
  b->width = std::max(0, shape_.width);
  b->action_dim = std::max(0, shape_.action_dim);
  b->proprio_dim = std::max(0, shape_.proprio_dim);
  b->store_tuples = static_cast<int64_t>(index_.tuples());
  const bool keys_only = q.mode == batch_request_t::MODE_SCAN_STALE;
  if (keys_only) b->n_cameras = b->height = b->width = b->action_dim = b->proprio_dim = 0;
  std::vector<int64_t> ids;
  std::vector<float> weights;
  if (q.mode == batch_request_t::MODE_SCAN || keys_only) {
    bool end = true;
    ids = keys_only ? index_.scan_stale(q.scan_after_id, static_cast<size_t>(q.size), q.bonus_below, &end)
                    : index_.scan(q.scan_after_id, static_cast<size_t>(q.size), &end);
    weights.assign(ids.size(), 1.0f);
    b->scan_end = end;
    ++c_.scans_built;
  } else {
    SampleSpec spec;
    spec.size = q.size;
    spec.demo_fraction = q.demo_fraction >= 0 ? std::min(1.0, double(q.demo_fraction)) : current_demo_fraction();
    spec.prioritized = q.mode == batch_request_t::MODE_PRIORITIZED;
    spec.beta = o_.per_beta;
    spec.seq_len = L;
    Sampled s = sample_tuples(index_, spec, rng_);
    ids = std::move(s.ids);
    weights = std::move(s.weights);
    b->demo_fraction = static_cast<float>(spec.demo_fraction);
    ++c_.batches_built;
    if (L > 1) {
      ++c_.window_batches_built;
      c_.window_redraws += uint64_t(s.redraws);
      c_.windows_missing += uint64_t(s.missing);
    }
  }
  b->resize(ids.size());
  ReadTransaction snapshot(rdb_.db());  // one read snapshot for the image loads
  ObsReaders readers{BlobReader(rdb_.db(), "records", "images"), BlobReader(rdb_.db(), "records", "proprio")};
  const size_t ib = b->image_bytes();
  const size_t ad = size_t(b->action_dim), pd = size_t(b->proprio_dim);
  for (size_t i = 0; i < ids.size(); ++i) {
    const int64_t id = ids[i];
    const TupleIndex::Tuple* t = index_.tuple(id);
    const RecordMeta* m = index_.record(id);
    b->ids[i] = id;
    b->weights[i] = weights[i];
    b->actor_id[i] = m->key.actor_id;
    b->episode_id[i] = m->key.episode_id;
    b->step[i] = m->key.step;
    if (!keys_only) {
      // Inside a window o is the previous element's o': copied, not read again (L + 1 record
      // reads per window instead of 2 L).
      if (i % size_t(L) != 0 && t->prev_id == ids[i - 1]) {
        std::memcpy(&b->obs[i * ib], &b->next_obs[(i - 1) * ib], ib);
        if (pd) std::memcpy(&b->proprio[i * pd], &b->next_proprio[(i - 1) * pd], pd * sizeof(float));
      } else {
        load_obs(readers, t->prev_id, &b->obs[i * ib], pd ? &b->proprio[i * pd] : nullptr);
      }
      load_obs(readers, id, &b->next_obs[i * ib], pd ? &b->next_proprio[i * pd] : nullptr);
    }
    for (size_t j = 0; j < ad; ++j) b->actions[i * ad + j] = j < m->action.size() ? m->action[j] : 0.0f;
    b->reward[i] = m->reward;
    b->bonus[i] = m->bonus;
    b->reward_dense[i] = m->reward + m->bonus;  // r_dense = r + alpha^(T-t) r_e
    b->terminal[i] = m->terminal;
    b->truncated[i] = m->truncated;
    b->is_demo[i] = t->demo;
    b->bonus_version = std::max(b->bonus_version, m->bonus_version);
  }
  return true;
}

}  // namespace lane::replay
