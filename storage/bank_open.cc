// Bank::Open: creating a bank (whole, under a staging name), and checking every shard of an
// existing one before anything is written to it (bank.h, "Creation is explicit and whole").
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>

#include "core/record_json.h"
#include "storage/bank.h"
#include "storage/bank_impl.h"
#include "storage/bank_manifest.h"
#include "storage/filesystem_kind.h"
#include "storage/schema.h"
#include "storage/shard_files.h"

namespace visa::storage {

namespace {

namespace fs = std::filesystem;

constexpr const char* kFormat = "visa-audit-bank";
constexpr const char* kStagingPrefix = ".creating-";

std::string NewBankId() {
  std::random_device rd;
  uint64_t a = (uint64_t{rd()} << 32) ^ rd(), b = (uint64_t{rd()} << 32) ^ rd();
  return Hex64(a) + Hex64(b);
}

// The way out, for an error about one shard file of the bank in `dir`.
std::string Recovery(const std::string& dir, uint32_t n) {
  return "restore that file from a backup of this bank, or save the other shards' audits with "
         "`visa merge --salvage --out NEW_DIR --bank-shards " +
         std::to_string(n) + " " + dir + "`";
}

Status ShardProblem(StatusCode code, const std::string& dir, uint32_t n, const std::string& path,
                    const std::string& what) {
  return Status(code, path + " " + what + ": " + Recovery(dir, n));
}

struct ShardMeta {
  std::string bank_id;   // "" for a bank made before bank ids
  std::string shard_id;  // "" for a bank made before manifests
};

// What the shard file at `path` (shard i of n of the bank in `dir`) is, through connection c:
// its meta, or why it is not a shard of this bank. Never writes.
// *meta_unreadable: the failure is the meta table's rows alone (a damaged page of it), the
// schema and the rest of the file readable so far.
StatusOr<ShardMeta> InspectShard(Connection& c, const std::string& dir, uint32_t i, uint32_t n,
                                 bool read_only, bool* meta_unreadable) {
  const std::string& path = c.path();
  StatusOr<int> v = internal::SchemaVersionOf(c);
  if (!v.ok()) {
    return ShardProblem(StatusCode::kDataLoss, dir, n, path,
                        "is not a readable database (" + v.status().message() + ")");
  }
  if (*v == 0) {
    StatusOr<int64_t> tables = c.QueryInt("SELECT count(*) FROM sqlite_master");
    if (!tables.ok()) return tables.status();
    return ShardProblem(StatusCode::kFailedPrecondition, dir, n, path,
                        *tables > 0 ? "is an SQLite file but not an audit bank shard"
                                    : "holds no bank data (an empty database)");
  }
  if (*v > internal::kSchemaVersion) {
    return Status::FailedPrecondition(path + " has schema version " + std::to_string(*v) +
                                      ", newer than this program's " +
                                      std::to_string(internal::kSchemaVersion) + " (upgrade visa)");
  }
  if (read_only && *v < internal::kSchemaVersion) {
    return Status::FailedPrecondition(
        path + " has schema version " + std::to_string(*v) + "; this program reads " +
        std::to_string(internal::kSchemaVersion) +
        " (open it writable once to migrate, e.g. with `visa serve`)");
  }
  std::map<std::string, std::string> meta;
  StatusOr<Stmt> s = c.TryPrepare("SELECT name, CAST(value AS TEXT) FROM meta");
  if (!s.ok()) {
    return ShardProblem(StatusCode::kFailedPrecondition, dir, n, path,
                        "is not an audit bank shard (" + s.status().message() + ")");
  }
  StepResult r;
  while ((r = s->Step()) == StepResult::kRow) meta[s->Text(0)] = s->Text(1);
  if (r == StepResult::kError) {
    Status e = s->error("read meta");
    *meta_unreadable = e.code() == StatusCode::kDataLoss;
    return e;
  }
  if (meta["format"] != kFormat) {
    return ShardProblem(StatusCode::kFailedPrecondition, dir, n, path,
                        "is not an audit bank shard (format '" + meta["format"] + "')");
  }
  if (meta["shard_index"] != std::to_string(i) || meta["shard_count"] != std::to_string(n)) {
    return ShardProblem(StatusCode::kFailedPrecondition, dir, n, path,
                        "records shard " + meta["shard_index"] + " of " + meta["shard_count"] +
                            ", but its name says " + std::to_string(i) + " of " +
                            std::to_string(n) + " (shard files of different banks mixed?)");
  }
  return ShardMeta{meta["bank_id"], meta["shard_id"]};
}

Status QuickCheck(Connection& c, const std::string& dir, uint32_t n) {
  StatusOr<Stmt> s = c.TryPrepare("PRAGMA quick_check");
  if (!s.ok()) return ShardProblem(StatusCode::kDataLoss, dir, n, c.path(), "fails quick_check");
  std::string problems;
  StepResult r;
  while ((r = s->Step()) == StepResult::kRow) {
    std::string line = s->Text(0);
    if (line != "ok" && problems.size() < 400) problems += (problems.empty() ? "" : "; ") + line;
  }
  if (r == StepResult::kError) {
    return ShardProblem(StatusCode::kDataLoss, dir, n, c.path(),
                        "fails quick_check (" + s->error("quick_check").message() + ")");
  }
  if (!problems.empty()) {
    return ShardProblem(StatusCode::kDataLoss, dir, n, c.path(),
                        "fails quick_check (" + problems + ")");
  }
  return Status::Ok();
}

// Writes every shard of a new bank into a staging directory inside `dir`, then its manifest
// (bank_manifest.h; so a staging directory with a manifest holds whole shards), then links the
// shards and last the manifest into place (link never replaces a file) and removes the staging
// directory. ALREADY_EXISTS when a shard file appeared meanwhile (another process created the
// bank first).
Status CreateBank(const std::string& dir, uint32_t n, int64_t now_ms, int busy_timeout_ms) {
  const std::string id = NewBankId();
  internal::BankManifest manifest{id, {}};
  const fs::path staging = fs::path(dir) / (kStagingPrefix + id);
  std::error_code ec;
  fs::create_directories(staging, ec);
  if (ec)
    return Status::FailedPrecondition("cannot create " + staging.string() + ": " + ec.message());
  auto cleanup = [&] { fs::remove_all(staging, ec); };
  for (uint32_t i = 0; i < n; ++i) {
    const std::string path = (staging / internal::ShardFileName(i, n)).string();
    auto c = Connection::Open(path, OpenMode::kCreate, busy_timeout_ms);
    if (!c.ok()) return cleanup(), c.status();
    Status s = internal::MigrateTo(**c);
    if (s.ok()) {
      manifest.shard_ids.push_back(NewBankId());
      Stmt m = (*c)->Prepare(
          "INSERT INTO meta(name, value) VALUES('format', ?1), ('shard_index', ?2), "
          "('shard_count', ?3), ('created_ms', ?4), ('bank_id', ?5), ('shard_id', ?6)");
      m.BindText(1, kFormat);
      m.BindInt(2, i);
      m.BindInt(3, n);
      m.BindInt(4, now_ms);
      m.BindText(5, id);
      m.BindText(6, manifest.shard_ids.back());
      s = m.Run("write meta");
    }
    // The whole shard in the main file: the log is checkpointed and removed at close.
    if (s.ok()) s = (*c)->Exec("PRAGMA wal_checkpoint(TRUNCATE)");
    if (!s.ok()) return cleanup(), s.WithContext("create " + path);
  }
  // Every connection is closed here, so no -wal or -shm file is left beside the shards.
  if (Status s = internal::WriteManifest(staging.string(), manifest); !s.ok()) {
    return cleanup(), s;
  }
  for (uint32_t i = 0; i <= n; ++i) {
    const std::string name = i < n ? internal::ShardFileName(i, n) : internal::kManifestName;
    const std::string from = (staging / name).string(), to = (fs::path(dir) / name).string();
    if (::link(from.c_str(), to.c_str()) != 0) {
      const int err = errno;
      cleanup();
      if (err == EEXIST) return Status::AlreadyExists(to + " appeared while creating the bank");
      return Status::FailedPrecondition("cannot create " + to + ": " + std::strerror(err));
    }
  }
  cleanup();
  return internal::SyncPath(dir, /*directory=*/true);
}

// A writable open of a bank whose set is incomplete or that has no manifest: a creation that
// died between its links left the missing shards and the manifest in a staging directory; link
// them and drop the staging directories.
void CompleteInterruptedCreation(const std::string& dir) {
  std::error_code ec;
  std::vector<fs::path> staged;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().filename().string().rfind(kStagingPrefix, 0) == 0) staged.push_back(e.path());
  }
  for (const fs::path& st : staged) {
    for (const auto& f : fs::directory_iterator(st, ec)) {
      const std::string name = f.path().filename().string();
      if (!internal::ParseShardFileName(name) && name != internal::kManifestName) continue;
      const std::string to = (fs::path(dir) / f.path().filename()).string();
      (void)::link(f.path().c_str(), to.c_str());  // EEXIST: that one was linked before
    }
    fs::remove_all(st, ec);
  }
}

// The shard count of the files in `dir`. An incomplete set is refused naming the missing file
// and the way out, or, with `salvage`, accepted (the missing shards are left out later).
StatusOr<uint32_t> ShardCountOf(const std::string& dir,
                                const std::vector<internal::ShardName>& files, bool salvage) {
  StatusOr<uint32_t> n = internal::CheckShardSet(dir, files);
  if (n.ok() || n.status().message().find("is missing") == std::string::npos) return n;
  if (salvage) return files.front().count;
  return Status::FailedPrecondition(n.status().message() + ": " +
                                    Recovery(dir, files.front().count));
}

// The bank id of a bank without a manifest: the one its shards record, when they all agree
// ("" when none records one). Shards that disagree are refused whatever the options: with no
// manifest nothing says which of the ids is this bank's, and no count of votes may decide.
StatusOr<std::string> AgreedBankId(const std::string& dir, const Bank::Impl& impl,
                                   const std::vector<std::string>& ids) {
  std::map<std::string, std::vector<uint32_t>> by_id;
  for (uint32_t i = 0; i < impl.n; ++i) {
    if (impl.Usable(i) && !ids[i].empty()) by_id[ids[i]].push_back(i);
  }
  if (by_id.size() <= 1) return by_id.empty() ? std::string() : by_id.begin()->first;
  std::string which;
  for (const auto& [bank_id, shards] : by_id) {
    for (uint32_t i : shards) {
      which += (which.empty() ? "" : ", ") + impl.shards[i]->path + ": bank id " + bank_id;
    }
  }
  return Status::FailedPrecondition(
      "the shards of " + dir + " record different bank ids (" + which +
      ") and the bank has no manifest (" + internal::ManifestPath(dir) +
      "; banks made before manifests have none) to say which is this bank's, so none is "
      "guessed: move the shard files that are not this bank's out of " +
      dir + ", then save the rest with `visa merge --salvage --out NEW_DIR --shards " +
      std::to_string(impl.n) + " " + dir + "`, or restore the files from a backup of this bank");
}

// Records `id` as the bank id of every shard that has none, gives every shard without one a
// shard id, and returns what the shards then hold: the manifest to write. Writable opens only.
StatusOr<internal::BankManifest> RecordIdentity(Bank::Impl& impl, const std::string& id) {
  internal::BankManifest m;
  for (uint32_t i = 0; i < impl.n; ++i) {
    ShardHandle& s = *impl.shards[i];
    MutexLock lock(&s.write_mu);
    Stmt put = s.writer->Prepare(
        "INSERT OR IGNORE INTO meta(name, value) VALUES('bank_id', ?1), ('shard_id', ?2)");
    put.BindText(1, id);
    put.BindText(2, NewBankId());
    VISA_RETURN_IF_ERROR(put.Run("record the bank id and shard id"));
    Stmt get = s.writer->Prepare(
        "SELECT CAST(value AS TEXT) FROM meta WHERE name IN ('bank_id', 'shard_id') ORDER BY name");
    StatusOr<std::vector<std::string>> got = get.ColumnTexts("read the bank id and shard id");
    if (!got.ok()) return got.status();
    if (got->size() != 2) return Status::Internal(s.path + ": bank id or shard id not recorded");
    const std::string& bank_id = (*got)[0];  // 'bank_id' sorts before 'shard_id'
    if (i == 0) m.bank_id = bank_id;
    if (bank_id != m.bank_id) {
      return Status::Unavailable(s.path + " records bank id " + bank_id + ", not " + m.bank_id +
                                 " (another process is giving this bank its id: open it again)");
    }
    m.shard_ids.push_back((*got)[1]);
  }
  return m;
}

}  // namespace

StatusOr<std::unique_ptr<Bank>> Bank::Open(const std::string& dir, const BankOptions& o) {
  if (o.create_shards > internal::kMaxShards || o.expect_shards > internal::kMaxShards) {
    return Status::InvalidArgument("shard count: at most " + std::to_string(internal::kMaxShards));
  }
  if (o.create_shards && o.expect_shards && o.create_shards != o.expect_shards) {
    return Status::InvalidArgument("create_shards and expect_shards differ");
  }
  if (o.busy_timeout_ms < 0) return Status::InvalidArgument("busy_timeout_ms: negative");
  if (o.salvage && !o.read_only) return Status::InvalidArgument("salvage: read-only opens only");
  // A writer only on a local disk (storage/filesystem_kind.h); readers anywhere.
  if (!o.read_only) VISA_RETURN_IF_ERROR(CheckWritableFilesystem(dir));
  const bool may_create = o.create_shards > 0 && !o.read_only;
  auto impl = std::make_unique<Impl>();
  impl->dir = dir;
  impl->opts = o;
  const Status no_bank =
      Status::NotFound("no audit bank in " + dir +
                       " (no shard files; a bank is created only when a shard count is given, e.g. "
                       "`visa serve --bank-shards N`)");
  auto files = internal::ListShardFiles(dir);
  if (!files.ok() && files.status().code() == StatusCode::kNotFound) {
    if (!may_create) return no_bank;
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return Status::FailedPrecondition("cannot create " + dir + ": " + ec.message());
    files = std::vector<internal::ShardName>{};
  }
  if (!files.ok()) return files.status();
  if (files->empty() && fs::exists(internal::ManifestPath(dir))) {
    return Status::FailedPrecondition(
        dir + " holds a bank manifest (" + internal::ManifestPath(dir) +
        ") but no shard file: the bank's shards are gone. Restore them from a backup of this "
        "bank; to make a new bank there instead, remove the manifest first");
  }
  if (files->empty()) {
    if (!may_create) return no_bank;
    Status created = CreateBank(dir, o.create_shards, impl->Now(), o.busy_timeout_ms);
    if (!created.ok() && created.code() != StatusCode::kAlreadyExists) return created;
    files = internal::ListShardFiles(dir);
    if (!files.ok()) return files.status();
  }
  if (!o.read_only &&
      (!internal::CheckShardSet(dir, *files).ok() || !fs::exists(internal::ManifestPath(dir)))) {
    CompleteInterruptedCreation(dir);
    files = internal::ListShardFiles(dir);
    if (!files.ok()) return files.status();
  }
  StatusOr<uint32_t> n = ShardCountOf(dir, *files, o.salvage);
  if (!n.ok()) return n.status();
  const uint32_t want = o.expect_shards ? o.expect_shards : o.create_shards;
  if (want && want != *n) {
    return Status::FailedPrecondition(
        "bank " + dir + " has " + std::to_string(*n) + " shards, not " + std::to_string(want) +
        " (the shard count is fixed when a bank is created; `visa merge` reshards)");
  }
  impl->n = *n;
  if (!o.read_only) {
    // A read-only mount or files without write permission: say so before SQLite does.
    for (uint32_t i = 0; i <= impl->n; ++i) {
      const std::string path =
          i == impl->n ? dir : (fs::path(dir) / internal::ShardFileName(i, impl->n)).string();
      if (::access(path.c_str(), W_OK) != 0 && errno != ENOENT) {
        return Status::FailedPrecondition(
            path + " is not writable (" + std::strerror(errno) +
            "): the bank is on a read-only mount or lacks write permission; open it read-only "
            "(`visa serve --bank-read-only`; stats, get, export and check only read)");
      }
    }
  }
  // The bank's identity is its manifest's: read before any shard is judged.
  StatusOr<internal::BankManifest> manifest = internal::ReadManifest(dir);
  if (!manifest.ok() && manifest.status().code() != StatusCode::kNotFound) {
    return manifest.status();
  }
  if (manifest.ok() && manifest->shard_ids.size() != impl->n) {
    return Status::FailedPrecondition(
        internal::ManifestPath(dir) + " records " + std::to_string(manifest->shard_ids.size()) +
        " shards, but the shard files of " + dir + " say " + std::to_string(impl->n) +
        " (shard files of another bank copied in?): " + Recovery(dir, impl->n));
  }
  std::vector<std::string> ids(impl->n), shard_ids(impl->n);
  for (uint32_t i = 0; i < impl->n; ++i) {
    auto s = std::make_unique<ShardHandle>();
    s->index = i;
    s->path = (fs::path(dir) / internal::ShardFileName(i, impl->n)).string();
    // Every check before the first write: a writable open must not turn a damaged or empty
    // file into a fresh shard.
    Status problem = Status::Ok();
    std::error_code ec;
    const auto size = fs::file_size(s->path, ec);
    if (ec) {
      problem = ShardProblem(StatusCode::kFailedPrecondition, dir, impl->n, s->path,
                             "is missing (" + ec.message() + ")");
    } else if (size == 0) {
      problem = ShardProblem(StatusCode::kFailedPrecondition, dir, impl->n, s->path,
                             "is empty (0 bytes)");
    }
    std::unique_ptr<Connection> conn;
    // A log the last writer left unfinished is no damage: never left out by a salvage.
    if (problem.ok() && o.read_only) VISA_RETURN_IF_ERROR(internal::CheckLogReadable(s->path));
    if (problem.ok()) {
      auto c = o.read_only ? OpenReader(s->path, o.busy_timeout_ms)
                           : Connection::Open(s->path, OpenMode::kReadWrite, o.busy_timeout_ms);
      if (c.ok()) {
        conn = std::move(c).value();
      } else {
        problem = c.status().code() == StatusCode::kDataLoss
                      ? ShardProblem(StatusCode::kDataLoss, dir, impl->n, s->path,
                                     "is not a readable database (" + c.status().message() + ")")
                      : c.status();
      }
    }
    if (problem.ok()) {
      bool meta_unreadable = false;
      StatusOr<ShardMeta> meta =
          InspectShard(*conn, dir, i, impl->n, o.read_only, &meta_unreadable);
      if (meta.ok()) {
        ids[i] = meta->bank_id;
        shard_ids[i] = meta->shard_id;
      } else if (o.salvage && meta_unreadable) {
        // Its audits may be intact: read them, by the file's name, and say so.
        s->unverified =
            Status::DataLoss(s->path + " has an unreadable identity (" + meta.status().message() +
                             "): read by its file name alone, its bank id and shard id unchecked");
      } else {
        problem = meta.status();
      }
    }
    if (problem.ok() && o.quick_check) problem = QuickCheck(*conn, dir, impl->n);
    if (!problem.ok()) {
      if (!o.salvage) return problem;
      s->unusable = problem;
      impl->shards.push_back(std::move(s));
      continue;
    }
    if (o.read_only) {
      PooledReader pooled;
      pooled.conn = std::move(conn);
      MutexLock lock(&s->read_mu);
      s->idle_readers.push_back(std::move(pooled));
    } else {
      VISA_RETURN_IF_ERROR(conn->Exec(SyncPragma(o.durability)));
      VISA_RETURN_IF_ERROR(conn->Exec(internal::kWriterPragmas));
      VISA_RETURN_IF_ERROR(internal::MigrateTo(*conn));
      {
        MutexLock lock(&s->write_mu);
        s->writer = std::move(conn);
      }
      Bank::Impl::InstallWalHook(*s);
    }
    impl->shards.push_back(std::move(s));
  }
  std::string id;
  if (manifest.ok()) {
    id = manifest->bank_id;
  } else {
    StatusOr<std::string> agreed = AgreedBankId(dir, *impl, ids);
    if (!agreed.ok()) return agreed.status();
    id = *agreed;
  }
  for (uint32_t i = 0; i < impl->n && manifest.ok(); ++i) {
    if (!impl->Usable(i) || !impl->shards[i]->unverified.ok()) continue;
    std::string why;
    if (ids[i] != id) {
      why = "belongs to another bank (bank id " + (ids[i].empty() ? "none" : ids[i]) +
            "; this bank's manifest " + internal::ManifestPath(dir) + " records " + id + ")";
    } else if (shard_ids[i] != manifest->shard_ids[i]) {
      why = "is not the shard this bank was created with (shard id " +
            (shard_ids[i].empty() ? "none" : shard_ids[i]) + "; the manifest " +
            internal::ManifestPath(dir) + " records " + manifest->shard_ids[i] + ")";
    }
    if (why.empty()) continue;
    Status foreign =
        ShardProblem(StatusCode::kFailedPrecondition, dir, impl->n, impl->shards[i]->path, why);
    if (!o.salvage) return foreign;
    ShardHandle& s = *impl->shards[i];
    s.unusable = foreign;
    MutexLock lock(&s.read_mu);
    s.idle_readers.clear();
  }
  if (!o.read_only && !manifest.ok()) {
    // A bank made before manifests (or before bank ids) gets them now; every step is
    // idempotent, so an upgrade interrupted half-way is finished by the next writable open.
    StatusOr<internal::BankManifest> made = RecordIdentity(*impl, id.empty() ? NewBankId() : id);
    if (!made.ok()) return made.status();
    VISA_RETURN_IF_ERROR(internal::WriteManifest(dir, *made));
    id = made->bank_id;
  }
  impl->bank_id = id;
  impl->has_manifest = manifest.ok() || !o.read_only;  // read above, or written just now
  impl->StartReaper();
  std::unique_ptr<Bank> bank(new Bank(std::move(impl)));
  if (!o.read_only) {
    StatusOr<int64_t> expired = bank->ExpireLeases();
    if (!expired.ok()) return expired.status();
  }
  return bank;
}

}  // namespace visa::storage
