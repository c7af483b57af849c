// `visa audit` through the real binary against the real simulator: one run audits every crop;
// N shard runs merged give exactly the bank one run gives; SIGINT then a rerun finishes with
// every crop audited once; a run records the crops it added to the queue (a rerun: none).
#include <gtest/gtest.h>
#include <signal.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "core/record_json.h"
#include "core/shard.h"
#include "extract/crop_extractor.h"
#include "sim/painted_manifest.h"
#include "storage/bank.h"
#include "tests/tooling/hostile_images.h"
#include "tests/tooling/sim_process.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using visa::testing::RunProcess;

constexpr int kCrops = 90;

class AuditTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = visa::testing::MakeTempDir("audit");
    manifest_ = visa::sim::WritePaintedManifest(dir_ + "/crops", kCrops);
  }
  void TearDown() override { fs::remove_all(dir_); }

  visa::testing::RunResult Audit(const visa::testing::SimProcess& sim, const std::string& bank,
                                 const std::string& shard = "0/1") {
    return RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints",
                       sim.base_url(), "--vlm-model", "Qwen/Qwen3-VL-8B-Instruct", "--bank", bank,
                       "--shard", shard, "--vlm-max-in-flight", "8", "--bank-shards", "1"});
  }

  // audit_key -> canonical audit JSON, from `visa export`.
  std::map<std::string, std::string> Export(const std::string& bank) {
    std::string out = bank + ".jsonl";
    auto r = RunProcess({VISA_BIN, "export", "--bank", bank, "--out", out});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::map<std::string, std::string> audits;
    std::ifstream in(out);
    for (std::string line; std::getline(in, line);) {
      auto rec = visa::AuditRecordFromJsonLine(line);
      EXPECT_TRUE(rec.ok()) << rec.status().ToString();
      if (!rec.ok()) continue;
      EXPECT_EQ(audits.count(rec->key()), 0u) << "duplicate " << rec->key();
      audits[rec->key()] = visa::CanonicalAuditToJson(rec->audit).dump() + " " +
                           std::string(visa::AuditStatusName(rec->status));
    }
    return audits;
  }

  std::string dir_, manifest_;
};

TEST_F(AuditTest, OneRunAuditsEveryCropAndARerunChangesNothing) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto r = Audit(sim, dir_ + "/bank");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto audits = Export(dir_ + "/bank");
  EXPECT_EQ(audits.size(), static_cast<size_t>(kCrops));
  size_t requests = sim.Log().size();
  EXPECT_EQ(requests, static_cast<size_t>(kCrops));  // no faults: one request per crop
  auto again = Audit(sim, dir_ + "/bank");
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(sim.Log().size(), requests) << "a done crop was sent again";
  EXPECT_EQ(Export(dir_ + "/bank"), audits);
}

TEST_F(AuditTest, MaxCropPixelsSendsCropsOverTheBudgetResizedAndStoresThemAsTheyWere) {
  auto crops = visa::extract::ReadManifest(manifest_);
  ASSERT_TRUE(crops.ok()) << crops.status().ToString();
  std::set<std::string> stored;
  int64_t smallest = INT64_MAX, largest = 0;
  for (const visa::CropRecord& c : *crops) {
    stored.insert(c.image_hash);
    smallest = std::min<int64_t>(smallest, static_cast<int64_t>(c.crop_width) * c.crop_height);
    largest = std::max<int64_t>(largest, static_cast<int64_t>(c.crop_width) * c.crop_height);
  }
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  // The image hashes the simulator received in one run with this budget.
  auto sent_with = [&](int64_t budget, const std::string& bank) {
    const size_t before = sim.Log().size();
    auto r = RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints",
                         sim.base_url(), "--bank", bank, "--vlm-max-in-flight", "8",
                         "--bank-shards", "1", "--vlm-max-crop-pixels", std::to_string(budget)});
    EXPECT_EQ(r.exit_code, 0) << r.err;
    std::set<std::string> sent;
    std::vector<nlohmann::json> log = sim.Log();
    for (size_t i = before; i < log.size(); ++i)
      sent.insert(log[i]["image_hash"].get<std::string>());
    return sent;
  };
  // Every crop within the budget: sent byte for byte as stored.
  EXPECT_EQ(sent_with(largest, dir_ + "/bank-within"), stored);
  // Every crop over it: none is sent as stored, and the bank keeps the crops' own records.
  std::set<std::string> resized = sent_with(smallest - 1, dir_ + "/bank-over");
  EXPECT_EQ(resized.size(), stored.size());
  for (const std::string& h : resized) EXPECT_EQ(stored.count(h), 0u) << h << " sent unresized";
  EXPECT_EQ(Export(dir_ + "/bank-over").size(), crops->size());
  auto bad =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints", sim.base_url(),
                  "--bank", dir_ + "/bank-over", "--vlm-max-crop-pixels", "-5"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--vlm-max-crop-pixels"), std::string::npos) << bad.err;
}

TEST_F(AuditTest, ShardRunsMergedEqualOneRun) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ASSERT_EQ(Audit(sim, dir_ + "/single").exit_code, 0);
  std::vector<std::string> merge = {VISA_BIN,         "merge",         "--out",
                                    dir_ + "/merged", "--bank-shards", "2"};
  size_t total = 0;
  for (int i = 0; i < 3; ++i) {
    std::string bank = dir_ + "/shard" + std::to_string(i);
    auto r = Audit(sim, bank, std::to_string(i) + "/3");
    ASSERT_EQ(r.exit_code, 0) << r.err;
    auto part = Export(bank);
    for (const auto& [key, audit] : part) {
      EXPECT_EQ(visa::ShardOf(key, 3), static_cast<uint32_t>(i)) << key << " in shard " << i;
    }
    total += part.size();
    merge.push_back(bank);
  }
  EXPECT_EQ(total, static_cast<size_t>(kCrops));
  auto m = RunProcess(merge);
  ASSERT_EQ(m.exit_code, 0) << m.err;
  EXPECT_EQ(Export(dir_ + "/merged"), Export(dir_ + "/single"));
}

// The runs table's "enqueued" is what the run added to the queue, as for `visa serve`: the
// first run queues every crop, a rerun of the same manifest none (they are all known).
TEST_F(AuditTest, ARunRecordsTheCropsItAddedToTheQueue) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string bank = dir_ + "/bank";
  for (int run = 0; run < 2; ++run) {
    auto r = Audit(sim, bank);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_NE(r.out.find(std::to_string(kCrops) + " crops; done " + std::to_string(kCrops)),
              std::string::npos)
        << r.out;
  }
  visa::storage::BankOptions ro;
  ro.read_only = true;
  auto b = visa::storage::Bank::Open(bank, ro);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  auto runs = (*b)->Runs();
  ASSERT_TRUE(runs.ok()) << runs.status().ToString();
  ASSERT_EQ(runs->size(), 2u);
  EXPECT_EQ((*runs)[0].enqueued, kCrops);
  EXPECT_EQ((*runs)[0].committed, kCrops);
  EXPECT_EQ((*runs)[1].enqueued, 0) << "a rerun queues nothing new";
  EXPECT_EQ((*runs)[1].committed, 0);
}

TEST_F(AuditTest, InterruptedRunResumesAndAuditsEachCropOnce) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "60"}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  std::string bank = dir_ + "/bank";
  visa::testing::Child c = visa::testing::Child::Start(
      {VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints", sim.base_url(), "--bank",
       bank, "--vlm-max-in-flight", "4", "--bank-shards", "1"},
      dir_ + "/audit.log");
  // Interrupt once some crops are done, well before all are.
  for (int i = 0; i < 200 && sim.Log().size() < 12; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  c.Kill(SIGINT);
  EXPECT_EQ(c.Wait(), 130) << visa::testing::ReadFile(dir_ + "/audit.log");
  size_t first = Export(bank).size();
  EXPECT_GT(first, 0u);
  EXPECT_LT(first, static_cast<size_t>(kCrops));
  auto r =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints", sim.base_url(),
                  "--bank", bank, "--vlm-max-in-flight", "8", "--bank-shards", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Export(bank).size(), static_cast<size_t>(kCrops));
  // Each image was answered once: a drained run commits what came back, and nothing done is
  // sent again (a request cancelled by the drain may be sent again; none were left here
  // because the drain waits for in-flight answers).
  std::map<std::string, int> per_image;
  for (const auto& line : sim.Log()) ++per_image[line.value("image_hash", "")];
  EXPECT_EQ(per_image.size(), static_cast<size_t>(kCrops));
  for (const auto& [hash, n] : per_image) EXPECT_EQ(n, 1) << hash;
}

// The crop files of a manifest are checked as `visa serve` checks a submitted image: a scan
// bomb is rejected before anything reaches the VLM, and a link to /dev/zero is refused unread.
TEST_F(AuditTest, HostileCropFilesAreRefusedBeforeTheVlm) {
  auto crops = visa::extract::ReadManifest(manifest_);
  ASSERT_TRUE(crops.ok());
  const std::string image = dir_ + "/crops/" + (*crops)[3].image_path;
  const std::string bomb = visa::testing::EmptyScanBomb(4000);
  std::ofstream(image, std::ios::binary | std::ios::trunc) << bomb;
  (*crops)[3].image_hash = visa::Hex64(visa::Fnv1a64(bomb));  // the manifest agrees with it
  std::ofstream m(manifest_, std::ios::trunc);
  for (const visa::CropRecord& c : *crops) m << visa::CropRecordToJsonLine(c) << "\n";
  m.close();
  visa::testing::SimProcess sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto r = Audit(sim, dir_ + "/bank-bomb");
  EXPECT_EQ(r.exit_code, 1) << r.err;
  // ASSERT: code that reads crop files unbounded would read the link below forever.
  ASSERT_NE(r.err.find("crop " + (*crops)[3].audit_key +
                       " rejected: image: JPEG does not decode cleanly"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(sim.Log().empty()) << "nothing is sent when a crop is rejected";
  fs::remove(image);
  fs::create_symlink("/dev/zero", image);
  auto z = Audit(sim, dir_ + "/bank-zero");
  EXPECT_EQ(z.exit_code, 1) << z.err;
  EXPECT_NE(z.err.find(image + ": not a regular file (a character device)"), std::string::npos)
      << z.err;
}

// The queue holds no crop bytes: each file is read when its crop is sent and checked against
// the hash it was queued with. A file deleted or changed mid-run fails only its own crop, with
// the reason; every other crop is audited, and after the files are restored a rerun with
// --retry-failed audits the two.
TEST_F(AuditTest, CropFilesAreReadWhenSentAndAMissingOrChangedOneFailsOnlyItsCrop) {
  auto crops = visa::extract::ReadManifest(manifest_);
  ASSERT_TRUE(crops.ok()) << crops.status().ToString();
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "50"}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string bank = dir_ + "/bank";
  visa::testing::Child c = visa::testing::Child::Start(
      {VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints", sim.base_url(), "--bank",
       bank, "--vlm-max-in-flight", "2", "--bank-shards", "1"},
      dir_ + "/audit.log");
  // Once the run sends (every crop is queued by then), the last two crops' files go: one is
  // deleted, the other overwritten with another crop's (valid) image.
  for (int i = 0; i < 400 && sim.Log().empty(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_FALSE(sim.Log().empty());
  const visa::CropRecord& gone = (*crops)[kCrops - 1];
  const visa::CropRecord& changed = (*crops)[kCrops - 2];
  const std::string gone_path = dir_ + "/crops/" + gone.image_path;
  const std::string changed_path = dir_ + "/crops/" + changed.image_path;
  fs::rename(gone_path, dir_ + "/gone.jpg");
  fs::rename(changed_path, dir_ + "/changed.jpg");
  fs::copy_file(dir_ + "/crops/" + (*crops)[0].image_path, changed_path);
  const std::string log_path = dir_ + "/audit.log";
  ASSERT_EQ(c.Wait(), 0) << visa::testing::ReadFile(log_path);
  const std::string log = visa::testing::ReadFile(log_path);
  EXPECT_NE(log.find("crop " + gone.audit_key + ": image file " + gone_path + " is missing"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("crop " + changed.audit_key + ": image file " + changed_path +
                     " changed since it was queued"),
            std::string::npos)
      << log;
  auto audits = Export(bank);
  ASSERT_EQ(audits.size(), static_cast<size_t>(kCrops));
  for (const auto& [key, audit] : audits) {
    const bool ours = key == gone.audit_key || key == changed.audit_key;
    EXPECT_EQ(audit.find(" failed") != std::string::npos, ours) << key << ": " << audit;
  }
  std::set<std::string> sent;
  for (const auto& line : sim.Log()) sent.insert(line.value("image_hash", ""));
  EXPECT_EQ(sent.count(gone.image_hash), 0u) << "the missing crop was sent";
  EXPECT_EQ(sent.count(changed.image_hash), 0u) << "the changed crop was sent";
  EXPECT_EQ(sim.Log().size(), static_cast<size_t>(kCrops - 2)) << "one request per other crop";

  fs::remove(changed_path);
  fs::rename(dir_ + "/gone.jpg", gone_path);
  fs::rename(dir_ + "/changed.jpg", changed_path);
  auto r =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints", sim.base_url(),
                  "--bank", bank, "--vlm-max-in-flight", "8", "--retry-failed"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("2 failed crops queued again"), std::string::npos) << r.err;
  audits = Export(bank);
  ASSERT_EQ(audits.size(), static_cast<size_t>(kCrops));
  for (const auto& [key, audit] : audits) {
    EXPECT_EQ(audit.find(" failed"), std::string::npos) << key << ": " << audit;
  }
  EXPECT_EQ(sim.Log().size(), static_cast<size_t>(kCrops));
  // The bank never held the crops' bytes.
  visa::storage::BankOptions ro;
  ro.read_only = true;
  auto b = visa::storage::Bank::Open(bank, ro);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  for (const visa::CropRecord& crop : *crops) {
    EXPECT_FALSE((*b)->GetItem(crop.audit_key)->has_image) << crop.audit_key;
  }
}

// --max-crops is a budget: a run stops once it has committed that many audits, says so and
// how many remain, and exits 0; reruns continue where it stopped, and no crop is sent twice.
TEST_F(AuditTest, MaxCropsStopsAtTheBudgetAndARerunContinues) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string bank = dir_ + "/bank";
  const auto audit = [&](const std::string& budget) {
    return RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints",
                       sim.base_url(), "--bank", bank, "--vlm-max-in-flight", "8", "--bank-shards",
                       "1", "--max-crops", budget});
  };
  auto first = audit("35");
  ASSERT_EQ(first.exit_code, 0) << first.err;
  EXPECT_NE(first.out.find("budget reached: this run committed 35 crops (--max-crops 35); " +
                           std::to_string(kCrops - 35) + " remain"),
            std::string::npos)
      << first.out;
  EXPECT_EQ(Export(bank).size(), 35u);
  EXPECT_EQ(sim.Log().size(), 35u) << "nothing past the budget is sent";
  auto second = audit("35");
  ASSERT_EQ(second.exit_code, 0) << second.err;
  EXPECT_EQ(Export(bank).size(), 70u);
  // The last run's budget exceeds what is left: it audits the rest and says nothing of one.
  auto last = audit("35");
  ASSERT_EQ(last.exit_code, 0) << last.err;
  EXPECT_EQ(last.out.find("budget reached"), std::string::npos) << last.out;
  EXPECT_NE(last.out.find("this run committed 20"), std::string::npos) << last.out;
  EXPECT_EQ(Export(bank).size(), static_cast<size_t>(kCrops));
  std::map<std::string, int> per_image;
  for (const auto& line : sim.Log()) ++per_image[line.value("image_hash", "")];
  EXPECT_EQ(per_image.size(), static_cast<size_t>(kCrops));
  for (const auto& [hash, n] : per_image) EXPECT_EQ(n, 1) << hash;
  visa::storage::BankOptions ro;
  ro.read_only = true;
  auto b = visa::storage::Bank::Open(bank, ro);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_TRUE((*b)->CheckIntegrity().ok());
  auto bad = audit("-1");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--max-crops"), std::string::npos) << bad.err;
}

// `visa audit --config` reads `visa serve`'s file (its serving keys unread) and the flags given
// override it.
TEST_F(AuditTest, ConfigIsServesFileAndFlagsOverrideIt) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string toml = dir_ + "/visa.toml";
  std::ofstream(toml)
      << "[server]\nlisten = \"127.0.0.1:0\"\n[auth]\nallow_unauthenticated = true\n"
      << "[bank]\ndir = \"" << dir_ << "/file-bank\"\nshards = 2\n"
      << "[vlm]\nendpoints = [\"" << sim.base_url() << "\"]\nmax_in_flight = 4\n"
      << "[workers]\nlease_s = 60\n";
  auto r = RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--config", toml});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir_ + "/file-bank/shard-00001-of-00002.sqlite"));
  const auto audits = Export(dir_ + "/file-bank");
  EXPECT_EQ(audits.size(), static_cast<size_t>(kCrops));
  auto flags = RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--config", toml, "--bank",
                           dir_ + "/flag-bank", "--bank-shards", "1"});
  ASSERT_EQ(flags.exit_code, 0) << flags.err;
  EXPECT_TRUE(fs::exists(dir_ + "/flag-bank/shard-00000-of-00001.sqlite"));
  EXPECT_EQ(Export(dir_ + "/flag-bank"), audits);
  std::ofstream(dir_ + "/bad.toml") << "[vlm]\nmax_in_fligth = 4\n";
  auto bad =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--config", dir_ + "/bad.toml"});
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("bad.toml:2: vlm.max_in_fligth: unknown option"), std::string::npos)
      << bad.err;
}

// A command line of the old names runs the same audit, with one warning per old name.
TEST_F(AuditTest, TheOldFlagNamesStillRunTheSameAudit) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto r = RunProcess({VISA_BIN,
                       "audit",
                       "--manifest",
                       manifest_,
                       "--vlm",
                       sim.base_url(),
                       "--model",
                       "Qwen/Qwen3-VL-8B-Instruct",
                       "--bank",
                       dir_ + "/old",
                       "--bank-shards",
                       "1",
                       "--inflight",
                       "8",
                       "--timeout-s",
                       "30",
                       "--max-attempts",
                       "3",
                       "--lease-s",
                       "60",
                       "--sync-full",
                       "--max-crop-pixels",
                       "0"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* warning :
       {"--vlm is now --vlm-endpoints", "--model is now --vlm-model",
        "--inflight is now --vlm-max-in-flight", "--timeout-s is now --vlm-request-timeout-s",
        "--max-attempts is now --vlm-max-attempts", "--lease-s is now --workers-lease-s",
        "--sync-full is now --bank-synchronous-full",
        "--max-crop-pixels is now --vlm-max-crop-pixels"}) {
    EXPECT_NE(r.err.find(warning), std::string::npos) << warning << " in\n" << r.err;
  }
  ASSERT_EQ(Audit(sim, dir_ + "/new").exit_code, 0);
  EXPECT_EQ(Export(dir_ + "/old"), Export(dir_ + "/new"));
}

// The worker's lines in `visa audit` are text among the command's own, not logfmt: each failed
// crop is one line, and retries and the drain are left to the summary.
TEST_F(AuditTest, TheWorkersLinesAreTextAndOnlyWhatNeedsAPerson) {
  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--rate-503", "0.6"}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  auto r = RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints",
                       sim.base_url(), "--bank", dir_ + "/bank", "--bank-shards", "1",
                       "--vlm-max-attempts", "1", "--vlm-max-in-flight", "8"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* logfmt : {"ts=", "level=", "event="}) {
    EXPECT_EQ(r.err.find(logfmt), std::string::npos) << r.err;
  }
  const size_t at = r.out.find(", failed ");
  ASSERT_NE(at, std::string::npos) << r.out;
  const int failed = std::stoi(r.out.substr(at + 9));
  EXPECT_GT(failed, 0) << r.out;
  int failed_lines = 0;
  for (size_t p = r.err.find("visa audit: failed: "); p != std::string::npos;
       p = r.err.find("visa audit: failed: ", p + 1)) {
    ++failed_lines;
  }
  EXPECT_EQ(failed_lines, failed) << r.err;
}

TEST_F(AuditTest, BadFlagsAreNamed) {
  auto r = RunProcess({VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints",
                       "http://127.0.0.1:1/v1", "--bank", dir_ + "/b", "--shard", "3/3"});
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--shard"), std::string::npos) << r.err;
  auto m = RunProcess({VISA_BIN, "audit", "--manifest", dir_ + "/none.jsonl", "--vlm-endpoints",
                       "http://127.0.0.1:1/v1", "--bank", dir_ + "/b", "--bank-shards", "1"});
  EXPECT_EQ(m.exit_code, 1);
  EXPECT_NE(m.err.find("--manifest"), std::string::npos) << m.err;
}

}  // namespace

namespace {

TEST_F(AuditTest, ThreeEndpointsOneKilledMidRunLosesNothing) {
  std::vector<visa::testing::SimProcess> sims;
  for (int i = 0; i < 3; ++i) {
    sims.push_back(visa::testing::SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "40"}, 5));
    ASSERT_TRUE(sims.back().ok()) << sims.back().error();
  }
  std::string bank = dir_ + "/bank";
  std::string vlm = sims[0].base_url() + "," + sims[1].base_url() + "," + sims[2].base_url();
  visa::testing::Child c = visa::testing::Child::Start(
      {VISA_BIN, "audit", "--manifest", manifest_, "--vlm-endpoints", vlm, "--bank", bank,
       "--vlm-max-in-flight", "2", "--vlm-request-timeout-s", "5", "--bank-shards", "1"},
      dir_ + "/audit.log");
  for (int i = 0; i < 200 && sims[1].Log().size() < 5; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  sims[1].child().Kill(SIGKILL);  // one endpoint dies mid-run
  EXPECT_EQ(c.Wait(), 0) << visa::testing::ReadFile(dir_ + "/audit.log");
  auto audits = Export(bank);
  EXPECT_EQ(audits.size(), static_cast<size_t>(kCrops));
  for (const auto& [key, audit] : audits) {
    EXPECT_EQ(audit.find(" failed"), std::string::npos) << key << ": " << audit;
  }
  EXPECT_GT(sims[0].Log().size() + sims[2].Log().size(), sims[1].Log().size());
}

}  // namespace
