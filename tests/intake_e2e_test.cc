// Hostile crop images and files against a real `visa serve` (and `visa submit`, `visa
// gallery`), as an attacker or an unlucky operator would send them:
//   - progressive-JPEG scan bombs arriving on four streams while readers query: the readers'
//     latency stays low (the image checks have their own threads) and each bomb is refused;
//   - JPEGs whose data does not cover their header (a lying size, half a file, random scan
//     data) are refused and never reach the VLM;
//   - PNG crops go through: stored, sent as image/png, shown in the gallery;
//   - `visa submit` refuses an oversize image, a link to /dev/zero, a directory and a FIFO
//     without reading them, counts them, and sends the rest.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>
#include <thread>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/record_json.h"
#include "core/shard.h"
#include "sim/painted_crop.h"
#include "tests/service_harness.h"
#include "tests/tooling/hostile_images.h"
#include "tests/tooling/sim_process.h"

namespace visa::testing {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

CropRecord Renamed(const CropRecord& base, const std::string& key) {
  CropRecord c = base;
  c.audit_key = key;
  c.instance_token = key;
  c.image_hash = "";
  c.crop_width = c.crop_height = 0;
  return c;
}

// Waits until the server has `n` crops done or failed.
void WaitDone(const ServerProcess& s, int64_t n) {
  auto reader = s.Client(TestRole::kReader);
  ASSERT_NE(reader, nullptr);
  const auto until = Clock::now() + std::chrono::seconds(60 * TestTimeScale());
  v1::Progress p;
  while (Clock::now() < until) {
    StatusOr<v1::Progress> got = reader->GetProgress();
    if (got.ok()) p = *got;
    if (got.ok() && p.done() + p.failed() >= n && p.pending() + p.leased() == 0) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  FAIL() << "not done in time: " << p.ShortDebugString();
}

// GetStats latencies (ms) from `threads` readers until *stop.
std::vector<double> ReadWhile(const ServerProcess& s, int threads, const std::atomic<bool>* stop,
                              std::atomic<int>* errors) {
  std::mutex mu;
  std::vector<double> all;
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&] {
      auto reader = s.Client(TestRole::kReader);
      std::vector<double> mine;
      while (!*stop) {
        const auto t0 = Clock::now();
        if (!reader->GetStats().ok()) ++*errors;
        mine.push_back(MsSince(t0));
      }
      std::lock_guard<std::mutex> lock(mu);
      all.insert(all.end(), mine.begin(), mine.end());
    });
  }
  for (std::thread& t : pool) t.join();
  return all;
}

TEST(IntakeE2eTest, ReadersKeepAnsweringWhileScanBombsArrive) {
  const std::string dir = MakeTempDir("intake_bombs");
  const std::vector<CropRecord> crops = WriteCropDataset(dir, 20);
  ServerProcess s = ServerProcess::Start(dir);
  ASSERT_GT(s.port(), 0);
  {
    auto w = s.Client(TestRole::kWriter);
    auto sub = w->StartSubmit(std::chrono::seconds(30));
    for (const CropRecord& c : crops)
      ASSERT_TRUE(sub->Write(c, ReadFile(dir + "/" + c.image_path)));
    StatusOr<v1::SubmitCropsResponse> sum = sub->Finish();
    ASSERT_TRUE(sum.ok()) << sum.status().ToString();
    ASSERT_EQ(sum->accepted(), 20);
  }
  std::atomic<int> errors{0};
  // Quiet: the readers' latency on this machine now.
  std::atomic<bool> stop{false};
  std::thread quiet_timer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(700));
    stop = true;
  });
  std::vector<double> quiet = ReadWhile(s, 2, &stop, &errors);
  quiet_timer.join();

  // Four streams, each a bomb as found (4000 empty scans) and one of well-formed scans past the
  // limit, while the readers go on.
  const std::string empty_scans = EmptyScanBomb(4000), many_scans = ManyScanJpeg(800);
  stop = false;
  std::vector<double> loaded;
  std::thread readers([&] { loaded = ReadWhile(s, 2, &stop, &errors); });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::vector<std::string> reasons(8);
  std::vector<int64_t> accepted(4, -1);
  std::vector<std::thread> bombers;
  const auto t_bombs = Clock::now();
  for (int b = 0; b < 4; ++b) {
    bombers.emplace_back([&, b] {
      auto w = s.Client(TestRole::kWriter);
      auto sub = w->StartSubmit(std::chrono::seconds(120));
      sub->Write(Renamed(crops[0], "bomb-empty-" + std::to_string(b)), empty_scans);
      sub->Write(Renamed(crops[0], "bomb-many-" + std::to_string(b)), many_scans);
      StatusOr<v1::SubmitCropsResponse> sum = sub->Finish();
      if (!sum.ok()) return;
      accepted[b] = sum->accepted();
      for (int k = 0; k < sum->rejections_size() && k < 2; ++k) {
        reasons[2 * b + k] = sum->rejections(k).reason();
      }
    });
  }
  for (std::thread& t : bombers) t.join();
  const double bombs_ms = MsSince(t_bombs);
  stop = true;
  readers.join();

  for (int b = 0; b < 4; ++b) {
    EXPECT_EQ(accepted[b], 0) << "stream " << b;
    EXPECT_NE(reasons[2 * b].find("image: JPEG does not decode cleanly"), std::string::npos)
        << reasons[2 * b];
    EXPECT_NE(reasons[2 * b + 1].find("more than 100 scans"), std::string::npos)
        << reasons[2 * b + 1];
  }
  EXPECT_EQ(errors.load(), 0);
  const double quiet_p99 = Percentile(quiet, 0.99), p99 = Percentile(loaded, 0.99);
  const double max_ms = loaded.empty() ? 0 : *std::max_element(loaded.begin(), loaded.end());
  std::cout << "readers: quiet p99 " << quiet_p99 << " ms (" << quiet.size() << " calls); with "
            << "bombs p99 " << p99 << " ms, max " << max_ms << " ms (" << loaded.size()
            << " calls); bombs refused in " << bombs_ms << " ms\n";
  ASSERT_GE(loaded.size(), 20u);
  // 50 ms, or twice what this (loaded) machine gives without bombs. Before the image checks had
  // their own threads and a scan limit, readers waited seconds.
  const double limit = std::max(50.0, 2 * quiet_p99) * TestTimeScale();
  EXPECT_LT(p99, limit) << "readers stalled by image checks";
  // A stall holds few calls (p99 can miss it): no call may wait long either.
  EXPECT_LT(max_ms, 1000.0 * TestTimeScale()) << "a reader waited for the image checks";
  EXPECT_LT(bombs_ms, 10000.0 * TestTimeScale());

  // SIGTERM while checks are queued and running: the server drains and exits cleanly.
  std::vector<std::thread> late;
  for (int b = 0; b < 4; ++b) {
    late.emplace_back([&, b] {
      auto w = s.Client(TestRole::kWriter);
      auto sub = w->StartSubmit(std::chrono::seconds(60));
      for (int k = 0; k < 3; ++k) {
        sub->Write(Renamed(crops[0], "late-" + std::to_string(b) + "-" + std::to_string(k)),
                   many_scans);
      }
      (void)sub->Finish();  // a summary, or the shutdown's status
    });
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0) << s.log();
  for (std::thread& t : late) t.join();
  fs::remove_all(dir);
}

TEST(IntakeE2eTest, JpegsWhoseDataDoesNotCoverTheHeaderAreRefusedAndNeverReachTheVlm) {
  const std::string dir = MakeTempDir("intake_lies");
  const std::vector<CropRecord> crops = WriteCropDataset(dir, 3);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(dir, {"--vlm-endpoints", sim.base_url()});
  ASSERT_GT(s.port(), 0);
  const std::string real = sim::PaintCropJpeg({.width = 183, .height = 112});
  struct Bad {
    const char* key;
    std::string image;
    const char* says;
  };
  const Bad bad[] = {
      {"claims-4096", JpegClaimingSize(real, 4096, 4096), "premature end of data segment"},
      {"half-plus-eoi", HalfJpegWithEnd(real), "JPEG does not decode cleanly"},
      {"random-scan", RandomScanJpeg(real, 3000, 7), "JPEG does not decode cleanly"},
      {"scan-bomb", EmptyScanBomb(3000), "JPEG does not decode cleanly"},
  };
  std::set<std::string> good_hashes;
  auto w = s.Client(TestRole::kWriter);
  auto sub = w->StartSubmit(std::chrono::seconds(60));
  for (const CropRecord& c : crops) {
    good_hashes.insert(c.image_hash);
    ASSERT_TRUE(sub->Write(c, ReadFile(dir + "/" + c.image_path)));
  }
  for (const Bad& b : bad) ASSERT_TRUE(sub->Write(Renamed(crops[0], b.key), b.image));
  StatusOr<v1::SubmitCropsResponse> sum = sub->Finish();
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  EXPECT_EQ(sum->accepted(), 3);
  ASSERT_EQ(sum->rejections_size(), static_cast<int>(std::size(bad)));
  for (int k = 0; k < sum->rejections_size(); ++k) {
    EXPECT_EQ(sum->rejections(k).audit_key(), bad[k].key);
    EXPECT_EQ(sum->rejections(k).index(), 3 + k);
    EXPECT_EQ(sum->rejections(k).reason().rfind("image: ", 0), 0u) << sum->rejections(k).reason();
    EXPECT_NE(sum->rejections(k).reason().find(bad[k].says), std::string::npos)
        << bad[k].key << ": " << sum->rejections(k).reason();
  }
  WaitDone(s, 3);
  const std::vector<nlohmann::json> log = sim.Log();
  EXPECT_GE(log.size(), 3u);
  for (const nlohmann::json& e : log) {
    EXPECT_TRUE(good_hashes.count(e.value("image_hash", ""))) << e.dump();
  }
  auto reader = s.Client(TestRole::kReader);
  for (const Bad& b : bad) {
    EXPECT_EQ(reader->GetAudit(b.key).status().code(), StatusCode::kNotFound) << b.key;
  }
  fs::remove_all(dir);
}

// Rewrites crop i of a WriteCropDataset manifest as a PNG (8-bit BGR, or 16-bit RGBA).
void MakePng(const std::string& dir, std::vector<CropRecord>* crops, size_t i, bool deep) {
  CropRecord& c = (*crops)[i];
  cv::Mat img = cv::imread(dir + "/" + c.image_path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  if (deep) {
    cv::Mat bgra;
    cv::cvtColor(img, bgra, cv::COLOR_BGR2BGRA);
    bgra.convertTo(img, CV_16UC4, 257);
  }
  std::vector<unsigned char> buf;
  ASSERT_TRUE(cv::imencode(".png", img, buf));
  const std::string png(buf.begin(), buf.end());
  fs::remove(dir + "/" + c.image_path);
  c.image_path = "crops/" + c.audit_key + ".png";
  c.image_hash = Hex64(Fnv1a64(png));
  std::ofstream(dir + "/" + c.image_path, std::ios::binary) << png;
}

void WriteManifest(const std::string& path, const std::vector<CropRecord>& crops) {
  std::ofstream m(path, std::ios::trunc);
  for (const CropRecord& c : crops) m << CropRecordToJsonLine(c) << "\n";
}

TEST(IntakeE2eTest, PngCropsAreStoredSentAsImagePngAndShownInTheGallery) {
  const std::string dir = MakeTempDir("intake_png");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 4);
  MakePng(dir, &crops, 0, /*deep=*/false);
  MakePng(dir, &crops, 1, /*deep=*/true);
  WriteManifest(dir + "/manifest.jsonl", crops);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(dir, {"--vlm-endpoints", sim.base_url()});
  ASSERT_GT(s.port(), 0);
  RunResult sub = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                              dir + "/writer.tokens", "--manifest", dir + "/manifest.jsonl"});
  ASSERT_EQ(sub.exit_code, 0) << sub.err;
  EXPECT_NE(sub.err.find("4 accepted"), std::string::npos) << sub.err;
  WaitDone(s, 4);

  auto reader = s.Client(TestRole::kReader);
  for (const CropRecord& c : crops) {
    StatusOr<AuditRecord> r = reader->GetAudit(c.audit_key);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_NE(r->status, AuditStatus::kFailed) << c.image_path << ": " << r->error;
    EXPECT_EQ(r->crop.image_hash, c.image_hash);
  }
  std::map<std::string, std::string> type_of_hash;
  for (const nlohmann::json& e : sim.Log()) {
    type_of_hash[e.value("image_hash", "")] = e.value("image_type", "");
  }
  EXPECT_EQ(type_of_hash[crops[0].image_hash], "image/png");
  EXPECT_EQ(type_of_hash[crops[1].image_hash], "image/png");
  EXPECT_EQ(type_of_hash[crops[2].image_hash], "image/jpeg");
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0);

  RunResult g = RunProcess(
      {VISA_BIN, "gallery", "--bank", dir + "/bank", "--crops", dir, "--out", dir + "/gallery"});
  ASSERT_EQ(g.exit_code, 0) << g.err;
  EXPECT_NE(g.out.find("gallery: 4 of 4 matching audits"), std::string::npos) << g.out;
  EXPECT_EQ(g.out.find("without an image"), std::string::npos) << g.out;
  fs::remove_all(dir);
}

TEST(IntakeE2eTest, SubmitRefusesFilesItMustNotReadCountsThemAndSendsTheRest) {
  const std::string dir = MakeTempDir("intake_files");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 6);
  // 1: over 16 MiB (gRPC's message limit); 2: a link to /dev/zero; 3: a directory; 4: a FIFO.
  std::ofstream(dir + "/crops/big.jpg", std::ios::binary)
      << ReadFile(dir + "/" + crops[1].image_path) << std::string(17 << 20, '\0');
  crops[1].image_path = "crops/big.jpg";
  fs::create_symlink("/dev/zero", dir + "/crops/zero.jpg");
  crops[2].image_path = "crops/zero.jpg";
  fs::create_directory(dir + "/crops/dir.jpg");
  crops[3].image_path = "crops/dir.jpg";
  ASSERT_EQ(::mkfifo((dir + "/crops/fifo.jpg").c_str(), 0600), 0);
  crops[4].image_path = "crops/fifo.jpg";
  WriteManifest(dir + "/manifest.jsonl", crops);
  ServerProcess s = ServerProcess::Start(dir);
  ASSERT_GT(s.port(), 0);
  const std::vector<std::string> cmd = {VISA_BIN,       "submit",
                                        "--server",     s.address(),
                                        "--token-file", dir + "/writer.tokens",
                                        "--manifest",   dir + "/manifest.jsonl"};
  RunResult r = RunProcess(cmd);
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("2 crops sent: 2 accepted"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("4 refused before sending"), std::string::npos) << r.err;
  const std::string m = dir + "/manifest.jsonl";
  EXPECT_NE(r.err.find("visa submit: " + m + ":2: refused " + crops[1].audit_key),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("over the limit of 8388608"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(m + ":3: refused"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a character device"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a directory"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("a FIFO"), std::string::npos) << r.err;
  auto reader = s.Client(TestRole::kReader);
  StatusOr<v1::Progress> p = reader->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->total(), 2);
  // A rerun does not block at the same place: the two are known, the four refused again.
  RunResult again = RunProcess(cmd);
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.err.find("2 already known"), std::string::npos) << again.err;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing
