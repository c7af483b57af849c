// JSONL export/import round trips and merges of real banks.
#include "storage/bank_jsonl.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <sstream>

#include "core/record_json.h"
#include "storage/bank_merge.h"
#include "storage/sample_records.h"
#include "storage/spoiled_record.h"
#include "storage/test_bank.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

using visa::testing::MakeTempDir;

std::string Export(const Bank& b) {
  std::ostringstream out;
  auto n = ExportJsonl(b, out, {});
  EXPECT_TRUE(n.ok()) << n.status().ToString();
  return out.str();
}

std::vector<AuditRecord> Samples(int first, int n, uint64_t seed = 1) {
  std::vector<AuditRecord> v;
  for (int i = first; i < first + n; ++i) v.push_back(SampleAudit(seed, i));
  return v;
}

TEST(BankJsonlTest, ExportImportExportIsIdenticalAcrossShardCounts) {
  std::string root = MakeTempDir("jsonl_roundtrip");
  auto a = OpenTestBank(root + "/a", 3);
  std::vector<AuditRecord> recs = Samples(0, 700);
  recs[1].audit = CanonicalAudit{};  // every field invalid
  recs[2].raw_response = "line\nbreaks\tand \"quotes\" \xc3\xa9";
  ASSERT_TRUE(a->CommitAudits(recs).ok());
  std::string first = Export(*a);
  EXPECT_EQ(std::count(first.begin(), first.end(), '\n'), 700);

  auto b = OpenTestBank(root + "/b", 7);
  std::istringstream in(first);
  auto rep = ImportJsonl(*b, in, {});
  ASSERT_TRUE(rep.ok()) << rep.status().ToString();
  EXPECT_EQ(rep->lines, 700);
  EXPECT_EQ(rep->put.inserted, 700);
  std::string second = Export(*b);
  EXPECT_EQ(first, second);
  // Importing again changes nothing.
  std::istringstream again(first);
  auto rep2 = ImportJsonl(*b, again, {});
  EXPECT_EQ(rep2->put.kept_existing, 700);
  EXPECT_EQ(Export(*b), first);
  // Every record reads back equal.
  for (const AuditRecord& r : recs) EXPECT_EQ(*b->GetAudit(r.key()), r);
}

TEST(BankJsonlTest, ExportIsInKeyOrderAndFilters) {
  auto a = OpenTestBank(MakeTempDir("jsonl_order"), 4);
  ASSERT_TRUE(a->CommitAudits(Samples(0, 300)).ok());
  std::istringstream lines(Export(*a));
  std::string line, last;
  while (std::getline(lines, line)) {
    auto r = AuditRecordFromJsonLine(line);
    ASSERT_TRUE(r.ok());
    EXPECT_LT(last, r->key());
    last = r->key();
  }
  ExportOptions o;
  o.filter.status = AuditStatus::kRepaired;
  std::ostringstream out;
  auto n = ExportJsonl(*a, out, o);
  ASSERT_TRUE(n.ok());
  int64_t want = 0;
  for (const auto& r : Samples(0, 300)) want += r.status == AuditStatus::kRepaired;
  EXPECT_EQ(*n, want);
  EXPECT_GT(want, 0);
}

TEST(BankJsonlTest, BadLineNamesTheLineAndKeepsWhatCameBefore) {
  auto a = OpenTestBank(MakeTempDir("jsonl_bad"), 2);
  std::string text;
  for (const auto& r : Samples(0, 5)) text += AuditRecordToJsonLine(r) + "\n";
  text += "\n";  // blank lines are fine
  text += "{\"audit_key\": \"k\", \"crop\": {\"audit_key\": \"k\", \"depth\": \"far\"}}\n";
  text += AuditRecordToJsonLine(SampleAudit(1, 9)) + "\n";
  std::istringstream in(text);
  ImportOptions o;
  o.source = "audits.jsonl";
  o.batch_size = 2;
  auto rep = ImportJsonl(*a, in, o);
  ASSERT_FALSE(rep.ok());
  EXPECT_EQ(rep.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(rep.status().message(), "audits.jsonl:7: crop: depth: expected a number");
  EXPECT_EQ(*a->CountAudits(), 5);  // the five good lines before it are stored
  std::istringstream garbage("not json\n");
  EXPECT_EQ(ImportJsonl(*a, garbage, o).status().message(), "audits.jsonl:1: not a JSON object");
}

// Every writer keeps the limits the readers enforce (core/record_limits.h): a record with 65
// possible_confusions (the decoder reads at most 64) or a 20 MiB raw_response (its full view
// would not fit a gRPC message) is refused at its line, naming the field; nothing of it is
// stored and what came before stays.
TEST(BankJsonlTest, ImportRefusesARecordPastTheLimitsNamingItsLineAndField) {
  auto a = OpenTestBank(MakeTempDir("jsonl_limits"), 2);
  ImportOptions o;
  o.source = "audits.jsonl";
  AuditRecord confused = SampleAudit(1, 50);
  confused.audit.confusions = std::vector<Confusion>(65, Confusion{ObjectClass::kCar, 0.01});
  AuditRecord talkative = SampleAudit(1, 51);
  talkative.raw_response.assign(20 << 20, 'x');
  const struct {
    AuditRecord record;
    std::string message;
  } cases[] = {
      {confused, "audits.jsonl:3: audit.possible_confusions: 65 entries, the limit is 64"},
      {talkative, "audits.jsonl:3: raw_response: 20971520 bytes, the limit is 1048576"},
  };
  for (const auto& c : cases) {
    std::string text;
    for (const auto& r : Samples(0, 2)) text += AuditRecordToJsonLine(r) + "\n";
    text += AuditRecordToJsonLine(c.record) + "\n";
    std::istringstream in(text);
    auto rep = ImportJsonl(*a, in, o);
    ASSERT_FALSE(rep.ok());
    EXPECT_EQ(rep.status().code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(rep.status().message(), c.message);
    EXPECT_EQ(a->GetAudit(c.record.key()).status().code(), StatusCode::kNotFound);
    EXPECT_EQ(*a->CountAudits(), 2);
  }
  // The bank's own writes refuse them too (merge and the worker write through these).
  EXPECT_EQ(a->CommitAudits({confused}).code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(a->PutAudits({talkative}, ConflictPolicy::kPreferValidThenNewer).status().code(),
            StatusCode::kInvalidArgument);
  Status ok = a->CommitAudits(Samples(0, 2));
  EXPECT_TRUE(ok.ok()) << ok.ToString();
}

// Import checks every field against its documented range (core/audit_ranges.h, the check the
// canonicalizer's output keeps) and its keys' characters, naming the line and the field.
TEST(BankJsonlTest, ImportRefusesImpossibleAuditsNamingTheField) {
  auto a = OpenTestBank(MakeTempDir("jsonl_ranges"), 2);
  ImportOptions o;
  o.source = "in.jsonl";
  auto with = [](const std::function<void(AuditRecord&)>& change) {
    AuditRecord r = SampleAudit(1, 60);
    change(r);
    return r;
  };
  const struct {
    AuditRecord record;
    std::string message;
  } cases[] = {
      {with([](AuditRecord& r) { r.audit.reliability = 1e308; }),
       "in.jsonl:1: audit.visual_reliability: 1e+308 is outside [0, 1]"},
      {with([](AuditRecord& r) { r.audit.confidence = 1e308; }),
       "in.jsonl:1: audit.class_confidence: 1e+308 is outside [0, 1]"},
      {with([](AuditRecord& r) { r.audit.motion_likelihood = 7; }),
       "in.jsonl:1: audit.motion_likelihood: 7 is outside [0, 1]"},
      {with([](AuditRecord& r) {
         r.crop.audit_key = r.crop.instance_token = std::string(100 << 10, 'k');
       }),
       "in.jsonl:1: crop.audit_key: 102400 bytes, the limit is 256"},
      {with([](AuditRecord& r) { r.crop.audit_key = r.crop.instance_token = "abc\ndef"; }),
       "in.jsonl:1: crop.audit_key: character 3 is not one of A-Z a-z 0-9 . _ : / -"},
      {with([](AuditRecord& r) {
         r.crop.audit_key = r.crop.instance_token = std::string("abc\0def", 7);
       }),
       "in.jsonl:1: crop.audit_key: character 3 is not one of A-Z a-z 0-9 . _ : / -"},
  };
  for (const auto& c : cases) {
    std::istringstream in(AuditRecordToJsonLine(c.record) + "\n");
    auto rep = ImportJsonl(*a, in, o);
    ASSERT_FALSE(rep.ok()) << c.message;
    EXPECT_EQ(rep.status().code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(rep.status().message().rfind(c.message, 0), 0u) << rep.status().message();
  }
  EXPECT_EQ(*a->CountAudits(), 0);
}

// A key whose stored crop has another image: importing would replace the crop silently; it is
// refused naming the key and the way to ask for it, and taken when asked.
TEST(BankJsonlTest, ImportOfAnotherImageUnderAStoredKeyIsRefusedUnlessAsked) {
  auto a = OpenTestBank(MakeTempDir("jsonl_images"), 2);
  AuditRecord stored = SampleAudit(1, 70);
  ASSERT_TRUE(a->CommitAudits({stored}).ok());
  AuditRecord other = stored;
  other.crop.image_hash = "0123456789abcdef";
  other.completed_unix_ms = stored.completed_unix_ms + 1000;  // would win the conflict
  other.raw_response = "another image";
  ImportOptions o;
  o.source = "in.jsonl";
  std::istringstream in(AuditRecordToJsonLine(other) + "\n");
  auto refused = ImportJsonl(*a, in, o);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kAlreadyExists);
  EXPECT_NE(refused.status().message().find("key '" + stored.key() + "' is stored with image " +
                                            stored.crop.image_hash),
            std::string::npos)
      << refused.status().message();
  EXPECT_NE(refused.status().message().find("--replace-images"), std::string::npos);
  EXPECT_EQ(*a->GetAudit(stored.key()), stored);
  o.replace_images = true;
  std::istringstream again(AuditRecordToJsonLine(other) + "\n");
  auto taken = ImportJsonl(*a, again, o);
  ASSERT_TRUE(taken.ok()) << taken.status().ToString();
  EXPECT_EQ(taken->put.replaced, 1);
  EXPECT_EQ(a->GetAudit(stored.key())->crop.image_hash, "0123456789abcdef");
}

// One record that does not decode takes down no batch, page or salvage: it is reported with its
// key, and the others are read; a plain merge stops naming it and --salvage.
TEST(BankMergeTest, AnUndecodableRecordIsReportedWithItsKeyAndTheRestIsRead) {
  const std::string root = MakeTempDir("merge_undecodable");
  std::vector<AuditRecord> recs = Samples(0, 10);
  std::vector<std::string> keys;
  for (const AuditRecord& r : recs) keys.push_back(r.key());
  const std::string bad = keys[4];
  {
    auto a = OpenTestBank(root + "/a", 2);
    ASSERT_TRUE(a->CommitAudits(recs).ok());
    Status spoiled = SpoilStoredAudit(root + "/a", 2, bad);
    ASSERT_TRUE(spoiled.ok()) << spoiled.ToString();
  }
  BankOptions ro;
  ro.read_only = true;
  auto a = OpenTestBank(root + "/a", ro);
  Status one = a->GetAudit(bad).status();
  EXPECT_EQ(one.code(), StatusCode::kDataLoss);
  EXPECT_NE(one.message().find(bad), std::string::npos) << one.message();

  StatusOr<BatchGetResult> batch = a->BatchGet(keys);
  ASSERT_TRUE(batch.ok()) << batch.status().ToString();
  EXPECT_EQ(batch->found.size(), 9u);
  EXPECT_TRUE(batch->missing.empty());
  ASSERT_EQ(batch->unreadable.size(), 1u);
  EXPECT_EQ(batch->unreadable[0].audit_key, bad);
  EXPECT_EQ(batch->unreadable[0].status.code(), StatusCode::kDataLoss);

  StatusOr<ListPage> page = a->List({}, "", 100);
  ASSERT_TRUE(page.ok()) << page.status().ToString();
  EXPECT_EQ(page->records.size(), 9u);
  ASSERT_EQ(page->unreadable.size(), 1u);
  EXPECT_EQ(page->unreadable[0].audit_key, bad);

  for (bool all_views : {false, true}) {
    ListFilter f;
    f.all_views = all_views;
    int read = 0;
    std::vector<std::string> lost;
    Status scan = a->ForEachAudit(
        f,
        [&read](const AuditRecord&) {
          ++read;
          return Status::Ok();
        },
        [&lost](const UnreadableRecord& u) {
          lost.push_back(u.audit_key);
          return Status::Ok();
        });
    EXPECT_TRUE(scan.ok()) << scan.ToString();
    EXPECT_EQ(read, 9);
    EXPECT_EQ(lost, std::vector<std::string>{bad});
  }

  auto out = OpenTestBank(root + "/out", 3);
  StatusOr<MergeReport> plain = MergeBanks({root + "/a"}, *out, {});
  ASSERT_FALSE(plain.ok());
  EXPECT_EQ(plain.status().code(), StatusCode::kDataLoss);
  EXPECT_NE(plain.status().message().find(bad), std::string::npos) << plain.status().message();
  EXPECT_NE(plain.status().message().find("--salvage"), std::string::npos);
  MergeOptions salvage;
  salvage.salvage = true;
  StatusOr<MergeReport> saved = MergeBanks({root + "/a"}, *out, salvage);
  ASSERT_TRUE(saved.ok()) << saved.status().ToString();
  ASSERT_EQ(saved->sources[0].left_out_records.size(), 1u);
  EXPECT_NE(saved->sources[0].left_out_records[0].find(bad), std::string::npos);
  EXPECT_EQ(*out->CountAudits(), 9);
}

TEST(BankMergeTest, MergesBanksOfOtherShardCountsAndResolvesConflicts) {
  std::string root = MakeTempDir("merge");
  auto a = OpenTestBank(root + "/a", 2);
  auto b = OpenTestBank(root + "/b", 5);
  // a: keys 0..99; b: keys 50..149. On the overlap:
  //   50..59  a valid, b invalid and newer      -> a (valid beats invalid)
  //   60..69  a invalid, b valid and older      -> b
  //   70..79  both valid, b newer               -> b
  //   80..89  both valid, a newer               -> a
  //   90..99  identical                         -> a (tie: first input stays)
  std::vector<AuditRecord> ra = Samples(0, 100), rb = Samples(50, 100);
  for (int k = 0; k < 50; ++k) {
    AuditRecord& x = ra[50 + k];
    AuditRecord& y = rb[k];
    x.status = y.status = AuditStatus::kValid;
    x.raw_response = "from a";
    y.raw_response = "from b";
    if (k < 10) {
      y.status = AuditStatus::kInvalid;
      y.completed_unix_ms = x.completed_unix_ms + 100;
    } else if (k < 20) {
      x.status = AuditStatus::kInvalid;
      y.completed_unix_ms = x.completed_unix_ms - 100;
    } else if (k < 30) {
      y.completed_unix_ms = x.completed_unix_ms + 100;
    } else if (k < 40) {
      x.completed_unix_ms = y.completed_unix_ms + 100;
    } else {
      y = x;
    }
  }
  ASSERT_TRUE(a->CommitAudits(ra).ok());
  ASSERT_TRUE(b->CommitAudits(rb).ok());
  RunInfo run;
  run.run_id = "run-b";
  run.model = "m";
  ASSERT_TRUE(b->BeginRun(run).ok());
  a.reset();
  b.reset();

  auto out = OpenTestBank(root + "/out", 3);
  auto rep = MergeBanks({root + "/a", root + "/b"}, *out, {});
  ASSERT_TRUE(rep.ok()) << rep.status().ToString();
  ASSERT_EQ(rep->sources.size(), 2u);
  EXPECT_EQ(rep->sources[0].read, 100);
  EXPECT_EQ(rep->sources[0].inserted, 100);
  EXPECT_EQ(rep->sources[0].shards, 2u);
  EXPECT_EQ(rep->sources[1].read, 100);
  EXPECT_EQ(rep->sources[1].inserted, 50);
  EXPECT_EQ(rep->sources[1].replaced, 20);       // 60..79
  EXPECT_EQ(rep->sources[1].kept_existing, 30);  // 50..59, 80..99
  EXPECT_EQ(rep->sources[1].runs, 1);
  EXPECT_EQ(*out->CountAudits(), 150);
  auto from = [&](int i) { return out->GetAudit(SampleAudit(1, i).key())->raw_response; };
  EXPECT_EQ(from(55), "from a");
  EXPECT_EQ(from(65), "from b");
  EXPECT_EQ(from(75), "from b");
  EXPECT_EQ(from(85), "from a");
  EXPECT_EQ(from(95), "from a");
  EXPECT_EQ(out->Runs()->size(), 1u);

  // Idempotent: merging again keeps everything as it is.
  std::string before = Export(*out);
  auto again = MergeBanks({root + "/a", root + "/b"}, *out, {});
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->sources[0].inserted + again->sources[1].inserted, 0);
  EXPECT_EQ(Export(*out), before);

  EXPECT_EQ(MergeBanks({root + "/out"}, *out, {}).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(MergeBanks({root + "/nope"}, *out, {}).status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace visa::storage
