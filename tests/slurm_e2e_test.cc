// The Slurm recipe for real: a one-node cluster on localhost (slurmctld, slurmd, a private
// munged) started by the test, deploy/slurm/submit.sh submitting a 4-task audit array in which
// the simulator stands in for vLLM, and a merge job that depends on it. Each task writes its
// bank on node-local storage (VISA_LOCAL_DIR), checks it and publishes it to the shared output
// (deploy/publish-bank.sh); the merge reads those copies and publishes its own bank the same
// way. The merged bank must equal the bank one `visa audit` run makes. A port the first task's
// endpoint would take is held by another listener meanwhile, as another array's endpoint on a
// shared node would hold it: the task must pick another.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <thread>
#include <vector>

#include "core/record_json.h"
#include "sim/painted_manifest.h"
#include "tests/tooling/sim_process.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using visa::testing::RunProcess;

// A listener on 127.0.0.1:port that never answers, closed when destroyed; fd < 0 when the port
// was already taken (then something else holds it, which serves the test as well).
struct HeldPort {
  int fd = -1;
  explicit HeldPort(int port) {
    fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd >= 0 &&
        (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || listen(fd, 4) != 0)) {
      close(fd);
      fd = -1;
    }
  }
  ~HeldPort() {
    if (fd >= 0) close(fd);
  }
};

std::map<std::string, std::string> Export(const std::string& bank) {
  std::string out = bank + ".jsonl";
  auto r = RunProcess({VISA_BIN, "export", "--bank", bank, "--out", out});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  std::map<std::string, std::string> audits;
  std::ifstream in(out);
  for (std::string line; std::getline(in, line);) {
    auto rec = visa::AuditRecordFromJsonLine(line);
    if (rec.ok()) audits[rec->key()] = visa::CanonicalAuditToJson(rec->audit).dump();
  }
  return audits;
}

TEST(SlurmTest, ArrayOfShardsThenMergeEqualsOneRun) {
  if (access("/usr/sbin/slurmctld", X_OK) != 0 || access("/usr/sbin/munged", X_OK) != 0) {
    GTEST_SKIP() << "slurm-wlm and munge are not installed (deploy/setup.sh installs them)";
  }
  std::string dir = visa::testing::MakeTempDir("slurm");
  std::string manifest = visa::sim::WritePaintedManifest(dir + "/crops", 60);
  std::string cluster = dir + "/cluster";
  std::string script = std::string(VISA_SOURCE) + "/deploy/slurm/";
  auto up = RunProcess({"/bin/bash", script + "local-cluster.sh", "start", cluster});
  ASSERT_EQ(up.exit_code, 0) << up.out << up.err;
  // Stops the daemons (by the pid files in the cluster directory), then removes the test's
  // directory: removing it first left slurmctld and slurmd running after every run.
  struct Down {
    std::string script, cluster, dir;
    ~Down() {
      RunProcess({"/bin/bash", script + "local-cluster.sh", "stop", cluster});
      fs::remove_all(dir);
    }
  } down{script, cluster, dir};
  std::string conf = "SLURM_CONF=" + cluster + "/slurm.conf";
  const std::string local = dir + "/node-local", out = dir + "/out";

  // Task 0's first candidate (deploy/slurm/audit-array.sbatch: VISA_PORT_BASE, 18000 unset).
  HeldPort held(18000);
  auto submit =
      RunProcess({"/usr/bin/env", "-u", "VISA_PORT_BASE", conf, std::string("VISA_BIN=") + VISA_BIN,
                  std::string("VISA_SIM_BIN=") + VISA_SIM_BIN, "VISA_BANK_SHARDS=2",
                  "VISA_LOCAL_DIR=" + local, "/bin/bash", script + "submit.sh", "--manifest",
                  manifest, "--out", out, "--tasks", "4", "--simulate"});
  ASSERT_EQ(submit.exit_code, 0) << submit.out << submit.err;
  std::string merge_id = submit.out.substr(submit.out.find("merge ") + 6);
  merge_id = merge_id.substr(0, merge_id.find('\n'));
  std::string array_id = submit.out.substr(submit.out.find("array ") + 6);
  array_id = array_id.substr(0, array_id.find('\n'));

  // Wait for the merge job to leave the queue (scontrol forgets it after MinJobAge).
  std::string state;
  for (int i = 0; i < 240; ++i) {
    auto q = RunProcess({"/usr/bin/env", conf, "/usr/bin/scontrol", "show", "job", merge_id});
    size_t p = q.out.find("JobState=");
    state = p == std::string::npos ? "" : q.out.substr(p + 9, q.out.find(' ', p) - p - 9);
    if (state == "COMPLETED" || state == "FAILED" || state == "CANCELLED" || state == "TIMEOUT") {
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  ASSERT_EQ(state, "COMPLETED") << visa::testing::ReadFile(cluster + "/log/slurmctld.log");

  // Written locally, published whole: each task's log names its node-local bank and the
  // shared copy; the shared output holds the checked copies (shard files only, no log of a
  // writer beside them, no temporary name left), node-local storage no bank.
  for (int i = 0; i < 4; ++i) {
    const std::string log =
        visa::testing::ReadFile(out + "/visa-audit-" + array_id + "_" + std::to_string(i) + ".out");
    const std::string line = "publish-bank: " + local + "/visa-" + array_id + "/shard-" +
                             std::to_string(i) + " checked and published to " + out + "/shards/" +
                             std::to_string(i);
    EXPECT_NE(log.find(line), std::string::npos) << log;
    // Published: the shard file alone (tests/publish_bank_test.sh); the merge, reading it on
    // this local disk, may leave an empty log and a -shm beside it, never a transaction.
    const std::string shard = out + "/shards/" + std::to_string(i) + "/shard-00000-of-00001.sqlite";
    EXPECT_TRUE(fs::is_regular_file(shard)) << shard;
    std::error_code ec;
    const uintmax_t wal = fs::file_size(shard + "-wal", ec);
    EXPECT_TRUE(ec || wal == 0) << "a writer wrote to the published copy " << shard;
  }
  EXPECT_NE(visa::testing::ReadFile(out + "/visa-merge-" + merge_id + ".out")
                .find("checked and published to " + out + "/bank"),
            std::string::npos);
  for (const std::string& shared : {out, out + "/shards"}) {
    for (const auto& e : fs::directory_iterator(shared)) {
      EXPECT_NE(e.path().filename().string()[0], '.') << "left behind: " << e.path();
    }
  }
  for (const auto& e : fs::recursive_directory_iterator(local)) {
    EXPECT_FALSE(e.is_regular_file()) << "left on node-local storage: " << e.path();
  }

  auto sim = visa::testing::SimProcess::Start(VISA_SIM_BIN, {}, 0);
  ASSERT_TRUE(sim.ok()) << sim.error();
  // Every array task's simulator has seed 0 (VISA_SIM_SEED), as this one: a fault-free
  // simulator's answer then depends on the image alone.
  auto single = RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--vlm-endpoints",
                            sim.base_url(), "--bank", dir + "/single", "--bank-shards", "1"});
  ASSERT_EQ(single.exit_code, 0) << single.err;
  auto merged = Export(out + "/bank");
  auto one = Export(dir + "/single");
  EXPECT_EQ(merged.size(), 60u);
  ASSERT_EQ(one.size(), 60u);
  int differ = 0;
  for (const auto& [key, audit] : one) {
    auto it = merged.find(key);
    if (it == merged.end() || it->second != audit) ++differ;
  }
  EXPECT_EQ(differ, 0) << "audits differ between the merged array and one run";
}

}  // namespace
