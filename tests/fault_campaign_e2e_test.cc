// The fault campaign: generation over a generated nuScenes dataset (visa_gen_dataset
// + visa extract) by the real `visa serve` against the VLM simulator with every fault kind on at
// once, while the server is SIGKILLed 10 times at random moments of its work and restarted. At
// the end:
//   - every crop has exactly one audit record: valid, repaired or invalid (raw answer kept), or
//     failed with its reason;
//   - the simulator's request log shows no crop sent after its audit was committed;
//   - every shard passes PRAGMA integrity_check (after each kill, and at the end);
//   - with the re-audit policy on (R = kReauditBelow), the next views of instances whose audits
//     are unusable were audited, one at a time, and no held view was ever sent;
//   - the scan bombs among the submitted crops (tests/tooling/hostile_images.h) are refused by
//     every submission, reach neither the bank nor the simulator, and change nothing else.
// Each kill comes once a life has finished a random 1..8 more crops (and a random 0..40 ms
// after), so it lands in the middle of work on any machine, fast or slow (TSan): never before
// the first crop is queued, and early enough that crops are left for the last life (a commit
// may finish a few more crops at once than asked for).
// The offsets come from a seed printed at the start; VISA_FAULT_SEED=<n> replays one.
// Where the machine permits mounting, the bank lives on a tmpfs that one life fills up (a file
// takes every free byte) until the server reports the bank refusing writes, then frees: no crop
// may fail for it, and the life goes on to its kill. Elsewhere that life runs without it.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <thread>

#include "core/record_json.h"
#include "core/shard.h"
#include "core/view_key.h"
#include "extract/crop_extractor.h"
#include "sim/painted_crop.h"
#include "sim/vlm_sim_faults.h"
#include "storage/bank.h"
#include "storage/test_bank.h"
#include "tests/service_harness.h"
#include "tests/tooling/hostile_images.h"
#include "tests/tooling/sim_process.h"

namespace visa::testing {
namespace {

using Clock = std::chrono::steady_clock;

constexpr int kKills = 10;
// Thirteen fault kinds at 7% each: 91% of the simulator's answers are faulty in some way
// (13 kinds at 10% would exceed 100%).
constexpr const char* kFaultRate = "0.07";
// An oversized answer's content: far beyond the server's vlm.max_response_bytes (64 KiB).
constexpr int64_t kOversizedBytes = int64_t{64} << 20;
constexpr int kStallMs = 1500;  // beyond the server's 1 s request timeout
constexpr int kFullDiskLife = 2;
// Instances given two more views (painted crops), audited when the earlier ones are unusable.
constexpr int kInstancesWithViews = 40;
constexpr double kReauditBelow = 0.5;

// A tmpfs mounted at `dir` for the life of the object (mounted() false where not permitted).
class Tmpfs {
 public:
  Tmpfs(const std::string& dir, const std::string& size) : dir_(dir) {
    std::filesystem::create_directories(dir);
    mounted_ = RunProcess({"/usr/bin/mount", "-t", "tmpfs", "-o", "size=" + size, "tmpfs", dir})
                   .exit_code == 0;
  }
  ~Tmpfs() { Unmount(); }
  void Unmount() {
    if (mounted_) RunProcess({"/usr/bin/umount", "-l", dir_});
    mounted_ = false;
  }
  bool mounted() const { return mounted_; }

 private:
  std::string dir_;
  bool mounted_ = false;
};

// Writes `path` until the filesystem is full.
void FillDisk(const std::string& path) {
  std::ofstream filler(path, std::ios::binary);
  const std::string chunk(1 << 16, 'f');
  while (filler.write(chunk.data(), static_cast<std::streamsize>(chunk.size())) && filler.flush()) {
  }
}

uint64_t CampaignSeed() {
  if (const char* s = std::getenv("VISA_FAULT_SEED"); s != nullptr && *s != 0) {
    return std::strtoull(s, nullptr, 10);
  }
  return std::random_device{}();
}

// Crops of a generated dataset, as a user makes them: the generator, then `visa extract`.
std::vector<CropRecord> ExtractDataset(const std::string& dir) {
  const std::string root = dir + "/nus";
  RunResult gen = RunProcess({GEN_BIN, "--out", root, "--scenes", "5", "--val-scenes", "0",
                              "--samples-per-scene", "2", "--seed", "13", "--no-occupancy"});
  EXPECT_EQ(gen.exit_code, 0) << gen.err;
  RunResult ex = RunProcess({VISA_BIN, "extract", "--dataroot", root, "--version", "v1.0-trainval",
                             "--split", "train", "--out", dir + "/crops", "--threads", "2"});
  EXPECT_EQ(ex.exit_code, 0) << ex.err;
  StatusOr<std::vector<CropRecord>> m = extract::ReadManifest(dir + "/crops/manifest.jsonl");
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return m.ok() ? *m : std::vector<CropRecord>{};
}

// Scan bombs (and a JPEG whose header claims more than its data) appended to the manifest as
// crops of their own keys; returns the keys. Each costs its check a few ms at most.
std::vector<std::string> AddBombs(const std::string& dir, const CropRecord& like) {
  const std::string real = ReadFile(dir + "/crops/" + like.image_path);
  const std::pair<const char*, std::string> bombs[] = {
      {"bomb-empty-scans", EmptyScanBomb(4000)},
      {"bomb-many-scans", ManyScanJpeg(400, 1024)},
      {"bomb-claims-4096", JpegClaimingSize(real, 4096, 4096)},
  };
  std::vector<std::string> keys;
  std::ofstream m(dir + "/crops/manifest.jsonl", std::ios::app);
  for (const auto& [key, bytes] : bombs) {
    CropRecord c = like;
    c.audit_key = c.instance_token = key;
    c.image_path = std::string("crops/") + key + ".jpg";
    c.image_hash = "";
    c.crop_width = c.crop_height = 0;
    std::ofstream(dir + "/crops/" + c.image_path, std::ios::binary) << bytes;
    m << CropRecordToJsonLine(c) << "\n";
    keys.push_back(key);
  }
  return keys;
}

// Views 1 and 2 of the first kInstancesWithViews instances, appended to the manifest (each its
// own painted image); returns them.
std::vector<CropRecord> AddViews(const std::string& dir, const std::vector<CropRecord>& crops) {
  std::vector<CropRecord> views;
  std::ofstream m(dir + "/crops/manifest.jsonl", std::ios::app);
  for (int i = 0; i < kInstancesWithViews && i < static_cast<int>(crops.size()); ++i) {
    for (int k = 1; k <= 2; ++k) {
      CropRecord c = crops[i];
      const std::string jpeg =
          sim::PaintCropJpeg({.cls = c.annotation_class.value_or(ObjectClass::kCar),
                              .width = 64 + 32 * k,
                              .height = 64 + 32 * k,
                              .seed = static_cast<uint64_t>(9000 + 3 * i + k)});
      c.instance_key = crops[i].audit_key;
      c.view_rank = k;
      c.audit_key = ViewKey(c.instance_key, k);
      c.image_path = "views/" + std::to_string(i) + "_" + std::to_string(k) + ".jpg";
      c.image_hash = Hex64(Fnv1a64(jpeg));
      c.crop_width = c.crop_height = 64 + 32 * k;
      std::filesystem::create_directories(dir + "/crops/views");
      std::ofstream(dir + "/crops/" + c.image_path, std::ios::binary) << jpeg;
      m << CropRecordToJsonLine(c) << "\n";
      views.push_back(c);
    }
  }
  return views;
}

bool UsableForPolicy(const AuditRecord& r) {
  return (r.status == AuditStatus::kValid || r.status == AuditStatus::kRepaired) &&
         r.audit.reliability && *r.audit.reliability >= kReauditBelow;
}

// A `visa submit` run that got through its manifest: exit 0, or 1 for the bombs' rejections
// alone (a broken stream says "rerun the same command" and is rerun next life).
bool SubmitFinished(int rc, const std::string& log) {
  return rc == 0 || (rc == 1 && log.find("rerun the same command") == std::string::npos &&
                     log.find("0 bad manifest lines") != std::string::npos);
}

std::vector<std::string> SimArgs() {
  std::vector<std::string> args = {"--stall-ms",        std::to_string(kStallMs),
                                   "--retry-after-s",   "1",
                                   "--latency-ms",      "20",
                                   "--latency-dist",    "exponential",
                                   "--oversized-bytes", std::to_string(kOversizedBytes)};
  for (const char* f :
       {"400", "429", "500", "503", "stall", "drop", "truncated", "invalid-json", "wrong-types",
        "unknown-class", "out-of-range", "missing-fields", "oversized"}) {
    args.push_back(std::string("--rate-") + f);
    args.push_back(kFaultRate);
  }
  return args;
}

std::vector<std::string> ServeArgs(const SimProcess& sim) {
  return {"--vlm-endpoints",         sim.base_url(),
          "--vlm-max-in-flight",     "24",
          "--vlm-request-timeout-s", "1",
          "--vlm-connect-timeout-s", "1",
          "--bank-shards",           "4",
          "--workers-drain-s",       "5",
          "--reaudit-below",         std::to_string(kReauditBelow),
          "--server-log-level",      "info"};
}

Child StartSubmit(const ServerProcess& s, const std::string& dir, int life) {
  return Child::Start(
      {VISA_BIN, "submit", "--server", s.address(), "--token-file", dir + "/writer.tokens",
       "--manifest", dir + "/crops/manifest.jsonl", "--chunk", "40"},
      dir + "/submit-" + std::to_string(life) + ".log");
}

std::unique_ptr<storage::Bank> OpenReadOnly(const std::string& dir) {
  storage::BankOptions o;
  o.read_only = true;
  return storage::OpenTestBank(dir, o);
}

TEST(FaultCampaignTest, EveryFaultAtOnceAndTenSigkillsLoseNothingAndResendNothingCommitted) {
  const uint64_t seed = CampaignSeed();
  std::cout << "fault campaign seed " << seed << " (replay: VISA_FAULT_SEED=" << seed << ")\n";
  SCOPED_TRACE("VISA_FAULT_SEED=" + std::to_string(seed));
  std::mt19937_64 rng(seed);

  const std::string dir = MakeTempDir("fault_campaign");
  const auto t_dataset = Clock::now();
  const std::vector<CropRecord> crops = ExtractDataset(dir);
  const double dataset_s = std::chrono::duration<double>(Clock::now() - t_dataset).count();
  ASSERT_GE(crops.size(), 150u) << "the generated dataset is too small for a campaign";
  const auto n = static_cast<int64_t>(crops.size());
  const std::vector<std::string> bombs = AddBombs(dir, crops[0]);
  const std::vector<CropRecord> views = AddViews(dir, crops);
  const auto n_all = static_cast<int64_t>(crops.size() + views.size());  // views included
  std::map<std::string, std::set<std::string>> keys_of_hash;
  for (const CropRecord& c : crops) keys_of_hash[c.image_hash].insert(c.audit_key);
  for (const CropRecord& c : views) keys_of_hash[c.image_hash].insert(c.audit_key);

  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, SimArgs(), seed);
  ASSERT_TRUE(sim.ok()) << sim.error();

  const std::string bank_dir = dir + "/bank";
  Tmpfs tmpfs(dir + "/mnt", "64m");
  if (tmpfs.mounted()) {
    std::filesystem::create_directories(dir + "/mnt/bank");
    std::filesystem::create_directory_symlink(dir + "/mnt/bank", bank_dir);
  } else {
    std::cout << "no tmpfs (mounting not permitted): the full-disk life is left out\n";
  }
  bool full_disk_seen = false;
  bool submitted = false;
  int kills_with_leases = 0, kills_mid_work = 0;  // with crops leased / leased or submitting
  int64_t done_before = 0;
  int progressed_lives = 0;
  auto t_start = Clock::now();
  double kills_s = 0;
  for (int life = 0; life <= kKills; ++life) {
    ServerProcess s = ServerProcess::Start(dir, ServeArgs(sim));
    ASSERT_GT(s.port(), 0) << "life " << life;
    std::optional<Child> submit;
    if (!submitted) submit = StartSubmit(s, dir, life);
    if (life == kKills) {
      kills_s = std::chrono::duration<double>(Clock::now() - t_start).count();
      // The last life runs to the end: submission finishes, then the queue empties.
      if (submit) {
        const int rc = submit->Wait();
        const std::string log = ReadFile(dir + "/submit-" + std::to_string(life) + ".log");
        ASSERT_TRUE(SubmitFinished(rc, log)) << log;
        // Every bomb refused at intake, naming why.
        for (const std::string& key : bombs) {
          EXPECT_NE(log.find(": rejected " + key + ": image: JPEG"), std::string::npos)
              << key << "\n"
              << log;
        }
        EXPECT_NE(log.find(std::to_string(bombs.size()) + " rejected"), std::string::npos) << log;
        submitted = true;
      }
      auto reader = s.Client(TestRole::kReader);
      ASSERT_NE(reader, nullptr);
      auto until = Clock::now() + std::chrono::seconds(60);
      v1::Progress p;
      while (Clock::now() < until) {
        StatusOr<v1::Progress> got = reader->GetProgress();
        if (got.ok()) {
          p = *got;
          if (p.total() + p.held() == n_all && p.pending() == 0 && p.leased() == 0) break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      ASSERT_EQ(p.total() + p.held(), n_all);
      ASSERT_EQ(p.pending() + p.leased(), 0) << "not finished in time: " << p.ShortDebugString();
      s.child().Kill(SIGTERM);
      EXPECT_EQ(s.child().Wait(), 0) << s.log();
      break;
    }
    if (life == kFullDiskLife && tmpfs.mounted()) {
      // The disk fills under the running server, which must say so; then space returns.
      auto reader = s.Client(TestRole::kReader);
      ASSERT_NE(reader, nullptr);
      FillDisk(dir + "/mnt/filler");
      const auto give_up = Clock::now() + std::chrono::seconds(20 * TestTimeScale());
      while (Clock::now() < give_up && !full_disk_seen) {
        StatusOr<v1::Progress> got = reader->GetProgress();
        full_disk_seen = got.ok() && !got->storage_error().empty();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      std::filesystem::remove(dir + "/mnt/filler");
      std::cout << "life " << life << ": disk full, then freed\n";
    }
    // A random moment of this life's work: once it has finished 1..8 more crops (audited or
    // failed), 0..40 ms later, while others are being submitted, leased, sent or committed. A
    // life that makes no progress in 30 s (x TestTimeScale) is killed anyway.
    {
      const int64_t target = done_before + 1 + static_cast<int64_t>(rng() % 8);
      const auto give_up = Clock::now() + std::chrono::seconds(30 * TestTimeScale());
      auto reader = s.Client(TestRole::kReader);
      ASSERT_NE(reader, nullptr);
      while (Clock::now() < give_up) {
        StatusOr<v1::Progress> got = reader->GetProgress();
        if (got.ok() && got->done() + got->failed() >= target) break;
        // Nothing left to kill in the middle of (a slow build finished early): no waiting.
        if (got.ok() && got->total() + got->held() == n_all &&
            got->pending() + got->leased() == 0) {
          break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(rng() % 41));
    }
    const bool submitting = submit && submit->running();
    s.child().Kill(SIGKILL);
    ASSERT_EQ(s.child().Wait(), -SIGKILL);
    if (submit) {  // a broken submission is rerun next life
      const int rc = submit->Wait();
      submitted = SubmitFinished(rc, ReadFile(dir + "/submit-" + std::to_string(life) + ".log"));
    }

    std::unique_ptr<storage::Bank> bank = OpenReadOnly(bank_dir);
    ASSERT_NE(bank, nullptr) << "after kill " << life + 1;
    Status integrity = bank->CheckIntegrity();
    ASSERT_TRUE(integrity.ok()) << "after kill " << life + 1 << ": " << integrity.ToString();
    StatusOr<storage::StateCounts> c = bank->CountsByState();
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    kills_with_leases += c->leased > 0;
    kills_mid_work += c->leased > 0 || submitting;
    progressed_lives += c->done + c->failed > done_before;
    done_before = c->done + c->failed;
    std::cout << "kill " << life + 1 << ": pending=" << c->pending << " leased=" << c->leased
              << " done=" << c->done << " failed=" << c->failed << "\n";
  }
  ASSERT_TRUE(submitted);
  if (tmpfs.mounted()) {
    EXPECT_TRUE(full_disk_seen) << "the server never reported the full disk";
  }
  const double secs = std::chrono::duration<double>(Clock::now() - t_start).count();

  // Stalled requests hold the simulator's answer (and its log line) for kStallMs after they
  // arrived; wait them out so the log holds every request ever sent.
  std::this_thread::sleep_for(std::chrono::milliseconds(kStallMs + 500));
  const std::vector<nlohmann::json> log = sim.Log();

  // ---- the bank
  std::unique_ptr<storage::Bank> bank = OpenReadOnly(bank_dir);
  ASSERT_NE(bank, nullptr);
  Status integrity = bank->CheckIntegrity();
  EXPECT_TRUE(integrity.ok()) << integrity.ToString();
  StatusOr<storage::StateCounts> counts = bank->CountsByState();
  ASSERT_TRUE(counts.ok());
  EXPECT_EQ(counts->pending, 0);
  EXPECT_EQ(counts->leased, 0);
  EXPECT_EQ(counts->done + counts->failed + counts->held, n_all);

  // Every crop (every view's, all_views): exactly one record, with its commit time.
  std::map<std::string, AuditRecord> records;
  int duplicates = 0;
  storage::ListFilter every_view;
  every_view.all_views = true;
  ASSERT_TRUE(bank->ForEachAudit(every_view,
                                 [&](const AuditRecord& r) {
                                   duplicates += records.count(r.key()) > 0;
                                   records[r.key()] = r;
                                   return Status::Ok();
                                 })
                  .ok());
  EXPECT_EQ(duplicates, 0);
  std::map<std::string, int> by_status;
  int oversized_records = 0;
  for (const CropRecord& c : crops) {
    SCOPED_TRACE(c.audit_key);
    auto it = records.find(c.audit_key);
    ASSERT_NE(it, records.end()) << "a crop without an audit record";
    const AuditRecord& r = it->second;
    ++by_status[std::string(AuditStatusName(r.status))];
    EXPECT_EQ(r.crop, c) << "the stored crop is the extracted one";
    EXPECT_GE(r.completed_unix_ms, r.created_unix_ms);
    if (r.status == AuditStatus::kFailed) {
      // The only permanent fault is HTTP 400; retryable ones fail a crop only after 3 leases;
      // a full disk fails none.
      EXPECT_TRUE(r.error.find("HTTP 400") != std::string::npos ||
                  r.error.find("gave up after") != std::string::npos)
          << r.error;
      EXPECT_EQ(bank->GetItem(c.audit_key)->state, storage::CropState::kFailed);
    } else {
      EXPECT_FALSE(r.raw_response.empty()) << "an answered crop keeps the raw answer";
      // Bounded by vlm.max_response_bytes (an oversized answer keeps its first 4 KiB).
      EXPECT_LE(r.raw_response.size(), size_t{64} << 10);
      EXPECT_EQ(r.endpoint, sim.base_url());
      if (r.status == AuditStatus::kInvalid) {
        EXPECT_FALSE(r.error.empty());
        oversized_records += r.error.find("vlm.max_response_bytes") != std::string::npos;
      }
      EXPECT_EQ(bank->GetItem(c.audit_key)->state, storage::CropState::kDone);
    }
  }
  // Views: audited one at a time while the instance's audits were unusable; the rest held.
  int audited_views = 0, reaudited = 0;
  for (const CropRecord& v : views) {
    SCOPED_TRACE(v.audit_key);
    auto it = records.find(v.audit_key);
    bool earlier_usable = false;
    for (int k = 0; k < v.view_rank; ++k) {
      auto e = records.find(ViewKey(v.instance_key, k));
      if (e == records.end()) {  // held: so are the later views
        EXPECT_EQ(it, records.end())
            << "view " << k << " has no record, view " << v.view_rank << " was due only after it";
        continue;
      }
      earlier_usable = earlier_usable || UsableForPolicy(e->second);
    }
    if (it == records.end()) {
      EXPECT_TRUE(earlier_usable) << "held although every earlier view is unusable (lost)";
      EXPECT_EQ(bank->GetItem(v.audit_key)->state, storage::CropState::kHeld);
    } else {
      EXPECT_FALSE(earlier_usable) << "audited although an earlier view was usable";
      EXPECT_EQ(it->second.crop, v);
      ++audited_views;
      reaudited += v.view_rank == 1;
    }
  }
  EXPECT_GT(reaudited, 0) << "no instance was re-audited";
  EXPECT_EQ(records.size(), crops.size() + audited_views)
      << "records for keys that were never submitted";
  for (const std::string& key : bombs) {
    EXPECT_EQ(records.count(key), 0u) << key;
    EXPECT_EQ(bank->GetItem(key).status().code(), StatusCode::kNotFound) << key;
  }
  EXPECT_GT(oversized_records, 0) << "no crop ended with an oversized answer";

  // ---- the simulator's log: nothing sent for a crop after its audit was committed.
  // The record's completed_unix_ms is read just before its commit transaction, on the same
  // machine clock as the simulator's t_ms (arrival, when its handler starts), so the commit is
  // at or after it. A request in flight when the commit happened arrived before it (a stalled
  // request of a killed server is logged long after, but with its arrival time: lines are in
  // order of completion, so compare times, not positions). A request that arrived after the
  // commit was sent after it.
  // Two crops may have the same bytes (the simulator only sees those): a request for such an
  // image is late only when it arrived after the commits of all of them.
  std::map<std::string, int64_t> committed_at;  // image hash -> last commit of its crops
  for (const auto& [hash, keys] : keys_of_hash) {
    int64_t last = 0;
    for (const std::string& k : keys) {
      auto r = records.find(k);
      last = std::max(last, r == records.end() ? INT64_MAX : r->second.completed_unix_ms);
    }
    committed_at[hash] = last;
  }
  std::map<std::string, int> outcomes;
  int resent = 0, unknown_images = 0;
  for (const nlohmann::json& e : log) {
    ++outcomes[e.value("outcome", "")];
    const std::string hash = e.value("image_hash", "");
    auto c = committed_at.find(hash);
    if (c == committed_at.end()) {
      ++unknown_images;
      continue;
    }
    if (c->second == INT64_MAX && ++resent <= 10) {
      ADD_FAILURE() << "image " << hash << " of " << *keys_of_hash[hash].begin()
                    << " sent although it has no audit (a held view)";
    }
    const int64_t t = e.value("t_ms", int64_t{0});
    if (t > c->second && ++resent <= 10) {
      ADD_FAILURE() << "image " << hash << " of crop " << *keys_of_hash[hash].begin() << " sent at "
                    << t << " (" << e.value("outcome", "") << "), after its audit was committed at "
                    << c->second;
    }
  }
  EXPECT_EQ(resent, 0);
  EXPECT_EQ(unknown_images, 0) << "the simulator saw images that are no crop of the dataset";

  // The campaign exercised what it claims: every fault kind was injected, the kills hit work
  // in flight, and generation moved on between kills.
  for (int f = 1; f < sim::kNumFaults; ++f) {
    std::string name(sim::FaultName(static_cast<sim::Fault>(f)));
    EXPECT_GT(outcomes[name], 0) << "fault " << name << " never injected";
  }
  EXPECT_GE(kills_mid_work, kKills / 2) << "most kills should land mid-submission or with crops "
                                           "leased";
  EXPECT_GE(progressed_lives, 3) << "generation hardly progressed between kills";

  std::cout << "fault campaign: " << n << " crops + " << views.size() << " views (" << audited_views
            << " audited), " << log.size() << " requests, " << kKills << " SIGKILLs ("
            << kills_with_leases << " with crops leased, " << kills_mid_work
            << " mid-work); dataset " << dataset_s << " s, lives with kills " << kills_s
            << " s, to the end " << secs << " s; audits:";
  for (const auto& [st, k] : by_status) std::cout << " " << st << "=" << k;
  std::cout << "; outcomes:";
  for (const auto& [o, k] : outcomes) std::cout << " " << o << "=" << k;
  std::cout << "\n";
  tmpfs.Unmount();
  if (!HasFailure()) std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing
