// "No SQL is built from input": with SQLite's statement trace on (SetSqlObserverForTesting),
// the same workload over every bank operation runs twice, once with plain values and once with
// hostile ones (keys, tokens, errors, run fields, page tokens full of quotes and SQL). The set
// of SQL texts SQLite runs must be the same both times and must never contain any of the
// values; the hostile run must leave every table in place. A source scan checks that only
// sqlite_db.cc calls sqlite3_prepare / sqlite3_exec.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "core/mutex.h"
#include "core/thread_annotations.h"
#include "storage/bank.h"
#include "storage/sample_records.h"
#include "storage/sqlite_db.h"
#include "tests/tooling/subprocess.h"

namespace visa::storage {
namespace {

struct Recorder {
  Mutex mu;
  std::set<std::string> texts VISA_GUARDED_BY(mu);
};

// The values a workload uses; `v` makes each distinct.
std::string Value(const std::string& base, int v) { return base + std::to_string(v); }

// Every bank operation with keys and strings built from `base`.
void Workload(const std::string& dir, const std::string& base) {
  BankOptions o;
  o.create_shards = 2;
  auto bank = Bank::Open(dir, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  Bank& b = **bank;
  std::vector<CropToEnqueue> crops;
  for (int i = 0; i < 6; ++i) {
    CropToEnqueue c;
    c.crop = SampleCrop(3, i);
    c.crop.audit_key = Value(base + "key", i);
    c.crop.instance_token = Value(base + "inst", i);
    c.crop.scene_token = base + "scene";
    c.crop.sample_token = Value(base + "sample", i % 2);
    c.crop.category_name = base + "cat";
    c.crop.image_path = Value(base + "path", i);
    c.jpeg = SampleJpeg(3, i);
    crops.push_back(c);
  }
  ASSERT_TRUE(b.Enqueue(crops, false).ok());
  ASSERT_TRUE(b.Enqueue({crops[0]}, true).ok());
  RunInfo run;
  run.model = base + "model";
  run.endpoint = base + "endpoint";
  run.prompt_version = base + "prompt";
  StatusOr<std::string> run_id = b.BeginRun(run);
  ASSERT_TRUE(run_id.ok());
  auto leased = b.LeasePending(6, std::chrono::seconds(60));
  ASSERT_TRUE(leased.ok());
  ASSERT_EQ(leased->size(), 6u);
  std::vector<AuditRecord> audits;
  for (int i = 0; i < 4; ++i) {
    AuditRecord r = SampleAudit(3, i);
    r.crop = crops[static_cast<size_t>(i)].crop;
    r.raw_response = base + "raw";
    r.model = base + "model";
    r.error = "";
    audits.push_back(r);
  }
  ASSERT_TRUE(b.CommitAudits(audits).ok());
  ASSERT_TRUE(b.PutAudits({audits[0]}, ConflictPolicy::kPreferValidThenNewer).ok());
  ASSERT_TRUE(b.MarkFailed(crops[4].crop.audit_key, base + "error").ok());
  ASSERT_TRUE(b.ReleaseLease(crops[5].crop.audit_key, base + "error").ok());
  ASSERT_TRUE(b.RetryFailed().ok());
  ASSERT_TRUE(b.EndRun(*run_id, 6, 4, 1).ok());
  ASSERT_TRUE(b.ExpireLeases().ok());
  ASSERT_TRUE(b.ReleaseAllLeases().ok());

  EXPECT_TRUE(b.GetAudit(crops[1].crop.audit_key).ok());
  EXPECT_EQ(b.GetAudit(base + "absent").status().code(), StatusCode::kNotFound);
  EXPECT_TRUE(b.GetItem(crops[2].crop.audit_key).ok());
  auto got = b.BatchGet({crops[0].crop.audit_key, base + "absent", crops[3].crop.audit_key});
  ASSERT_TRUE(got.ok());
  ListFilter f;
  f.scene_token = base + "scene";
  f.sample_token = base + "sample0";
  f.status = AuditStatus::kValid;
  f.audited_class = audits[0].audit.cls;
  auto page = b.List(f, "", 1);
  ASSERT_TRUE(page.ok());
  if (!page->next_page_token.empty()) {
    EXPECT_TRUE(b.List(f, page->next_page_token, 1).ok());
  }
  EXPECT_FALSE(b.List({}, base + "page-token", 10).ok());
  EXPECT_TRUE(b.AuditsOfSample(base + "sample1").ok());
  EXPECT_TRUE(b.AuditsOfScene(base + "scene").ok());
  int n = 0;
  EXPECT_TRUE(b.ForEachAudit(f, [&](const AuditRecord&) {
                 ++n;
                 return Status::Ok();
               }).ok());
  EXPECT_TRUE(b.CountAudits().ok());
  EXPECT_TRUE(b.CountsByState().ok());
  EXPECT_TRUE(b.Stats().ok());
  StatusOr<std::vector<RunInfo>> runs = b.Runs();
  ASSERT_TRUE(runs.ok());
  EXPECT_TRUE(b.PutRuns(*runs).ok());
  EXPECT_TRUE(b.CheckIntegrity().ok());
  EXPECT_TRUE(b.Checkpoint().ok());
  EXPECT_EQ(*b.CountAudits(), 4);  // the tables are all there
}

std::set<std::string> TracedWorkload(const std::string& dir, const std::string& base) {
  auto rec = std::make_shared<Recorder>();
  internal::SetSqlObserverForTesting([rec](std::string_view sql) {
    MutexLock lock(&rec->mu);
    rec->texts.emplace(sql);
  });
  Workload(dir, base);
  internal::SetSqlObserverForTesting(nullptr);
  MutexLock lock(&rec->mu);
  return rec->texts;
}

TEST(SqlText, NoSqlTextDependsOnInput) {
  const std::string root = visa::testing::MakeTempDir("sql_text");
  const std::string hostile = "x'; DROP TABLE audits;-- \"q\" ) OR 1=1; /* zq7-hostile ";
  std::set<std::string> plain = TracedWorkload(root + "/plain", "plain-");
  std::set<std::string> evil = TracedWorkload(root + "/hostile", hostile);
  ASSERT_GT(plain.size(), 20u) << "the trace saw too little";
  EXPECT_EQ(evil, plain) << "the SQL text changed with the input";
  for (const std::string& sql : evil) {
    EXPECT_EQ(sql.find("DROP TABLE"), std::string::npos) << sql;
    EXPECT_EQ(sql.find("plain-"), std::string::npos) << sql;
    EXPECT_EQ(sql.find("zq7-hostile"), std::string::npos) << sql;
    EXPECT_EQ(sql.find("OR 1=1"), std::string::npos) << sql;
  }
  std::filesystem::remove_all(root);
}

// Only sqlite_db.cc hands SQL text to SQLite, and only through Exec/Prepare of constant SQL.
TEST(SqlText, OnlySqliteDbCallsTheSqliteSqlEntryPoints) {
  const char* src = VISA_STORAGE_SOURCE_DIR;
  int scanned = 0;
  namespace fs = std::filesystem;
  for (auto it =
           fs::recursive_directory_iterator(src, fs::directory_options::skip_permission_denied);
       it != fs::recursive_directory_iterator(); ++it) {
    const fs::directory_entry& e = *it;
    const std::string p = e.path().string();
    // Build trees and git's own files are not sources.
    const std::string rel = fs::relative(e.path(), src).string();
    if (rel.rfind("build", 0) == 0 || rel.rfind(".git", 0) == 0) {
      if (e.is_directory()) it.disable_recursion_pending();
      continue;
    }
    if (!e.is_regular_file()) continue;
    const std::string ext = e.path().extension().string();
    if (ext != ".cc" && ext != ".h") continue;
    if (e.path().filename().string().find("_test.cc") != std::string::npos) continue;
    const std::string text = visa::testing::ReadFile(p);
    ++scanned;
    for (const char* fn : {"sqlite3_prepare", "sqlite3_exec("}) {
      if (text.find(fn) != std::string::npos) {
        EXPECT_EQ(e.path().filename(), "sqlite_db.cc") << p << " calls " << fn;
      }
    }
  }
  EXPECT_GT(scanned, 100);
}

}  // namespace
}  // namespace visa::storage
