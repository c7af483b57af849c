// JSONL export/import round trips and merges of real banks.
#include "storage/bank_jsonl.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>

#include "core/record_json.h"
#include "storage/bank_merge.h"
#include "storage/sample_records.h"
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
