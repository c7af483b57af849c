// `visa extract` into the audit through the real binaries:
//   - --priority rare-first: the priority reaches the bank through `visa audit` (the manifest
//     enqueuer) and through `visa submit` (SubmitCrops), and an audit run interrupted part way
//     has audited the paper's rare classes first;
//   - --views K: `visa audit` with the re-audit policy audits the extracted views of a track in
//     rank order, only while the earlier ones are not usable, and the instance's audit is one
//     of its own views, its crop the extracted record.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "core/record_json.h"
#include "core/taxonomy.h"
#include "core/view_key.h"
#include "extract/manifest.h"
#include "storage/bank.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using visa::testing::Child;
using visa::testing::MakeTempDir;
using visa::testing::ReadFile;
using visa::testing::RunProcess;
using visa::testing::SimProcess;

// A synthetic dataset extracted with `flags`: <dir>/crops/manifest.jsonl.
std::string Extract(const std::string& dir, const std::vector<std::string>& flags) {
  auto g = RunProcess({GEN_BIN, "--out", dir + "/nus", "--scenes", "2", "--samples-per-scene", "3",
                       "--seed", "4", "--no-occupancy"});
  EXPECT_EQ(g.exit_code, 0) << g.err;
  std::vector<std::string> argv = {VISA_BIN,  "extract", "--dataroot", dir + "/nus",
                                   "--split", "train",   "--out",      dir + "/crops"};
  argv.insert(argv.end(), flags.begin(), flags.end());
  auto e = RunProcess(argv);
  EXPECT_EQ(e.exit_code, 0) << e.err;
  return dir + "/crops/manifest.jsonl";
}

std::string ExtractRareFirst(const std::string& dir) {
  return Extract(dir, {"--priority", "rare-first"});
}

// audit_key -> the exported record, from `visa export`.
std::map<std::string, visa::AuditRecord> Export(const std::string& bank) {
  const std::string out = bank + ".jsonl";
  auto r = RunProcess({VISA_BIN, "export", "--bank", bank, "--out", out});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::map<std::string, visa::AuditRecord> audits;
  std::ifstream in(out);
  for (std::string line; std::getline(in, line);) {
    auto rec = visa::AuditRecordFromJsonLine(line);
    EXPECT_TRUE(rec.ok()) << rec.status().ToString();
    if (rec.ok()) audits[rec->key()] = *rec;
  }
  return audits;
}

TEST(ExtractAuditE2e, AnInterruptedAuditHasAuditedTheRareClassesFirst) {
  const std::string dir = MakeTempDir("prio");
  const std::string manifest = ExtractRareFirst(dir);
  auto crops = visa::extract::ReadManifest(manifest);
  ASSERT_TRUE(crops.ok()) << crops.status().ToString();
  std::map<std::string, const visa::CropRecord*> by_hash;
  size_t rare = 0;
  for (const visa::CropRecord& c : *crops) {
    by_hash[c.image_hash] = &c;
    rare += c.priority == 1;
  }
  ASSERT_GE(rare, 6u);
  ASSERT_GE(crops->size(), rare + 6);
  // In manifest order the rare crops are spread out: a FIFO queue would interleave them.
  size_t first_common = 0;
  while ((*crops)[first_common].priority == 1) ++first_common;
  ASSERT_LT(first_common, rare) << "the manifest happens to list the rare crops first";

  auto sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "40"}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string bank = dir + "/bank";
  const std::vector<std::string> audit = {
      VISA_BIN, "audit", "--manifest",          manifest, "--vlm-endpoints", sim.base_url(),
      "--bank", bank,    "--vlm-max-in-flight", "1",      "--bank-shards",   "1"};
  Child c = Child::Start(audit, dir + "/audit.log");
  const size_t stop_at = rare / 2;
  for (int i = 0; i < 400 && sim.Log().size() < stop_at; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  c.Kill(SIGINT);
  ASSERT_EQ(c.Wait(), 130) << ReadFile(dir + "/audit.log");
  const std::map<std::string, visa::AuditRecord> partial = Export(bank);
  ASSERT_GE(partial.size(), 1u);
  ASSERT_LT(partial.size(), rare) << "stopped too late to tell";
  for (const auto& [key, r] : partial) {
    ASSERT_TRUE(r.crop.annotation_class.has_value());
    EXPECT_TRUE(visa::IsRare(*r.crop.annotation_class))
        << key << " (" << visa::ObjectClassName(*r.crop.annotation_class)
        << ") was audited before a rare crop";
    EXPECT_EQ(r.crop.priority, 1) << key;
  }
  // The resumed run finishes every crop; the VLM saw every rare crop before any other.
  auto rest = RunProcess(audit);
  ASSERT_EQ(rest.exit_code, 0) << rest.err;
  const std::map<std::string, visa::AuditRecord> all = Export(bank);
  EXPECT_EQ(all.size(), crops->size());
  for (const auto& [key, r] : all) {
    EXPECT_EQ(r.crop.priority, r.crop.annotation_class && visa::IsRare(*r.crop.annotation_class))
        << key;
  }
  const std::vector<nlohmann::json> log = sim.Log();
  ASSERT_GE(log.size(), crops->size());
  for (size_t i = 0; i < rare; ++i) {
    const visa::CropRecord* sent = by_hash.at(log[i]["image_hash"].get<std::string>());
    EXPECT_EQ(sent->priority, 1) << "request " << i << ": " << sent->audit_key;
  }
  fs::remove_all(dir);
}

TEST(ExtractAuditE2e, SubmitCarriesThePriorityIntoTheBank) {
  const std::string dir = MakeTempDir("prio-submit");
  const std::string manifest = ExtractRareFirst(dir);
  auto crops = visa::extract::ReadManifest(manifest);
  ASSERT_TRUE(crops.ok()) << crops.status().ToString();
  auto sim = SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  visa::testing::ServerProcess s =
      visa::testing::ServerProcess::Start(dir, {"--vlm-endpoints", sim.base_url()});
  ASSERT_GT(s.port(), 0);
  auto sub = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                         dir + "/writer.tokens", "--manifest", manifest});
  ASSERT_EQ(sub.exit_code, 0) << sub.err << s.log();
  auto reader = s.Client(visa::testing::TestRole::kReader);
  for (int i = 0; i < 1200; ++i) {  // until every crop is audited
    auto p = reader->GetProgress();
    if (p.ok() && p->done() + p->failed() >= static_cast<int64_t>(crops->size())) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  size_t rare = 0;
  for (const visa::CropRecord& c : *crops) {
    auto r = reader->GetAudit(c.audit_key);
    ASSERT_TRUE(r.ok()) << c.audit_key << ": " << r.status().ToString();
    EXPECT_EQ(r->crop.priority, c.priority) << c.audit_key;
    rare += c.priority == 1;
  }
  EXPECT_GT(rare, 0u);
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0);
  fs::remove_all(dir);
}

TEST(ExtractAuditE2e, ExtractedViewsAreReauditedInRankOrder) {
  const std::string dir = MakeTempDir("views-audit");
  const std::string manifest = Extract(dir, {"--views", "3"});
  auto crops = visa::extract::ReadManifest(manifest);
  ASSERT_TRUE(crops.ok()) << crops.status().ToString();
  std::map<std::string, visa::CropRecord> crop_of;  // audit key -> extracted record
  std::map<std::string, int> views_of;              // instance key -> views extracted
  for (const visa::CropRecord& c : *crops) {
    crop_of[c.audit_key] = c;
    ++views_of[visa::InstanceKeyOf(c)];
  }
  ASSERT_LT(views_of.size(), crops->size()) << "no track has a second view";
  auto sim = SimProcess::Start(VISA_SIM_BIN, {}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string bank_dir = dir + "/bank";
  const std::vector<std::string> audit = {VISA_BIN,
                                          "audit",
                                          "--manifest",
                                          manifest,
                                          "--vlm-endpoints",
                                          sim.base_url(),
                                          "--bank",
                                          bank_dir,
                                          "--bank-shards",
                                          "2",
                                          "--vlm-max-in-flight",
                                          "4",
                                          "--reaudit-below",
                                          "0.4",
                                          "--reaudit-max-views",
                                          "3"};
  auto r = RunProcess(audit);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  visa::storage::BankOptions ro;
  ro.read_only = true;
  auto bank = visa::storage::Bank::Open(bank_dir, ro);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  size_t audited = 0, reaudited = 0;
  for (const auto& [key, n] : views_of) {
    SCOPED_TRACE(key);
    size_t chosen = 99;
    auto views = (*bank)->AuditsOfInstance(key, &chosen);
    ASSERT_TRUE(views.ok()) << views.status().ToString();
    ASSERT_LE(views->size(), static_cast<size_t>(n));
    for (size_t k = 0; k < views->size(); ++k) {
      const visa::AuditRecord& v = (*views)[k];
      EXPECT_EQ(v.crop.view_rank, static_cast<int>(k)) << "views audited out of rank order";
      EXPECT_EQ(v.crop, crop_of.at(v.key())) << "the bank's crop is not the extracted one";
      if (k + 1 < views->size()) {  // a later view only when this one was not usable
        const bool usable =
            (v.status == visa::AuditStatus::kValid || v.status == visa::AuditStatus::kRepaired) &&
            v.audit.reliability.value_or(0) >= 0.4;
        EXPECT_FALSE(usable) << v.key();
      }
    }
    ASSERT_LT(chosen, views->size());
    auto got = (*bank)->GetAudit(key);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    EXPECT_EQ(got->key(), (*views)[chosen].key());
    audited += views->size();
    reaudited += views->size() > 1;
  }
  EXPECT_GT(reaudited, 0u) << "no extracted crop of the synthetic scenes was unreliable";
  // One VLM call per audited view, none for a view left held; a rerun sends nothing.
  EXPECT_EQ(sim.Log().size(), audited);
  auto again = RunProcess(audit);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(sim.Log().size(), audited);
  fs::remove_all(dir);
}

}  // namespace
