// AuditRecordCache on a real bank: its answers are byte for byte what the bank's BatchGet gives
// through ToProto, hits included; writes through this bank and through another one on the same
// files reach it; it keeps to its budget; and concurrent readers beside a writer only ever see
// whole records that were stored.
#include "server/audit_record_cache.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include "proto_convert/audit_view.h"
#include "proto_convert/proto_convert.h"
#include "storage/sample_records.h"
#include "storage/spoiled_record.h"
#include "tests/tooling/subprocess.h"
#include "visa/v1/audit_service.pb.h"

namespace visa::server {
namespace {

constexpr int kStored = 200;

class AuditRecordCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("audit_cache");
    storage::BankOptions o;
    o.create_shards = 3;
    auto b = storage::Bank::Open(dir_, o);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    bank_ = std::move(b).value();
    for (int i = 0; i < kStored; ++i) stored_.push_back(storage::SampleAudit(3, i));
    ASSERT_TRUE(bank_->CommitAudits(stored_).ok());
    Settle();
  }

  // Waits until no shard's stamp moves for three periods: the reaper also sees this bank's own
  // commits (through data_version) and bumps the stamp once more, up to a period later, which
  // would empty the cache between two calls of a test that counts hits.
  void Settle() {
    std::vector<uint64_t> last;
    for (int quiet = 0; quiet < 3;) {
      std::vector<uint64_t> now;
      for (uint32_t s = 0; s < bank_->shard_count(); ++s) now.push_back(bank_->ChangeStamp(s));
      quiet = now == last ? quiet + 1 : 0;
      last = now;
      std::this_thread::sleep_for(storage::kChangeStampPeriod);
    }
  }
  void TearDown() override {
    bank_.reset();
    std::filesystem::remove_all(dir_);
  }

  // What BatchGetAudits answered before the cache: the bank's answer, ToProto, serialized.
  std::string Direct(const std::vector<std::string>& keys,
                     v1::AuditView view = v1::AUDIT_VIEW_FULL) {
    auto r = bank_->BatchGet(keys);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    v1::BatchGetAuditsResponse resp;
    for (const AuditRecord& a : r->found) {
      v1::AuditRecord pb;
      proto_convert::ToProto(a, &pb);
      *resp.add_records() = proto_convert::InView(pb, view);
    }
    for (const std::string& k : r->missing) resp.add_missing_keys(k);
    for (const storage::UnreadableRecord& u : r->unreadable) {
      v1::UnreadableAudit* out = resp.add_unreadable();
      out->set_audit_key(u.audit_key);
      out->set_error(u.status.message());
    }
    return resp.SerializeAsString();
  }

  std::string Cached(AuditRecordCache& cache, const std::vector<std::string>& keys,
                     v1::AuditView view = v1::AUDIT_VIEW_FULL) {
    StatusOr<std::string> w = cache.BatchGetResponse(keys, view);
    EXPECT_TRUE(w.ok()) << w.status().ToString();
    return w.ok() ? *w : "";
  }

  std::string RawResponseOf(AuditRecordCache& cache, const std::string& key) {
    v1::BatchGetAuditsResponse resp;
    EXPECT_TRUE(resp.ParseFromString(Cached(cache, {key})));
    return resp.records_size() == 1 ? resp.records(0).raw_response() : "<absent>";
  }

  std::string dir_;
  std::unique_ptr<storage::Bank> bank_;
  std::vector<AuditRecord> stored_;
};

TEST_F(AuditRecordCacheTest, AnswersExactlyAsTheBankDoesHitOrMiss) {
  AuditRecordCache cache(bank_.get(), 64 << 20);
  std::vector<std::string> keys = {stored_[5].key(), "no-such-key",    stored_[190].key(),
                                   stored_[5].key(), stored_[0].key(), "another-absent-key"};
  for (int i = 20; i < 84; ++i) keys.push_back(stored_[i].key());
  const std::string want = Direct(keys);
  EXPECT_EQ(Cached(cache, keys), want);  // all misses
  EXPECT_EQ(Cached(cache, keys), want);  // all hits but the absent keys
  AuditRecordCache::Counters c = cache.counters();
  EXPECT_EQ(c.misses, static_cast<int64_t>(keys.size()) + 2);
  EXPECT_EQ(c.hits, static_cast<int64_t>(keys.size()) - 2);
  EXPECT_GT(c.bytes, 0);
  // A different mix, parsed: request order, duplicates kept, absent keys named.
  v1::BatchGetAuditsResponse resp;
  ASSERT_TRUE(
      resp.ParseFromString(Cached(cache, {"x-absent", stored_[7].key(), stored_[7].key()})));
  ASSERT_EQ(resp.records_size(), 2);
  EXPECT_EQ(resp.records(0).crop().audit_key(), stored_[7].key());
  EXPECT_EQ(resp.records(1).crop().audit_key(), stored_[7].key());
  ASSERT_EQ(resp.missing_keys_size(), 1);
  EXPECT_EQ(resp.missing_keys(0), "x-absent");
  EXPECT_EQ(Cached(cache, {}), "");
}

// A stored record that does not decode fails no batch: the others are answered, it is named in
// `unreadable` (not in missing_keys), and it is never cached.
TEST_F(AuditRecordCacheTest, AnUndecodableRecordIsNamedAndTheRestAnswered) {
  const std::string bad = stored_[9].key();
  bank_.reset();
  Status spoiled = storage::SpoilStoredAudit(dir_, 3, bad);
  ASSERT_TRUE(spoiled.ok()) << spoiled.ToString();
  auto b = storage::Bank::Open(dir_, {});
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  bank_ = std::move(b).value();
  AuditRecordCache cache(bank_.get(), 64 << 20);
  const std::vector<std::string> keys = {stored_[8].key(), bad, "no-such-key", stored_[10].key()};
  for (int round = 0; round < 2; ++round) {
    const std::string wire = Cached(cache, keys);
    EXPECT_EQ(wire, Direct(keys));
    v1::BatchGetAuditsResponse resp;
    ASSERT_TRUE(resp.ParseFromString(wire));
    ASSERT_EQ(resp.records_size(), 2);
    EXPECT_EQ(resp.records(0).crop().audit_key(), stored_[8].key());
    EXPECT_EQ(resp.records(1).crop().audit_key(), stored_[10].key());
    ASSERT_EQ(resp.missing_keys_size(), 1);
    EXPECT_EQ(resp.missing_keys(0), "no-such-key");
    ASSERT_EQ(resp.unreadable_size(), 1);
    EXPECT_EQ(resp.unreadable(0).audit_key(), bad);
    EXPECT_NE(resp.unreadable(0).error().find("undecodable"), std::string::npos);
  }
}

TEST_F(AuditRecordCacheTest, TheTrainingViewIsTheFullAnswerInThatViewHitOrMiss) {
  AuditRecordCache cache(bank_.get(), 64 << 20);
  std::vector<std::string> keys = {stored_[9].key(), "no-such-key", stored_[150].key()};
  for (int i = 30; i < 60; ++i) keys.push_back(stored_[i].key());
  const std::string want = Direct(keys, v1::AUDIT_VIEW_TRAINING);
  EXPECT_EQ(Cached(cache, keys, v1::AUDIT_VIEW_TRAINING), want);      // misses fill both views
  EXPECT_EQ(Cached(cache, keys, v1::AUDIT_VIEW_FULL), Direct(keys));  // hits
  EXPECT_EQ(Cached(cache, keys, v1::AUDIT_VIEW_TRAINING), want);      // hits
  EXPECT_LT(want.size() * 4, Direct(keys).size());
  v1::BatchGetAuditsResponse resp;
  ASSERT_TRUE(resp.ParseFromString(want));
  ASSERT_EQ(resp.records_size(), static_cast<int>(keys.size()) - 1);
  EXPECT_EQ(resp.records(0).crop().audit_key(), stored_[9].key());
  EXPECT_TRUE(resp.records(0).raw_response().empty());
  ASSERT_EQ(resp.missing_keys_size(), 1);
  EXPECT_EQ(resp.missing_keys(0), "no-such-key");
}

TEST_F(AuditRecordCacheTest, AWriteThroughThisBankIsSeenByTheNextCall) {
  AuditRecordCache cache(bank_.get(), 64 << 20);
  const std::string key = stored_[11].key();
  EXPECT_EQ(RawResponseOf(cache, key), stored_[11].raw_response);
  EXPECT_EQ(RawResponseOf(cache, key), stored_[11].raw_response);  // now a hit
  AuditRecord changed = stored_[11];
  changed.raw_response = "re-audited";
  ASSERT_TRUE(bank_->PutAudits({changed}, storage::ConflictPolicy::kReplace).ok());
  EXPECT_EQ(RawResponseOf(cache, key), "re-audited");
  // An audit that appears is found on the next call too (absent keys are not cached).
  AuditRecord added = storage::SampleAudit(4, 1);
  EXPECT_EQ(RawResponseOf(cache, added.key()), "<absent>");
  ASSERT_TRUE(bank_->CommitAudits({added}).ok());
  EXPECT_EQ(RawResponseOf(cache, added.key()), added.raw_response);
}

// Another Bank on the same files has its own connections, as another process does (`visa bank`
// commands, a second writer): its commit reaches the cache within a few change-stamp periods.
TEST_F(AuditRecordCacheTest, AWriteThroughAnotherBankIsSeenWithinAFewPeriods) {
  AuditRecordCache cache(bank_.get(), 64 << 20);
  const std::string key = stored_[42].key();
  EXPECT_EQ(RawResponseOf(cache, key), stored_[42].raw_response);
  EXPECT_EQ(RawResponseOf(cache, key), stored_[42].raw_response);
  ASSERT_EQ(cache.counters().hits, 1) << "the old record must be cached before the write";
  {
    auto other = storage::Bank::Open(dir_, storage::BankOptions());
    ASSERT_TRUE(other.ok()) << other.status().ToString();
    AuditRecord changed = stored_[42];
    changed.raw_response = "changed elsewhere";
    ASSERT_TRUE((*other)->PutAudits({changed}, storage::ConflictPolicy::kReplace).ok());
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  std::string seen = RawResponseOf(cache, key);
  while (seen != "changed elsewhere" && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    seen = RawResponseOf(cache, key);
  }
  EXPECT_EQ(seen, "changed elsewhere");
  EXPECT_GE(cache.counters().dropped, 1);
}

TEST_F(AuditRecordCacheTest, KeepsToItsBudgetAndStaysExact) {
  const int64_t budget = 3 * 8 * 1024;  // 8 KiB a shard: a handful of ~1.5 KB records
  AuditRecordCache cache(bank_.get(), budget);
  for (int round = 0; round < 3; ++round) {
    for (int i = 0; i + 16 <= kStored; i += 16) {
      std::vector<std::string> keys;
      for (int j = i; j < i + 16; ++j) keys.push_back(stored_[j].key());
      ASSERT_EQ(Cached(cache, keys), Direct(keys));
      ASSERT_LE(cache.counters().bytes, budget);
    }
  }
  EXPECT_GT(cache.counters().dropped, 0);
  AuditRecordCache none(bank_.get(), 0);
  std::vector<std::string> keys = {stored_[1].key(), stored_[2].key()};
  EXPECT_EQ(Cached(none, keys), Direct(keys));
  EXPECT_EQ(Cached(none, keys), Direct(keys));
  EXPECT_EQ(none.counters().hits, 0);
  EXPECT_EQ(none.counters().bytes, 0);
}

// Readers beside a writer that keeps re-auditing a few keys: every record read parses, is for
// the key asked, and is one of the versions written; once the writer is done, every reader
// sees the last version.
TEST_F(AuditRecordCacheTest, ConcurrentReadersSeeOnlyStoredVersions) {
  AuditRecordCache cache(bank_.get(), 64 << 20);
  constexpr int kHot = 8, kVersions = 40;
  std::atomic<bool> done{false}, bad{false};
  std::thread writer([&] {
    for (int v = 1; v <= kVersions; ++v) {
      std::vector<AuditRecord> batch;
      for (int i = 0; i < kHot; ++i) {
        AuditRecord a = stored_[i];
        a.raw_response = "version " + std::to_string(v);
        batch.push_back(a);
      }
      if (!bank_->PutAudits(batch, storage::ConflictPolicy::kReplace).ok()) bad = true;
    }
    done = true;
  });
  auto read_all = [&](std::vector<std::string>* texts) {
    std::vector<std::string> keys;
    for (int i = 0; i < kHot; ++i) keys.push_back(stored_[i].key());
    v1::BatchGetAuditsResponse resp;
    StatusOr<std::string> w = cache.BatchGetResponse(keys);
    if (!w.ok() || !resp.ParseFromString(*w) || resp.records_size() != kHot) return false;
    texts->clear();
    for (int i = 0; i < kHot; ++i) {
      if (resp.records(i).crop().audit_key() != keys[i]) return false;
      texts->push_back(resp.records(i).raw_response());
    }
    return true;
  };
  std::vector<std::thread> readers;
  for (int t = 0; t < 3; ++t) {
    readers.emplace_back([&] {
      std::vector<std::string> texts;
      while (!done) {
        if (!read_all(&texts)) {
          bad = true;
          continue;
        }
        for (int i = 0; i < kHot; ++i) {
          if (texts[i] != stored_[i].raw_response && texts[i].rfind("version ", 0) != 0) {
            bad = true;
          }
        }
      }
    });
  }
  writer.join();
  for (auto& r : readers) r.join();
  EXPECT_FALSE(bad);
  std::vector<std::string> texts;
  ASSERT_TRUE(read_all(&texts));
  for (const std::string& t : texts) EXPECT_EQ(t, "version " + std::to_string(kVersions));
}

}  // namespace
}  // namespace visa::server
