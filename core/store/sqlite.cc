#include "core/store/sqlite.h"

#include <sqlite3.h>

#include <utility>

namespace lane {

bool StorageError::unavailable() const {
  switch (code & 0xff) {
    case SQLITE_FULL: case SQLITE_READONLY: case SQLITE_IOERR: case SQLITE_CANTOPEN: return true;
    default: return false;
  }
}

static void check(sqlite3* db, int rc, const std::string& what) {
  if (rc != SQLITE_OK && rc != SQLITE_DONE && rc != SQLITE_ROW)
    throw StorageError(what + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc)),
                       db ? sqlite3_extended_errcode(db) : rc);
}

Stmt::Stmt(sqlite3* db, const std::string& sql) : db_(db), st_(nullptr), sql_(sql) {
  check(db_, sqlite3_prepare_v2(db_, sql.c_str(), -1, &st_, nullptr), "prepare '" + sql + "'");
}
Stmt::~Stmt() {
  if (st_) sqlite3_finalize(st_);
}
Stmt::Stmt(Stmt&& o) noexcept : db_(o.db_), st_(o.st_), sql_(std::move(o.sql_)) { o.st_ = nullptr; }

Stmt& Stmt::bind(int i, int64_t v) {
  check(db_, sqlite3_bind_int64(st_, i, v), "bind");
  return *this;
}
Stmt& Stmt::bind(int i, double v) {
  check(db_, sqlite3_bind_double(st_, i, v), "bind");
  return *this;
}
Stmt& Stmt::bind(int i, const std::string& v) {
  check(db_, sqlite3_bind_text(st_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT), "bind");
  return *this;
}
Stmt& Stmt::bind_blob(int i, const void* data, size_t size) {
  check(db_, sqlite3_bind_blob64(st_, i, size ? data : "", size, SQLITE_TRANSIENT), "bind");
  return *this;
}
Stmt& Stmt::bind_null(int i) {
  check(db_, sqlite3_bind_null(st_, i), "bind");
  return *this;
}
bool Stmt::step() {
  int rc = sqlite3_step(st_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  std::string msg = sqlite3_errmsg(db_);
  const int code = sqlite3_extended_errcode(db_);
  sqlite3_reset(st_);
  throw StorageError("step '" + sql_ + "': " + msg, code);
}
void Stmt::reset() {
  sqlite3_reset(st_);
  sqlite3_clear_bindings(st_);
}
void Stmt::run() {
  while (step()) {
  }
  reset();
}
int64_t Stmt::col_int(int i) const { return sqlite3_column_int64(st_, i); }
double Stmt::col_double(int i) const { return sqlite3_column_double(st_, i); }
std::string Stmt::col_text(int i) const {
  auto p = sqlite3_column_text(st_, i);
  return p ? std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(st_, i)) : std::string();
}
const uint8_t* Stmt::col_blob_ptr(int i, size_t* size) const {
  auto p = static_cast<const uint8_t*>(sqlite3_column_blob(st_, i));
  *size = static_cast<size_t>(sqlite3_column_bytes(st_, i));
  return p;
}
std::vector<uint8_t> Stmt::col_blob(int i) const {
  size_t n = 0;
  const uint8_t* p = col_blob_ptr(i, &n);
  return p ? std::vector<uint8_t>(p, p + n) : std::vector<uint8_t>();
}
bool Stmt::col_null(int i) const { return sqlite3_column_type(st_, i) == SQLITE_NULL; }

Db::Db(const std::string& path, int new_file_page_size) : path_(path) {
  int rc = sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, nullptr);
  if (rc != SQLITE_OK) {
    std::string msg = db_ ? sqlite3_errmsg(db_) : sqlite3_errstr(rc);
    if (db_) sqlite3_close(db_);
    db_ = nullptr;
    throw StorageError("cannot open database '" + path + "': " + msg, rc);
  }
  sqlite3_busy_timeout(db_, 10000);
  try {
    if (new_file_page_size > 0) {
      bool empty = false;
      {
        Stmt pc = prepare("PRAGMA page_count");
        empty = pc.step() && pc.col_int(0) == 0;
      }  // finalized: no statement open while the page size is set
      if (empty) exec("PRAGMA page_size=" + std::to_string(new_file_page_size));
    }
    exec("PRAGMA journal_mode=WAL");
  } catch (const StorageError& e) {  // e.g. "file is not a database", or a read-only directory
    sqlite3_close(db_);
    db_ = nullptr;
    if (e.unavailable()) throw StorageError("database '" + path + "': " + e.what(), e.code);
    throw StorageError("database '" + path + "' is not a usable SQLite file (" + e.what() +
                           "); restore it from a copy, or move it away to start afresh",
                       e.code);
  }
  exec("PRAGMA synchronous=NORMAL");
  exec("PRAGMA foreign_keys=ON");
}
Db::~Db() {
  if (db_) sqlite3_close_v2(db_);
}
void Db::exec(const std::string& sql) {
  char* err = nullptr;
  int rc = sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, &err);
  if (rc != SQLITE_OK) {
    std::string msg = err ? err : sqlite3_errstr(rc);
    sqlite3_free(err);
    throw StorageError("'" + sql.substr(0, 80) + "': " + msg, sqlite3_extended_errcode(db_));
  }
}
int64_t Db::last_insert_id() const { return sqlite3_last_insert_rowid(db_); }
int Db::changes() const { return sqlite3_changes(db_); }
int Db::user_version() {
  Stmt s(db_, "PRAGMA user_version");
  s.step();
  return static_cast<int>(s.col_int(0));
}
void Db::set_user_version(int v) { exec("PRAGMA user_version=" + std::to_string(v)); }
bool Db::has_table(const std::string& name) {
  Stmt s(db_, "SELECT 1 FROM sqlite_master WHERE type='table' AND name=?");
  s.bind(1, name);
  return s.step();
}

void Db::check_integrity() {
  std::string first;
  try {
    Stmt s(db_, "PRAGMA quick_check(1)");
    if (s.step()) first = s.col_text(0);
  } catch (const StorageError& e) {
    first = e.what();
  }
  if (first == "ok") return;
  const std::string prefix = "*** in database main ***";
  if (first.rfind(prefix, 0) == 0) first = first.substr(prefix.size());
  for (char& c : first)
    if (c == '\n' || c == '\r') c = ' ';
  while (!first.empty() && first.front() == ' ') first.erase(first.begin());
  throw StorageError("database '" + path_ + "' is corrupted (" + first.substr(0, 160) +
                     "); restore it from a copy, or move it away to start afresh");
}

Transaction::Transaction(Db& db) : db_(db) {
  // A statement of this connection that still holds a row keeps a read transaction open, and
  // SQLite upgrades that to a write without calling the busy handler: while any other connection
  // writes, BEGIN IMMEDIATE fails at once with "database is locked", a race that shows only
  // under load. Refused here on every call, so that a test finds it.
  for (sqlite3_stmt* s = sqlite3_next_stmt(db_.raw(), nullptr); s; s = sqlite3_next_stmt(db_.raw(), s))
    if (sqlite3_stmt_busy(s))
      throw std::logic_error(std::string("a write transaction began while a statement still reads (reset it first): ") +
                             std::string(sqlite3_sql(s)).substr(0, 80));
  db_.exec("BEGIN IMMEDIATE");
}
Transaction::~Transaction() {
  if (!done_) {
    try {
      db_.exec("ROLLBACK");
    } catch (...) {
    }
  }
}
void Transaction::commit() {
  db_.exec("COMMIT");
  done_ = true;
}

BlobReader::BlobReader(Db& db, std::string table, std::string column)
    : db_(db), table_(std::move(table)), column_(std::move(column)) {}

BlobReader::~BlobReader() {
  if (blob_) sqlite3_blob_close(blob_);
}

int64_t BlobReader::seek(int64_t rowid) {
  // reopen keeps the cursor (cheaper than close + open); after a failed reopen the handle is
  // aborted, so it is closed and the next seek opens a new one.
  int rc = blob_ ? sqlite3_blob_reopen(blob_, rowid)
                 : sqlite3_blob_open(db_.raw(), "main", table_.c_str(), column_.c_str(), rowid, 0, &blob_);
  if (rc != SQLITE_OK) {
    if (blob_) sqlite3_blob_close(blob_);
    blob_ = nullptr;
    // SQLITE_ERROR: no such row, or the value there is not a blob; anything else is the storage.
    if (rc == SQLITE_ERROR) return -1;
    throw StorageError("reading " + table_ + "." + column_ + " of row " + std::to_string(rowid) + ": " +
                           sqlite3_errstr(rc),
                       rc);
  }
  return sqlite3_blob_bytes(blob_);
}

void BlobReader::read(void* dst, size_t n) {
  if (!blob_ || n > size_t(sqlite3_blob_bytes(blob_)))
    throw StorageError("reading " + table_ + "." + column_ + ": " + std::to_string(n) + " bytes past the blob");
  const int rc = sqlite3_blob_read(blob_, dst, static_cast<int>(n), 0);
  if (rc != SQLITE_OK)
    throw StorageError("reading " + table_ + "." + column_ + ": " + sqlite3_errstr(rc), rc);
}

ReadTransaction::ReadTransaction(Db& db) : db_(db) { db_.exec("BEGIN"); }
ReadTransaction::~ReadTransaction() {
  try {
    db_.exec("COMMIT");
  } catch (...) {
  }
}

}  // namespace lane
