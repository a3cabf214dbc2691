// Step records (lane::transition_t, one row per env step) in SQLite: the replay's store and the
// demonstration file format (`lane-env demos --out`, `lane-replay --import-demos`). Schema in
// docs/STORAGE.md. Owns its Db; one thread at a time. Writers batch inserts inside a
// Transaction on db().
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "core/store/sqlite.h"
#include "lane/transition_t.hpp"

namespace lane {

class RecordDb {
 public:
  static constexpr int kSchemaVersion = 1;

  // Opens or creates `path` (a new file with new_file_page_size-byte pages when > 0). Throws
  // StorageError (also when the file has a newer schema).
  explicit RecordDb(const std::string& path, int new_file_page_size = 0);

  Db& db() { return *db_; }

  // Inserts one record; returns its id, or -1 when (actor_id, episode_id, step) is already stored.
  int64_t insert(const transition_t& r);
  std::optional<transition_t> get(int64_t id);
  std::optional<int64_t> find(int32_t actor_id, int64_t episode_id, int32_t step);
  // Records with id > after_id in id order (at most limit, < 0 = all); fn returns false to stop.
  void for_each(const std::function<bool(int64_t id, const transition_t&)>& fn, int64_t after_id = 0,
                int64_t limit = -1, bool demos_only = false);
  int64_t count(bool demos_only = false);

 private:
  transition_t read_row(Stmt& s);
  std::unique_ptr<Db> db_;
  std::unique_ptr<Stmt> insert_;
  std::unique_ptr<Stmt> get_;
  std::unique_ptr<Stmt> find_;
};

// Records the schema version of a component in the shared `schema_versions` table; throws
// StorageError when the file holds a newer version than this build knows.
void check_schema_version(Db& db, const std::string& component, int version);

}  // namespace lane
