// A SQLite VFS for tests that simulates a power cut: what the files hold afterwards is only
// what SQLite had synced (xSync) before it, as on a machine whose page cache was lost.
//
//   PowerCutVfs vfs;            // the default VFS of this process until it is destroyed
//   vfs.Arm();                  // from here, unsynced changes are remembered
//   { auto bank = Bank::Open(dir, o); ...commit...; vfs.CutPower(); }  // writes stop reaching disk
//   vfs.RestoreSyncedState();   // every file back to its last synced content
//   // reopen the bank (after `vfs` is gone, or while it passes everything through)
//
// How: writes go through to the real files, but before the first change of a file after Arm()
// or after its last xSync, the VFS keeps the file's whole content (or that it did not exist);
// xSync forgets it (the content is durable now; a new file's directory entry too, as SQLite
// syncs the directory at a journal's first sync). CutPower() makes every later write, truncate,
// sync and delete a no-op (a dead machine), so closing the connections changes nothing.
// RestoreSyncedState() writes the kept contents back, deletes files that never were synced and
// every -shm file (the WAL index lives in memory; SQLite rebuilds it from the WAL), then passes
// everything through again. No connection may be open during RestoreSyncedState().
//
// A full disk, too: SetDiskFull(true) makes every write to any file fail with SQLITE_FULL (what
// SQLite sees when write(2) returns ENOSPC) until SetDiskFull(false); reads, syncs and
// truncates go through. Arm() is not needed for it.
//
// Thread safety: SQLite may call the VFS from any thread; its state is behind a mutex. One
// PowerCutVfs at a time per process. Test support only (library visa::storage_testing).
#ifndef VISA_STORAGE_POWER_CUT_VFS_H_
#define VISA_STORAGE_POWER_CUT_VFS_H_

#include <cstdint>
#include <memory>

namespace visa::storage {

class PowerCutVfs {
 public:
  // Registers the VFS as SQLite's default; the previous default is restored on destruction.
  PowerCutVfs();
  ~PowerCutVfs();
  PowerCutVfs(const PowerCutVfs&) = delete;
  PowerCutVfs& operator=(const PowerCutVfs&) = delete;

  void Arm();
  void CutPower();
  void SetDiskFull(bool full);
  // Writes refused with SQLITE_FULL so far.
  int64_t refused_writes() const;
  // Returns how many files were rolled back to their synced content or deleted.
  int RestoreSyncedState();

  struct State;

 private:
  std::unique_ptr<State> state_;
};

}  // namespace visa::storage

#endif  // VISA_STORAGE_POWER_CUT_VFS_H_
