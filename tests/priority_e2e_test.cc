// `visa extract --priority rare-first` through the real binaries: the priority reaches the bank
// through `visa audit` (the manifest enqueuer) and through `visa submit` (SubmitCrops), and an
// audit run interrupted part way has audited the paper's rare classes first.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "core/record_json.h"
#include "core/taxonomy.h"
#include "extract/manifest.h"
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

// A synthetic dataset extracted with rare-first: <dir>/crops/manifest.jsonl.
std::string ExtractRareFirst(const std::string& dir) {
  auto g = RunProcess({GEN_BIN, "--out", dir + "/nus", "--scenes", "2", "--samples-per-scene", "3",
                       "--seed", "4", "--no-occupancy"});
  EXPECT_EQ(g.exit_code, 0) << g.err;
  auto e = RunProcess({VISA_BIN, "extract", "--dataroot", dir + "/nus", "--split", "train", "--out",
                       dir + "/crops", "--priority", "rare-first"});
  EXPECT_EQ(e.exit_code, 0) << e.err;
  return dir + "/crops/manifest.jsonl";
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

TEST(PriorityE2e, AnInterruptedAuditHasAuditedTheRareClassesFirst) {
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
      VISA_BIN, "audit", "--manifest", manifest, "--vlm",         sim.base_url(),
      "--bank", bank,    "--inflight", "1",      "--bank-shards", "1"};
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

TEST(PriorityE2e, SubmitCarriesThePriorityIntoTheBank) {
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

}  // namespace
