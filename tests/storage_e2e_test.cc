// The bank attacked from outside, with real processes and real files: a shard emptied,
// removed or with a corrupt page (every command refuses it, naming the file and the way out;
// `visa merge --salvage` saves the rest; `visa check` finds it), the serve lock's old file
// deleted under a live server (a second server is still refused), a bank on a read-only mount
// (stats, get, export and a read-only server work), and a full disk: in process with the
// power-cut VFS failing writes with SQLITE_FULL under a real AuditWorker, and with a real
// `visa serve` whose bank is on a 3 MiB tmpfs (skipped where mounting is not permitted).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/mount.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "audit/audit_worker.h"
#include "core/prompt.h"
#include "core/shard.h"
#include "storage/bank.h"
#include "storage/power_cut_vfs.h"
#include "storage/sample_records.h"
#include "storage/shard_files.h"
#include "storage/spoiled_record.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"
#include "vlm/vlm_client.h"

namespace visa::testing {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr uint32_t kShards = 4;
constexpr int kAudits = 120;

std::string ShardFile(const std::string& bank, uint32_t i) {
  return bank + "/" + storage::internal::ShardFileName(i, kShards);
}

// A closed bank of kShards shards holding kAudits audits.
void MakeBank(const std::string& bank) {
  storage::BankOptions o;
  o.create_shards = kShards;
  auto b = storage::Bank::Open(bank, o);
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  std::vector<AuditRecord> recs;
  for (int i = 0; i < kAudits; ++i) recs.push_back(storage::SampleAudit(3, i));
  ASSERT_TRUE((*b)->CommitAudits(recs).ok());
}

int InShard(uint32_t shard) {
  int n = 0;
  for (int i = 0; i < kAudits; ++i)
    n += ShardOf(storage::SampleAudit(3, i).key(), kShards) == shard;
  return n;
}

// Runs a command that should exit at once; one still running after `seconds` (a server that
// started when it should have refused) is killed by timeout(1): exit code 137.
RunResult RunBounded(const std::vector<std::string>& argv, int seconds = 20) {
  std::vector<std::string> bounded = {"/usr/bin/timeout", "-s", "KILL", std::to_string(seconds)};
  bounded.insert(bounded.end(), argv.begin(), argv.end());
  return RunProcess(bounded);
}

void CorruptMiddlePage(const std::string& path) {
  // The bank is closed: the shard file holds everything. Page size 4096 (SQLite's default).
  const auto size = static_cast<int64_t>(fs::file_size(path));
  ASSERT_GT(size, 8 * 4096);
  std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
  f.seekp((size / 4096 / 2) * 4096);
  f << std::string(4096, '\x5a');
}

// The health of `service` as the server says it, or the error.
std::string Health(client::AuditClient& c, const std::string& service = "") {
  StatusOr<std::string> h = c.HealthCheck(service);
  return h.ok() ? *h : h.status().ToString();
}

bool WaitFor(const std::function<bool()>& done, std::chrono::milliseconds limit) {
  const auto until = Clock::now() + limit;
  while (Clock::now() < until) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return done();
}

class StorageE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = MakeTempDir("storage_e2e");
    bank_ = dir_ + "/bank";
  }
  void TearDown() override {
    for (auto it = mounts_.rbegin(); it != mounts_.rend(); ++it) ::umount2(it->c_str(), MNT_DETACH);
    fs::remove_all(dir_);
  }
  // Mounts (mount(8) arguments); false when this machine does not permit it.
  bool Mount(const std::vector<std::string>& args, const std::string& target) {
    std::vector<std::string> argv = {"/usr/bin/mount"};
    argv.insert(argv.end(), args.begin(), args.end());
    RunResult r = RunProcess(argv);
    if (r.exit_code != 0) {
      mount_error_ = r.err;
      return false;
    }
    mounts_.push_back(target);
    return true;
  }

  std::string dir_, bank_, mount_error_;
  std::vector<std::string> mounts_;
};

TEST_F(StorageE2eTest, AnEmptiedShardIsRefusedByEveryCommandAndSalvageSavesTheRest) {
  MakeBank(bank_);
  ASSERT_EQ(
      RunProcess({VISA_BIN, "export", "--bank", bank_, "--out", dir_ + "/all.jsonl"}).exit_code, 0);
  const std::string shard = ShardFile(bank_, 0);
  fs::resize_file(shard, 0);  // truncate -s 0
  const std::string key = storage::SampleAudit(3, 0).key();
  const std::vector<std::vector<std::string>> commands = {
      {VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank", bank_,
       "--auth-allow-unauthenticated"},
      {VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank", bank_, "--bank-shards", "4",
       "--auth-allow-unauthenticated"},
      {VISA_BIN, "stats", "--bank", bank_},
      {VISA_BIN, "get", key, "--bank", bank_},
      {VISA_BIN, "export", "--bank", bank_, "--out", "-"},
      {VISA_BIN, "import", "--bank", bank_, "--in", dir_ + "/all.jsonl"},
      {VISA_BIN, "merge", "--out", dir_ + "/m", "--bank-shards", "2", bank_},
      {VISA_BIN, "check", "--bank", bank_},
  };
  for (const auto& argv : commands) {
    RunResult r = RunBounded(argv);
    EXPECT_EQ(r.exit_code, 1) << argv[1] << ": " << r.err;
    EXPECT_NE(r.err.find(shard), std::string::npos) << argv[1] << ": " << r.err;
    EXPECT_NE(r.err.find("visa merge --salvage"), std::string::npos) << argv[1] << ": " << r.err;
    EXPECT_EQ(r.err.find("open it writable"), std::string::npos) << argv[1] << ": " << r.err;
  }
  EXPECT_EQ(fs::file_size(shard), 0u) << "no command wrote to the emptied shard";

  RunResult saved = RunProcess(
      {VISA_BIN, "merge", "--salvage", "--out", dir_ + "/saved", "--bank-shards", "2", bank_});
  ASSERT_EQ(saved.exit_code, 0) << saved.err;
  EXPECT_NE(saved.err.find("left out: " + shard), std::string::npos) << saved.err;
  RunResult out = RunProcess({VISA_BIN, "export", "--bank", dir_ + "/saved", "--out", "-"});
  ASSERT_EQ(out.exit_code, 0) << out.err;
  EXPECT_EQ(std::count(out.out.begin(), out.out.end(), '\n'), kAudits - InShard(0));
}

TEST_F(StorageE2eTest, CheckFindsACorruptPageAndServeRefusesTheBankAtOpen) {
  MakeBank(bank_);
  RunResult help = RunProcess({VISA_BIN, "check", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE((help.out + help.err).find("integrity_check"), std::string::npos);
  RunResult sound = RunProcess({VISA_BIN, "check", "--bank", bank_});
  EXPECT_EQ(sound.exit_code, 0) << sound.err;
  EXPECT_NE(sound.err.find("all 4 shards sound"), std::string::npos) << sound.err;
  EXPECT_EQ(RunProcess({VISA_BIN, "check"}).exit_code, 2);

  const std::string shard = ShardFile(bank_, 2);
  CorruptMiddlePage(shard);
  RunResult check = RunProcess({VISA_BIN, "check", "--bank", bank_});
  EXPECT_EQ(check.exit_code, 1) << check.err;
  EXPECT_NE(check.err.find(shard), std::string::npos) << check.err;
  EXPECT_NE(check.err.find("1 of 4 shards are not sound"), std::string::npos) << check.err;

  RunResult serve = RunBounded({VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank",
                                bank_, "--auth-allow-unauthenticated"});
  EXPECT_EQ(serve.exit_code, 1) << serve.err;
  EXPECT_NE(serve.err.find(shard + " fails quick_check"), std::string::npos) << serve.err;
  EXPECT_NE(serve.err.find("visa merge --salvage"), std::string::npos) << serve.err;

  // Skipping the check is the operator's choice: the server starts.
  WriteTokenFiles(dir_);
  ServerProcess s = ServerProcess::Start(dir_, {"--bank-skip-quick-check"});
  EXPECT_GT(s.port(), 0);
}

TEST_F(StorageE2eTest, DeletingTheOldLockFileDoesNotLetASecondServerTakeTheBank) {
  WriteTokenFiles(dir_);
  ServerProcess first = ServerProcess::Start(dir_, {"--bank-shards", "2"});
  ASSERT_GT(first.port(), 0);
  fs::remove(bank_ + "/serve.lock");  // what let a second server in, when the lock lived there
  RunResult second = RunBounded({VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank",
                                 bank_, "--auth-allow-unauthenticated"});
  EXPECT_EQ(second.exit_code, 1) << second.err;
  EXPECT_NE(second.err.find("another `visa serve` is working this bank"), std::string::npos)
      << second.err;
  // Through another path to the same directory too (the lock is on the directory's inode).
  fs::create_directory_symlink(bank_, dir_ + "/alias");
  RunResult alias = RunBounded({VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank",
                                dir_ + "/alias", "--auth-allow-unauthenticated"});
  EXPECT_EQ(alias.exit_code, 1) << alias.err;
  EXPECT_EQ(Health(*first.Client(TestRole::kReader)), "SERVING");
}

TEST_F(StorageE2eTest, AReadOnlyBankServesStatsGetExportAndAReadOnlyServer) {
  // The bank is made in <dir>/src and mounted read-only at <dir>/bank (the harness's bank).
  const std::string src = dir_ + "/src", ro = bank_;
  MakeBank(src);
  fs::create_directories(ro);
  if (!Mount({"--bind", src, ro}, ro) || !Mount({"-o", "remount,bind,ro", ro}, ro)) {
    GTEST_SKIP() << "a read-only bind mount is not permitted here: " << mount_error_;
  }
  ASSERT_NE(::access((ro + "/x").c_str(), F_OK), 0);
  std::ofstream probe(ro + "/probe");
  ASSERT_FALSE(probe.good()) << "the mount is writable";

  RunResult stats = RunProcess({VISA_BIN, "stats", "--bank", ro, "--json"});
  EXPECT_EQ(stats.exit_code, 0) << stats.err;
  const AuditRecord want = storage::SampleAudit(3, 7);
  RunResult get = RunProcess({VISA_BIN, "get", want.key(), "--bank", ro, "--json"});
  EXPECT_EQ(get.exit_code, 0) << get.err;
  EXPECT_NE(get.out.find(want.key()), std::string::npos);
  RunResult exp = RunProcess({VISA_BIN, "export", "--bank", ro, "--out", dir_ + "/out.jsonl"});
  EXPECT_EQ(exp.exit_code, 0) << exp.err;
  const std::string jsonl = ReadFile(dir_ + "/out.jsonl");
  EXPECT_EQ(std::count(jsonl.begin(), jsonl.end(), '\n'), kAudits);
  RunResult check = RunProcess({VISA_BIN, "check", "--bank", ro});
  EXPECT_EQ(check.exit_code, 0) << check.err;

  // A writing server is refused with the reason; a read-only one serves.
  WriteTokenFiles(dir_);
  RunResult writer = RunBounded({VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank", ro,
                                 "--auth-allow-unauthenticated"});
  EXPECT_EQ(writer.exit_code, 1) << writer.err;
  EXPECT_NE(writer.err.find("--bank-read-only"), std::string::npos) << writer.err;
  ServerProcess s = ServerProcess::Start(dir_, {"--bank-read-only"});
  ASSERT_GT(s.port(), 0) << s.log();
  auto got = s.Client(TestRole::kReader)->GetAudit(want.key());
  ASSERT_TRUE(got.ok()) << got.status().ToString();
  EXPECT_EQ(got->key(), want.key());
  EXPECT_EQ(Health(*s.Client(TestRole::kReader), "visa.bank.writes"), "NOT_SERVING");
}

TEST_F(StorageE2eTest, AReadOnlyBankWithAnUnfinishedLogSaysHowToFinishItAndNeverAdvisesSalvage) {
  // What a writer killed mid-run leaves, mounted read-only: the shard files as of the bank's
  // creation and a -wal beside each holding every commit since, with no -shm.
  const std::string src = dir_ + "/src", ro = bank_, work = dir_ + "/work";
  {
    storage::BankOptions o;
    o.create_shards = kShards;
    ASSERT_TRUE(storage::Bank::Open(work, o).ok());
  }
  fs::create_directories(src);
  for (uint32_t i = 0; i < kShards; ++i) fs::copy_file(ShardFile(work, i), ShardFile(src, i));
  for (const auto& e : fs::directory_iterator(work)) {  // the manifest, when there is one
    if (e.path().extension() == ".json")
      fs::copy_file(e.path(), src + "/" + e.path().filename().string());
  }
  {
    auto b = storage::Bank::Open(work, {});
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    std::vector<AuditRecord> recs;
    for (int i = 0; i < kAudits; ++i) recs.push_back(storage::SampleAudit(3, i));
    ASSERT_TRUE((*b)->CommitAudits(recs).ok());
    for (uint32_t i = 0; i < kShards; ++i) {
      ASSERT_GT(fs::file_size(ShardFile(work, i) + "-wal"), 0u);
      fs::copy_file(ShardFile(work, i) + "-wal", ShardFile(src, i) + "-wal");
    }
  }
  fs::create_directories(ro);
  if (!Mount({"--bind", src, ro}, ro) || !Mount({"-o", "remount,bind,ro", ro}, ro)) {
    GTEST_SKIP() << "a read-only bind mount is not permitted here: " << mount_error_;
  }
  for (const std::vector<std::string>& argv :
       {std::vector<std::string>{VISA_BIN, "check", "--bank", ro},
        {VISA_BIN, "stats", "--bank", ro},
        {VISA_BIN, "export", "--bank", ro, "--out", "-"},
        {VISA_BIN, "merge", "--salvage", "--out", dir_ + "/m", "--shards", "2", ro}}) {
    RunResult r = RunBounded(argv);
    EXPECT_EQ(r.exit_code, 1) << argv[1] << ": " << r.err;
    EXPECT_NE(r.err.find(ShardFile(ro, 0) + " holds an unfinished write-ahead log"),
              std::string::npos)
        << argv[1] << ": " << r.err;
    EXPECT_NE(r.err.find("`visa import --bank " + ro + " --in /dev/null`"), std::string::npos)
        << argv[1] << ": " << r.err;
    EXPECT_EQ(r.err.find("salvage"), std::string::npos) << argv[1] << ": " << r.err;
  }
  EXPECT_FALSE(fs::exists(dir_ + "/m")) << "nothing salvaged from a bank that is not damaged";

  // The advice, followed where the directory can be written, finishes the log: the read-only
  // mount then reads every audit.
  RunResult finish = RunProcess({VISA_BIN, "import", "--bank", src, "--in", "/dev/null"});
  ASSERT_EQ(finish.exit_code, 0) << finish.err;
  EXPECT_FALSE(fs::exists(ShardFile(src, 0) + "-wal"));
  RunResult check = RunProcess({VISA_BIN, "check", "--bank", ro});
  EXPECT_EQ(check.exit_code, 0) << check.err;
  RunResult out = RunProcess({VISA_BIN, "export", "--bank", ro, "--out", "-"});
  ASSERT_EQ(out.exit_code, 0) << out.err;
  EXPECT_EQ(std::count(out.out.begin(), out.out.end(), '\n'), kAudits);
}

TEST_F(StorageE2eTest, AForeignShardZeroOfATwoShardBankIsBlamedByCheckStatsServeAndSalvage) {
  // One shard of each bank: a vote of the shards tied, and blamed the genuine shard 1.
  const std::string other = dir_ + "/other";
  for (const std::string& d : {bank_, other}) {
    storage::BankOptions o;
    o.create_shards = 2;
    auto b = storage::Bank::Open(d, o);
    ASSERT_TRUE(b.ok()) << b.status().ToString();
    std::vector<AuditRecord> recs;
    for (int i = 0; i < kAudits; ++i) recs.push_back(storage::SampleAudit(d == bank_ ? 3 : 4, i));
    ASSERT_TRUE((*b)->CommitAudits(recs).ok());
  }
  const std::string foreign = bank_ + "/" + storage::internal::ShardFileName(0, 2);
  const std::string genuine = bank_ + "/" + storage::internal::ShardFileName(1, 2);
  fs::copy_file(other + "/" + storage::internal::ShardFileName(0, 2), foreign,
                fs::copy_options::overwrite_existing);
  for (const std::vector<std::string>& argv :
       {std::vector<std::string>{VISA_BIN, "check", "--bank", bank_},
        {VISA_BIN, "stats", "--bank", bank_},
        {VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank-dir", bank_,
         "--auth-allow-unauthenticated"}}) {
    RunResult r = RunBounded(argv);
    EXPECT_EQ(r.exit_code, 1) << argv[1] << ": " << r.err;
    EXPECT_NE(r.err.find(foreign + " belongs to another bank"), std::string::npos)
        << argv[1] << ": " << r.err;
    EXPECT_EQ(r.err.find(genuine), std::string::npos) << argv[1] << ": " << r.err;
  }
  RunResult saved = RunProcess(
      {VISA_BIN, "merge", "--salvage", "--out", dir_ + "/saved", "--shards", "2", bank_});
  ASSERT_EQ(saved.exit_code, 0) << saved.err;
  EXPECT_NE(saved.err.find("left out: " + foreign), std::string::npos) << saved.err;
  RunResult out = RunProcess({VISA_BIN, "export", "--bank", dir_ + "/saved", "--out", "-"});
  ASSERT_EQ(out.exit_code, 0) << out.err;
  int genuine_audits = 0;
  for (int i = 0; i < kAudits; ++i) {
    const std::string key = storage::SampleAudit(3, i).key();
    const bool kept = out.out.find("\"" + key + "\"") != std::string::npos;
    EXPECT_EQ(kept, ShardOf(key, 2) == 1) << key;
    genuine_audits += ShardOf(key, 2) == 1;
  }
  EXPECT_EQ(std::count(out.out.begin(), out.out.end(), '\n'), genuine_audits)
      << "none of the other bank's audits";
}

TEST_F(StorageE2eTest, SalvageReadsAroundADamagedPageKeepsTheRestAndNamesWhatItLost) {
  MakeBank(bank_);
  const std::string shard = ShardFile(bank_, 2);
  StatusOr<storage::DamagedPage> page = storage::OverwriteItemsPage(shard, 800);
  ASSERT_TRUE(page.ok()) << page.status().ToString();
  RunResult check = RunProcess({VISA_BIN, "check", "--bank", bank_});
  EXPECT_EQ(check.exit_code, 1) << check.err;
  EXPECT_NE(check.err.find(shard), std::string::npos) << check.err;
  // Every other record is still decoded, and what the page held is counted.
  const std::string lost = std::to_string(page->cells);
  EXPECT_NE(check.err.find(shard + ": " + lost + " audits on pages SQLite refuses"),
            std::string::npos)
      << check.err;
  EXPECT_NE(check.err.find("0 of " + std::to_string(kAudits - page->cells) + " records are not, " +
                           lost + " more on pages SQLite refuses"),
            std::string::npos)
      << check.err;
  RunResult stats = RunProcess({VISA_BIN, "stats", "--bank", bank_});
  EXPECT_EQ(stats.exit_code, 1) << stats.err;
  EXPECT_NE(stats.err.find("--salvage"), std::string::npos) << stats.err;

  RunResult saved = RunProcess(
      {VISA_BIN, "merge", "--salvage", "--out", dir_ + "/saved", "--shards", "2", bank_});
  ASSERT_EQ(saved.exit_code, 0) << saved.err;
  EXPECT_NE(saved.err.find("lost: " + shard + ": " + lost + " audits on pages SQLite refuses"),
            std::string::npos)
      << saved.err;
  EXPECT_NE(saved.err.find(lost + " audits of the inputs could not be read"), std::string::npos)
      << saved.err;
  RunResult out = RunProcess({VISA_BIN, "export", "--bank", dir_ + "/saved", "--out", "-"});
  ASSERT_EQ(out.exit_code, 0) << out.err;
  EXPECT_EQ(std::count(out.out.begin(), out.out.end(), '\n'), kAudits - page->cells);
  EXPECT_LT(page->cells, InShard(2)) << "one page of the shard, not all of it";
}

// The crops of a painted dataset, with their JPEG bytes.
std::vector<storage::CropToEnqueue> PaintedCrops(const std::string& dir, int n) {
  std::vector<storage::CropToEnqueue> out;
  for (const CropRecord& c : WriteCropDataset(dir, n)) {
    out.push_back({c, ReadFile(dir + "/" + c.image_path)});
  }
  return out;
}

// A worker's options with the audit prompt and a lease of a minute.
audit::WorkerOptions PromptedWorker() {
  audit::WorkerOptions wo;
  wo.lease = std::chrono::seconds(60);
  wo.prompt = AuditPrompt::Get().text;
  wo.prompt_version = AuditPrompt::Get().version;
  return wo;
}

std::map<std::string, int> RequestsPerImage(const SimProcess& sim) {
  std::map<std::string, int> n;
  for (const auto& line : sim.Log()) ++n[line.value("image_hash", "")];
  return n;
}

TEST_F(StorageE2eTest, AFullDiskUnderTheWorkerHoldsTheAnswersAndResumesByItself) {
  constexpr int kCrops = 24;
  auto sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "150"}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::vector<storage::CropToEnqueue> crops = PaintedCrops(dir_, kCrops);
  storage::PowerCutVfs vfs;  // the default VFS of every connection opened from here
  storage::BankOptions o;
  o.create_shards = 2;
  auto bank = storage::Bank::Open(bank_, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  auto queued = (*bank)->Enqueue(crops, false);
  ASSERT_TRUE(queued.ok()) << queued.status().ToString();
  for (const auto& q : *queued) ASSERT_TRUE(q.status.ok()) << q.status.ToString();

  vlm::VlmClientOptions vo;
  vo.endpoints.push_back({sim.base_url(), 4});
  vo.request_timeout_ms = 10000;
  auto client = vlm::VlmClient::Create(vo);
  ASSERT_TRUE(client.ok()) << client.status().ToString();
  audit::WorkerOptions wo = PromptedWorker();
  wo.storage_retry = std::chrono::milliseconds(50);
  wo.storage_retry_max = std::chrono::milliseconds(200);
  audit::AuditWorker worker(bank->get(), client->get(), wo);
  worker.Start();
  ASSERT_TRUE(WaitFor([&] { return sim.Log().size() >= 4; }, std::chrono::seconds(20)));

  vfs.SetDiskFull(true);
  ASSERT_TRUE(WaitFor([&] { return !worker.storage_error().empty(); }, std::chrono::seconds(20)));
  EXPECT_NE(worker.storage_error().find("RESOURCE_EXHAUSTED"), std::string::npos)
      << worker.storage_error();
  ASSERT_TRUE(WaitFor([&] { return worker.counts().held > 0; }, std::chrono::seconds(20)));
  // Nothing new is leased while the disk is full: the requests stop once those in flight end.
  std::this_thread::sleep_for(std::chrono::milliseconds(600 * TestTimeScale()));
  const size_t sent_while_full = sim.Log().size();
  std::this_thread::sleep_for(std::chrono::milliseconds(800 * TestTimeScale()));
  EXPECT_EQ(sim.Log().size(), sent_while_full) << "leasing went on with the disk full";
  const WorkProgress p = worker.Progress(1);
  EXPECT_FALSE(p.storage_error.empty());
  EXPECT_GT(p.answers_held, 0);
  auto mid = (*bank)->CountsByState();
  ASSERT_TRUE(mid.ok());
  EXPECT_EQ(mid->failed, 0) << "a full disk is not the crops' fault";

  vfs.SetDiskFull(false);
  ASSERT_TRUE(WaitFor(
      [&] {
        auto c = (*bank)->CountsByState();
        return c.ok() && c->done == kCrops;
      },
      std::chrono::seconds(60)))
      << "done " << (*bank)->CountsByState()->done;
  EXPECT_EQ(worker.storage_error(), "");
  EXPECT_EQ(worker.counts().held, 0);
  EXPECT_EQ((*bank)->CountsByState()->failed, 0);
  worker.Drain(std::chrono::seconds(5));
  // Every answer was kept: no image went to the endpoint twice.
  const auto per_image = RequestsPerImage(sim);
  EXPECT_EQ(per_image.size(), static_cast<size_t>(kCrops));
  for (const auto& [hash, n] : per_image) EXPECT_EQ(n, 1) << hash;
  for (const auto& c : crops) {
    auto a = (*bank)->GetAudit(c.crop.audit_key);
    ASSERT_TRUE(a.ok()) << a.status().ToString();
    EXPECT_NE(a->status, AuditStatus::kFailed) << a->error;
  }
}

TEST_F(StorageE2eTest, ARunningWorkerReleasesExpiredLeasesItDoesNotHold) {
  constexpr int kCrops = 8;
  auto sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "20"}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  storage::BankOptions o;
  o.create_shards = 2;
  auto bank = storage::Bank::Open(bank_, o);
  ASSERT_TRUE(bank.ok()) << bank.status().ToString();
  ASSERT_TRUE((*bank)->Enqueue(PaintedCrops(dir_, kCrops), false).ok());
  // Leases whose holder lost them (a write that failed before this fix, a dead process): they
  // expire in 300 ms, long before anyone restarts the server.
  auto lost = (*bank)->LeasePending(kCrops, std::chrono::milliseconds(300));
  ASSERT_TRUE(lost.ok());
  ASSERT_EQ(lost->size(), static_cast<size_t>(kCrops));
  vlm::VlmClientOptions vo;
  vo.endpoints.push_back({sim.base_url(), 4});
  auto client = vlm::VlmClient::Create(vo);
  ASSERT_TRUE(client.ok()) << client.status().ToString();
  audit::WorkerOptions wo = PromptedWorker();
  wo.expire_every = std::chrono::milliseconds(100);
  audit::AuditWorker worker(bank->get(), client->get(), wo);
  worker.Start();
  EXPECT_TRUE(WaitFor(
      [&] {
        auto c = (*bank)->CountsByState();
        return c.ok() && c->done == kCrops;
      },
      std::chrono::seconds(30 * TestTimeScale())));
  EXPECT_EQ(worker.counts().expired, kCrops);
  worker.Drain(std::chrono::seconds(5));
}

// The lease limit at its line: a crop whose first `faults` requests meet an HTTP 500 (one
// attempt per lease), under a worker with the default limit of 3 leases. Returns the crops'
// counts when every crop is done or failed, and the requests each image got.
struct LeaseOutcome {
  storage::StateCounts counts;
  std::map<std::string, int> requests;
  std::vector<AuditRecord> records;
};

LeaseOutcome RunWithRetryableFaults(const std::string& dir, const std::string& bank_dir,
                                    int faults) {
  constexpr int kCrops = 3;
  LeaseOutcome out;
  fs::create_directories(dir);
  auto sim = SimProcess::Start(
      VISA_SIM_BIN,
      {"--rate-500", "1", "--max-faults-per-image", std::to_string(faults), "--latency-ms", "5"},
      5);
  EXPECT_TRUE(sim.ok()) << sim.error();
  if (!sim.ok()) return out;
  storage::BankOptions o;
  o.create_shards = 2;
  auto bank = storage::Bank::Open(bank_dir, o);
  EXPECT_TRUE(bank.ok()) << bank.status().ToString();
  if (!bank.ok()) return out;
  const std::vector<storage::CropToEnqueue> crops = PaintedCrops(dir, kCrops);
  EXPECT_TRUE((*bank)->Enqueue(crops, false).ok());
  vlm::VlmClientOptions vo;
  vo.endpoints.push_back({sim.base_url(), 4});
  vo.max_attempts = 1;                  // one request per lease
  vo.breaker_failure_threshold = 1000;  // the endpoint is never paused
  auto client = vlm::VlmClient::Create(vo);
  EXPECT_TRUE(client.ok()) << client.status().ToString();
  if (!client.ok()) return out;
  audit::WorkerOptions wo = PromptedWorker();
  EXPECT_EQ(wo.max_leases, 3);
  audit::AuditWorker worker(bank->get(), client->get(), wo);
  worker.Start();
  EXPECT_TRUE(WaitFor(
      [&] {
        auto c = (*bank)->CountsByState();
        return c.ok() && c->done + c->failed == kCrops;
      },
      std::chrono::seconds(30 * TestTimeScale())));
  worker.Drain(std::chrono::seconds(5));
  out.counts = *(*bank)->CountsByState();
  out.requests = RequestsPerImage(sim);
  for (const auto& c : crops) {
    auto a = (*bank)->GetAudit(c.crop.audit_key);
    EXPECT_TRUE(a.ok()) << a.status().ToString();
    if (a.ok()) out.records.push_back(*a);
  }
  return out;
}

TEST_F(StorageE2eTest, ACropIsFailedAtItsThirdRetryableFailureAndDoneWhenTheThirdLeaseAnswers) {
  // Two failures: the third lease is still allowed and answers.
  LeaseOutcome two = RunWithRetryableFaults(dir_ + "/two", dir_ + "/two/bank", 2);
  EXPECT_EQ(two.counts.done, 3);
  EXPECT_EQ(two.counts.failed, 0);
  ASSERT_EQ(two.requests.size(), 3u);
  for (const auto& [hash, n] : two.requests) EXPECT_EQ(n, 3) << hash;
  for (const AuditRecord& r : two.records) EXPECT_NE(r.status, AuditStatus::kFailed) << r.error;

  // Three failures: the third is the last; no fourth lease.
  LeaseOutcome three = RunWithRetryableFaults(dir_ + "/three", dir_ + "/three/bank", 3);
  EXPECT_EQ(three.counts.done, 0);
  EXPECT_EQ(three.counts.failed, 3);
  ASSERT_EQ(three.requests.size(), 3u);
  for (const auto& [hash, n] : three.requests) EXPECT_EQ(n, 3) << hash;
  for (const AuditRecord& r : three.records) {
    EXPECT_EQ(r.status, AuditStatus::kFailed);
    EXPECT_NE(r.error.find("gave up after 3 leases"), std::string::npos) << r.error;
  }
}

TEST_F(StorageE2eTest, ARealFullTmpfsUnderVisaServeLosesNoAnswerAndRecoversWithoutARestart) {
  const std::string mnt = dir_ + "/mnt";
  fs::create_directories(mnt);
  if (!Mount({"-t", "tmpfs", "-o", "size=3m", "tmpfs", mnt}, mnt)) {
    GTEST_SKIP() << "mounting a tmpfs is not permitted here: " << mount_error_;
  }
  constexpr int kCrops = 30;
  auto sim = SimProcess::Start(VISA_SIM_BIN, {"--latency-ms", "250"}, 5);
  ASSERT_TRUE(sim.ok()) << sim.error();
  WriteCropDataset(dir_, kCrops);
  fs::create_directories(mnt + "/bank");
  fs::create_directory_symlink(mnt + "/bank", bank_);  // the harness's <dir>/bank on the tmpfs
  WriteTokenFiles(dir_);
  ServerProcess s =
      ServerProcess::Start(dir_, {"--vlm-endpoints", sim.base_url(), "--vlm-max-in-flight", "4",
                                  "--bank-shards", "2", "--workers-lease-s", "120"});
  ASSERT_GT(s.port(), 0);
  RunResult submit = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                                 dir_ + "/writer.tokens", "--manifest", dir_ + "/manifest.jsonl"});
  ASSERT_EQ(submit.exit_code, 0) << submit.err;
  ASSERT_TRUE(WaitFor([&] { return sim.Log().size() >= 6; }, std::chrono::seconds(30)));

  // Fill the disk.
  {
    std::ofstream filler(mnt + "/filler", std::ios::binary);
    const std::string chunk(16384, 'f');
    while (filler.write(chunk.data(), chunk.size()) && filler.flush()) {
    }
  }
  auto reader = s.Client(TestRole::kReader);
  // The server notices (before this was fixed it failed crops for it, or left them leased).
  EXPECT_TRUE(WaitFor(
      [&] {
        auto p = reader->GetProgress();
        return p.ok() && (!p->storage_error().empty() || p->failed() > 0);
      },
      std::chrono::seconds(30)))
      << s.log();
  auto p = reader->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->failed(), 0) << "a full disk is not the crops' fault";
  EXPECT_NE(p->storage_error().find("full"), std::string::npos) << p->storage_error();
  EXPECT_EQ(Health(*reader, "visa.bank.writes"), "NOT_SERVING");
  EXPECT_EQ(Health(*reader), "SERVING") << "queries go on";

  fs::remove(mnt + "/filler");
  ASSERT_TRUE(WaitFor(
      [&] {
        auto q = reader->GetProgress();
        return q.ok() && q->done() == kCrops;
      },
      std::chrono::seconds(60)))
      << s.log();
  p = reader->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->failed(), 0);
  EXPECT_EQ(p->leased(), 0) << "no crop is left leased";
  EXPECT_EQ(p->storage_error(), "");
  EXPECT_EQ(Health(*reader, "visa.bank.writes"), "SERVING");
  const std::string log = s.log();
  EXPECT_NE(log.find("worker.storage_down"), std::string::npos);
  EXPECT_NE(log.find("worker.storage_recovered"), std::string::npos);
  for (const auto& [hash, n] : RequestsPerImage(sim)) EXPECT_EQ(n, 1) << hash;
}

}  // namespace
}  // namespace visa::testing
