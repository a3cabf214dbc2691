#include "core/store/record_db.h"

namespace lane {

static const char* kColumns =
    "id, actor_id, actor_epoch, record_seq, episode_id, step, policy_version, is_demo, terminal, "
    "truncated, reward, task, action, n_cameras, height, width, images, proprio, utime";

void check_schema_version(Db& db, const std::string& component, int version) {
  db.exec("CREATE TABLE IF NOT EXISTS schema_versions(component TEXT PRIMARY KEY, version INTEGER NOT NULL)");
  Stmt q = db.prepare("SELECT version FROM schema_versions WHERE component=?");
  q.bind(1, component);
  if (q.step()) {
    int64_t have = q.col_int(0);
    if (have > version)
      throw StorageError("'" + db.path() + "': " + component + " schema version " + std::to_string(have) +
                         " is newer than this build's " + std::to_string(version));
    return;
  }
  Stmt ins = db.prepare("INSERT INTO schema_versions(component, version) VALUES(?, ?)");
  ins.bind(1, component).bind(2, version).run();
}

RecordDb::RecordDb(const std::string& path, int new_file_page_size)
    : db_(std::make_unique<Db>(path, new_file_page_size)) {
  db_->check_integrity();
  db_->exec(
      "CREATE TABLE IF NOT EXISTS records("
      " id INTEGER PRIMARY KEY AUTOINCREMENT,"
      " actor_id INTEGER NOT NULL, actor_epoch INTEGER NOT NULL, record_seq INTEGER NOT NULL,"
      " episode_id INTEGER NOT NULL, step INTEGER NOT NULL, policy_version INTEGER NOT NULL,"
      " is_demo INTEGER NOT NULL, terminal INTEGER NOT NULL, truncated INTEGER NOT NULL,"
      " reward REAL NOT NULL, task TEXT NOT NULL, action BLOB NOT NULL,"
      " n_cameras INTEGER NOT NULL, height INTEGER NOT NULL, width INTEGER NOT NULL,"
      " images BLOB NOT NULL, proprio BLOB NOT NULL, utime INTEGER NOT NULL,"
      " UNIQUE(actor_id, episode_id, step))");
  db_->exec("CREATE INDEX IF NOT EXISTS records_demo ON records(is_demo, id)");
  check_schema_version(*db_, "records", kSchemaVersion);
  insert_ = std::make_unique<Stmt>(db_->prepare(
      "INSERT OR IGNORE INTO records(actor_id, actor_epoch, record_seq, episode_id, step, policy_version,"
      " is_demo, terminal, truncated, reward, task, action, n_cameras, height, width, images, proprio, utime)"
      " VALUES(?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)"));
  get_ = std::make_unique<Stmt>(db_->prepare(std::string("SELECT ") + kColumns + " FROM records WHERE id=?"));
  find_ = std::make_unique<Stmt>(db_->prepare("SELECT id FROM records WHERE actor_id=? AND episode_id=? AND step=?"));
}

int64_t RecordDb::insert(const transition_t& r) {
  Stmt& s = *insert_;
  s.bind(1, r.actor_id).bind(2, r.actor_epoch).bind(3, r.record_seq).bind(4, r.episode_id);
  s.bind(5, r.step).bind(6, r.policy_version).bind(7, int(r.is_demo)).bind(8, int(r.terminal));
  s.bind(9, int(r.truncated)).bind(10, double(r.reward)).bind(11, r.task);
  s.bind_blob(12, r.action.data(), r.action.size() * sizeof(float));
  s.bind(13, int(r.n_cameras)).bind(14, int(r.height)).bind(15, int(r.width));
  s.bind_blob(16, r.images.data(), r.images.size());
  s.bind_blob(17, r.proprio.data(), r.proprio.size() * sizeof(float));
  s.bind(18, r.header.utime);
  s.run();
  return db_->changes() == 1 ? db_->last_insert_id() : -1;
}

transition_t RecordDb::read_row(Stmt& s) {
  transition_t r;
  r.header.utime = s.col_int(18);
  r.header.seq = r.record_seq = s.col_int(3);
  r.actor_id = static_cast<int32_t>(s.col_int(1));
  r.actor_epoch = s.col_int(2);
  r.episode_id = s.col_int(4);
  r.step = static_cast<int32_t>(s.col_int(5));
  r.policy_version = static_cast<int32_t>(s.col_int(6));
  r.is_demo = s.col_int(7) != 0;
  r.terminal = s.col_int(8) != 0;
  r.truncated = s.col_int(9) != 0;
  r.reward = static_cast<float>(s.col_double(10));
  r.task = s.col_text(11);
  size_t n = 0;
  const uint8_t* p = s.col_blob_ptr(12, &n);
  r.action.assign(reinterpret_cast<const float*>(p), reinterpret_cast<const float*>(p) + n / sizeof(float));
  r.action_dim = static_cast<int8_t>(r.action.size());
  r.n_cameras = static_cast<int8_t>(s.col_int(13));
  r.height = static_cast<int16_t>(s.col_int(14));
  r.width = static_cast<int16_t>(s.col_int(15));
  r.images = s.col_blob(16);
  r.image_bytes = static_cast<int32_t>(r.images.size());
  p = s.col_blob_ptr(17, &n);
  r.proprio.assign(reinterpret_cast<const float*>(p), reinterpret_cast<const float*>(p) + n / sizeof(float));
  r.proprio_dim = static_cast<int8_t>(r.proprio.size());
  return r;
}

std::optional<transition_t> RecordDb::get(int64_t id) {
  Stmt& s = *get_;
  s.bind(1, id);
  std::optional<transition_t> out;
  if (s.step()) out = read_row(s);
  s.reset();
  return out;
}

std::optional<int64_t> RecordDb::find(int32_t actor_id, int64_t episode_id, int32_t step) {
  Stmt& s = *find_;
  s.bind(1, actor_id).bind(2, episode_id).bind(3, step);
  std::optional<int64_t> out;
  if (s.step()) out = s.col_int(0);
  s.reset();
  return out;
}

void RecordDb::for_each(const std::function<bool(int64_t, const transition_t&)>& fn, int64_t after_id,
                        int64_t limit, bool demos_only) {
  Stmt s = db_->prepare(std::string("SELECT ") + kColumns + " FROM records WHERE id > ?" +
                        (demos_only ? " AND is_demo=1" : "") + " ORDER BY id LIMIT ?");
  s.bind(1, after_id).bind(2, limit);
  while (s.step()) {
    if (!fn(s.col_int(0), read_row(s))) break;
  }
}

int64_t RecordDb::count(bool demos_only) {
  Stmt s = db_->prepare(std::string("SELECT COUNT(*) FROM records") + (demos_only ? " WHERE is_demo=1" : ""));
  s.step();
  return s.col_int(0);
}

}  // namespace lane
