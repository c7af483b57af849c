// The crop queue: enqueue outcomes, leases, expiry, release, failure, retry, resume.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "core/record_json.h"
#include "core/shard.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

using visa::testing::MakeTempDir;

struct FakeClock {
  int64_t now = 1'700'000'000'000;
};

std::unique_ptr<Bank> OpenWithClock(const std::string& dir, uint32_t shards, FakeClock* clock) {
  BankOptions o;
  o.create_shards = shards;
  o.now_ms = [clock] { return clock->now; };
  return OpenTestBank(dir, o);
}

std::vector<CropToEnqueue> Crops(int first, int n, uint64_t seed = 1) {
  std::vector<CropToEnqueue> v;
  for (int i = first; i < first + n; ++i) v.push_back({SampleCrop(seed, i), SampleJpeg(seed, i)});
  return v;
}

// View `rank` of `instance`'s instance: crop `i`'s record and image under the view's key.
CropToEnqueue ViewOf(const CropToEnqueue& instance, int i, int rank) {
  CropToEnqueue view = Crops(i, 1)[0];
  view.crop.view_rank = rank;
  view.crop.instance_key = instance.crop.audit_key;
  view.crop.audit_key = instance.crop.audit_key + "#v" + std::to_string(rank);
  return view;
}

TEST(BankQueueTest, EnqueueOutcomes) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_enqueue"), 3, &clock);
  auto first = bank->Enqueue(Crops(0, 10), false);
  ASSERT_TRUE(first.ok());
  for (const auto& r : *first) EXPECT_EQ(r.outcome, EnqueueOutcome::kAccepted);

  // The same crops again: no-ops.
  auto again = bank->Enqueue(Crops(0, 10), false);
  for (const auto& r : *again) EXPECT_EQ(r.outcome, EnqueueOutcome::kAlreadyKnown);

  // Same key, different image: ALREADY_EXISTS unless replacing.
  CropToEnqueue other = {SampleCrop(1, 4), SampleJpeg(99, 4)};
  other.crop.image_hash = "";
  auto clash = bank->Enqueue({other}, false);
  ASSERT_EQ((*clash)[0].outcome, EnqueueOutcome::kRejected);
  EXPECT_EQ((*clash)[0].status.code(), StatusCode::kAlreadyExists);
  EXPECT_NE((*clash)[0].status.message().find("replace"), std::string::npos);
  auto replaced = bank->Enqueue({other}, true);
  EXPECT_EQ((*replaced)[0].outcome, EnqueueOutcome::kReplaced);

  // Bad input, each naming the field; good crops in the same batch still go in.
  std::vector<CropToEnqueue> bad = Crops(20, 5);
  bad[0].crop.audit_key = "";
  bad[1].jpeg = "";
  bad[2].jpeg = "GIF89a....";
  bad[3].crop.image_hash = "0000000000000000";
  auto mixed = bank->Enqueue(bad, false);
  ASSERT_TRUE(mixed.ok());
  EXPECT_EQ((*mixed)[0].status.message(), "crops[0].crop.audit_key: empty");
  EXPECT_EQ((*mixed)[1].status.message(), "crops[1].jpeg: empty");
  EXPECT_NE((*mixed)[2].status.message().find("crops[2].jpeg: neither a JPEG nor a PNG"),
            std::string::npos);
  EXPECT_NE((*mixed)[3].status.message().find("crops[3].crop.image_hash"), std::string::npos);
  for (int i = 0; i < 4; ++i) EXPECT_EQ((*mixed)[i].status.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*mixed)[4].outcome, EnqueueOutcome::kAccepted);
  EXPECT_EQ(bank->CountsByState()->pending, 11);
}

TEST(BankQueueTest, HigherPriorityIsLeasedFirstThenEnqueueOrder) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_priority"), 1, &clock);
  std::vector<CropToEnqueue> crops = Crops(0, 9);
  for (int i = 0; i < 9; ++i) crops[i].crop.priority = i % 3 == 2 ? 5 : (i % 3 == 1 ? 1 : 0);
  ASSERT_TRUE(bank->Enqueue(crops, false).ok());
  std::vector<std::string> order;
  for (int round = 0; round < 3; ++round) {
    auto leased = bank->LeasePending(3, std::chrono::seconds(60));
    ASSERT_TRUE(leased.ok()) << leased.status().ToString();
    for (const LeasedCrop& c : *leased) order.push_back(c.crop.audit_key);
  }
  std::vector<std::string> want;
  for (int p : {5, 1, 0}) {
    for (int i = 0; i < 9; ++i) {
      if (crops[i].crop.priority == p) want.push_back(crops[i].crop.audit_key);
    }
  }
  EXPECT_EQ(order, want);
}

TEST(BankQueueTest, AViewIsStoredInItsInstancesShardWithItsFields) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_views"), 7, &clock);
  std::vector<CropToEnqueue> crops = Crops(0, 1);
  CropToEnqueue view = ViewOf(crops[0], 1, 2);
  crops.push_back(view);
  CropToEnqueue bad = Crops(2, 1)[0];
  bad.crop.view_rank = 1;  // no instance named
  crops.push_back(bad);
  auto r = bank->Enqueue(crops, false);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ((*r)[0].outcome, EnqueueOutcome::kAccepted);
  EXPECT_EQ((*r)[1].outcome, EnqueueOutcome::kAccepted);
  EXPECT_EQ((*r)[2].outcome, EnqueueOutcome::kRejected);
  EXPECT_NE((*r)[2].status.message().find("instance_key"), std::string::npos)
      << (*r)[2].status.message();
  EXPECT_EQ(ShardOfAuditKey(view.crop.audit_key, 7), ShardOf(crops[0].crop.audit_key, 7));
  // The view is held (the re-audit policy is off): only view 0 leases.
  auto leased = bank->LeasePending(10, std::chrono::seconds(60));
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 1u);
  EXPECT_EQ((*leased)[0].crop.view_rank, 0);
  EXPECT_EQ(bank->GetItem(view.crop.audit_key)->state, CropState::kHeld);
  // With the policy on, view 0's failure releases it, and it leases with its fields.
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.5, 8}).ok());
  ASSERT_TRUE(bank->MarkFailed(crops[0].crop.audit_key, "HTTP 400").ok());
  leased = bank->LeasePending(10, std::chrono::seconds(60));
  ASSERT_EQ(leased->size(), 1u);
  EXPECT_EQ((*leased)[0].crop, view.crop);
  EXPECT_EQ((*leased)[0].jpeg, view.jpeg);
}

TEST(BankQueueTest, APngCropIsStoredAndLeasedBackByteForByte) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_png"), 2, &clock);
  const std::string png = std::string("\x89PNG\r\n\x1A\n", 8) + "rest of a PNG file";
  CropToEnqueue c = {SampleCrop(3, 1), png};
  c.crop.image_hash = "";
  auto r = bank->Enqueue({c}, false);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ((*r)[0].outcome, EnqueueOutcome::kAccepted) << (*r)[0].status.ToString();
  auto leased = bank->LeasePending(4, std::chrono::seconds(60));
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 1u);
  EXPECT_EQ((*leased)[0].jpeg, png);
}

TEST(BankQueueTest, LeaseCommitAndTheJpegTravel) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_lease"), 4, &clock);
  ASSERT_TRUE(bank->Enqueue(Crops(0, 40), false).ok());
  auto leased = bank->LeasePending(16, std::chrono::seconds(60));
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 16u);
  std::set<std::string> keys;
  std::map<uint32_t, int> per_shard;
  for (const LeasedCrop& c : *leased) {
    keys.insert(c.crop.audit_key);
    ++per_shard[ShardOf(c.crop.audit_key, 4)];
    EXPECT_EQ(c.attempts, 1);
    EXPECT_EQ(c.lease_expiry_unix_ms, clock.now + 60000);
    EXPECT_EQ(c.created_unix_ms, clock.now);
    EXPECT_EQ(Hex64(Fnv1a64(c.jpeg)), c.crop.image_hash);
  }
  EXPECT_EQ(keys.size(), 16u);
  EXPECT_EQ(per_shard.size(), 4u) << "every shard must give crops";
  auto counts = bank->CountsByState();
  EXPECT_EQ(counts->leased, 16);
  EXPECT_EQ(counts->pending, 24);

  // A second lease never hands out the same crops.
  auto more = bank->LeasePending(100, std::chrono::seconds(60));
  ASSERT_EQ(more->size(), 24u);
  for (const auto& c : *more) EXPECT_FALSE(keys.count(c.crop.audit_key));
  EXPECT_TRUE(bank->LeasePending(5, std::chrono::seconds(60))->empty());

  // Commit: the audit is stored and the crop is done, with its JPEG dropped.
  std::vector<AuditRecord> audits;
  for (const auto& c : *leased) {
    AuditRecord r;
    r.crop = c.crop;
    r.status = AuditStatus::kValid;
    r.audit.cls = ObjectClass::kCar;
    r.attempts = c.attempts;
    r.created_unix_ms = c.created_unix_ms;
    audits.push_back(r);
  }
  ASSERT_TRUE(bank->CommitAudits(audits).ok());
  counts = bank->CountsByState();
  EXPECT_EQ(counts->done, 16);
  EXPECT_EQ(counts->leased, 24);
  EXPECT_EQ(*bank->GetAudit(audits[0].key()), audits[0]);
  EXPECT_FALSE(bank->GetItem(audits[0].key())->has_image);

  EXPECT_EQ(bank->LeasePending(0, std::chrono::seconds(1)).status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(bank->LeasePending(1, std::chrono::milliseconds(0)).status().code(),
            StatusCode::kInvalidArgument);
}

TEST(BankQueueTest, LeasesRotateAcrossShardsFairly) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_fair"), 4, &clock);
  ASSERT_TRUE(bank->Enqueue(Crops(0, 400), false).ok());
  std::map<uint32_t, int> per_shard;
  for (int round = 0; round < 20; ++round) {
    auto got = bank->LeasePending(3, std::chrono::seconds(60));  // fewer than the shards
    ASSERT_EQ(got->size(), 3u);
    for (const auto& c : *got) ++per_shard[ShardOf(c.crop.audit_key, 4)];
  }
  ASSERT_EQ(per_shard.size(), 4u);
  for (auto [shard, n] : per_shard) EXPECT_EQ(n, 15) << "shard " << shard;
}

TEST(BankQueueTest, ExpiredLeasesReturnOnOpenAndOnDemand) {
  FakeClock clock;
  std::string dir = MakeTempDir("queue_expire");
  {
    auto bank = OpenWithClock(dir, 2, &clock);
    ASSERT_TRUE(bank->Enqueue(Crops(0, 10), false).ok());
    ASSERT_EQ(bank->LeasePending(6, std::chrono::seconds(30))->size(), 6u);
    clock.now += 10'000;
    EXPECT_EQ(*bank->ExpireLeases(), 0);  // not yet
    clock.now += 25'000;
    EXPECT_EQ(*bank->ExpireLeases(), 6);
    EXPECT_EQ(bank->CountsByState()->pending, 10);
    ASSERT_EQ(bank->LeasePending(4, std::chrono::seconds(30))->size(), 4u);
  }  // the "server" dies with 4 leases out
  clock.now += 60'000;
  auto bank = OpenWithClock(dir, 2, &clock);
  auto counts = bank->CountsByState();
  EXPECT_EQ(counts->pending, 10);
  EXPECT_EQ(counts->leased, 0);
  // Attempts count every lease.
  auto again = bank->LeasePending(10, std::chrono::seconds(30));
  int max_attempts = 0;
  for (const auto& c : *again) max_attempts = std::max(max_attempts, c.attempts);
  EXPECT_EQ(max_attempts, 3);
}

TEST(BankQueueTest, ReleaseAllLeasesReturnsUnexpiredLeasesToo) {
  FakeClock clock;
  std::string dir = MakeTempDir("queue_release_all");
  {
    auto bank = OpenWithClock(dir, 2, &clock);
    ASSERT_TRUE(bank->Enqueue(Crops(0, 10), false).ok());
    ASSERT_EQ(bank->LeasePending(7, std::chrono::minutes(5))->size(), 7u);
  }  // killed with 7 leases that expire in 5 minutes
  auto bank = OpenWithClock(dir, 2, &clock);
  EXPECT_EQ(bank->CountsByState()->leased, 7);  // not expired: still leased on open
  EXPECT_EQ(*bank->ReleaseAllLeases(), 7);
  auto counts = bank->CountsByState();
  EXPECT_EQ(counts->pending, 10);
  EXPECT_EQ(counts->leased, 0);
  EXPECT_EQ(*bank->ReleaseAllLeases(), 0);
}

TEST(BankQueueTest, ReleaseFailAndRetry) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_fail"), 2, &clock);
  ASSERT_TRUE(bank->Enqueue(Crops(0, 3), false).ok());
  auto leased = bank->LeasePending(3, std::chrono::seconds(30));
  ASSERT_EQ(leased->size(), 3u);
  const std::string a = (*leased)[0].crop.audit_key, b = (*leased)[1].crop.audit_key;
  ASSERT_TRUE(bank->ReleaseLease(a, "HTTP 503").ok());
  auto item = bank->GetItem(a);
  EXPECT_EQ(item->state, CropState::kPending);
  EXPECT_EQ(item->last_error, "HTTP 503");
  EXPECT_EQ(item->attempts, 1);
  EXPECT_EQ(bank->ReleaseLease(a, "").code(), StatusCode::kFailedPrecondition);  // not leased
  EXPECT_EQ(bank->ReleaseLease("nope", "").code(), StatusCode::kNotFound);

  ASSERT_TRUE(bank->MarkFailed(b, "attempts exhausted: HTTP 500").ok());
  EXPECT_EQ(bank->GetItem(b)->state, CropState::kFailed);
  EXPECT_EQ(bank->CountsByState()->failed, 1);
  // A failed crop has its record: status failed, the reason, the queued crop.
  StatusOr<AuditRecord> failed = bank->GetAudit(b);
  ASSERT_TRUE(failed.ok()) << failed.status().ToString();
  EXPECT_EQ(failed->status, AuditStatus::kFailed);
  EXPECT_EQ(failed->error, "attempts exhausted: HTTP 500");
  EXPECT_EQ(failed->crop, (*leased)[1].crop);
  EXPECT_EQ(failed->attempts, 1);
  EXPECT_GT(failed->completed_unix_ms, 0);
  EXPECT_EQ(*bank->CountAudits(), 1);
  EXPECT_EQ(*bank->RetryFailed(), 1);
  item = bank->GetItem(b);
  EXPECT_EQ(item->state, CropState::kPending);
  EXPECT_EQ(item->attempts, 0);
  EXPECT_TRUE(item->has_image);
  EXPECT_FALSE(item->has_audit) << "a requeued crop keeps no failure record";
  EXPECT_EQ(bank->GetAudit(b).status().code(), StatusCode::kNotFound);

  // The worker's form carries what it knows of the failure; a non-failure is refused.
  auto again = bank->LeasePending(1, std::chrono::seconds(1));
  ASSERT_EQ(again->size(), 1u);
  AuditRecord f;
  f.crop = (*again)[0].crop;
  f.status = AuditStatus::kFailed;
  f.error = "HTTP 400 from http://127.0.0.1:1/v1: context too long";
  f.endpoint = "http://127.0.0.1:1/v1";
  f.model = "m";
  f.completed_unix_ms = 1234;
  AuditRecord not_failed = f;
  not_failed.status = AuditStatus::kInvalid;
  EXPECT_EQ(bank->MarkFailed(not_failed).code(), StatusCode::kInvalidArgument);
  ASSERT_TRUE(bank->MarkFailed(f).ok());
  StatusOr<AuditRecord> got = bank->GetAudit(f.key());
  ASSERT_TRUE(got.ok());
  EXPECT_EQ(got->endpoint, f.endpoint);
  EXPECT_EQ(got->error, f.error);
  EXPECT_EQ(got->completed_unix_ms, 1234);
  EXPECT_EQ(bank->GetItem(f.key())->state, CropState::kFailed);

  AuditRecord done;
  done.crop = (*leased)[2].crop;
  ASSERT_TRUE(bank->CommitAudits({done}).ok());
  EXPECT_EQ(bank->MarkFailed(done.key(), "late").code(), StatusCode::kFailedPrecondition);
  // A pending crop is NOT_FOUND as an audit.
  const std::string pending = f.key() == a ? b : a;
  EXPECT_EQ(bank->GetItem(pending)->state, CropState::kPending);
  EXPECT_EQ(bank->GetAudit(pending).status().code(), StatusCode::kNotFound);
}

TEST(BankQueueTest, ReplacingADoneCropRequeuesItWithoutTheOldAudit) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_replace"), 1, &clock);
  ASSERT_TRUE(bank->Enqueue(Crops(0, 1), false).ok());
  ASSERT_TRUE(bank->CommitAudits({SampleAudit(1, 0)}).ok());
  CropToEnqueue fresh = {SampleCrop(1, 0), SampleJpeg(5, 0)};
  fresh.crop.image_hash = "";
  auto r = bank->Enqueue({fresh}, true);
  EXPECT_EQ((*r)[0].outcome, EnqueueOutcome::kReplaced);
  EXPECT_EQ(bank->GetAudit(fresh.crop.audit_key).status().code(), StatusCode::kNotFound);
  auto leased = bank->LeasePending(1, std::chrono::seconds(1));
  ASSERT_EQ(leased->size(), 1u);
  EXPECT_EQ((*leased)[0].jpeg, fresh.jpeg);
}

// A replace while the key is leased (an admin's SubmitCrops with replace during the request):
// the worker's commit of the old image's answer is fenced by the lease, so it is dropped as
// stale and the bank keeps the new image queued; a release or failure of the old lease leaves
// the new one alone. The same for a view of an instance being re-audited.
TEST(BankQueueTest, ACommitFencedByTheLeaseDropsTheAnswerOfACropReplacedMeanwhile) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_fence"), 2, &clock);
  std::vector<CropToEnqueue> crops = Crops(0, 1);
  const CropToEnqueue view = ViewOf(crops[0], 1, 1);
  crops.push_back(view);
  ASSERT_TRUE(bank->Enqueue(crops, false).ok());
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.5, 8}).ok());
  auto first = bank->LeasePending(1, std::chrono::seconds(60));
  ASSERT_EQ(first->size(), 1u);
  ASSERT_TRUE(bank->MarkFailed((*first)[0].crop.audit_key, "HTTP 400").ok());

  for (const CropToEnqueue& old : {crops[0], view}) {
    const std::string& key = old.crop.audit_key;
    SCOPED_TRACE(key);
    if (old.crop.view_rank == 0) {
      ASSERT_EQ(*bank->RetryFailed(), 1);  // leasable again
    }
    auto leased = bank->LeasePending(1, std::chrono::seconds(60));
    ASSERT_EQ(leased->size(), 1u);
    ASSERT_EQ((*leased)[0].crop.audit_key, key);
    AuditRecord stale_answer = SampleAudit((*leased)[0].crop, 0);
    AuditRecord stale_failure = stale_answer;
    stale_failure.status = AuditStatus::kFailed;
    stale_failure.error = "HTTP 400";

    CropToEnqueue fresh = old;
    fresh.jpeg = SampleJpeg(77, old.crop.view_rank);
    fresh.crop.image_hash = "";
    auto r = bank->Enqueue({fresh}, /*replace=*/true);
    ASSERT_EQ((*r)[0].outcome, EnqueueOutcome::kReplaced) << (*r)[0].status.ToString();
    const std::string fresh_hash = Hex64(Fnv1a64(fresh.jpeg));

    StatusOr<PutReport> dropped = bank->CommitLeased({stale_answer});
    ASSERT_TRUE(dropped.ok()) << dropped.status().ToString();
    EXPECT_EQ(dropped->inserted, 0);
    EXPECT_EQ(dropped->stale, std::vector<std::string>{key});
    EXPECT_EQ(bank->GetItem(key)->has_audit, false);
    EXPECT_EQ(bank->GetItem(key)->state, CropState::kPending) << "queued again";

    auto again = bank->LeasePending(1, std::chrono::seconds(60));
    ASSERT_EQ(again->size(), 1u);
    EXPECT_EQ((*again)[0].jpeg, fresh.jpeg);
    EXPECT_EQ((*again)[0].crop.image_hash, fresh_hash);
    Status release = bank->ReleaseLease(key, "HTTP 500", false, old.crop.image_hash);
    EXPECT_EQ(release.code(), StatusCode::kFailedPrecondition);
    EXPECT_NE(release.message().find("replaced"), std::string::npos) << release.message();
    EXPECT_EQ(bank->MarkFailed(stale_failure).code(), StatusCode::kFailedPrecondition);
    EXPECT_EQ(bank->GetItem(key)->state, CropState::kLeased) << "the new lease is left alone";

    AuditRecord answer = SampleAudit((*again)[0].crop, 0);
    answer.audit.reliability = 0.1;  // view 0 below the policy's 0.5: view 1 is due
    StatusOr<PutReport> stored = bank->CommitLeased({answer});
    ASSERT_TRUE(stored.ok()) << stored.status().ToString();
    EXPECT_EQ(stored->inserted, 1);
    EXPECT_TRUE(stored->stale.empty());
    EXPECT_EQ(bank->GetAudit(key)->crop.image_hash, fresh_hash);
    // Done now: a second answer for the same lease is stale too, and changes nothing.
    EXPECT_EQ(bank->CommitLeased({stale_answer})->stale.size(), 1u);
    EXPECT_EQ(bank->GetAudit(key)->crop.image_hash, fresh_hash);
  }
}

// A file-backed crop (store_image false): its bytes are checked as any crop's, its record is
// queued, and no image row is written, so it leases with no bytes; a replace that makes a
// stored crop file-backed drops the old bytes.
TEST(BankQueueTest, AFileBackedCropIsQueuedAndLeasedWithoutItsBytes) {
  FakeClock clock;
  auto bank = OpenWithClock(MakeTempDir("queue_file_backed"), 2, &clock);
  std::vector<CropToEnqueue> crops = Crops(0, 3);
  for (CropToEnqueue& c : crops) c.store_image = false;
  crops[2].crop.image_hash = "0000000000000000";  // still checked against the bytes
  auto r = bank->Enqueue(crops, false);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ((*r)[0].outcome, EnqueueOutcome::kAccepted);
  EXPECT_EQ((*r)[1].outcome, EnqueueOutcome::kAccepted);
  EXPECT_NE((*r)[2].status.message().find("crops[2].crop.image_hash"), std::string::npos);
  EXPECT_FALSE(bank->GetItem(crops[0].crop.audit_key)->has_image);
  auto leased = bank->LeasePending(8, std::chrono::seconds(60));
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 2u);
  std::map<std::string, std::string> hashes = {
      {crops[0].crop.audit_key, Hex64(Fnv1a64(crops[0].jpeg))},
      {crops[1].crop.audit_key, Hex64(Fnv1a64(crops[1].jpeg))}};
  for (const LeasedCrop& c : *leased) {
    EXPECT_TRUE(c.jpeg.empty()) << c.crop.audit_key;
    EXPECT_EQ(c.crop.image_hash, hashes[c.crop.audit_key]);
  }
  ASSERT_TRUE(bank->CommitAudits({SampleAudit(1, 0)}).ok());
  EXPECT_EQ(bank->GetItem(crops[0].crop.audit_key)->state, CropState::kDone);

  // A stored crop replaced by a file-backed one loses its stored bytes.
  ASSERT_TRUE(bank->Enqueue(Crops(5, 1), false).ok());
  EXPECT_TRUE(bank->GetItem(SampleCrop(1, 5).audit_key)->has_image);
  CropToEnqueue fresh = {SampleCrop(1, 5), SampleJpeg(7, 5), false};
  fresh.crop.image_hash = "";
  auto re = bank->Enqueue({fresh}, true);
  ASSERT_TRUE(re.ok());
  EXPECT_EQ((*re)[0].outcome, EnqueueOutcome::kReplaced);
  EXPECT_FALSE(bank->GetItem(fresh.crop.audit_key)->has_image);
  auto again = bank->LeasePending(8, std::chrono::seconds(60));
  ASSERT_EQ(again->size(), 1u);
  EXPECT_TRUE((*again)[0].jpeg.empty());
  EXPECT_EQ((*again)[0].crop.image_hash, Hex64(Fnv1a64(fresh.jpeg)));
}

}  // namespace
}  // namespace visa::storage
