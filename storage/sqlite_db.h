// A thin, internal C++ layer over the SQLite C API for the audit bank: a connection that
// caches prepared statements, a statement handle that resets itself, and a write transaction
// guard (BEGIN IMMEDIATE ... COMMIT, rolled back when abandoned).
//
// Only constant SQL text is prepared (every value is bound): SQL is never built from input.
//
//   auto c = Connection::Open(path, OpenMode::kReadWrite, /*busy_timeout_ms=*/5000);
//   Stmt s = (*c)->Prepare("SELECT state FROM items WHERE audit_key = ?1");
//   s.BindText(1, key);
//   if (s.Step() == StepResult::kRow) state = s.Int(0);
//
// Errors: SQLITE_BUSY / SQLITE_LOCKED become UNAVAILABLE (retry later), SQLITE_CORRUPT /
// SQLITE_NOTADB DATA_LOSS, SQLITE_READONLY FAILED_PRECONDITION, the rest INTERNAL; every
// message names the file and what was being done.
//
// Thread safety: a Connection and its statements belong to one thread at a time (the bank
// hands connections out under a mutex). Internal to storage/: no other folder includes this.
#ifndef VISA_STORAGE_SQLITE_DB_H_
#define VISA_STORAGE_SQLITE_DB_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "core/status.h"

struct sqlite3;
struct sqlite3_stmt;

namespace visa::storage::internal {

enum class OpenMode { kReadOnly, kReadWrite, kCreate };
enum class StepResult { kRow, kDone, kError };

// A prepared statement borrowed from a Connection's cache. Resets and clears its bindings when
// it goes out of scope, so the next user starts clean. Columns and parameters are 0- and
// 1-based, as in SQLite.
class Stmt {
 public:
  Stmt(sqlite3_stmt* s, sqlite3* db) : s_(s), db_(db) {}
  Stmt(Stmt&& o) noexcept : s_(o.s_), db_(o.db_) { o.s_ = nullptr; }
  Stmt(const Stmt&) = delete;
  Stmt& operator=(const Stmt&) = delete;
  Stmt& operator=(Stmt&&) = delete;
  ~Stmt();

  void BindInt(int i, int64_t v);
  void BindDouble(int i, double v);
  void BindText(int i, std::string_view v);  // "" binds an empty string, not NULL
  void BindBlob(int i, std::string_view v);  // "" binds an empty blob, not NULL
  // As BindText / BindBlob without a copy: the bytes must stay valid and unchanged until the
  // statement is reset (the end of the Stmt's scope, or Run/Reset).
  void BindTextRef(int i, std::string_view v);
  void BindBlobRef(int i, std::string_view v);
  void BindNull(int i);
  void BindOptText(int i, const std::optional<std::string>& v);
  void BindOptDouble(int i, const std::optional<double>& v);

  // kError leaves the message in error(); the statement may be stepped again after Reset().
  StepResult Step();
  // Steps once, expecting SQLITE_DONE; the Status names `what`.
  Status Run(std::string_view what);
  // Steps to the end, returning column 0 of every row as text; the Status names `what`.
  StatusOr<std::vector<std::string>> ColumnTexts(std::string_view what);
  Status error(std::string_view what) const;
  void Reset();

  int ColumnCount() const;
  bool IsNull(int col) const;
  int64_t Int(int col) const;
  double Double(int col) const;
  std::string Text(int col) const;  // "" for NULL
  std::optional<std::string> OptText(int col) const;
  std::optional<double> OptDouble(int col) const;
  std::optional<int64_t> OptInt(int col) const;
  std::string Blob(int col) const;  // raw bytes of a blob or text column
  // The bytes of a blob column, valid until the next Step/Reset of this statement.
  std::string_view BlobView(int col) const;

 private:
  sqlite3_stmt* s_;
  sqlite3* db_;
  int last_rc_ = 0;
};

class Connection {
 public:
  // Opens `path` (kCreate creates it), sets busy_timeout and, for writers, WAL. Read-only
  // connections never write, not even the journal mode; on a directory they cannot write
  // (a read-only mount) and with no -shm and no (or an empty) -wal beside the file, they open
  // it immutable. A read-only open there with a -wal holding frames and no -shm is
  // FAILED_PRECONDITION (CheckLogReadable).
  static StatusOr<std::unique_ptr<Connection>> Open(const std::string& path, OpenMode mode,
                                                    int busy_timeout_ms);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // Runs constant SQL (one or more statements, no parameters).
  Status Exec(const char* sql);
  // A cached prepared statement for constant `sql`. Aborts the process on SQL that does not
  // compile (a bug, caught by every test); use TryPrepare for SQL from a schema under test.
  Stmt Prepare(const std::string& sql);
  StatusOr<Stmt> TryPrepare(const std::string& sql);
  // Returns the single integer a query yields (e.g. PRAGMA user_version).
  StatusOr<int64_t> QueryInt(const std::string& sql);

  // Rows changed by the last INSERT, UPDATE or DELETE on this connection.
  int64_t Changes() const;
  // The rowid of the last successful INSERT on this connection.
  int64_t LastInsertRowid() const;

  sqlite3* db() const { return db_; }
  const std::string& path() const { return path_; }
  Status LastError(std::string_view what) const;

 private:
  Connection(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}

  sqlite3* db_;
  std::string path_;
  std::unordered_map<std::string, sqlite3_stmt*> cache_;
};

// BEGIN IMMEDIATE on construction (call status() before use); ROLLBACK on destruction unless
// Commit() succeeded.
class WriteTxn {
 public:
  explicit WriteTxn(Connection& c);
  ~WriteTxn();
  WriteTxn(const WriteTxn&) = delete;
  WriteTxn& operator=(const WriteTxn&) = delete;

  const Status& status() const { return status_; }
  Status Commit();

 private:
  Connection& c_;
  Status status_;
  bool open_ = false;
};

// FAILED_PRECONDITION when a read-only open of `path` cannot read its write-ahead log: a -wal
// holding frames, no -shm, and a directory that cannot be written (a read-only mount), which
// is what a writer that stopped without closing the file leaves. The message says the file is
// not damaged and how to finish the log (a writable open where the directory can be written).
Status CheckLogReadable(const std::string& path);

// The Status for an SQLite result code.
Status SqliteStatus(int rc, std::string_view message);

// Testing: from now on, every connection opened passes the text of each SQL statement it runs
// (SQLite's SQLITE_TRACE_STMT trace: the text as prepared, parameters unexpanded; statements of
// triggers as "-- ..." comments) to `observer`; an empty function stops it for connections
// opened later. Proves that no SQL text is built from input (storage/sql_text_test.cc). The
// observer runs on the thread that steps the statement and must be thread safe.
void SetSqlObserverForTesting(std::function<void(std::string_view sql)> observer);

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_SQLITE_DB_H_
