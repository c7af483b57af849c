#include "storage/filesystem_kind.h"

#include <sys/vfs.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <utility>
#include <vector>

#include "core/mutex.h"
#include "core/thread_annotations.h"

namespace visa::storage {

namespace {

namespace fs = std::filesystem;

struct Magic {
  int64_t f_type;
  std::string_view name;
};
// statfs(2)'s magic numbers (linux/magic.h, and the drivers that keep theirs to themselves).
constexpr Magic kNetworkMagics[] = {
    {0x6969, "NFS"},          {0x517B, "SMB/CIFS"},   {0xFF534D42, "SMB/CIFS"},
    {0xFE534D42, "SMB/CIFS"}, {0x0BD00BD0, "Lustre"}, {0x47504653, "GPFS"},
    {0x00C36400, "CephFS"},   {0x01021997, "9p"},     {0x65735546, "FUSE"},
    {0x6B414653, "AFS"},      {0x5346414F, "AFS"},    {0x19830326, "BeeGFS"},
    {0xAAD7AAEA, "PanFS"},    {0x73757245, "Coda"},   {0x20030528, "OrangeFS"},
};

struct MountType {
  std::string_view fstype;  // exact, or a prefix when it ends with '.'
  std::string_view name;
};
constexpr MountType kNetworkMountTypes[] = {
    {"nfs", "NFS"},        {"nfs4", "NFS"},      {"cifs", "SMB/CIFS"},     {"smb3", "SMB/CIFS"},
    {"smbfs", "SMB/CIFS"}, {"lustre", "Lustre"}, {"gpfs", "GPFS"},         {"ceph", "CephFS"},
    {"9p", "9p"},          {"fuse", "FUSE"},     {"fuseblk", "FUSE"},      {"fuse.", "FUSE"},
    {"virtiofs", "FUSE"},  {"afs", "AFS"},       {"beegfs", "BeeGFS"},     {"glusterfs", "FUSE"},
    {"panfs", "PanFS"},    {"coda", "Coda"},     {"orangefs", "OrangeFS"},
};

// mountinfo escapes ' ', '\t', '\n' and '\\' as \ooo.
std::string Unescape(std::string_view s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '\\' && s.size() - i >= 4) {
      const char a = s[i + 1], b = s[i + 2], c = s[i + 3];
      if (a >= '0' && a <= '3' && b >= '0' && b <= '7' && c >= '0' && c <= '7') {
        out += static_cast<char>((a - '0') * 64 + (b - '0') * 8 + (c - '0'));
        i += 3;
        continue;
      }
    }
    out += s[i];
  }
  return out;
}

// true when `mount` is `path` or a parent directory of it.
bool Covers(const std::string& mount, const std::string& path) {
  if (mount == "/") return !path.empty() && path[0] == '/';
  return path.compare(0, mount.size(), mount) == 0 &&
         (path.size() == mount.size() || path[mount.size()] == '/');
}

// The path itself when it exists, else its nearest existing parent; absolute and normalized.
std::string ExistingPath(const std::string& path) {
  std::error_code ec;
  fs::path p = fs::absolute(path, ec);
  if (ec) p = path;
  p = p.lexically_normal();
  while (!p.empty() && !fs::exists(p, ec) && p.has_relative_path()) p = p.parent_path();
  fs::path canonical = fs::canonical(p, ec);
  std::string s = (ec ? p : canonical).string();
  if (s.size() > 1 && s.back() == '/') s.pop_back();
  return s;
}

struct OverrideSlot {
  Mutex mu;
  std::optional<FilesystemOverride> fs VISA_GUARDED_BY(mu);
};
OverrideSlot& Override() {
  static auto* slot = new OverrideSlot();
  return *slot;
}

// statfs's f_type and the mountinfo text for `path` (an existing path), or the override.
std::pair<int64_t, std::string> Probe(const std::string& path) {
  {
    OverrideSlot& slot = Override();
    MutexLock lock(&slot.mu);
    if (slot.fs) return {slot.fs->f_type, slot.fs->mountinfo};
  }
  struct statfs st {};
  const int64_t f_type = ::statfs(path.c_str(), &st) == 0 ? static_cast<int64_t>(st.f_type) : 0;
  std::ifstream in("/proc/self/mountinfo");
  std::stringstream text;
  text << in.rdbuf();
  return {f_type, text.str()};
}

// The network filesystem `path` is on: {name, detail} ("NFS", "nfs4"), or an empty name.
std::pair<std::string, std::string> Classify(const std::string& path, int64_t f_type,
                                             std::string_view mountinfo) {
  const std::optional<std::string> type = MountTypeOf(mountinfo, path);
  std::string_view by_mount = type ? NetworkFilesystemOfMountType(*type) : std::string_view();
  if (!by_mount.empty()) return {std::string(by_mount), *type};
  std::string_view by_magic = NetworkFilesystemOfMagic(f_type);
  if (by_magic.empty()) return {};
  std::ostringstream magic;
  magic << "statfs type 0x" << std::hex << (static_cast<uint64_t>(f_type) & 0xffffffffu);
  return {std::string(by_magic), magic.str()};
}

}  // namespace

std::string_view NetworkFilesystemOfMagic(int64_t f_type) {
  const int64_t t = f_type & 0xffffffff;  // f_type is signed on some ABIs
  for (const Magic& m : kNetworkMagics) {
    if (m.f_type == t) return m.name;
  }
  return {};
}

std::string_view NetworkFilesystemOfMountType(std::string_view fstype) {
  for (const MountType& m : kNetworkMountTypes) {
    if (m.fstype.back() == '.' ? fstype.substr(0, m.fstype.size()) == m.fstype
                               : fstype == m.fstype) {
      return m.name;
    }
  }
  return {};
}

std::optional<std::string> MountTypeOf(std::string_view mountinfo, const std::string& path) {
  std::optional<std::string> best_type;
  size_t best_len = 0;
  std::istringstream lines{std::string(mountinfo)};
  for (std::string line; std::getline(lines, line);) {
    // id parent major:minor root mount-point options [optional fields] - fstype source super
    std::istringstream fields(line);
    std::vector<std::string> f;
    for (std::string w; fields >> w;) f.push_back(w);
    size_t dash = 6;
    while (dash < f.size() && f[dash] != "-") ++dash;
    if (f.size() < 5 || dash + 1 >= f.size()) continue;
    const std::string mount = Unescape(f[4]);
    if (!Covers(mount, path) || mount.size() < best_len) continue;
    best_len = mount.size();
    best_type = f[dash + 1];
  }
  return best_type;
}

Status CheckWritableFilesystemAs(const std::string& path, int64_t f_type,
                                 std::string_view mountinfo) {
  auto [name, detail] = Classify(path, f_type, mountinfo);
  if (name.empty()) return Status::Ok();
  const std::string kind = name == "FUSE" ? "a FUSE filesystem" : "a network filesystem";
  return Status::FailedPrecondition(
      path + " is on " + kind + " (" + name + ", " + detail +
      "): an audit bank is written only on a local disk (SQLite's write-ahead log shares "
      "memory between the processes that open a shard, and its locks do not hold on " +
      kind +
      ", so writers there can corrupt the bank). Write the bank on node-local storage (a local "
      "SSD, $TMPDIR), run `visa check --bank DIR` on it, then copy it to shared storage; reading "
      "it from there is fine (stats, get, export, merge, `visa serve --bank-read-only`)");
}

Status CheckWritableFilesystem(const std::string& path) {
  const std::string existing = ExistingPath(path);
  auto [f_type, mountinfo] = Probe(existing);
  Status s = CheckWritableFilesystemAs(existing, f_type, mountinfo);
  if (s.ok() || existing == path) return s;
  return Status(s.code(), path + " (its parent " + s.message() + ")");
}

bool OnNetworkFilesystem(const std::string& path) {
  const std::string existing = ExistingPath(path);
  auto [f_type, mountinfo] = Probe(existing);
  return !Classify(existing, f_type, mountinfo).first.empty();
}

void SetFilesystemForTesting(std::optional<FilesystemOverride> fs) {
  OverrideSlot& slot = Override();
  MutexLock lock(&slot.mu);
  slot.fs = std::move(fs);
}

}  // namespace visa::storage
