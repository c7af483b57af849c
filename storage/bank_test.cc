// The bank's records, reads and shard handling on real SQLite files.
#include "storage/bank.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <set>
#include <thread>

#include "core/shard.h"
#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

using visa::testing::MakeTempDir;

std::vector<AuditRecord> Samples(int n, uint64_t seed = 1) {
  std::vector<AuditRecord> v;
  for (int i = 0; i < n; ++i) v.push_back(SampleAudit(seed, i));
  return v;
}

TEST(BankTest, CreatesShardFilesAndReopensWithTheRecordedCount) {
  std::string dir = MakeTempDir("bank_create") + "/bank";
  {
    auto bank = OpenTestBank(dir, 4);
    ASSERT_NE(bank, nullptr);
    EXPECT_EQ(bank->shard_count(), 4u);
    EXPECT_EQ(bank->ShardPath(3), dir + "/shard-00003-of-00004.sqlite");
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_TRUE(
        std::filesystem::exists(dir + "/shard-0000" + std::to_string(i) + "-of-00004.sqlite"));
  }
  auto again = Bank::Open(dir, BankOptions{});
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ((*again)->shard_count(), 4u);
  EXPECT_TRUE(BankExists(dir));
}

TEST(BankTest, MissingBankIsNotFoundUnlessCreating) {
  std::string dir = MakeTempDir("bank_missing") + "/none";
  auto b = Bank::Open(dir, BankOptions{});
  EXPECT_EQ(b.status().code(), StatusCode::kNotFound) << b.status().ToString();
  EXPECT_FALSE(BankExists(dir));
}

TEST(BankTest, ShardCountMismatchIsFailedPrecondition) {
  std::string dir = MakeTempDir("bank_mismatch");
  ASSERT_NE(OpenTestBank(dir, 4), nullptr);
  BankOptions o;
  o.expect_shards = 8;
  auto b = Bank::Open(dir, o);
  EXPECT_EQ(b.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(b.status().message().find("has 4 shards, not 8"), std::string::npos)
      << b.status().message();
  BankOptions c;
  c.create_shards = 2;
  EXPECT_EQ(Bank::Open(dir, c).status().code(), StatusCode::kFailedPrecondition);
}

TEST(BankTest, MissingOrForeignShardFilesAreRefused) {
  std::string root = MakeTempDir("bank_foreign");
  std::string a = root + "/a", b = root + "/b";
  ASSERT_NE(OpenTestBank(a, 2), nullptr);
  ASSERT_NE(OpenTestBank(b, 3), nullptr);
  // A shard of a 3-shard bank copied into a 2-shard bank.
  std::filesystem::copy_file(b + "/shard-00000-of-00003.sqlite",
                             a + "/shard-00000-of-00003.sqlite");
  auto mixed = Bank::Open(a, BankOptions{});
  EXPECT_EQ(mixed.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(mixed.status().message().find("mixes shard files"), std::string::npos);
  std::filesystem::remove(a + "/shard-00000-of-00003.sqlite");
  // A shard renamed to another index: its meta disagrees with its name.
  std::filesystem::remove(a + "/shard-00001-of-00002.sqlite");
  std::filesystem::copy_file(a + "/shard-00000-of-00002.sqlite",
                             a + "/shard-00001-of-00002.sqlite");
  auto renamed = Bank::Open(a, BankOptions{});
  EXPECT_EQ(renamed.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(renamed.status().message().find("records shard 0 of 2"), std::string::npos)
      << renamed.status().message();
  // A missing shard.
  std::filesystem::remove(a + "/shard-00001-of-00002.sqlite");
  auto missing = Bank::Open(a, BankOptions{});
  EXPECT_EQ(missing.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(missing.status().message().find("shard-00001-of-00002.sqlite is missing"),
            std::string::npos);
  // Not an SQLite file at all.
  std::string c = root + "/c";
  std::filesystem::create_directories(c);
  {
    std::FILE* f = std::fopen((c + "/shard-00000-of-00001.sqlite").c_str(), "w");
    std::fputs("this is not a database, just text that is long enough to look like a header..", f);
    std::fclose(f);
  }
  auto garbage = Bank::Open(c, BankOptions{});
  EXPECT_FALSE(garbage.ok());
  EXPECT_EQ(garbage.status().code(), StatusCode::kDataLoss) << garbage.status().ToString();
}

// ChangeStamp moves at once after a write through this Bank, within a few periods after a
// write through another Bank on the same files (other connections, as another process's are),
// and not at all while nobody writes.
TEST(BankTest, ChangeStampMovesAfterEveryCommitAndOnlyThen) {
  const std::string dir = MakeTempDir("bank_stamp");
  auto bank = OpenTestBank(dir, 2);
  ASSERT_NE(bank, nullptr);
  std::vector<AuditRecord> recs = Samples(4);
  ASSERT_TRUE(bank->CommitAudits(recs).ok());
  const uint32_t sh = ShardOf(recs[0].key(), 2);
  // Let the watcher see our own commit (it does: another connection) before taking a baseline.
  std::this_thread::sleep_for(5 * kChangeStampPeriod);
  const uint64_t quiet = bank->ChangeStamp(sh);
  std::this_thread::sleep_for(5 * kChangeStampPeriod);
  EXPECT_EQ(bank->ChangeStamp(sh), quiet) << "moved with no commit";

  recs[0].raw_response = "changed through this bank";
  ASSERT_TRUE(bank->PutAudits({recs[0]}, ConflictPolicy::kReplace).ok());
  EXPECT_NE(bank->ChangeStamp(sh), quiet) << "a write through this Bank must show at once";

  std::this_thread::sleep_for(5 * kChangeStampPeriod);
  const uint64_t before = bank->ChangeStamp(sh);
  {
    BankOptions o;
    auto other = Bank::Open(dir, o);
    ASSERT_TRUE(other.ok()) << other.status().ToString();
    recs[0].raw_response = "changed through another bank";
    ASSERT_TRUE((*other)->PutAudits({recs[0]}, ConflictPolicy::kReplace).ok());
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (bank->ChangeStamp(sh) == before && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_NE(bank->ChangeStamp(sh), before) << "another connection's commit never showed";
  // And a read after the stamp moved sees it (the pooled snapshot was not reused).
  auto got = bank->GetAudit(recs[0].key());
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->raw_response, "changed through another bank");
  std::filesystem::remove_all(dir);
}

TEST(BankTest, CommittedAuditsReadBackIdentical) {
  auto bank = OpenTestBank(MakeTempDir("bank_roundtrip"), 3);
  ASSERT_NE(bank, nullptr);
  std::vector<AuditRecord> recs = Samples(300);
  // Edge cases the codec must keep apart: empty vs absent strings, empty confusion list,
  // invalid fields, an instance token different from the key, embedded NUL and UTF-8.
  recs[0].audit.subtype = "";
  recs[0].audit.confusions = std::vector<Confusion>{};
  recs[1].audit = CanonicalAudit{};
  recs[2].crop.instance_token = "other-token";
  recs[3].raw_response = std::string("a\0b \xc3\xa9", 6);
  recs[4].repairs = {"x", "", "\"quoted\""};
  recs[5].created_unix_ms = 0;
  ASSERT_TRUE(bank->CommitAudits(recs).ok());
  for (const AuditRecord& r : recs) {
    auto got = bank->GetAudit(r.key());
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    EXPECT_EQ(*got, r) << r.key();
  }
  EXPECT_EQ(*bank->CountAudits(), 300);
  auto missing = bank->GetAudit("no-such-key");
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
  EXPECT_EQ(bank->GetAudit("").status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(bank->CheckIntegrity().ok());
}

TEST(BankTest, InvalidRecordsAreRejectedNamingTheFieldAndNothingIsWritten) {
  auto bank = OpenTestBank(MakeTempDir("bank_invalid"), 2);
  std::vector<AuditRecord> recs = Samples(5);
  recs[3].audit.confidence = std::nan("");
  Status s = bank->CommitAudits(recs);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(s.message(), "audits[3].audit.class_confidence: not a finite number");
  recs[3] = SampleAudit(1, 3);
  recs[2].crop.audit_key = "";
  s = bank->CommitAudits(recs);
  EXPECT_EQ(s.message(), "audits[2].crop.audit_key: empty");
  EXPECT_EQ(*bank->CountAudits(), 0);
}

TEST(BankTest, BatchGetReturnsFoundInOrderAndMissing) {
  auto bank = OpenTestBank(MakeTempDir("bank_batch"), 4);
  std::vector<AuditRecord> recs = Samples(100);
  ASSERT_TRUE(bank->CommitAudits(recs).ok());
  std::vector<std::string> keys;
  for (int i = 99; i >= 0; i -= 3) keys.push_back(recs[i].key());
  keys.insert(keys.begin() + 2, "absent-1");
  keys.push_back("absent-2");
  keys.push_back(recs[99].key());  // a duplicate
  auto got = bank->BatchGet(keys);
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  ASSERT_EQ(got->found.size(), keys.size() - 2);
  EXPECT_EQ(got->missing, (std::vector<std::string>{"absent-1", "absent-2"}));
  size_t f = 0;
  for (const std::string& k : keys) {
    if (k.rfind("absent", 0) == 0) continue;
    EXPECT_EQ(got->found[f++].key(), k);
  }
  EXPECT_EQ(got->found[0], recs[99]);
  EXPECT_EQ(bank->BatchGet({"x", ""}).status().message(), "keys[1]: empty");
}

TEST(BankTest, ListPagesInKeyOrderAcrossShardsWithFilters) {
  auto bank = OpenTestBank(MakeTempDir("bank_list"), 5);
  std::vector<AuditRecord> recs = Samples(1000);
  ASSERT_TRUE(bank->CommitAudits(recs).ok());
  std::vector<std::string> want;
  for (const auto& r : recs) want.push_back(r.key());
  std::sort(want.begin(), want.end());
  std::vector<std::string> seen;
  std::string token;
  int pages = 0;
  do {
    auto page = bank->List(ListFilter{}, token, 77);
    ASSERT_TRUE(page.ok()) << page.status().ToString();
    for (const auto& r : page->records) seen.push_back(r.key());
    token = page->next_page_token;
    ++pages;
  } while (!token.empty());
  EXPECT_EQ(seen, want);
  EXPECT_EQ(pages, 13);  // 1000 / 77 rounded up

  // Filters: scene, sample, status, classes; each compared with a plain scan of the records.
  ListFilter f;
  f.scene_token = recs[500].crop.scene_token;
  f.audited_class = ObjectClass::kCar;
  f.status = AuditStatus::kValid;
  std::vector<std::string> expect;
  for (const auto& r : recs) {
    if (r.crop.scene_token == f.scene_token && r.audit.cls == ObjectClass::kCar &&
        r.status == AuditStatus::kValid) {
      expect.push_back(r.key());
    }
  }
  std::sort(expect.begin(), expect.end());
  ASSERT_FALSE(expect.empty());
  std::vector<std::string> got;
  token.clear();
  do {
    auto page = bank->List(f, token, 3);
    ASSERT_TRUE(page.ok());
    for (const auto& r : page->records) got.push_back(r.key());
    token = page->next_page_token;
  } while (!token.empty());
  EXPECT_EQ(got, expect);

  auto sample = bank->AuditsOfSample(recs[123].crop.sample_token);
  ASSERT_TRUE(sample.ok());
  EXPECT_EQ(sample->size(), 20u);
  for (const auto& r : *sample) EXPECT_EQ(r.crop.sample_token, recs[123].crop.sample_token);
  auto scene = bank->AuditsOfScene(recs[0].crop.scene_token);
  ASSERT_TRUE(scene.ok());
  EXPECT_EQ(scene->size(), 800u);  // 40 samples x 20 objects
  EXPECT_TRUE(std::is_sorted(scene->begin(), scene->end(),
                             [](const auto& a, const auto& b) { return a.key() < b.key(); }));

  EXPECT_EQ(bank->List(ListFilter{}, "bogus", 10).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(bank->List(ListFilter{}, "", 0).status().code(), StatusCode::kInvalidArgument);
}

TEST(BankTest, ForEachAuditVisitsEveryAuditOnceInKeyOrder) {
  auto bank = OpenTestBank(MakeTempDir("bank_scan"), 3);
  ASSERT_TRUE(bank->CommitAudits(Samples(2000)).ok());
  std::string last;
  int n = 0;
  ASSERT_TRUE(bank->ForEachAudit(ListFilter{},
                                 [&](const AuditRecord& r) {
                                   EXPECT_LT(last, r.key());
                                   last = r.key();
                                   ++n;
                                   return Status::Ok();
                                 })
                  .ok());
  EXPECT_EQ(n, 2000);
  int stop = 0;
  Status s = bank->ForEachAudit(ListFilter{}, [&](const AuditRecord&) {
    return ++stop == 10 ? Status::Cancelled("enough") : Status::Ok();
  });
  EXPECT_EQ(s.code(), StatusCode::kCancelled);
  EXPECT_EQ(stop, 10);
}

TEST(BankTest, ConflictPolicyPrefersValidThenNewer) {
  auto bank = OpenTestBank(MakeTempDir("bank_conflict"), 2);
  AuditRecord valid = SampleAudit(3, 1);
  valid.status = AuditStatus::kValid;
  valid.completed_unix_ms = 1000;
  AuditRecord invalid_newer = valid;
  invalid_newer.status = AuditStatus::kInvalid;
  invalid_newer.completed_unix_ms = 2000;
  AuditRecord valid_newer = valid;
  valid_newer.completed_unix_ms = 3000;
  valid_newer.raw_response = "newer";
  auto put = [&](const AuditRecord& r) {
    auto rep = bank->PutAudits({r}, ConflictPolicy::kPreferValidThenNewer);
    EXPECT_TRUE(rep.ok());
    return *rep;
  };
  EXPECT_EQ(put(valid).inserted, 1);
  EXPECT_EQ(put(invalid_newer).kept_existing, 1);  // valid beats invalid even if older
  EXPECT_EQ(bank->GetAudit(valid.key())->status, AuditStatus::kValid);
  EXPECT_EQ(put(valid_newer).replaced, 1);  // same rank: newer wins
  EXPECT_EQ(bank->GetAudit(valid.key())->raw_response, "newer");
  EXPECT_EQ(put(valid).kept_existing, 1);  // older loses
  // kReplace (a worker's commit) always wins.
  ASSERT_TRUE(bank->CommitAudits({invalid_newer}).ok());
  EXPECT_EQ(bank->GetAudit(valid.key())->status, AuditStatus::kInvalid);
}

TEST(BankTest, ReadOnlyBankReadsAndRefusesWrites) {
  std::string dir = MakeTempDir("bank_ro");
  {
    auto bank = OpenTestBank(dir, 2);
    ASSERT_TRUE(bank->CommitAudits(Samples(10)).ok());
  }
  BankOptions o;
  o.read_only = true;
  auto ro = Bank::Open(dir, o);
  ASSERT_TRUE(ro.ok()) << ro.status().ToString();
  EXPECT_EQ(*(*ro)->CountAudits(), 10);
  Status s = (*ro)->CommitAudits(Samples(1, 9));
  EXPECT_EQ(s.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(s.message().find("read-only"), std::string::npos);
}

TEST(BankTest, ReadsGoOnWhileAnotherWriterHoldsTheLockAndWritesReportUnavailable) {
  std::string dir = MakeTempDir("bank_locked");
  BankOptions o;
  o.create_shards = 1;
  o.busy_timeout_ms = 100;
  auto opened = Bank::Open(dir, o);
  ASSERT_TRUE(opened.ok());
  Bank& bank = **opened;
  ASSERT_TRUE(bank.CommitAudits(Samples(50)).ok());
  // Another writer (as another process would) takes the write lock and keeps it.
  sqlite3* other = nullptr;
  ASSERT_EQ(sqlite3_open(bank.ShardPath(0).c_str(), &other), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(other, "BEGIN IMMEDIATE; UPDATE items SET attempts = attempts + 1;",
                         nullptr, nullptr, nullptr),
            SQLITE_OK);
  std::vector<std::thread> readers;
  std::atomic<int> ok_reads{0};
  for (int t = 0; t < 3; ++t) {
    readers.emplace_back([&, t] {
      for (int k = 0; k < 200; ++k) {
        auto r = bank.GetAudit(SampleAudit(1, (k + t) % 50).key());
        if (r.ok() && r->attempts == SampleAudit(1, (k + t) % 50).attempts) ++ok_reads;
      }
    });
  }
  for (auto& r : readers) r.join();
  EXPECT_EQ(ok_reads, 600);  // all reads answered, from the last committed state
  Status w = bank.CommitAudits({SampleAudit(1, 999)});
  EXPECT_EQ(w.code(), StatusCode::kUnavailable) << w.ToString();
  ASSERT_EQ(sqlite3_exec(other, "ROLLBACK", nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(other);
  EXPECT_TRUE(bank.CommitAudits({SampleAudit(1, 999)}).ok());
  EXPECT_EQ(*bank.CountAudits(), 51);
}

TEST(BankTest, OneBankIsSafeFromManyThreads) {
  auto bank = OpenTestBank(MakeTempDir("bank_threads"), 3);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int b = 0; b < 10; ++b) {
        std::vector<AuditRecord> batch;
        for (int i = 0; i < 25; ++i) batch.push_back(SampleAudit(1, t * 1000 + b * 25 + i));
        EXPECT_TRUE(bank->CommitAudits(batch).ok());
        EXPECT_TRUE(bank->GetAudit(batch[3].key()).ok());
        EXPECT_TRUE(bank->CountsByState().ok());
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(*bank->CountAudits(), 4 * 10 * 25);
}

TEST(BankTest, ImagesAreDroppedOnCommitUnlessKept) {
  for (bool keep : {false, true}) {
    BankOptions o;
    o.create_shards = 2;
    o.keep_images = keep;
    auto bank = Bank::Open(MakeTempDir("bank_images"), o);
    ASSERT_TRUE(bank.ok());
    CropRecord c = SampleCrop(1, 7);
    auto res = (*bank)->Enqueue({{c, SampleJpeg(1, 7)}}, false);
    ASSERT_TRUE(res.ok());
    EXPECT_TRUE((*bank)->GetItem(c.audit_key)->has_image);
    ASSERT_TRUE((*bank)->CommitAudits({SampleAudit(1, 7)}).ok());
    auto item = (*bank)->GetItem(c.audit_key);
    ASSERT_TRUE(item.ok());
    EXPECT_EQ(item->state, CropState::kDone);
    EXPECT_TRUE(item->has_audit);
    EXPECT_EQ(item->has_image, keep);
  }
}

TEST(BankTest, RunsAreLoggedInEveryShard) {
  std::string dir = MakeTempDir("bank_runs");
  auto bank = OpenTestBank(dir, 3);
  RunInfo info;
  info.model = "Qwen3-VL-8B";
  info.endpoint = "http://h:8000/v1";
  info.prompt_version = "v1";
  auto id = bank->BeginRun(info);
  ASSERT_TRUE(id.ok());
  RunInfo dup;
  dup.run_id = *id;
  EXPECT_EQ(bank->BeginRun(dup).status().code(), StatusCode::kAlreadyExists);
  ASSERT_TRUE(bank->EndRun(*id, 10, 9, 1).ok());
  EXPECT_EQ(bank->EndRun("nope", 0, 0, 0).code(), StatusCode::kNotFound);
  auto runs = bank->Runs();
  ASSERT_TRUE(runs.ok());
  ASSERT_EQ(runs->size(), 1u);
  EXPECT_EQ((*runs)[0].run_id, *id);
  EXPECT_EQ((*runs)[0].model, "Qwen3-VL-8B");
  EXPECT_EQ((*runs)[0].committed, 9);
  EXPECT_GT((*runs)[0].ended_unix_ms, 0);
  EXPECT_EQ(bank->Stats()->runs, 1);
}

}  // namespace
}  // namespace visa::storage
