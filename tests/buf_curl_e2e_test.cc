// The `buf curl` commands that docs/service.md and README.md show, run as written (each one
// through bash, with $VISA_SERVER and $VISA_TOKEN set) against a real `visa serve` found by
// reflection: list services, GetAudit by instance token, BatchGetAudits, GetStats, with the
// bearer header. buf comes from deploy/setup.sh (npm package @bufbuild/buf).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "storage/bank.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"

namespace visa::testing {
namespace {

constexpr char kMarker[] = "<!-- buf-curl-examples:";
// The instance token the examples look up (a nuScenes-style 32-hex-digit token).
constexpr char kDocumentedKey[] = "e93e98b63d3b40209056d129dc53ceee";

// The commands of the ```sh block after the marker, backslash continuations joined.
std::vector<std::string> ExampleCommands(const std::string& doc_path) {
  const std::string text = ReadFile(doc_path);
  std::vector<std::string> out;
  size_t at = text.find(kMarker);
  if (at == std::string::npos) {
    ADD_FAILURE() << doc_path << ": no " << kMarker << " block";
    return out;
  }
  size_t begin = text.find("```sh\n", at);
  size_t end = begin == std::string::npos ? begin : text.find("```", begin + 6);
  if (end == std::string::npos) {
    ADD_FAILURE() << doc_path << ": the block after " << kMarker << " is no ```sh block";
    return out;
  }
  std::istringstream lines(text.substr(begin + 6, end - begin - 6));
  std::string line, command;
  while (std::getline(lines, line)) {
    if (!line.empty() && line.back() == '\\') {
      command += line.substr(0, line.size() - 1);
      continue;
    }
    command += line;
    if (!command.empty()) out.push_back(command);
    command.clear();
  }
  return out;
}

std::string BufPath() {
  for (const char* p : {"/usr/bin/buf", "/usr/local/bin/buf"}) {
    if (access(p, X_OK) == 0) return p;
  }
  return "";
}

RunResult RunExample(const std::string& command, const std::string& server,
                     const std::string& token) {
  return RunProcess({"/bin/bash", "-c",
                     "export VISA_SERVER='" + server + "' VISA_TOKEN='" + token + "'; " + command});
}

nlohmann::json ParseJson(const RunResult& r, const std::string& command) {
  nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(j.is_discarded()) << command << ": not JSON: " << r.out << r.err;
  return j;
}

TEST(BufCurlTest, TheDocumentedCommandsWorkAgainstARealServer) {
  ASSERT_FALSE(BufPath().empty()) << "buf is not installed: run deploy/setup.sh (it installs "
                                     "npm package @bufbuild/buf)";
  const std::string src = VISA_SERVICE_SOURCE_DIR;
  const std::vector<std::string> commands = ExampleCommands(src + "/docs/service.md");
  ASSERT_EQ(commands.size(), 4u);
  // The README shows the same commands.
  EXPECT_EQ(ExampleCommands(src + "/README.md"), commands);

  const std::string dir = MakeTempDir("buf_curl");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 3);
  crops[0].audit_key = crops[0].instance_token = kDocumentedKey;
  std::vector<AuditRecord> audits;
  for (int i = 0; i < 3; ++i) audits.push_back(storage::SampleAudit(crops[i], i));
  {
    storage::BankOptions o;
    o.create_shards = 1;
    auto bank = storage::Bank::Open(dir + "/bank", o);
    ASSERT_TRUE(bank.ok()) << bank.status().ToString();
    ASSERT_TRUE((*bank)->CommitAudits(audits).ok());
  }
  ServerProcess server = ServerProcess::Start(dir);
  const std::string reader = TokenOf(TestRole::kReader);

  // list services
  RunResult listed = RunExample(commands[0], server.address(), reader);
  ASSERT_EQ(listed.exit_code, 0) << commands[0] << "\n" << listed.err;
  for (const char* service :
       {"visa.v1.AuditService", "visa.v1.MetaService", "grpc.health.v1.Health"}) {
    EXPECT_NE(listed.out.find(service), std::string::npos) << service << " in\n" << listed.out;
  }

  // GetAudit by instance token
  RunResult got = RunExample(commands[1], server.address(), reader);
  ASSERT_EQ(got.exit_code, 0) << commands[1] << "\n" << got.err;
  nlohmann::json record = ParseJson(got, commands[1])["record"];
  EXPECT_EQ(record["crop"]["auditKey"], kDocumentedKey) << got.out;
  std::string want_class = "OBJECT_CLASS_" + std::string(ObjectClassName(*audits[0].audit.cls));
  std::transform(want_class.begin(), want_class.end(), want_class.begin(),
                 [](unsigned char ch) { return static_cast<char>(std::toupper(ch)); });
  EXPECT_EQ(record["audit"]["objectClass"], want_class) << got.out;
  EXPECT_EQ(record["rawResponse"], audits[0].raw_response) << got.out;
  // Without the bearer header's token: refused, and buf says so.
  RunResult refused = RunExample(commands[1], server.address(), "");
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE((refused.out + refused.err).find("unauthenticated"), std::string::npos)
      << refused.out << refused.err;

  // BatchGetAudits: the documented key found, the other one missing, in the training view.
  RunResult batch = RunExample(commands[2], server.address(), reader);
  ASSERT_EQ(batch.exit_code, 0) << commands[2] << "\n" << batch.err;
  nlohmann::json b = ParseJson(batch, commands[2]);
  ASSERT_EQ(b["records"].size(), 1u) << batch.out;
  EXPECT_EQ(b["records"][0]["crop"]["auditKey"], kDocumentedKey);
  EXPECT_FALSE(b["records"][0].contains("rawResponse")) << "the training view has no raw answer";
  EXPECT_EQ(b["missingKeys"], nlohmann::json::array({"no-such-key"})) << batch.out;

  // GetStats
  RunResult stats = RunExample(commands[3], server.address(), reader);
  ASSERT_EQ(stats.exit_code, 0) << commands[3] << "\n" << stats.err;
  nlohmann::json s = ParseJson(stats, commands[3]);
  // proto3 JSON writes int64 as a string.
  EXPECT_EQ(s["done"], "3") << stats.out;
  EXPECT_EQ(s["auditedInstances"], "3") << stats.out;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing
