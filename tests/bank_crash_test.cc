// The audit bank under real processes: a writer SIGKILLed at random moments, and several
// read-only reader processes beside one writer.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "core/shard.h"
#include "storage/bank.h"
#include "storage/test_bank.h"
#include "tests/bank_child_keys.h"
#include "tests/tooling/subprocess.h"

namespace {

using visa::storage::Bank;
using visa::storage::BankOptions;
using visa::storage::OpenTestBank;
using visa::testing::Child;
using visa::testing::ChildKey;
using visa::testing::MakeTempDir;
using visa::testing::ReadFile;

constexpr uint32_t kShards = 3;
constexpr int kBatch = 60;

// The batches a child's log says were committed.
std::set<int64_t> CommittedBatches(const std::string& log) {
  std::set<int64_t> out;
  std::istringstream in(ReadFile(log));
  std::string word;
  int64_t b;
  while (in >> word >> b) {
    if (word == "committed") out.insert(b);
  }
  return out;
}

TEST(BankCrashTest, SigkilledWriterLosesNoCommittedBatchAndLeavesNoPartialOne) {
  std::string root = MakeTempDir("bank_crash");
  std::string dir = root + "/bank";
  {
    BankOptions o;
    o.create_shards = kShards;
    ASSERT_NE(OpenTestBank(dir, o), nullptr);
  }
  const unsigned seed = static_cast<unsigned>(std::random_device{}());
  std::mt19937 rng(seed);
  SCOPED_TRACE("seed " + std::to_string(seed));
  int64_t committed_total = 0, partial_seen = 0;
  for (int run = 0; run < 20; ++run) {
    const std::string prefix = "r" + std::to_string(run);
    const std::string log = root + "/" + prefix + ".log";
    Child child = Child::Start({VISA_BANK_CHILD, "write", "--bank", dir, "--prefix", prefix,
                                "--batch-size", std::to_string(kBatch)},
                               log);
    std::this_thread::sleep_for(std::chrono::milliseconds(100 + rng() % 500));
    child.Kill(SIGKILL);
    EXPECT_EQ(child.Wait(), -SIGKILL) << ReadFile(log);

    auto bank = OpenTestBank(dir);
    ASSERT_NE(bank, nullptr);
    ASSERT_TRUE(bank->CheckIntegrity().ok()) << "run " << run;
    std::set<int64_t> committed = CommittedBatches(log);
    committed_total += static_cast<int64_t>(committed.size());
    int64_t last = committed.empty() ? -1 : *committed.rbegin();
    // Every batch reported committed is there, whole, and reads back as written.
    for (int64_t b : committed) {
      std::vector<std::string> keys;
      for (int i = 0; i < kBatch; ++i) keys.push_back(ChildKey(prefix, b, i));
      auto got = bank->BatchGet(keys);
      ASSERT_TRUE(got.ok());
      ASSERT_TRUE(got->missing.empty())
          << prefix << " batch " << b << " lost " << got->missing.size() << " records";
      for (int i = 0; i < kBatch; ++i) {
        ASSERT_EQ(got->found[i], visa::testing::ChildAudit(prefix, b, i));
      }
    }
    // The batch in flight when the kill came: per shard, all of it or none (a batch commits
    // one transaction per shard). No batch after it exists at all.
    for (int64_t b = last + 1; b <= last + 2; ++b) {
      std::vector<std::string> keys;
      for (int i = 0; i < kBatch; ++i) keys.push_back(ChildKey(prefix, b, i));
      auto got = bank->BatchGet(keys);
      ASSERT_TRUE(got.ok());
      std::vector<int> present(kShards, 0), total(kShards, 0);
      std::set<std::string> found;
      for (const auto& r : got->found) found.insert(r.key());
      for (const std::string& k : keys) {
        uint32_t s = visa::ShardOf(k, kShards);
        ++total[s];
        present[s] += found.count(k);
      }
      for (uint32_t s = 0; s < kShards; ++s) {
        EXPECT_TRUE(present[s] == 0 || present[s] == total[s])
            << prefix << " batch " << b << " shard " << s << ": " << present[s] << " of "
            << total[s] << " records visible";
      }
      if (b == last + 2) {
        EXPECT_TRUE(found.empty()) << prefix << " batch " << b;
      }
      if (b == last + 1 && !found.empty()) ++partial_seen;
    }
  }
  // The kills landed while the child was writing (not all before its first commit).
  EXPECT_GT(committed_total, 20);
  std::cout << "committed batches over 20 kills: " << committed_total
            << "; runs killed with a batch partly across shards committed: " << partial_seen
            << "\n";
}

TEST(BankCrashTest, ReaderProcessesReadConsistentlyBesideOneWriter) {
  std::string root = MakeTempDir("bank_readers");
  std::string dir = root + "/bank";
  {
    BankOptions o;
    o.create_shards = kShards;
    auto bank = OpenTestBank(dir, o);
    ASSERT_NE(bank, nullptr);
    std::vector<visa::AuditRecord> first;
    for (int i = 0; i < kBatch; ++i) first.push_back(visa::testing::ChildAudit("seed", 0, i));
    ASSERT_TRUE(bank->CommitAudits(first).ok());
  }
  Child writer = Child::Start({VISA_BANK_CHILD, "write", "--bank", dir, "--prefix", "w",
                               "--batches", "150", "--batch-size", "40"},
                              root + "/writer.log");
  std::vector<Child> readers;
  for (int r = 0; r < 3; ++r) {
    readers.push_back(Child::Start({VISA_BANK_CHILD, "read", "--bank", dir, "--seconds", "3"},
                                   root + "/reader" + std::to_string(r) + ".log"));
  }
  for (int r = 0; r < 3; ++r) {
    EXPECT_EQ(readers[r].Wait(), 0) << ReadFile(root + "/reader" + std::to_string(r) + ".log");
  }
  ASSERT_EQ(writer.Wait(), 0) << ReadFile(root + "/writer.log");
  BankOptions ro;
  ro.read_only = true;
  auto bank = OpenTestBank(dir, ro);
  EXPECT_EQ(*bank->CountAudits(), kBatch + 150 * 40);
  EXPECT_TRUE(bank->CheckIntegrity().ok());
}

}  // namespace
