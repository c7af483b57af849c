#include "storage/power_cut_vfs.h"

#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstring>
#include <fstream>
#include <map>
#include <new>
#include <optional>
#include <set>
#include <string>

#include "core/mutex.h"
#include "core/status.h"
#include "core/thread_annotations.h"
#include "fileio/regular_file.h"

namespace visa::storage {

struct PowerCutVfs::State {
  sqlite3_vfs vfs;
  sqlite3_vfs* real = nullptr;
  Mutex mu;
  bool armed VISA_GUARDED_BY(mu) = false;
  bool dead VISA_GUARDED_BY(mu) = false;
  bool full VISA_GUARDED_BY(mu) = false;
  int64_t refused VISA_GUARDED_BY(mu) = 0;
  // Path -> its content before its first change since Arm() or its last sync; nullopt: the
  // file did not exist then.
  std::map<std::string, std::optional<std::string>> unsynced VISA_GUARDED_BY(mu);
  std::set<std::string> databases VISA_GUARDED_BY(mu);  // main database files opened
};

namespace {

using State = PowerCutVfs::State;

State* StateOf(sqlite3_vfs* vfs) { return static_cast<State*>(vfs->pAppData); }

struct File {
  sqlite3_file base;
  State* state;
  std::string path;  // empty for SQLite's nameless temporary files
  sqlite3_file* real() {
    return reinterpret_cast<sqlite3_file*>(reinterpret_cast<char*>(this) + sizeof(File));
  }
};

File* FileOf(sqlite3_file* f) { return reinterpret_cast<File*>(f); }

bool Exists(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0;
}

std::optional<std::string> ContentOf(const std::string& path) {
  StatusOr<std::string> content = fileio::ReadFileToString(path);
  if (!content.ok()) return std::nullopt;
  return std::move(content).value();
}

// Before a change to `f`: remembers its synced content, the first time since the last sync.
// Returns false when the power is cut (the change must not happen).
bool BeforeChange(File* f) {
  MutexLock lock(&f->state->mu);
  if (f->state->dead) return false;
  if (f->state->armed && !f->path.empty() && !f->state->unsynced.count(f->path)) {
    f->state->unsynced[f->path] = ContentOf(f->path);
  }
  return true;
}

int Close(sqlite3_file* sf) {
  File* f = FileOf(sf);
  int rc = f->real()->pMethods ? f->real()->pMethods->xClose(f->real()) : SQLITE_OK;
  f->~File();
  return rc;
}

int Read(sqlite3_file* sf, void* buf, int n, sqlite3_int64 off) {
  return FileOf(sf)->real()->pMethods->xRead(FileOf(sf)->real(), buf, n, off);
}

int Write(sqlite3_file* sf, const void* buf, int n, sqlite3_int64 off) {
  File* f = FileOf(sf);
  {
    MutexLock lock(&f->state->mu);
    if (f->state->full && !f->state->dead) {
      ++f->state->refused;
      return SQLITE_FULL;
    }
  }
  if (!BeforeChange(f)) return SQLITE_OK;
  return f->real()->pMethods->xWrite(f->real(), buf, n, off);
}

int Truncate(sqlite3_file* sf, sqlite3_int64 size) {
  File* f = FileOf(sf);
  if (!BeforeChange(f)) return SQLITE_OK;
  return f->real()->pMethods->xTruncate(f->real(), size);
}

int Sync(sqlite3_file* sf, int flags) {
  File* f = FileOf(sf);
  {
    MutexLock lock(&f->state->mu);
    if (f->state->dead) return SQLITE_OK;
  }
  int rc = f->real()->pMethods->xSync(f->real(), flags);
  if (rc == SQLITE_OK) {
    MutexLock lock(&f->state->mu);
    f->state->unsynced.erase(f->path);
  }
  return rc;
}

int FileSize(sqlite3_file* sf, sqlite3_int64* size) {
  return FileOf(sf)->real()->pMethods->xFileSize(FileOf(sf)->real(), size);
}
int Lock(sqlite3_file* sf, int level) {
  return FileOf(sf)->real()->pMethods->xLock(FileOf(sf)->real(), level);
}
int Unlock(sqlite3_file* sf, int level) {
  return FileOf(sf)->real()->pMethods->xUnlock(FileOf(sf)->real(), level);
}
int CheckReservedLock(sqlite3_file* sf, int* out) {
  return FileOf(sf)->real()->pMethods->xCheckReservedLock(FileOf(sf)->real(), out);
}
int FileControl(sqlite3_file* sf, int op, void* arg) {
  return FileOf(sf)->real()->pMethods->xFileControl(FileOf(sf)->real(), op, arg);
}
int SectorSize(sqlite3_file* sf) {
  return FileOf(sf)->real()->pMethods->xSectorSize(FileOf(sf)->real());
}
int DeviceCharacteristics(sqlite3_file* sf) {
  return FileOf(sf)->real()->pMethods->xDeviceCharacteristics(FileOf(sf)->real());
}
int ShmMap(sqlite3_file* sf, int page, int size, int extend, void volatile** out) {
  return FileOf(sf)->real()->pMethods->xShmMap(FileOf(sf)->real(), page, size, extend, out);
}
int ShmLock(sqlite3_file* sf, int offset, int n, int flags) {
  return FileOf(sf)->real()->pMethods->xShmLock(FileOf(sf)->real(), offset, n, flags);
}
void ShmBarrier(sqlite3_file* sf) { FileOf(sf)->real()->pMethods->xShmBarrier(FileOf(sf)->real()); }
int ShmUnmap(sqlite3_file* sf, int delete_flag) {
  return FileOf(sf)->real()->pMethods->xShmUnmap(FileOf(sf)->real(), delete_flag);
}
int Fetch(sqlite3_file* sf, sqlite3_int64 off, int n, void** out) {
  return FileOf(sf)->real()->pMethods->xFetch(FileOf(sf)->real(), off, n, out);
}
int Unfetch(sqlite3_file* sf, sqlite3_int64 off, void* p) {
  return FileOf(sf)->real()->pMethods->xUnfetch(FileOf(sf)->real(), off, p);
}

const sqlite3_io_methods kMethods = {3,
                                     Close,
                                     Read,
                                     Write,
                                     Truncate,
                                     Sync,
                                     FileSize,
                                     Lock,
                                     Unlock,
                                     CheckReservedLock,
                                     FileControl,
                                     SectorSize,
                                     DeviceCharacteristics,
                                     ShmMap,
                                     ShmLock,
                                     ShmBarrier,
                                     ShmUnmap,
                                     Fetch,
                                     Unfetch};

int Open(sqlite3_vfs* vfs, sqlite3_filename name, sqlite3_file* sf, int flags, int* out_flags) {
  State* st = StateOf(vfs);
  File* f = new (sf) File;
  f->base.pMethods = nullptr;
  f->state = st;
  if (name != nullptr) f->path = name;
  f->real()->pMethods = nullptr;
  if (!f->path.empty()) {
    MutexLock lock(&st->mu);
    if (flags & SQLITE_OPEN_MAIN_DB) st->databases.insert(f->path);
    if (st->armed && !st->dead && (flags & SQLITE_OPEN_CREATE) && !st->unsynced.count(f->path) &&
        !Exists(f->path)) {
      st->unsynced[f->path] = std::nullopt;  // its directory entry is not durable yet
    }
  }
  int rc = st->real->xOpen(st->real, name, f->real(), flags, out_flags);
  if (rc != SQLITE_OK || f->real()->pMethods == nullptr) {
    f->~File();
    sf->pMethods = nullptr;
    return rc;
  }
  f->base.pMethods = &kMethods;
  return SQLITE_OK;
}

int Delete(sqlite3_vfs* vfs, const char* name, int sync_dir) {
  State* st = StateOf(vfs);
  {
    MutexLock lock(&st->mu);
    if (st->dead) return SQLITE_OK;
    st->unsynced.erase(name);
  }
  return st->real->xDelete(st->real, name, sync_dir);
}

int Access(sqlite3_vfs* vfs, const char* name, int flags, int* out) {
  return StateOf(vfs)->real->xAccess(StateOf(vfs)->real, name, flags, out);
}
int FullPathname(sqlite3_vfs* vfs, const char* name, int n, char* out) {
  return StateOf(vfs)->real->xFullPathname(StateOf(vfs)->real, name, n, out);
}
void* DlOpen(sqlite3_vfs* vfs, const char* name) {
  return StateOf(vfs)->real->xDlOpen(StateOf(vfs)->real, name);
}
void DlError(sqlite3_vfs* vfs, int n, char* out) {
  StateOf(vfs)->real->xDlError(StateOf(vfs)->real, n, out);
}
void (*DlSym(sqlite3_vfs* vfs, void* handle, const char* sym))(void) {
  return StateOf(vfs)->real->xDlSym(StateOf(vfs)->real, handle, sym);
}
void DlClose(sqlite3_vfs* vfs, void* handle) {
  StateOf(vfs)->real->xDlClose(StateOf(vfs)->real, handle);
}
int Randomness(sqlite3_vfs* vfs, int n, char* out) {
  return StateOf(vfs)->real->xRandomness(StateOf(vfs)->real, n, out);
}
int Sleep(sqlite3_vfs* vfs, int us) { return StateOf(vfs)->real->xSleep(StateOf(vfs)->real, us); }
int CurrentTime(sqlite3_vfs* vfs, double* out) {
  return StateOf(vfs)->real->xCurrentTime(StateOf(vfs)->real, out);
}
int GetLastError(sqlite3_vfs* vfs, int n, char* out) {
  return StateOf(vfs)->real->xGetLastError(StateOf(vfs)->real, n, out);
}
int CurrentTimeInt64(sqlite3_vfs* vfs, sqlite3_int64* out) {
  return StateOf(vfs)->real->xCurrentTimeInt64(StateOf(vfs)->real, out);
}

}  // namespace

PowerCutVfs::PowerCutVfs() : state_(std::make_unique<State>()) {
  sqlite3_initialize();
  State* st = state_.get();
  st->real = sqlite3_vfs_find(nullptr);
  std::memset(&st->vfs, 0, sizeof(st->vfs));
  st->vfs.iVersion = 2;
  st->vfs.szOsFile = static_cast<int>(sizeof(File)) + st->real->szOsFile;
  st->vfs.mxPathname = st->real->mxPathname;
  st->vfs.zName = "visa-power-cut";
  st->vfs.pAppData = st;
  st->vfs.xOpen = Open;
  st->vfs.xDelete = Delete;
  st->vfs.xAccess = Access;
  st->vfs.xFullPathname = FullPathname;
  st->vfs.xDlOpen = DlOpen;
  st->vfs.xDlError = DlError;
  st->vfs.xDlSym = DlSym;
  st->vfs.xDlClose = DlClose;
  st->vfs.xRandomness = Randomness;
  st->vfs.xSleep = Sleep;
  st->vfs.xCurrentTime = CurrentTime;
  st->vfs.xGetLastError = GetLastError;
  st->vfs.xCurrentTimeInt64 = CurrentTimeInt64;
  sqlite3_vfs_register(&st->vfs, /*makeDflt=*/1);
}

PowerCutVfs::~PowerCutVfs() {
  sqlite3_vfs_unregister(&state_->vfs);
  sqlite3_vfs_register(state_->real, /*makeDflt=*/1);
}

void PowerCutVfs::Arm() {
  MutexLock lock(&state_->mu);
  state_->armed = true;
  state_->dead = false;
  state_->unsynced.clear();
}

void PowerCutVfs::SetDiskFull(bool full) {
  MutexLock lock(&state_->mu);
  state_->full = full;
}

int64_t PowerCutVfs::refused_writes() const {
  MutexLock lock(&state_->mu);
  return state_->refused;
}

void PowerCutVfs::CutPower() {
  MutexLock lock(&state_->mu);
  state_->dead = true;
}

int PowerCutVfs::RestoreSyncedState() {
  MutexLock lock(&state_->mu);
  int n = 0;
  for (const auto& [path, content] : state_->unsynced) {
    ++n;
    if (!content) {
      ::unlink(path.c_str());
      continue;
    }
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(content->data(), static_cast<std::streamsize>(content->size()));
  }
  for (const std::string& db : state_->databases) ::unlink((db + "-shm").c_str());
  state_->unsynced.clear();
  state_->armed = false;
  state_->dead = false;
  return n;
}

}  // namespace visa::storage
