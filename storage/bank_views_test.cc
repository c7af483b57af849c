// Views of an instance in the bank: held views, the re-audit policy applied in the commit's
// transaction, reconciliation on a policy change, the chosen audit and the reads by instance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/view_key.h"
#include "storage/bank.h"
#include "storage/reaudit.h"
#include "storage/sample_records.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

using visa::testing::MakeTempDir;

// View `rank` of sample object `i` (view 0 is SampleCrop itself).
CropToEnqueue View(int64_t i, int rank) {
  CropRecord c = SampleCrop(1, i);
  std::string jpeg = SampleJpeg(1, i);
  if (rank >= 1) {
    c.instance_key = c.audit_key;
    c.audit_key = ViewKey(c.instance_key, rank);
    c.view_rank = rank;
    jpeg = SampleJpeg(100 + rank, i);  // another image
    c.image_hash = "";
  }
  return {c, jpeg};
}

AuditRecord AuditOf(const CropRecord& crop, AuditStatus status, double reliability) {
  AuditRecord a = SampleAudit(crop, 0);
  a.status = status;
  if (status == AuditStatus::kInvalid) {
    a.audit = CanonicalAudit{};
    a.error = "no JSON";
  } else {
    a.audit.reliability = reliability;
  }
  return a;
}

// Leases everything pending and returns the keys.
std::vector<std::string> LeaseKeys(Bank& bank) {
  auto l = bank.LeasePending(100, std::chrono::minutes(5));
  EXPECT_TRUE(l.ok()) << l.status().ToString();
  std::vector<std::string> keys;
  for (const LeasedCrop& c : *l) keys.push_back(c.crop.audit_key);
  std::sort(keys.begin(), keys.end());
  return keys;
}

TEST(ReauditRulesTest, ChooseAndRelease) {
  std::vector<ViewRow> rows = {
      {1, 0, 2, AuditStatus::kValid, 0.3, false},
      {2, 1, 2, AuditStatus::kRepaired, 0.3, false},
      {3, 2, 2, AuditStatus::kInvalid, std::nullopt, false},
      {4, 3, 4, std::nullopt, std::nullopt, false},
  };
  // Same reliability: the better-ranked view wins.
  EXPECT_EQ(ChooseView(rows), 0u);
  rows[1].reliability = 0.35;
  EXPECT_EQ(ChooseView(rows), 1u);
  ReauditPolicy p{true, 0.4, 8};
  EXPECT_EQ(ViewToRelease(rows, p), 3u);
  p.max_views = 3;
  EXPECT_EQ(ViewToRelease(rows, p), std::nullopt);
  p = {true, 0.3, 8};  // view 0 is usable at 0.3
  EXPECT_EQ(ViewToRelease(rows, p), std::nullopt);
  p.enabled = false;
  EXPECT_EQ(ViewToRelease(rows, {false, 0.9, 8}), std::nullopt);
  // None valid: view 0's record.
  std::vector<ViewRow> bad = {{1, 0, 3, AuditStatus::kFailed, std::nullopt, false},
                              {2, 1, 2, AuditStatus::kInvalid, std::nullopt, false}};
  EXPECT_EQ(ChooseView(bad), 0u);
  EXPECT_FALSE(
      ValidateReauditPolicy({true, 1.5, 3}, "--reaudit-below", "--reaudit-max-views").ok());
  Status s = ValidateReauditPolicy({true, 0.5, 9}, "--reaudit-below", "--reaudit-max-views");
  EXPECT_NE(s.message().find("--reaudit-max-views"), std::string::npos) << s.ToString();
}

// A valid audit whose reliability equals R exactly is usable: no re-audit at R, nor above it;
// just below R the next view is released.
TEST(ReauditRulesTest, AReliabilityExactlyAtTheThresholdIsUsable) {
  constexpr double kR = 0.4;
  const double below = std::nextafter(kR, 0.0), above = std::nextafter(kR, 1.0);
  for (AuditStatus st : {AuditStatus::kValid, AuditStatus::kRepaired}) {
    EXPECT_TRUE(UsableForPolicy(st, kR, kR));
    EXPECT_TRUE(UsableForPolicy(st, above, kR));
    EXPECT_FALSE(UsableForPolicy(st, below, kR));
  }
  EXPECT_FALSE(UsableForPolicy(AuditStatus::kInvalid, kR, kR));
  EXPECT_FALSE(UsableForPolicy(AuditStatus::kValid, std::nullopt, kR));
  // Edges of the range: R = 0 makes every valid audit usable, R = 1 only a reliability of 1.
  EXPECT_TRUE(UsableForPolicy(AuditStatus::kValid, 0.0, 0.0));
  EXPECT_TRUE(UsableForPolicy(AuditStatus::kValid, 1.0, 1.0));

  const ReauditPolicy p{true, kR, 8};
  auto rows_with = [](double view0_reliability) {
    constexpr int kDone = static_cast<int>(CropState::kDone);
    constexpr int kHeld = static_cast<int>(CropState::kHeld);
    return std::vector<ViewRow>{{1, 0, kDone, AuditStatus::kValid, view0_reliability, false},
                                {2, 1, kHeld, std::nullopt, std::nullopt, false}};
  };
  EXPECT_EQ(ViewToRelease(rows_with(kR), p), std::nullopt) << "re-audited at R exactly";
  EXPECT_EQ(ViewToRelease(rows_with(above), p), std::nullopt);
  EXPECT_EQ(ViewToRelease(rows_with(below), p), 1u);
  // A pending view k >= 1 of an instance usable at R exactly is held again.
  std::vector<ViewRow> pending = rows_with(kR);
  pending[1].state = static_cast<int>(CropState::kPending);
  EXPECT_EQ(ViewsToHold(pending, p), std::vector<size_t>{1});
  pending[0].reliability = below;
  EXPECT_TRUE(ViewsToHold(pending, p).empty());
}

TEST(BankViewsTest, ViewsAreHeldWithThePolicyOff) {
  auto bank = OpenTestBank(MakeTempDir("views_off"), 2);
  ASSERT_NE(bank, nullptr);
  std::vector<CropToEnqueue> all = {View(0, 0), View(0, 1), View(0, 2)};
  ASSERT_TRUE(bank->Enqueue(all, false).ok());
  auto counts = bank->CountsByState();
  EXPECT_EQ(counts->pending, 1);
  EXPECT_EQ(counts->held, 2);
  EXPECT_EQ(LeaseKeys(*bank), std::vector<std::string>{all[0].crop.audit_key});
  ASSERT_TRUE(bank->CommitAudits({AuditOf(all[0].crop, AuditStatus::kInvalid, 0)}).ok());
  EXPECT_TRUE(LeaseKeys(*bank).empty());  // off: no view is ever released
  EXPECT_EQ(bank->CountsByState()->held, 2);
  auto item = bank->GetItem(all[1].crop.audit_key);
  EXPECT_EQ(item->state, CropState::kHeld);
  EXPECT_EQ(CropStateName(item->state), "held");
}

TEST(BankViewsTest, CommitReleasesTheNextViewUntilOnePasses) {
  auto bank = OpenTestBank(MakeTempDir("views_on"), 3);
  ASSERT_NE(bank, nullptr);
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.4, 8}).ok());
  std::vector<CropToEnqueue> all = {View(0, 0), View(0, 1), View(0, 2),
                                    View(0, 3), View(1, 0), View(1, 1)};
  ASSERT_TRUE(bank->Enqueue(all, false).ok());
  const std::string x = all[0].crop.audit_key, y = all[4].crop.audit_key;
  // Round 1: only the views 0.
  std::vector<std::string> want = {x, y};
  std::sort(want.begin(), want.end());
  EXPECT_EQ(LeaseKeys(*bank), want);
  // x: low reliability -> view 1 released in the same commit; y: usable -> nothing.
  ASSERT_TRUE(bank->CommitAudits({AuditOf(all[0].crop, AuditStatus::kValid, 0.2),
                                  AuditOf(all[4].crop, AuditStatus::kValid, 0.9)})
                  .ok());
  EXPECT_EQ(LeaseKeys(*bank), std::vector<std::string>{ViewKey(x, 1)});
  // View 1 failed: view 2 comes next.
  ASSERT_TRUE(bank->MarkFailed(ViewKey(x, 1), "HTTP 500").ok());
  EXPECT_EQ(LeaseKeys(*bank), std::vector<std::string>{ViewKey(x, 2)});
  ASSERT_TRUE(bank->CommitAudits({AuditOf(all[2].crop, AuditStatus::kValid, 0.7)}).ok());
  EXPECT_TRUE(LeaseKeys(*bank).empty());  // passed: view 3 stays held
  EXPECT_EQ(bank->GetItem(ViewKey(x, 3))->state, CropState::kHeld);

  // The chosen audit: view 2 (most reliable valid); by instance key and in every read.
  auto chosen = bank->GetAudit(x);
  ASSERT_TRUE(chosen.ok()) << chosen.status().ToString();
  EXPECT_EQ(chosen->key(), ViewKey(x, 2));
  EXPECT_EQ(bank->GetAudit(ViewKey(x, 1))->status, AuditStatus::kFailed);
  EXPECT_EQ(bank->GetAudit(ViewKey(x, 0 + 2))->audit.reliability, 0.7);
  auto batch = bank->BatchGet({y, x, "nope"});
  ASSERT_EQ(batch->found.size(), 2u);
  EXPECT_EQ(batch->found[1].key(), ViewKey(x, 2));
  EXPECT_EQ(batch->missing, std::vector<std::string>{"nope"});
  auto page = bank->List({}, "", 10);
  ASSERT_EQ(page->records.size(), 2u);  // one per instance
  size_t idx = 99;
  auto views = bank->AuditsOfInstance(ViewKey(x, 1), &idx);
  ASSERT_EQ(views->size(), 3u);
  EXPECT_EQ((*views)[0].key(), x);
  EXPECT_EQ(idx, 2u);
  int n = 0;
  ASSERT_TRUE(bank->ForEachAudit({},
                                 [&](const AuditRecord&) {
                                   ++n;
                                   return Status::Ok();
                                 })
                  .ok());
  EXPECT_EQ(n, 2);
  ListFilter every;
  every.all_views = true;
  n = 0;
  ASSERT_TRUE(bank->ForEachAudit(every,
                                 [&](const AuditRecord&) {
                                   ++n;
                                   return Status::Ok();
                                 })
                  .ok());
  EXPECT_EQ(n, 4);
  EXPECT_EQ(*bank->CountAudits(), 4);
  // List pages every view too, a page at a time, each key its own row: x is view 0's audit
  // (not the instance's chosen view 2), as ForEachAudit gives it.
  std::vector<AuditRecord> scanned, paged;
  ASSERT_TRUE(bank->ForEachAudit(every,
                                 [&](const AuditRecord& r) {
                                   scanned.push_back(r);
                                   return Status::Ok();
                                 })
                  .ok());
  std::string token;
  do {
    auto p = bank->List(every, token, 1);
    ASSERT_TRUE(p.ok()) << p.status().ToString();
    ASSERT_LE(p->records.size(), 1u);
    for (const AuditRecord& r : p->records) paged.push_back(r);
    token = p->next_page_token;
  } while (!token.empty());
  ASSERT_EQ(paged.size(), scanned.size());
  for (size_t k = 0; k < paged.size(); ++k) {
    EXPECT_EQ(paged[k].key(), scanned[k].key()) << k;
    EXPECT_EQ(paged[k].status, scanned[k].status) << k;
  }
  auto x_row =
      std::find_if(paged.begin(), paged.end(), [&](const AuditRecord& r) { return r.key() == x; });
  ASSERT_NE(x_row, paged.end());
  EXPECT_EQ(x_row->crop.view_rank, 0);

  // Stats count the chosen one per instance, and the re-audits.
  auto st = bank->Stats();
  ASSERT_TRUE(st.ok());
  EXPECT_EQ(st->audited_instances, 2);
  EXPECT_EQ(st->reaudits.reaudited, 1);
  EXPECT_EQ(st->reaudits.extra_audits, 2);
  EXPECT_EQ(st->reaudits.chosen_not_view0, 1);
  EXPECT_EQ(st->reaudits.held, 2);  // x#v3 and y#v1
}

TEST(BankViewsTest, ReconcileOnPolicyChangeMatchesAnUninterruptedRun) {
  const std::string dir = MakeTempDir("views_reconcile");
  std::vector<CropToEnqueue> all = {View(0, 0), View(0, 1), View(0, 2)};
  {
    auto bank = OpenTestBank(dir, 2);
    ASSERT_NE(bank, nullptr);
    ASSERT_TRUE(bank->Enqueue(all, false).ok());
    LeaseKeys(*bank);
    // Audited with the policy off: nothing released.
    ASSERT_TRUE(bank->CommitAudits({AuditOf(all[0].crop, AuditStatus::kValid, 0.3)}).ok());
    EXPECT_EQ(bank->CountsByState()->held, 2);
  }
  auto bank = OpenTestBank(dir);
  ASSERT_NE(bank, nullptr);
  // A run with R = 0.4 starts: view 1 is due at once.
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.4, 8}).ok());
  EXPECT_EQ(bank->CountsByState()->pending, 1);
  EXPECT_EQ(bank->GetItem(ViewKey(all[0].crop.audit_key, 1))->state, CropState::kPending);
  // A resume with R = 0.25 (view 0 passes now) holds it again, as that run would never have.
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.25, 8}).ok());
  EXPECT_EQ(bank->CountsByState()->pending, 0);
  EXPECT_EQ(bank->CountsByState()->held, 2);
  // max_views = 1 (view 0 only) with a high R: nothing either.
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.9, 1}).ok());
  EXPECT_EQ(bank->CountsByState()->pending, 0);
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.9, 2}).ok());
  EXPECT_EQ(bank->CountsByState()->pending, 1);
  // Off again: held.
  ASSERT_TRUE(bank->SetReauditPolicy({}).ok());
  EXPECT_EQ(bank->CountsByState()->held, 2);
}

TEST(BankViewsTest, RetryFailedHoldsViewsAndChoosesAgain) {
  auto bank = OpenTestBank(MakeTempDir("views_retry"), 1);
  ASSERT_NE(bank, nullptr);
  ASSERT_TRUE(bank->SetReauditPolicy({true, 0.4, 8}).ok());
  std::vector<CropToEnqueue> all = {View(0, 0), View(0, 1)};
  const std::string x = all[0].crop.audit_key;
  ASSERT_TRUE(bank->Enqueue(all, false).ok());
  LeaseKeys(*bank);
  ASSERT_TRUE(bank->MarkFailed(x, "HTTP 500").ok());
  EXPECT_EQ(bank->GetAudit(x)->status, AuditStatus::kFailed);  // the only audit so far
  EXPECT_EQ(LeaseKeys(*bank), std::vector<std::string>{ViewKey(x, 1)});
  ASSERT_TRUE(bank->MarkFailed(ViewKey(x, 1), "HTTP 500").ok());
  EXPECT_EQ(*bank->RetryFailed(), 2);
  // View 0 pending again, view 1 held until view 0's new audit says so.
  EXPECT_EQ(bank->GetItem(ViewKey(x, 1))->state, CropState::kHeld);
  EXPECT_EQ(bank->GetAudit(x).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(LeaseKeys(*bank), std::vector<std::string>{x});
  ASSERT_TRUE(bank->CommitAudits({AuditOf(all[0].crop, AuditStatus::kValid, 0.8)}).ok());
  EXPECT_EQ(bank->GetAudit(x)->key(), x);
  EXPECT_TRUE(LeaseKeys(*bank).empty());
}

TEST(BankViewsTest, ImportOfViewsChoosesAndMergeCopiesEveryView) {
  auto bank = OpenTestBank(MakeTempDir("views_import"), 2);
  ASSERT_NE(bank, nullptr);
  CropRecord v0 = View(3, 0).crop, v1 = View(3, 1).crop;
  // A view audited before view 0 is known: it is the instance's audit for now.
  ASSERT_TRUE(bank->PutAudits({AuditOf(v1, AuditStatus::kValid, 0.5)},
                              ConflictPolicy::kPreferValidThenNewer)
                  .ok());
  EXPECT_EQ(bank->GetAudit(v0.audit_key)->key(), v1.audit_key);
  // View 0, valid but less reliable: view 1 stays chosen; more reliable: view 0.
  ASSERT_TRUE(bank->CommitAudits({AuditOf(v0, AuditStatus::kValid, 0.4)}).ok());
  EXPECT_EQ(bank->GetAudit(v0.audit_key)->key(), v1.audit_key);
  ASSERT_TRUE(bank->CommitAudits({AuditOf(v0, AuditStatus::kValid, 0.6)}).ok());
  EXPECT_EQ(bank->GetAudit(v0.audit_key)->key(), v0.audit_key);
}

}  // namespace
}  // namespace visa::storage
