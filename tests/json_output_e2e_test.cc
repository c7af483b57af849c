// `--json` on every command that reports figures (version, progress, submit, audit, check),
// through the real binary: stdout is one JSON document whose figures are those of the text
// form, so a script never parses prose.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/record_json.h"
#include "core/view_key.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"

namespace visa::testing {
namespace {

namespace fs = std::filesystem;

// stdout of a run that must succeed, as JSON (the test fails naming the run otherwise).
nlohmann::json JsonOf(const RunResult& r, const std::string& what) {
  EXPECT_EQ(r.exit_code, 0) << what << ": " << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << what << " printed no JSON: " << r.out;
  return j;
}

class JsonOutputTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir("json-output"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

// `visa progress` watching a server that drains (SIGTERM) ends with the last figures, pending,
// leased and held crops included, and says the server went away, not only an error.
TEST_F(JsonOutputTest, ProgressOfADrainedServerPrintsItsLastFigures) {
  WriteCropDataset(dir_ + "/data", 4);
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  const std::vector<std::string> writer = {"--server", s.address(), "--token-file",
                                           dir_ + "/writer.tokens"};
  std::vector<std::string> submit = {VISA_BIN, "submit", "--manifest",
                                     dir_ + "/data/manifest.jsonl"};
  submit.insert(submit.end(), writer.begin(), writer.end());
  ASSERT_EQ(RunProcess(submit).exit_code, 0);
  std::vector<std::string> watch = {VISA_BIN, "progress", "--interval-ms", "100"};
  watch.insert(watch.end(), writer.begin(), writer.end());
  const std::string log = dir_ + "/progress.log";
  Child progress = Child::Start(watch, log);
  for (int i = 0; i < 100 && ReadFile(log).find("audit:") == std::string::npos; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  s.child().Kill(SIGTERM);
  s.child().Wait();
  EXPECT_EQ(progress.Wait(), 1);
  const std::string out = ReadFile(log);
  EXPECT_NE(out.find("pending=4 leased=0 done=0 failed=0 total=4"), std::string::npos) << out;
  EXPECT_NE(out.find("visa progress: the server stopped"), std::string::npos) << out;
  EXPECT_NE(out.find(" with 4 crops pending; restart it to continue (UNAVAILABLE"),
            std::string::npos)
      << out;
}

TEST_F(JsonOutputTest, VersionPrintsItsFieldsAsJson) {
  nlohmann::json j = JsonOf(RunProcess({VISA_BIN, "version", "--json"}), "version");
  RunResult text = RunProcess({VISA_BIN, "version"});
  ASSERT_TRUE(j.contains("version") && j.contains("sqlite_version")) << j.dump();
  EXPECT_EQ(text.out.rfind("visa " + j["version"].get<std::string>() + " (git " +
                               j["git_revision"].get<std::string>() + ")",
                           0),
            0u)
      << text.out;
}

TEST_F(JsonOutputTest, SubmitProgressAndCheckPrintTheirFiguresAsJson) {
  WriteCropDataset(dir_ + "/data", 5);
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  const std::vector<std::string> writer = {"--server", s.address(), "--token-file",
                                           dir_ + "/writer.tokens"};
  std::vector<std::string> submit = {VISA_BIN, "submit", "--manifest",
                                     dir_ + "/data/manifest.jsonl", "--json"};
  submit.insert(submit.end(), writer.begin(), writer.end());
  nlohmann::json sent = JsonOf(RunProcess(submit), "submit");
  EXPECT_EQ(sent["sent"], 5);
  EXPECT_EQ(sent["accepted"], 5);
  EXPECT_EQ(sent["already_known"], 0);
  EXPECT_EQ(sent["error"], "");
  nlohmann::json again = JsonOf(RunProcess(submit), "submit again");
  EXPECT_EQ(again["already_known"], 5);

  std::vector<std::string> progress = {VISA_BIN, "progress", "--once", "--json"};
  progress.insert(progress.end(), writer.begin(), writer.end());
  nlohmann::json p = JsonOf(RunProcess(progress), "progress");
  EXPECT_EQ(p["pending"], 5) << p.dump();  // no VLM: queued, not audited
  EXPECT_EQ(p["total"], 5);
  EXPECT_EQ(p["done"], 0) << "a zero is printed, not left out";
  EXPECT_TRUE(p["endpoints"].is_array());
  s.child().Kill(SIGTERM);
  s.child().Wait();

  nlohmann::json c =
      JsonOf(RunProcess({VISA_BIN, "check", "--bank", dir_ + "/bank", "--json"}), "check");
  EXPECT_EQ(c["sound"], true);
  EXPECT_EQ(c["shards"], 1);
  EXPECT_TRUE(c["problems"].empty());
  EXPECT_FALSE(c["bank_id"].get<std::string>().empty());
}

TEST_F(JsonOutputTest, AuditPrintsItsSummaryAsJson) {
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  std::vector<CropRecord> crops = WriteCropDataset(dir_ + "/data", 4);
  // A second view of the first instance: held, since no re-audit policy releases it.
  CropRecord view = crops[0];
  view.instance_key = crops[0].audit_key;
  view.audit_key = ViewKey(crops[0].audit_key, 1);
  view.view_rank = 1;
  std::ofstream(dir_ + "/data/manifest.jsonl", std::ios::app) << CropRecordToJsonLine(view) << "\n";
  nlohmann::json j =
      JsonOf(RunProcess({VISA_BIN, "audit", "--manifest", dir_ + "/data/manifest.jsonl", "--bank",
                         dir_ + "/bank", "--bank-shards", "1", "--vlm-endpoints",
                         "http://127.0.0.1:" + std::to_string(sim.port()) + "/v1", "--json"}),
             "audit");
  EXPECT_EQ(j["shard"], "0/1");
  EXPECT_EQ(j["crops"], 5);
  EXPECT_EQ(j["done"], 4) << j.dump();
  EXPECT_EQ(j["failed"], 0);
  EXPECT_EQ(j["pending"], 0);
  EXPECT_EQ(j["leased"], 0);
  EXPECT_EQ(j["held"], 1) << "every crop is accounted for";
  EXPECT_EQ(j["committed"], 4);
  EXPECT_EQ(j["interrupted"], false);
}

}  // namespace
}  // namespace visa::testing
