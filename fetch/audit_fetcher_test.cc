#include "fetch/audit_fetcher.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>

#include "core/record_json.h"
#include "fetch/bank_audit_source.h"

namespace visa::fetch {
namespace {

AuditRecord Rec(const std::string& key, ObjectClass cls) {
  AuditRecord r;
  r.crop.audit_key = key;
  r.crop.instance_token = key;
  r.crop.scene_token = "scene";
  r.crop.sample_token = "sample";
  r.status = AuditStatus::kValid;
  r.audit.cls = cls;
  r.audit.confidence = 0.9;
  r.audit.reliability = 0.8;
  r.model = "test";
  return r;
}

std::string TempDir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() /
           ("visa_fetch_" + name + "_" + std::to_string(getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d.string();
}

std::string WriteExport(const std::vector<AuditRecord>& recs) {
  std::string path = TempDir("jsonl") + "/audits.jsonl";
  std::ofstream f(path);
  for (const AuditRecord& r : recs) f << AuditRecordToJsonLine(r) << "\n";
  return path;
}

// Counts calls into a real source.
class CountingSource final : public AuditSource {
 public:
  CountingSource(std::unique_ptr<AuditSource> inner, std::atomic<int>* calls)
      : inner_(std::move(inner)), calls_(calls) {}
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override {
    ++*calls_;
    keys_ += keys.size();
    return inner_->BatchGet(keys, found);
  }
  std::unique_ptr<AuditSource> inner_;
  std::atomic<int>* calls_;
  size_t keys_ = 0;
};

TEST(JsonlAuditSourceTest, IndexesAnExportAndReadsOnDemand) {
  std::vector<AuditRecord> recs = {Rec("a", ObjectClass::kCar), Rec("b", ObjectClass::kBus),
                                   Rec("a", ObjectClass::kTruck)};  // a later "a" wins
  auto src = JsonlAuditSource::Open(WriteExport(recs));
  ASSERT_TRUE(src.ok()) << src.status().ToString();
  EXPECT_EQ((*src)->size(), 2u);
  std::vector<AuditRecord> found;
  ASSERT_TRUE((*src)->BatchGet({"a", "zzz", "b"}, &found).ok());
  ASSERT_EQ(found.size(), 2u);
  EXPECT_EQ(found[0], recs[2]);
  EXPECT_EQ(found[1], recs[1]);
}

// An instance's chosen audit may be one of its views: its key is "X#v2", asked for as "X".
TEST(AuditFetcherTest, AChosenViewIsFoundByItsInstanceKey) {
  AuditRecord view = Rec("inst#v2", ObjectClass::kBus);
  view.crop.instance_token = "inst";
  view.crop.instance_key = "inst";
  view.crop.view_rank = 2;
  auto src = JsonlAuditSource::Open(WriteExport({view, Rec("other", ObjectClass::kCar)}));
  ASSERT_TRUE(src.ok()) << src.status().ToString();
  AuditFetcher f(std::move(src).value());
  auto got = f.Fetch({"inst", "other", "absent"});
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  ASSERT_NE(got->Find("inst"), nullptr);
  EXPECT_EQ(got->Find("inst")->key(), "inst#v2");
  EXPECT_NE(got->Find("other"), nullptr);
  EXPECT_EQ(got->Find("absent"), nullptr);
}

TEST(JsonlAuditSourceTest, BadLinesAndMissingFilesAreNamed) {
  std::string path = TempDir("bad") + "/audits.jsonl";
  std::ofstream(path) << AuditRecordToJsonLine(Rec("a", ObjectClass::kCar)) << "\n{nope\n";
  auto src = JsonlAuditSource::Open(path);
  EXPECT_EQ(src.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(src.status().message().find(":2"), std::string::npos) << src.status().message();
  EXPECT_EQ(JsonlAuditSource::Open(path + ".absent").status().code(), StatusCode::kNotFound);
}

TEST(AuditFetcherTest, CachesFoundAndMissingKeys) {
  std::atomic<int> calls{0};
  auto src = JsonlAuditSource::Open(
      WriteExport({Rec("a", ObjectClass::kCar), Rec("b", ObjectClass::kBus)}));
  ASSERT_TRUE(src.ok());
  AuditFetcher f(std::make_unique<CountingSource>(std::move(src).value(), &calls));
  StatusOr<FrameAudits> one = f.Fetch({"a", "b", "none"});
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(one->size(), 2u);
  EXPECT_EQ(one->Find("b")->audit.cls, ObjectClass::kBus);
  EXPECT_EQ(one->Find("none"), nullptr);
  EXPECT_EQ(calls, 1);
  StatusOr<FrameAudits> two = f.Fetch({"b", "none", "a"});
  EXPECT_EQ(calls, 1);  // all from the cache, the absent key too
  EXPECT_EQ(two->Lookup()("a")->audit.cls, ObjectClass::kCar);
  FetcherStats s = f.stats();
  EXPECT_EQ(s.misses, 3);
  EXPECT_EQ(s.hits, 3);
}

TEST(AuditFetcherTest, EvictsTheLeastRecentlyUsed) {
  std::vector<AuditRecord> recs;
  for (int i = 0; i < 10; ++i) recs.push_back(Rec("k" + std::to_string(i), ObjectClass::kCar));
  std::atomic<int> calls{0};
  auto src = JsonlAuditSource::Open(WriteExport(recs));
  ASSERT_TRUE(src.ok());
  AuditFetcher f(std::make_unique<CountingSource>(std::move(src).value(), &calls),
                 {.cache_capacity = 3});
  ASSERT_TRUE(f.Fetch({"k0"}).ok());
  ASSERT_TRUE(f.Fetch({"k1"}).ok());
  ASSERT_TRUE(f.Fetch({"k2"}).ok());
  ASSERT_TRUE(f.Fetch({"k0"}).ok());  // k0 most recent; k1 is now the oldest
  ASSERT_TRUE(f.Fetch({"k3"}).ok());  // evicts k1
  EXPECT_EQ(f.stats().evictions, 1);
  int before = calls;
  ASSERT_TRUE(f.Fetch({"k0", "k2", "k3"}).ok());
  EXPECT_EQ(calls, before);
  ASSERT_TRUE(f.Fetch({"k1"}).ok());
  EXPECT_EQ(calls, before + 1);
}

TEST(AuditFetcherTest, PrefetchLoadsTheNextFramesInTheBackground) {
  std::vector<AuditRecord> recs;
  for (int i = 0; i < 40; ++i) recs.push_back(Rec("k" + std::to_string(i), ObjectClass::kCar));
  std::atomic<int> calls{0};
  auto src = JsonlAuditSource::Open(WriteExport(recs));
  ASSERT_TRUE(src.ok());
  AuditFetcher f(std::make_unique<CountingSource>(std::move(src).value(), &calls),
                 {.max_batch = 8});
  std::vector<std::string> next;
  for (int i = 0; i < 20; ++i) next.push_back("k" + std::to_string(i));
  f.Prefetch(next);
  f.WaitForPrefetches();
  EXPECT_EQ(f.stats().prefetched_keys, 20);
  EXPECT_EQ(calls, 3);  // 20 keys in batches of 8
  StatusOr<FrameAudits> a = f.Fetch(next);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->size(), 20u);
  EXPECT_EQ(f.stats().hits, 20);
  EXPECT_EQ(calls, 3);
}

// A source that gains records while it is read (a bank being generated), counting its calls.
// Its BatchGet runs `during_get` first, when set.
class GrowingSource final : public AuditSource {
 public:
  void Add(AuditRecord r) {
    MutexLock l(&mu_);
    by_key_.insert_or_assign(r.key(), std::move(r));
  }
  Status BatchGet(const std::vector<std::string>& keys, std::vector<AuditRecord>* found) override {
    if (during_get) during_get();
    MutexLock l(&mu_);
    ++calls;
    for (const std::string& k : keys) {
      auto it = by_key_.find(k);
      if (it != by_key_.end()) found->push_back(it->second);
    }
    return Status::Ok();
  }
  std::atomic<int> calls{0};
  std::function<void()> during_get;

 private:
  Mutex mu_;
  std::unordered_map<std::string, AuditRecord> by_key_ VISA_GUARDED_BY(mu_);
};

// A clock the test moves by hand.
struct HandClock {
  std::chrono::steady_clock::time_point t{std::chrono::hours(1)};
  std::function<std::chrono::steady_clock::time_point()> Fn() {
    return [this] { return t; };
  }
};

AuditRecord WithStatus(AuditRecord r, AuditStatus s) {
  r.status = s;
  return r;
}

TEST(AuditFetcherTest, AMissIsAskedForAgainAfterItsLifetime) {
  auto owned = std::make_unique<GrowingSource>();
  GrowingSource* src = owned.get();
  HandClock clock;
  AuditFetcher f(std::move(owned), {.miss_lifetime = std::chrono::seconds(30), .now = clock.Fn()});
  ASSERT_EQ(f.Fetch({"late"})->Find("late"), nullptr);
  src->Add(Rec("late", ObjectClass::kBus));  // audited after the first fetch
  clock.t += std::chrono::seconds(29);
  EXPECT_EQ(f.Fetch({"late"})->Find("late"), nullptr) << "a miss is cached for its lifetime";
  EXPECT_EQ(src->calls, 1);
  clock.t += std::chrono::seconds(1);
  StatusOr<FrameAudits> later = f.Fetch({"late"});
  ASSERT_TRUE(later.ok());
  ASSERT_NE(later->Find("late"), nullptr) << "past its lifetime the miss is asked again";
  EXPECT_EQ(later->Find("late")->audit.cls, ObjectClass::kBus);
  EXPECT_EQ(src->calls, 2);
  EXPECT_EQ(f.stats().expired, 1);
  // A valid record is kept however long it is held.
  clock.t += std::chrono::hours(24);
  EXPECT_NE(f.Fetch({"late"})->Find("late"), nullptr);
  EXPECT_EQ(src->calls, 2);
}

TEST(AuditFetcherTest, ARecordThatIsNotUsableExpiresLikeAMiss) {
  auto owned = std::make_unique<GrowingSource>();
  GrowingSource* src = owned.get();
  src->Add(WithStatus(Rec("inv", ObjectClass::kCar), AuditStatus::kInvalid));
  src->Add(WithStatus(Rec("fail", ObjectClass::kCar), AuditStatus::kFailed));
  src->Add(WithStatus(Rec("rep", ObjectClass::kCar), AuditStatus::kRepaired));
  HandClock clock;
  AuditFetcher f(std::move(owned), {.miss_lifetime = std::chrono::seconds(10), .now = clock.Fn()});
  ASSERT_TRUE(f.Fetch({"inv", "fail", "rep"}).ok());
  // The instance's next view is audited (the re-audit policy), the failed crop retried.
  src->Add(Rec("inv", ObjectClass::kBus));
  src->Add(Rec("fail", ObjectClass::kTruck));
  src->Add(Rec("rep", ObjectClass::kTrailer));
  EXPECT_EQ(f.Fetch({"inv"})->Find("inv")->status, AuditStatus::kInvalid);
  clock.t += std::chrono::seconds(10);
  StatusOr<FrameAudits> later = f.Fetch({"inv", "fail", "rep"});
  ASSERT_TRUE(later.ok());
  EXPECT_EQ(later->Find("inv")->audit.cls, ObjectClass::kBus);
  EXPECT_EQ(later->Find("fail")->audit.cls, ObjectClass::kTruck);
  EXPECT_EQ(later->Find("rep")->audit.cls, ObjectClass::kCar) << "a repaired record is kept";
}

TEST(AuditFetcherTest, RefreshDropsTheMissesAndWithRecordsEverything) {
  auto owned = std::make_unique<GrowingSource>();
  GrowingSource* src = owned.get();
  src->Add(Rec("kept", ObjectClass::kCar));
  AuditFetcher f(std::move(owned), {.miss_lifetime = std::chrono::steady_clock::duration::max()});
  ASSERT_TRUE(f.Fetch({"kept", "late"}).ok());
  src->Add(Rec("late", ObjectClass::kBus));
  src->Add(Rec("kept", ObjectClass::kTruck));  // an admin's replace, say
  EXPECT_EQ(f.Fetch({"late"})->Find("late"), nullptr) << "no lifetime: kept until a refresh";
  f.Refresh();
  StatusOr<FrameAudits> a = f.Fetch({"kept", "late"});
  ASSERT_TRUE(a.ok());
  ASSERT_NE(a->Find("late"), nullptr);
  EXPECT_EQ(a->Find("kept")->audit.cls, ObjectClass::kCar) << "Refresh() keeps valid records";
  EXPECT_EQ(src->calls, 2);
  f.Refresh(/*records=*/true);
  EXPECT_EQ(f.Fetch({"kept"})->Find("kept")->audit.cls, ObjectClass::kTruck);
}

TEST(AuditFetcherTest, PrefetchAsksAgainForAnExpiredMiss) {
  auto owned = std::make_unique<GrowingSource>();
  GrowingSource* src = owned.get();
  HandClock clock;
  AuditFetcher f(std::move(owned), {.miss_lifetime = std::chrono::seconds(5), .now = clock.Fn()});
  ASSERT_TRUE(f.Fetch({"k"}).ok());
  src->Add(Rec("k", ObjectClass::kBus));
  f.Prefetch({"k"});
  f.WaitForPrefetches();
  EXPECT_EQ(src->calls, 1) << "a fresh miss is not prefetched again";
  clock.t += std::chrono::seconds(5);
  f.Prefetch({"k"});
  f.WaitForPrefetches();
  EXPECT_EQ(src->calls, 2);
  EXPECT_NE(f.Fetch({"k"})->Find("k"), nullptr);
  EXPECT_EQ(src->calls, 2);
}

// A load that read before a Refresh answers its own caller, but is not trusted after it.
TEST(AuditFetcherTest, ALoadUnderWayDuringARefreshIsAskedAgainAfterIt) {
  auto owned = std::make_unique<GrowingSource>();
  GrowingSource* src = owned.get();
  AuditFetcher f(std::move(owned), {.miss_lifetime = std::chrono::steady_clock::duration::max()});
  src->during_get = [&] {
    src->during_get = nullptr;
    f.Refresh();  // lands while the load is in the source
  };
  EXPECT_EQ(f.Fetch({"k"})->Find("k"), nullptr);
  src->Add(Rec("k", ObjectClass::kBus));
  EXPECT_NE(f.Fetch({"k"})->Find("k"), nullptr);
  EXPECT_EQ(src->calls, 2);
}

TEST(BankAuditSourceTest, ReadsABankDirectory) {
  std::string dir = TempDir("bank");
  {
    storage::BankOptions o;
    o.create_shards = 3;
    auto bank = storage::Bank::Open(dir, o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    ASSERT_TRUE(
        (*bank)->CommitAudits({Rec("x", ObjectClass::kBus), Rec("y", ObjectClass::kCar)}).ok());
  }
  auto src = BankAuditSource::Open(dir);
  ASSERT_TRUE(src.ok()) << src.status().ToString();
  AuditFetcher f(std::move(src).value());
  StatusOr<FrameAudits> a = f.Fetch({"x", "y", "nope"});
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->size(), 2u);
  EXPECT_EQ(a->Find("x")->audit.cls, ObjectClass::kBus);
  EXPECT_EQ(BankAuditSource::Open(dir + "/absent").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace visa::fetch
