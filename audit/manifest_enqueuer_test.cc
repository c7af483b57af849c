// ManifestEnqueuer on a real bank and real JPEG files: the check threads change nothing a
// user sees. The same manifest with damaged images gives the same warnings, in manifest order,
// and the same queue with one thread or four; a file that cannot be read stops the intake at
// its line with nothing of its batch queued; a stop request ends the intake after the record
// it came at, with the batches before it queued.
#include "audit/manifest_enqueuer.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/record_json.h"
#include "sim/painted_manifest.h"
#include "storage/test_bank.h"
#include "tests/tooling/counting_job.h"
#include "tests/tooling/subprocess.h"

namespace visa::audit {
namespace {

namespace fs = std::filesystem;

constexpr int kCrops = 90;

struct Outcome {
  Status finish;
  std::vector<std::string> warnings;
  storage::StateCounts counts;
};

Outcome Enqueue(const std::string& manifest, const std::string& bank_dir, int threads,
                JobControl* job = nullptr) {
  std::unique_ptr<storage::Bank> bank = storage::OpenTestBank(bank_dir, /*create_shards=*/2);
  Outcome out;
  EnqueueOptions eo;
  eo.batch = 40;  // several batches, the last one short
  eo.check_threads = threads;
  ManifestEnqueuer q(bank.get(), manifest, eo, job,
                     [&out](std::string_view w) { out.warnings.emplace_back(w); });
  std::istringstream lines(testing::ReadFile(manifest));
  int64_t n = 0;
  for (std::string line; std::getline(lines, line);) {
    StatusOr<CropRecord> r = CropRecordFromJsonLine(line);
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    out.finish = q.Add(std::move(r).value(), ++n);
    if (!out.finish.ok()) break;
  }
  if (out.finish.ok()) out.finish = q.Finish().status();
  StatusOr<storage::StateCounts> c = bank->CountsByState();
  EXPECT_TRUE(c.ok());
  if (c.ok()) out.counts = *c;
  return out;
}

std::vector<CropRecord> Records(const std::string& manifest) {
  std::vector<CropRecord> v;
  std::istringstream lines(testing::ReadFile(manifest));
  for (std::string line; std::getline(lines, line);) v.push_back(*CropRecordFromJsonLine(line));
  return v;
}

// Cuts a crop file to its first half: its header still parses, its entropy data ends early.
void Truncate(const std::string& path) {
  std::string bytes = testing::ReadFile(path);
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
}

TEST(ManifestEnqueuerTest, CheckThreadsGiveTheSameWarningsInManifestOrderAndTheSameQueue) {
  const std::string dir = testing::MakeTempDir("enqueuer_threads");
  const std::string manifest = sim::WritePaintedManifest(dir + "/crops", kCrops);
  const std::vector<CropRecord> crops = Records(manifest);
  const fs::path base = fs::path(manifest).parent_path();
  // Damaged images spread over the batches; the manifest still carries their old hashes, so
  // the check (not the hash) must refuse them.
  const std::vector<int> damaged = {3, 39, 40, 41, 77, 89};
  for (int i : damaged) Truncate((base / crops[i].image_path).string());

  const Outcome one = Enqueue(manifest, dir + "/bank1", 1);
  const Outcome four = Enqueue(manifest, dir + "/bank4", 4);
  EXPECT_EQ(one.finish.code(), StatusCode::kInvalidArgument) << one.finish.ToString();
  EXPECT_NE(one.finish.message().find("6 crops rejected"), std::string::npos)
      << one.finish.message();
  ASSERT_EQ(one.warnings.size(), damaged.size());
  for (size_t k = 0; k < damaged.size(); ++k) {
    const std::string at = manifest + ":" + std::to_string(damaged[k] + 1) + ": crop " +
                           crops[damaged[k]].audit_key + " rejected: image: JPEG";
    EXPECT_EQ(one.warnings[k].rfind(at, 0), 0u) << one.warnings[k];
  }
  EXPECT_EQ(four.warnings, one.warnings);
  EXPECT_EQ(four.finish.ToString(), one.finish.ToString());
  EXPECT_EQ(one.counts.pending, kCrops - static_cast<int64_t>(damaged.size()));
  EXPECT_EQ(four.counts, one.counts);
  fs::remove_all(dir);
}

TEST(ManifestEnqueuerTest, AnUnreadableFileStopsAtItsLineWithNothingOfItsBatchQueued) {
  const std::string dir = testing::MakeTempDir("enqueuer_unreadable");
  const std::string manifest = sim::WritePaintedManifest(dir + "/crops", kCrops);
  const std::vector<CropRecord> crops = Records(manifest);
  const fs::path base = fs::path(manifest).parent_path();
  fs::remove(base / crops[50].image_path);  // in the second batch (lines 41..80)
  const Outcome out = Enqueue(manifest, dir + "/bank", 4);
  EXPECT_EQ(out.finish.code(), StatusCode::kNotFound) << out.finish.ToString();
  EXPECT_NE(out.finish.message().find(manifest + ":51"), std::string::npos) << out.finish.message();
  EXPECT_EQ(out.counts.total(), 40) << "the first batch only";
  fs::remove_all(dir);
}

TEST(ManifestEnqueuerTest, AStopRequestEndsTheIntakeAfterItsRecordWithTheBatchesBeforeQueued) {
  const std::string dir = testing::MakeTempDir("enqueuer_stop");
  const std::string manifest = sim::WritePaintedManifest(dir + "/crops", kCrops);
  testing::CountingJob stop_at_45(/*stop_at_poll=*/45);  // one poll per record
  const Outcome out = Enqueue(manifest, dir + "/bank", 2, &stop_at_45);
  EXPECT_EQ(out.finish.code(), StatusCode::kCancelled) << out.finish.ToString();
  EXPECT_EQ(out.finish.message(), "interrupted while enqueueing");
  EXPECT_EQ(stop_at_45.polls(), 45);
  EXPECT_EQ(out.counts.total(), 40) << "the first batch only";
  EXPECT_EQ(stop_at_45.done(), 40);  // the job was told what was queued
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::audit
