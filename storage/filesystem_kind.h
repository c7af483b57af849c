// Which filesystem a bank is on, and whether it may be written there. A bank is written only on
// a local disk: SQLite's WAL shares memory (the -shm file, mapped) between the processes that
// open it, and its locks are not reliable over a network or FUSE filesystem, where concurrent
// writers can corrupt a shard. Reading a finished bank from shared storage is normal (trainers
// do): read-only opens there use SQLite's immutable mode (no locks, no -shm).
//
//   Status s = CheckWritableFilesystem("/shared/visa/bank");
//   // FAILED_PRECONDITION: "/shared/visa/bank is on a network filesystem (NFS, nfs4): ..."
//
// The classification reads statfs's f_type (the kernel's magic number) and the mount's type in
// /proc/self/mountinfo (which names a FUSE mount's driver, e.g. fuse.sshfs); either one naming
// a network or FUSE filesystem is enough. The pure functions below take both as arguments, so
// tests inject any type. Thread safety: all functions are; the testing override is global.
#ifndef VISA_STORAGE_FILESYSTEM_KIND_H_
#define VISA_STORAGE_FILESYSTEM_KIND_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "core/status.h"

namespace visa::storage {

// The network or FUSE filesystem statfs's f_type names ("NFS", "SMB/CIFS", "Lustre", "GPFS",
// "CephFS", "9p", "FUSE", ...), or "" for any other type.
std::string_view NetworkFilesystemOfMagic(int64_t f_type);

// The same for a mount type as /proc/self/mountinfo spells it ("nfs4", "cifs", "fuse.sshfs").
std::string_view NetworkFilesystemOfMountType(std::string_view fstype);

// The type of the mount that holds `path` (an absolute, normalized path) in mountinfo's text:
// the longest mount point that is `path` or one of its parents, the last such line winning
// (a later mount hides an earlier one on the same point). nullopt when no line parses.
std::optional<std::string> MountTypeOf(std::string_view mountinfo, const std::string& path);

// What a writable open decides for `path` given its f_type and the mountinfo text: OK on a
// local filesystem; FAILED_PRECONDITION naming the filesystem and the way out otherwise.
Status CheckWritableFilesystemAs(const std::string& path, int64_t f_type,
                                 std::string_view mountinfo);

// The filesystem of `path` (or of its nearest existing parent, for a directory not made yet):
// OK when a bank may be written there. An unreadable statfs is OK (the open itself will say
// what is wrong).
Status CheckWritableFilesystem(const std::string& path);

// true when `path` (or its nearest existing parent) is on a network or FUSE filesystem.
bool OnNetworkFilesystem(const std::string& path);

// Tests: every probe above answers as if statfs gave `f_type` and mountinfo held `mountinfo`,
// until reset (nullopt).
struct FilesystemOverride {
  int64_t f_type = 0;
  std::string mountinfo;
};
void SetFilesystemForTesting(std::optional<FilesystemOverride> fs);

}  // namespace visa::storage

#endif  // VISA_STORAGE_FILESYSTEM_KIND_H_
