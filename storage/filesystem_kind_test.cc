// Where a bank may be written: the classification of filesystems by statfs magic and by
// mountinfo type (injected), checked against every filesystem mounted on the machine running
// the test, and Bank::Open refusing a writable open on a network or FUSE filesystem while
// read-only opens there work (immutable: no -shm beside the shards).
#include "storage/filesystem_kind.h"

#include <gtest/gtest.h>
#include <sys/vfs.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

namespace fs = std::filesystem;
using visa::testing::MakeTempDir;

// An override for the length of a test.
struct ScopedFilesystem {
  ScopedFilesystem(int64_t f_type, std::string mountinfo) {
    SetFilesystemForTesting(FilesystemOverride{f_type, std::move(mountinfo)});
  }
  ~ScopedFilesystem() { SetFilesystemForTesting(std::nullopt); }
};

constexpr const char* kLocalMountinfo = "22 1 254:0 / / rw,relatime - ext4 /dev/vda rw\n";
constexpr int64_t kExt4 = 0xEF53;

TEST(FilesystemKindTest, MagicNumbersOfNetworkAndFuseFilesystems) {
  EXPECT_EQ(NetworkFilesystemOfMagic(0x6969), "NFS");
  EXPECT_EQ(NetworkFilesystemOfMagic(0xFF534D42), "SMB/CIFS");
  EXPECT_EQ(NetworkFilesystemOfMagic(0xFE534D42), "SMB/CIFS");
  EXPECT_EQ(NetworkFilesystemOfMagic(0x517B), "SMB/CIFS");
  EXPECT_EQ(NetworkFilesystemOfMagic(0x0BD00BD0), "Lustre");
  EXPECT_EQ(NetworkFilesystemOfMagic(0x47504653), "GPFS");
  EXPECT_EQ(NetworkFilesystemOfMagic(0x00C36400), "CephFS");
  EXPECT_EQ(NetworkFilesystemOfMagic(0x01021997), "9p");
  EXPECT_EQ(NetworkFilesystemOfMagic(0x65735546), "FUSE");
  // A 32-bit f_type read as signed (CIFS's magic has the top bit set).
  EXPECT_EQ(NetworkFilesystemOfMagic(static_cast<int32_t>(0xFF534D42)), "SMB/CIFS");
  // Local ones: ext4, tmpfs, xfs, btrfs, overlayfs, zfs, proc.
  for (int64_t local : std::initializer_list<int64_t>{0xEF53, 0x01021994, 0x58465342, 0x9123683E,
                                                      0x794C7630, 0x2FC12FC1, 0x9FA0}) {
    EXPECT_EQ(NetworkFilesystemOfMagic(local), "") << std::hex << local;
  }
}

TEST(FilesystemKindTest, MountTypes) {
  EXPECT_EQ(NetworkFilesystemOfMountType("nfs"), "NFS");
  EXPECT_EQ(NetworkFilesystemOfMountType("nfs4"), "NFS");
  EXPECT_EQ(NetworkFilesystemOfMountType("cifs"), "SMB/CIFS");
  EXPECT_EQ(NetworkFilesystemOfMountType("smb3"), "SMB/CIFS");
  EXPECT_EQ(NetworkFilesystemOfMountType("lustre"), "Lustre");
  EXPECT_EQ(NetworkFilesystemOfMountType("gpfs"), "GPFS");
  EXPECT_EQ(NetworkFilesystemOfMountType("ceph"), "CephFS");
  EXPECT_EQ(NetworkFilesystemOfMountType("9p"), "9p");
  EXPECT_EQ(NetworkFilesystemOfMountType("fuse"), "FUSE");
  EXPECT_EQ(NetworkFilesystemOfMountType("fuseblk"), "FUSE");
  EXPECT_EQ(NetworkFilesystemOfMountType("fuse.sshfs"), "FUSE");
  EXPECT_EQ(NetworkFilesystemOfMountType("fuse.s3fs"), "FUSE");
  for (const char* local :
       {"ext4", "xfs", "btrfs", "tmpfs", "overlay", "zfs", "proc", "nfsd", "fusectl", "ext4.x"}) {
    EXPECT_EQ(NetworkFilesystemOfMountType(local), "") << local;
  }
}

TEST(FilesystemKindTest, MountTypeOfPathIsTheLongestMountPointAbove) {
  const std::string mountinfo =
      "22 1 254:0 / / rw,relatime - ext4 /dev/vda rw\n"
      "30 22 0:50 / /shared rw,relatime shared:5 master:1 - nfs4 filer:/export rw,vers=4.2\n"
      "31 30 254:1 / /shared/scratch rw - xfs /dev/vdb rw\n"
      "32 22 0:51 / /mnt/my\\040disk rw - fuse.sshfs me@host:/ rw\n"
      "33 22 0:52 / /data rw - ext4 /dev/vdc rw\n"
      "34 22 0:53 / /data rw - cifs //srv/data rw\n"  // mounted over /data later: it hides it
      "garbage\n";
  EXPECT_EQ(MountTypeOf(mountinfo, "/"), "ext4");
  EXPECT_EQ(MountTypeOf(mountinfo, "/home/me/bank"), "ext4");
  EXPECT_EQ(MountTypeOf(mountinfo, "/shared"), "nfs4");
  EXPECT_EQ(MountTypeOf(mountinfo, "/shared/visa/bank"), "nfs4");
  EXPECT_EQ(MountTypeOf(mountinfo, "/sharedx/bank"), "ext4");  // a whole component only
  EXPECT_EQ(MountTypeOf(mountinfo, "/shared/scratch/bank"), "xfs");
  EXPECT_EQ(MountTypeOf(mountinfo, "/mnt/my disk/bank"), "fuse.sshfs");
  EXPECT_EQ(MountTypeOf(mountinfo, "/data/bank"), "cifs");
  EXPECT_EQ(MountTypeOf("", "/"), std::nullopt);
}

TEST(FilesystemKindTest, WritableCheckNamesTheFilesystemAndTheWayOut) {
  const std::string nfs_root = "1 0 0:40 / / rw - nfs4 filer:/export rw\n";
  Status s = CheckWritableFilesystemAs("/shared/bank", 0x6969, nfs_root);
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  for (const char* part :
       {"/shared/bank", "network filesystem", "NFS", "nfs4", "local disk", "node-local",
        "visa check --bank", "copy it to shared storage", "--bank-read-only"}) {
    EXPECT_NE(s.message().find(part), std::string::npos) << part << " in: " << s.message();
  }
  // By magic alone (a mountinfo that does not say).
  s = CheckWritableFilesystemAs("/x", 0x0BD00BD0, "");
  EXPECT_NE(s.message().find("Lustre, statfs type 0xbd00bd0"), std::string::npos) << s.message();
  s = CheckWritableFilesystemAs("/x", 0x47504653, kLocalMountinfo);
  EXPECT_NE(s.message().find("GPFS"), std::string::npos) << s.message();
  // By mountinfo alone: FUSE's driver name.
  s = CheckWritableFilesystemAs("/mnt/b", kExt4, "1 0 0:40 / /mnt rw - fuse.sshfs h:/ rw\n");
  EXPECT_NE(s.message().find("a FUSE filesystem (FUSE, fuse.sshfs)"), std::string::npos)
      << s.message();
  s = CheckWritableFilesystemAs("/mnt/b", 0x01021997, "");
  EXPECT_NE(s.message().find("9p"), std::string::npos) << s.message();
  s = CheckWritableFilesystemAs("/mnt/b", 0x00C36400, "");
  EXPECT_NE(s.message().find("CephFS"), std::string::npos) << s.message();
  s = CheckWritableFilesystemAs("/mnt/b", 0xFF534D42, "");
  EXPECT_NE(s.message().find("SMB/CIFS"), std::string::npos) << s.message();
  EXPECT_TRUE(CheckWritableFilesystemAs("/x", kExt4, kLocalMountinfo).ok());
  EXPECT_TRUE(CheckWritableFilesystemAs("/x", 0x01021994, "").ok());  // tmpfs
}

// Every filesystem mounted here, through both probes: statfs's magic and the mount's type
// must agree on "network or FUSE" for each mount point, and the writable check must follow.
TEST(FilesystemKindTest, TheRealMountsHereClassifyAlikeByMagicAndByType) {
  std::ifstream in("/proc/self/mountinfo");
  ASSERT_TRUE(in) << "no /proc/self/mountinfo";
  std::stringstream text;
  text << in.rdbuf();
  const std::string mountinfo = text.str();
  int checked = 0;
  std::istringstream lines(mountinfo);
  for (std::string line; std::getline(lines, line);) {
    std::istringstream f(line);
    std::string id, parent, dev, root, mount;
    f >> id >> parent >> dev >> root >> mount;
    if (mount.find('\\') != std::string::npos) continue;  // escaped names: covered above
    struct statfs st {};
    if (::statfs(mount.c_str(), &st) != 0) continue;
    const std::optional<std::string> type = MountTypeOf(mountinfo, mount);
    ASSERT_TRUE(type.has_value()) << mount;
    const bool by_magic = !NetworkFilesystemOfMagic(st.f_type).empty();
    const bool by_type = !NetworkFilesystemOfMountType(*type).empty();
    EXPECT_EQ(by_magic, by_type) << mount << " is " << *type << ", statfs type 0x" << std::hex
                                 << st.f_type;
    EXPECT_EQ(CheckWritableFilesystem(mount).ok(), !by_magic && !by_type) << mount;
    ++checked;
  }
  EXPECT_GE(checked, 1);
  // The test's own directory is where every other bank test writes: local.
  const std::string dir = MakeTempDir("fs_kind");
  EXPECT_TRUE(CheckWritableFilesystem(dir).ok()) << CheckWritableFilesystem(dir).ToString();
  EXPECT_TRUE(CheckWritableFilesystem(dir + "/not/made/yet").ok());
  EXPECT_FALSE(OnNetworkFilesystem(dir));
  fs::remove_all(dir);
}

TEST(FilesystemKindTest, BankRefusesAWritableOpenOnNfsAndReadsFromIt) {
  const std::string dir = MakeTempDir("fs_kind_bank");
  {
    BankOptions o;
    o.create_shards = 2;
    auto bank = Bank::Open(dir, o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    ASSERT_TRUE((*bank)->CommitAudits({SampleAudit(7, 0), SampleAudit(7, 1)}).ok());
  }
  ScopedFilesystem nfs(0x6969, "1 0 0:40 / / rw - nfs4 filer:/export rw\n");
  // A new bank: refused before anything is made.
  BankOptions create;
  create.create_shards = 2;
  auto made = Bank::Open(dir + "/new", create);
  ASSERT_FALSE(made.ok());
  EXPECT_EQ(made.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(made.status().message().find("NFS"), std::string::npos) << made.status().ToString();
  EXPECT_NE(made.status().message().find("its parent"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir + "/new"));
  // The existing bank, writable: refused; read-only: read, immutable (no -shm made).
  auto writable = Bank::Open(dir, BankOptions{});
  ASSERT_FALSE(writable.ok());
  EXPECT_NE(writable.status().message().find("node-local"), std::string::npos);
  BankOptions ro;
  ro.read_only = true;
  auto reader = Bank::Open(dir, ro);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  auto got = (*reader)->GetAudit(SampleAudit(7, 1).key());
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  for (uint32_t i = 0; i < 2; ++i) {
    const std::string shard = (fs::path(dir) / internal::ShardFileName(i, 2)).string();
    EXPECT_FALSE(fs::exists(shard + "-shm")) << shard;
    EXPECT_FALSE(fs::exists(shard + "-wal")) << shard;
  }
  // FUSE, named by mountinfo only.
  SetFilesystemForTesting(FilesystemOverride{kExt4, "1 0 0:40 / / rw - fuse.s3fs s3fs rw\n"});
  auto on_fuse = Bank::Open(dir, BankOptions{});
  ASSERT_FALSE(on_fuse.ok());
  EXPECT_NE(on_fuse.status().message().find("fuse.s3fs"), std::string::npos);
  reader->reset();
  SetFilesystemForTesting(std::nullopt);
  EXPECT_TRUE(Bank::Open(dir, BankOptions{}).ok());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::storage
