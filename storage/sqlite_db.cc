#include "storage/sqlite_db.h"

#include <sqlite3.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

#include "core/mutex.h"
#include "core/thread_annotations.h"
#include "storage/filesystem_kind.h"

namespace visa::storage::internal {
namespace {

// The SQL observer (SetSqlObserverForTesting); never destroyed, so that a statement traced
// during exit finds it.
struct ObserverSlot {
  Mutex mu;
  std::function<void(std::string_view)> observer VISA_GUARDED_BY(mu);
};
ObserverSlot& Observer() {
  static auto* slot = new ObserverSlot();
  return *slot;
}

int TraceStatement(unsigned type, void*, void* stmt, void* text) {
  if (type != SQLITE_TRACE_STMT) return 0;
  (void)stmt;
  const char* sql = static_cast<const char*>(text);  // unexpanded: '?N', never the values
  std::function<void(std::string_view)> f;
  {
    ObserverSlot& slot = Observer();
    MutexLock lock(&slot.mu);
    f = slot.observer;
  }
  if (f && sql != nullptr) f(sql);
  return 0;
}

// "file:<path>?immutable=1" with the characters a URI path cannot hold escaped.
std::string ImmutableUri(const std::string& path) {
  std::string uri = "file:";
  for (unsigned char ch : path) {
    if (ch == '%' || ch == '?' || ch == '#' || ch <= ' ' || ch >= 0x7f) {
      char b[4];
      std::snprintf(b, sizeof b, "%%%02X", ch);
      uri += b;
    } else {
      uri += static_cast<char>(ch);
    }
  }
  return uri + "?immutable=1";
}

// A read-only open of a WAL database needs its -shm file, which SQLite creates when missing. On
// a read-only mount (or without write permission on the directory) it cannot, and the open
// fails; on a network or FUSE filesystem the mapped -shm is not shared memory at all. When
// there is no -wal either (or an empty one), no writer is at work and the file holds
// everything, so it is opened as immutable (no locks, no -shm): a bank copied to shared storage
// is read that way. A -wal with frames and no -shm, where no -shm can be made, is a log the last
// writer left unfinished: its commits are not in the file, so neither open reads the bank.
enum class ReadOnlyOpen { kShared, kImmutable, kUnfinishedLog };

ReadOnlyOpen HowToOpenReadOnly(const std::string& path, std::string* dir_out) {
  const size_t slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : path.substr(0, slash + 1);
  *dir_out = slash == std::string::npos ? "." : path.substr(0, slash);
  if (::access((path + "-shm").c_str(), F_OK) == 0) return ReadOnlyOpen::kShared;
  struct stat wal {};
  const bool has_wal = ::stat((path + "-wal").c_str(), &wal) == 0;
  const bool dir_read_only = ::access(dir.c_str(), W_OK) != 0;
  if (has_wal && wal.st_size > 0) {
    return dir_read_only ? ReadOnlyOpen::kUnfinishedLog : ReadOnlyOpen::kShared;
  }
  if (has_wal && !dir_read_only) return ReadOnlyOpen::kShared;
  return dir_read_only || OnNetworkFilesystem(dir) ? ReadOnlyOpen::kImmutable
                                                   : ReadOnlyOpen::kShared;
}

Status UnfinishedLogProblem(const std::string& path, const std::string& dir) {
  return Status::FailedPrecondition(
      path + " holds an unfinished write-ahead log (" + path +
      "-wal, with no -shm beside it: the last writer stopped without closing the bank, and its "
      "latest commits are in that log), and " +
      dir +
      " cannot be written, so the log cannot be read here. The bank is not damaged: finish the "
      "log by opening the bank writable once where its directory can be written (remount it "
      "read-write, or copy the directory with its -wal files to a local disk), e.g. `visa "
      "import --bank " +
      dir +
      " --in /dev/null` (imports nothing; closing the bank folds the "
      "log into the shard files), then read it here again");
}

bool ObserverSet() {
  ObserverSlot& slot = Observer();
  MutexLock lock(&slot.mu);
  return static_cast<bool>(slot.observer);
}

}  // namespace

void SetSqlObserverForTesting(std::function<void(std::string_view sql)> observer) {
  ObserverSlot& slot = Observer();
  MutexLock lock(&slot.mu);
  slot.observer = std::move(observer);
}

Status CheckLogReadable(const std::string& path) {
  std::string dir;
  if (HowToOpenReadOnly(path, &dir) != ReadOnlyOpen::kUnfinishedLog) return Status::Ok();
  return UnfinishedLogProblem(path, dir);
}

Status SqliteStatus(int rc, std::string_view message) {
  std::string m(message);
  switch (rc & 0xff) {
    case SQLITE_OK:
    case SQLITE_DONE:
    case SQLITE_ROW:
      return Status::Ok();
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return Status::Unavailable(m + " (the bank is busy: another writer holds it; retry)");
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return Status::DataLoss(m +
                              " (the shard file is damaged: `visa check --bank DIR` lists the "
                              "damage; restore the file from a backup, or save the other "
                              "shards with `visa merge --salvage`)");
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_CANTOPEN:
      return Status::FailedPrecondition(m);
    case SQLITE_FULL:
      return Status::ResourceExhausted(m);
    case SQLITE_CONSTRAINT:
    case SQLITE_MISMATCH:
    case SQLITE_TOOBIG:
    case SQLITE_RANGE:
      return Status::InvalidArgument(m);
    default:
      return Status::Internal(m);
  }
}

// ---- Stmt

Stmt::~Stmt() {
  if (s_ != nullptr) {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
}

void Stmt::BindInt(int i, int64_t v) { sqlite3_bind_int64(s_, i, v); }
void Stmt::BindDouble(int i, double v) { sqlite3_bind_double(s_, i, v); }
namespace {

// `copy`: SQLite copies the bytes (SQLITE_TRANSIENT), else it reads them in place until reset.
void BindTextTo(sqlite3_stmt* s, int i, std::string_view v, bool copy) {
  // A non-null pointer even for "" so that SQLite stores '' rather than NULL.
  sqlite3_bind_text(s, i, v.empty() ? "" : v.data(), static_cast<int>(v.size()),
                    copy ? SQLITE_TRANSIENT : SQLITE_STATIC);
}

void BindBlobTo(sqlite3_stmt* s, int i, std::string_view v, bool copy) {
  if (v.empty()) {
    sqlite3_bind_zeroblob(s, i, 0);
  } else {
    sqlite3_bind_blob(s, i, v.data(), static_cast<int>(v.size()),
                      copy ? SQLITE_TRANSIENT : SQLITE_STATIC);
  }
}

}  // namespace

void Stmt::BindText(int i, std::string_view v) { BindTextTo(s_, i, v, true); }
void Stmt::BindBlob(int i, std::string_view v) { BindBlobTo(s_, i, v, true); }
void Stmt::BindTextRef(int i, std::string_view v) { BindTextTo(s_, i, v, false); }
void Stmt::BindBlobRef(int i, std::string_view v) { BindBlobTo(s_, i, v, false); }
void Stmt::BindNull(int i) { sqlite3_bind_null(s_, i); }
void Stmt::BindOptText(int i, const std::optional<std::string>& v) {
  if (v)
    BindText(i, *v);
  else
    BindNull(i);
}
void Stmt::BindOptDouble(int i, const std::optional<double>& v) {
  if (v)
    BindDouble(i, *v);
  else
    BindNull(i);
}

StepResult Stmt::Step() {
  last_rc_ = sqlite3_step(s_);
  if (last_rc_ == SQLITE_ROW) return StepResult::kRow;
  if (last_rc_ == SQLITE_DONE) return StepResult::kDone;
  return StepResult::kError;
}

Status Stmt::Run(std::string_view what) {
  StepResult r = Step();
  if (r == StepResult::kError) return error(what);
  Reset();
  return Status::Ok();
}

StatusOr<std::vector<std::string>> Stmt::ColumnTexts(std::string_view what) {
  std::vector<std::string> out;
  StepResult r;
  while ((r = Step()) == StepResult::kRow) out.push_back(Text(0));
  if (r == StepResult::kError) return error(what);
  return out;
}

Status Stmt::error(std::string_view what) const {
  std::string m = std::string(what) + ": " + sqlite3_errmsg(db_) + " (" +
                  (sqlite3_db_filename(db_, "main") ? sqlite3_db_filename(db_, "main") : "?") + ")";
  return SqliteStatus(last_rc_, m);
}

void Stmt::Reset() {
  sqlite3_reset(s_);
  sqlite3_clear_bindings(s_);
}

int Stmt::ColumnCount() const { return sqlite3_column_count(s_); }
bool Stmt::IsNull(int col) const { return sqlite3_column_type(s_, col) == SQLITE_NULL; }
int64_t Stmt::Int(int col) const { return sqlite3_column_int64(s_, col); }
double Stmt::Double(int col) const { return sqlite3_column_double(s_, col); }
std::string Stmt::Text(int col) const {
  const unsigned char* p = sqlite3_column_text(s_, col);
  if (p == nullptr) return "";
  return std::string(reinterpret_cast<const char*>(p), sqlite3_column_bytes(s_, col));
}
std::optional<std::string> Stmt::OptText(int col) const {
  if (IsNull(col)) return std::nullopt;
  return Text(col);
}
std::optional<double> Stmt::OptDouble(int col) const {
  if (IsNull(col)) return std::nullopt;
  return Double(col);
}
std::optional<int64_t> Stmt::OptInt(int col) const {
  if (IsNull(col)) return std::nullopt;
  return Int(col);
}
std::string_view Stmt::BlobView(int col) const {
  const void* p = sqlite3_column_blob(s_, col);
  if (p == nullptr) return {};
  return std::string_view(static_cast<const char*>(p), sqlite3_column_bytes(s_, col));
}

std::string Stmt::Blob(int col) const {
  const void* p = sqlite3_column_blob(s_, col);
  if (p == nullptr) return "";
  return std::string(static_cast<const char*>(p), sqlite3_column_bytes(s_, col));
}

// ---- Connection

StatusOr<std::unique_ptr<Connection>> Connection::Open(const std::string& path, OpenMode mode,
                                                       int busy_timeout_ms) {
  // SQLite's memory statistics take a global mutex on every allocation, which all connections
  // of all threads then share; nothing here reads them. Only possible before SQLite's first
  // use in the process (otherwise SQLITE_MISUSE, harmless: the statistics stay on).
  static std::once_flag config_once;
  std::call_once(config_once, [] { (void)sqlite3_config(SQLITE_CONFIG_MEMSTATUS, 0); });
  int flags = SQLITE_OPEN_NOMUTEX;  // the bank serializes access to each connection
  switch (mode) {
    case OpenMode::kReadOnly:
      flags |= SQLITE_OPEN_READONLY;
      break;
    case OpenMode::kReadWrite:
      flags |= SQLITE_OPEN_READWRITE;
      break;
    case OpenMode::kCreate:
      flags |= SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE;
      break;
  }
  std::string name = path;
  if (mode == OpenMode::kReadOnly) {
    std::string dir;
    const ReadOnlyOpen how = HowToOpenReadOnly(path, &dir);
    if (how == ReadOnlyOpen::kUnfinishedLog) return UnfinishedLogProblem(path, dir);
    if (how == ReadOnlyOpen::kImmutable) {
      name = ImmutableUri(path);
      flags |= SQLITE_OPEN_URI;
    }
  }
  sqlite3* db = nullptr;
  int rc = sqlite3_open_v2(name.c_str(), &db, flags, nullptr);
  if (rc != SQLITE_OK) {
    std::string m = "cannot open " + path + ": " + (db ? sqlite3_errmsg(db) : sqlite3_errstr(rc));
    sqlite3_close(db);
    return SqliteStatus(rc, m);
  }
  sqlite3_extended_result_codes(db, 1);
  sqlite3_busy_timeout(db, busy_timeout_ms);
  if (ObserverSet()) sqlite3_trace_v2(db, SQLITE_TRACE_STMT, TraceStatement, nullptr);
  std::unique_ptr<Connection> c(new Connection(db, path));
  if (mode != OpenMode::kReadOnly) {
    StatusOr<Stmt> ps = c->TryPrepare("PRAGMA journal_mode=WAL");
    if (!ps.ok()) return ps.status();
    Stmt& s = *ps;
    StepResult r = s.Step();
    if (r == StepResult::kError) return s.error("set WAL mode");
    if (r != StepResult::kRow || s.Text(0) != "wal") {
      return Status::FailedPrecondition("cannot put " + path +
                                        " in WAL mode (is it on a network filesystem?)");
    }
  }
  return c;
}

Connection::~Connection() {
  for (auto& [sql, s] : cache_) sqlite3_finalize(s);
  sqlite3_close(db_);
}

Status Connection::LastError(std::string_view what) const {
  return SqliteStatus(sqlite3_extended_errcode(db_),
                      std::string(what) + ": " + sqlite3_errmsg(db_) + " (" + path_ + ")");
}

int64_t Connection::Changes() const { return sqlite3_changes64(db_); }
int64_t Connection::LastInsertRowid() const { return sqlite3_last_insert_rowid(db_); }

Status Connection::Exec(const char* sql) {
  char* err = nullptr;
  int rc = sqlite3_exec(db_, sql, nullptr, nullptr, &err);
  if (rc == SQLITE_OK) return Status::Ok();
  std::string m = std::string(err ? err : sqlite3_errstr(rc)) + " (" + path_ + ")";
  sqlite3_free(err);
  return SqliteStatus(rc, m);
}

StatusOr<Stmt> Connection::TryPrepare(const std::string& sql) {
  auto it = cache_.find(sql);
  if (it != cache_.end()) return Stmt(it->second, db_);
  sqlite3_stmt* s = nullptr;
  int rc = sqlite3_prepare_v3(db_, sql.c_str(), static_cast<int>(sql.size()),
                              SQLITE_PREPARE_PERSISTENT, &s, nullptr);
  if (rc != SQLITE_OK) return LastError("prepare '" + sql + "'");
  cache_.emplace(sql, s);
  return Stmt(s, db_);
}

Stmt Connection::Prepare(const std::string& sql) {
  StatusOr<Stmt> s = TryPrepare(sql);
  if (!s.ok()) {
    std::fprintf(stderr, "visa storage bug: %s\n", s.status().ToString().c_str());
    std::abort();
  }
  return std::move(s).value();
}

StatusOr<int64_t> Connection::QueryInt(const std::string& sql) {
  StatusOr<Stmt> s = TryPrepare(sql);
  if (!s.ok()) return s.status();
  StepResult r = s->Step();
  if (r == StepResult::kError) return s->error(sql);
  if (r == StepResult::kDone) return Status::Internal("no row from " + sql);
  return s->Int(0);
}

// ---- WriteTxn

WriteTxn::WriteTxn(Connection& c) : c_(c) {
  status_ = c_.Exec("BEGIN IMMEDIATE");
  if (!status_.ok()) status_ = status_.WithContext("begin write transaction");
  open_ = status_.ok();
}

WriteTxn::~WriteTxn() {
  if (open_) (void)c_.Exec("ROLLBACK");
}

Status WriteTxn::Commit() {
  if (!open_) return status_;
  Status s = c_.Exec("COMMIT");
  if (!s.ok()) return s.WithContext("commit");
  open_ = false;
  return s;
}

}  // namespace visa::storage::internal
