// Thin RAII layer over the SQLite C API: a database handle (WAL, busy timeout, foreign keys),
// prepared statements with typed bind/column, and IMMEDIATE transactions. Errors throw
// StorageError naming the statement and SQLite's message. A Db is used by one thread.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;
struct sqlite3_blob;

namespace lane {

struct StorageError : std::runtime_error {
  explicit StorageError(const std::string& what, int sqlite_code = 0)
      : std::runtime_error(what), code(sqlite_code) {}
  int code;  // SQLite's (extended) result code, 0 when not from SQLite
  // The storage cannot take writes now (disk full, read-only file or directory, I/O error):
  // a condition that may pass, unlike a corrupted file or a bad statement.
  bool unavailable() const;
};

class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql);
  ~Stmt();
  Stmt(Stmt&& o) noexcept;
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;

  // 1-based parameter index, as SQLite.
  Stmt& bind(int i, int64_t v);
  Stmt& bind(int i, int v) { return bind(i, static_cast<int64_t>(v)); }
  Stmt& bind(int i, double v);
  Stmt& bind(int i, const std::string& v);
  Stmt& bind_blob(int i, const void* data, size_t size);
  Stmt& bind_null(int i);
  // true when a row is available; false when done.
  bool step();
  void reset();  // reset + clear bindings
  // Runs to completion (for INSERT/UPDATE), then resets.
  void run();

  // 0-based column index, as SQLite.
  int64_t col_int(int i) const;
  double col_double(int i) const;
  std::string col_text(int i) const;
  std::vector<uint8_t> col_blob(int i) const;
  const uint8_t* col_blob_ptr(int i, size_t* size) const;
  bool col_null(int i) const;

 private:
  sqlite3* db_;
  sqlite3_stmt* st_;
  std::string sql_;
};

class Db {
 public:
  // Opens (creating) `path` in WAL mode, synchronous=NORMAL (a committed transaction survives a
  // process kill), busy timeout 10 s so several processes can share one file. A new (empty) file
  // gets new_file_page_size bytes per page when > 0, set before WAL mode (it cannot change later
  // without leaving WAL, which fails while any reader has the file open).
  explicit Db(const std::string& path, int new_file_page_size = 0);
  ~Db();
  Db(const Db&) = delete;
  Db& operator=(const Db&) = delete;

  void exec(const std::string& sql);
  Stmt prepare(const std::string& sql) { return Stmt(db_, sql); }
  int64_t last_insert_id() const;
  int changes() const;
  int user_version();
  void set_user_version(int v);
  bool has_table(const std::string& name);
  // PRAGMA quick_check (reads every page): throws StorageError with one line naming the file and
  // SQLite's first complaint when the file is truncated or corrupted. For a service's start.
  void check_integrity();
  const std::string& path() const { return path_; }
  sqlite3* raw() { return db_; }

 private:
  sqlite3* db_ = nullptr;
  std::string path_;
};

// One BLOB column of a table read by rowid straight into the caller's memory (sqlite3_blob):
// one copy out of SQLite's page, where a SELECT copies the value into a buffer of its own
// first. For reads inside a ReadTransaction; destroy it before the transaction ends.
class BlobReader {
 public:
  BlobReader(Db& db, std::string table, std::string column);
  ~BlobReader();
  BlobReader(const BlobReader&) = delete;
  BlobReader& operator=(const BlobReader&) = delete;
  // Moves to the row: the size of its blob, or -1 when there is no such row (or the column is
  // not a blob there). Throws StorageError on an I/O error.
  int64_t seek(int64_t rowid);
  // Copies n bytes from offset 0 of the current row's blob (n <= what seek returned).
  void read(void* dst, size_t n);

 private:
  Db& db_;
  std::string table_, column_;
  sqlite3_blob* blob_ = nullptr;
};

// BEGIN IMMEDIATE ... COMMIT; rolls back when destroyed uncommitted. Throws std::logic_error when
// a statement of the connection still holds a row (reset it first: see the constructor).
class Transaction {
 public:
  explicit Transaction(Db& db);
  ~Transaction();
  void commit();

 private:
  Db& db_;
  bool done_ = false;
};

// BEGIN (deferred) ... COMMIT for a run of reads: one WAL read snapshot and one lock
// round-trip instead of one per statement. Ends the transaction when destroyed.
class ReadTransaction {
 public:
  explicit ReadTransaction(Db& db);
  ~ReadTransaction();
  ReadTransaction(const ReadTransaction&) = delete;
  ReadTransaction& operator=(const ReadTransaction&) = delete;

 private:
  Db& db_;
};

}  // namespace lane
