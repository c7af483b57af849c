// Errors a user meets first, through the real `visa` binary: each names the cause and the next
// step, exits non-zero, and never suggests a rerun that cannot help. Nothing listening at the
// server address, a URL given as --server, a token the server does not hold, a refused
// submission, typos in commands, flags and classes, `visa help CMD`, `visa get`/`visa stats`
// without --bank or --server, a crop manifest given to `visa import`, `visa export` into a
// missing directory, a VLM URL without /v1 (and no bank left behind), and a manifest with a
// bad line or a torn last line, which `visa audit` and `visa submit` read by the same rule;
// $VISA_SERVER as the default server.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/record_json.h"
#include "storage/sample_records.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"

namespace visa::testing {
namespace {

namespace fs = std::filesystem;

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// A loopback port nothing listens on: bound, then closed again.
int ClosedPort() {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    close(fd);
    return 0;
  }
  close(fd);
  return ntohs(a.sin_port);
}

class ErrorsTest : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = MakeTempDir("errors"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string dir_;
};

TEST_F(ErrorsTest, NothingListeningNamesTheAddressAndVisaServe) {
  const int port = ClosedPort();
  ASSERT_GT(port, 0);
  const std::string addr = "127.0.0.1:" + std::to_string(port);
  for (std::vector<std::string> argv :
       {std::vector<std::string>{VISA_BIN, "stats", "--server", addr},
        std::vector<std::string>{VISA_BIN, "get", "somekey", "--server", addr},
        std::vector<std::string>{VISA_BIN, "progress", "--once", "--server", addr}}) {
    RunResult r = RunProcess(argv);
    EXPECT_EQ(r.exit_code, 1) << argv[1] << ": " << r.err;
    EXPECT_TRUE(Has(r.err, "nothing answers at " + addr + "; is `visa serve` running there?"))
        << argv[1] << ": " << r.err;
  }
}

TEST_F(ErrorsTest, AUrlAsServerSaysToGiveHostPort) {
  RunResult r = RunProcess({VISA_BIN, "stats", "--server", "http://127.0.0.1:50051"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(Has(r.err, "give host:port (e.g. 127.0.0.1:50051), not a URL")) << r.err;
  EXPECT_FALSE(Has(r.err, "C-ares")) << r.err;
  for (const char* no_port : {"127.0.0.1:", "127.0.0.1:http", "127.0.0.1:70000"}) {
    RunResult p = RunProcess({VISA_BIN, "stats", "--server", no_port});
    EXPECT_NE(p.exit_code, 0);
    EXPECT_TRUE(Has(
        p.err, "expected host:port with a port in [1, 65535], got '" + std::string(no_port) + "'"))
        << p.err;
  }
  // A name that does not resolve (.invalid never does): said in words, C-ares' text after.
  RunResult dns = RunProcess(
      {VISA_BIN, "stats", "--server", "no-such-host.invalid:50051", "--timeout-s", "10"});
  EXPECT_EQ(dns.exit_code, 1);
  EXPECT_TRUE(Has(dns.err,
                  "the host of 'no-such-host.invalid:50051' does not resolve; give "
                  "host:port"))
      << dns.err;
}

TEST_F(ErrorsTest, GetAndStatsWithoutBankOrServerUseTheDefaultServer) {
  RunResult help = RunProcess({VISA_BIN, "get", "--help"});
  ASSERT_EQ(help.exit_code, 0);
  EXPECT_TRUE(Has(help.out, "(default 127.0.0.1:50051)")) << help.out;
  for (const char* cmd : {"get", "stats"}) {
    std::vector<std::string> argv = {VISA_BIN, cmd};
    if (std::string(cmd) == "get") argv.push_back("somekey");
    RunResult r = RunProcess(argv);
    EXPECT_NE(r.exit_code, 0);
    EXPECT_FALSE(Has(r.err, "give exactly one")) << r.err;
    EXPECT_TRUE(Has(r.err, "127.0.0.1:50051")) << cmd << ": " << r.err;  // it tried the default
  }
  RunResult both = RunProcess({VISA_BIN, "stats", "--bank", dir_, "--server", "127.0.0.1:1"});
  EXPECT_EQ(both.exit_code, 2);
  EXPECT_TRUE(Has(both.err, "not both")) << both.err;
}

// $VISA_SERVER is the default of --server in every command that takes one; --server wins over
// it, and a failure names where the address came from.
TEST_F(ErrorsTest, VisaServerIsTheDefaultServerOfEveryClientCommand) {
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  ASSERT_EQ(setenv("VISA_SERVER", s.address().c_str(), 1), 0);
  ASSERT_EQ(setenv("VISA_TOKEN", TokenOf(TestRole::kReader).c_str(), 1), 0);
  for (std::vector<std::string> argv : {std::vector<std::string>{VISA_BIN, "stats", "--json"},
                                        std::vector<std::string>{VISA_BIN, "get", "nokey"},
                                        std::vector<std::string>{VISA_BIN, "progress", "--once"}}) {
    RunResult r = RunProcess(argv);
    // `get` of a key without an audit exits 1 saying so: it reached the server.
    EXPECT_TRUE(r.exit_code == 0 || Has(r.err, "no audit")) << argv[1] << ": " << r.err;
    EXPECT_FALSE(Has(r.err, "nothing answers")) << argv[1] << ": " << r.err;
  }
  RunResult help = RunProcess({VISA_BIN, "stats", "--help"});
  EXPECT_TRUE(Has(help.out, "(default " + s.address() + ")")) << help.out;
  // From a server the generation cost (the bank's run log) is said to be missing, not dropped.
  RunResult text = RunProcess({VISA_BIN, "stats"});
  EXPECT_EQ(text.exit_code, 0) << text.err;
  EXPECT_TRUE(Has(text.out, "Generation cost: not available from a server")) << text.out;
  RunResult json = RunProcess({VISA_BIN, "stats", "--json"});
  EXPECT_TRUE(Has(json.out, "\"available\": false")) << json.out;
  const int port = ClosedPort();
  ASSERT_GT(port, 0);
  const std::string closed = "127.0.0.1:" + std::to_string(port);
  RunResult flag_wins = RunProcess({VISA_BIN, "stats", "--server", closed});
  EXPECT_EQ(flag_wins.exit_code, 1);
  EXPECT_TRUE(Has(flag_wins.err, "--server " + closed)) << flag_wins.err;
  ASSERT_EQ(setenv("VISA_SERVER", closed.c_str(), 1), 0);
  RunResult from_env = RunProcess({VISA_BIN, "stats"});
  EXPECT_EQ(from_env.exit_code, 1);
  EXPECT_TRUE(Has(from_env.err, "$VISA_SERVER " + closed)) << from_env.err;
  unsetenv("VISA_SERVER");
  unsetenv("VISA_TOKEN");
}

TEST_F(ErrorsTest, AnUnknownTokenNamesItsFileAndTheServersTokensFile) {
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  const std::string token_file = dir_ + "/stale.token";
  std::ofstream(token_file) << "a-token-the-server-never-had-4d2f\n";
  RunResult r =
      RunProcess({VISA_BIN, "stats", "--server", s.address(), "--token-file", token_file});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "unknown token")) << r.err;
  EXPECT_TRUE(Has(r.err, "the token from --token-file " + token_file)) << r.err;
  EXPECT_TRUE(Has(r.err, "tokens file of `visa serve`")) << r.err;
  EXPECT_FALSE(Has(r.err, "a-token-the-server-never-had")) << "the token is never echoed";

  // No token at all: says how to give one.
  RunResult none = RunProcess({VISA_BIN, "stats", "--server", s.address()});
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_TRUE(Has(none.err, "no token was sent: give one with --token-file FILE or $VISA_TOKEN"))
      << none.err;
}

TEST_F(ErrorsTest, ARefusedSubmissionDoesNotSuggestARerun) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_ + "/data", 3);
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  const std::string manifest = dir_ + "/data/manifest.jsonl";
  std::ofstream(dir_ + "/reader.token") << TokenOf(TestRole::kReader) << "\n";
  std::ofstream(dir_ + "/stale.token") << "a-token-the-server-never-had-4d2f\n";
  RunResult reader = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                                 dir_ + "/reader.token", "--manifest", manifest});
  EXPECT_EQ(reader.exit_code, 1);
  EXPECT_TRUE(Has(reader.err, "PERMISSION_DENIED")) << reader.err;
  EXPECT_TRUE(Has(reader.err, "needs a writer or admin token")) << reader.err;
  EXPECT_FALSE(Has(reader.err, "rerun")) << reader.err;
  // The token is checked before the first crop is read or sent.
  EXPECT_TRUE(Has(reader.err, "visa submit: 0 crops sent")) << reader.err;
  RunResult stale = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                                dir_ + "/stale.token", "--manifest", manifest});
  EXPECT_EQ(stale.exit_code, 1);
  EXPECT_TRUE(Has(stale.err, "UNAUTHENTICATED")) << stale.err;
  EXPECT_FALSE(Has(stale.err, "rerun")) << stale.err;
  EXPECT_TRUE(Has(stale.err, "visa submit: 0 crops sent")) << stale.err;
  // Nothing listening: a rerun once the server is up does help, and says so.
  RunResult down =
      RunProcess({VISA_BIN, "submit", "--server", "127.0.0.1:" + std::to_string(ClosedPort()),
                  "--token-file", dir_ + "/reader.token", "--manifest", manifest});
  EXPECT_EQ(down.exit_code, 1);
  EXPECT_TRUE(Has(down.err, "is `visa serve` running there?")) << down.err;
  EXPECT_TRUE(Has(down.err, "rerun the same command to resume")) << down.err;
}

TEST_F(ErrorsTest, TyposGetTheClosestName) {
  RunResult cmd = RunProcess({VISA_BIN, "stast"});
  EXPECT_EQ(cmd.exit_code, 2);
  EXPECT_TRUE(Has(cmd.err, "unknown command 'stast' (did you mean 'stats'?)")) << cmd.err;
  RunResult flag = RunProcess({VISA_BIN, "export", "--bnak", "b", "--out", "-"});
  EXPECT_EQ(flag.exit_code, 2);
  EXPECT_TRUE(Has(flag.err, "unknown flag --bnak (did you mean --bank?)")) << flag.err;
  RunResult far = RunProcess({VISA_BIN, "export", "--zzzzzz"});
  EXPECT_EQ(far.exit_code, 2);
  EXPECT_TRUE(Has(far.err, "unknown flag --zzzzzz")) << far.err;
  EXPECT_FALSE(Has(far.err, "did you mean")) << far.err;  // no wild guesses
  RunResult cls =
      RunProcess({VISA_BIN, "export", "--bank", dir_, "--out", "-", "--class", "trcuk"});
  EXPECT_EQ(cls.exit_code, 2);
  EXPECT_TRUE(Has(cls.err, "'trcuk' is not an object class (did you mean 'truck'?)")) << cls.err;
  EXPECT_TRUE(Has(cls.err, "construction_vehicle")) << "the valid classes are listed";
}

TEST_F(ErrorsTest, HelpCmdPrintsThatCommandsHelp) {
  RunResult r = RunProcess({VISA_BIN, "help", "export"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(Has(r.out, "Usage: visa export")) << r.out;
  EXPECT_TRUE(Has(r.out, "--bank")) << r.out;
  RunResult unknown = RunProcess({VISA_BIN, "help", "exprot"});
  EXPECT_EQ(unknown.exit_code, 2);
  EXPECT_TRUE(Has(unknown.err, "did you mean 'export'?")) << unknown.err;
}

TEST_F(ErrorsTest, ImportOfACropManifestNamesSubmitAndAuditAndCreatesNoBank) {
  WriteCropDataset(dir_ + "/data", 3);
  const std::string manifest = dir_ + "/data/manifest.jsonl", bank = dir_ + "/bank";
  RunResult r =
      RunProcess({VISA_BIN, "import", "--bank", bank, "--in", manifest, "--bank-shards", "2"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "a crop manifest (crops, no audits), not an export")) << r.err;
  EXPECT_TRUE(Has(r.err, "visa audit --manifest " + manifest)) << r.err;
  EXPECT_TRUE(Has(r.err, "visa submit --manifest " + manifest)) << r.err;
  EXPECT_FALSE(fs::exists(bank)) << "no empty bank left behind";
}

// A directory as --in says what it is and the command that fits, and creates no bank.
TEST_F(ErrorsTest, ImportOfABankOrCropDirectoryNamesTheCommandThatFits) {
  WriteCropDataset(dir_ + "/data", 2);
  ServerProcess s = ServerProcess::Start(dir_);  // makes dir_/bank, a bank of one shard
  ASSERT_GT(s.port(), 0);
  s.child().Kill(SIGTERM);
  s.child().Wait();
  const std::string other = dir_ + "/other";
  RunResult bank = RunProcess(
      {VISA_BIN, "import", "--bank", other, "--in", dir_ + "/bank", "--bank-shards", "2"});
  EXPECT_EQ(bank.exit_code, 1);
  EXPECT_TRUE(Has(bank.err,
                  ": an audit bank directory (shard-*.sqlite files), not an export: copy it "
                  "into a bank with `visa merge"))
      << bank.err;
  RunResult crops = RunProcess(
      {VISA_BIN, "import", "--bank", other, "--in", dir_ + "/data", "--bank-shards", "2"});
  EXPECT_EQ(crops.exit_code, 1);
  EXPECT_TRUE(Has(crops.err,
                  ": a crop directory (manifest.jsonl: crops, no audits), not an export: audit "
                  "it with `visa audit --manifest " +
                      dir_ + "/data/manifest.jsonl"))
      << crops.err;
  RunResult none = RunProcess(
      {VISA_BIN, "import", "--bank", other, "--in", dir_ + "/nothing", "--bank-shards", "2"});
  EXPECT_TRUE(Has(none.err, "no such file")) << none.err;
  EXPECT_FALSE(fs::exists(other)) << "no empty bank left behind";
}

// Every flag that takes a path, given the wrong kind (an export, a crop directory or manifest,
// a bank, nothing), says what it is in one line, names the command that fits, exits at once,
// and writes nothing: `visa submit --manifest audits.jsonl` printed one error per line.
TEST_F(ErrorsTest, EveryPathFlagNamesTheWrongKindOfPathAndTheCommandThatFits) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_ + "/data", 3);
  const std::string data = dir_ + "/data", manifest = data + "/manifest.jsonl";
  const std::string audits = dir_ + "/audits.jsonl", bank = dir_ + "/bank";
  {
    std::ofstream f(audits);
    for (int i = 0; i < 3; ++i)
      f << AuditRecordToJsonLine(storage::SampleAudit(crops[i], i)) << "\n";
  }
  ASSERT_EQ(RunProcess({VISA_BIN, "import", "--bank", bank, "--in", audits, "--bank-shards", "1"})
                .exit_code,
            0);
  const std::string export_text = ReadFile(audits), manifest_text = ReadFile(manifest);
  const std::string nowhere = dir_ + "/nowhere", srv = "127.0.0.1:1";
  struct Case {
    std::vector<std::string> argv;
    std::string want;  // in the one error line
  };
  const std::vector<Case> cases = {
      {{"submit", "--server", srv, "--manifest", audits},
       "--manifest " + audits +
           ": an audit export (JSONL of audit records), not a crop "
           "manifest: read it into a bank with `visa import --in " +
           audits},
      {{"submit", "--server", srv, "--manifest", bank},
       "--manifest " + bank +
           ": an audit bank directory (shard-*.sqlite files), not a crop "
           "manifest: its crops are audited: look at them with `visa stats --bank " +
           bank},
      {{"submit", "--server", srv, "--manifest", nowhere},
       "--manifest " + nowhere + ": no such file (give the crop manifest `visa extract` wrote)"},
      {{"audit", "--manifest", audits, "--bank", dir_ + "/b2", "--bank-shards", "1",
        "--vlm-endpoints", "http://127.0.0.1:1/v1"},
       "--manifest " + audits + ": an audit export"},
      {{"audit", "--manifest", manifest, "--bank", data, "--bank-shards", "1", "--vlm-endpoints",
        "http://127.0.0.1:1/v1"},
       "--bank " + data +
           ": a crop directory (manifest.jsonl: crops, no audits), not a bank "
           "directory: it would be written into"},
      {{"import", "--bank", dir_ + "/b3", "--in", manifest, "--bank-shards", "1"},
       "--in " + manifest +
           ": a crop manifest (crops, no audits), not an export: audit it with "
           "`visa audit --manifest " +
           manifest},
      {{"import", "--bank", dir_ + "/b3", "--in", bank, "--bank-shards", "1"},
       "--in " + bank +
           ": an audit bank directory (shard-*.sqlite files), not an export: copy "
           "it into a bank with `visa merge --out DIR --bank-shards N " +
           bank},
      {{"import", "--bank", data, "--in", audits, "--bank-shards", "1"},
       "--bank " + data + ": a crop directory"},
      {{"export", "--bank", bank, "--out", manifest},
       "--out " + manifest +
           ": a crop manifest (crops, no audits), not a file to write: it "
           "would be written over"},
      {{"export", "--bank", audits, "--out", dir_ + "/x.jsonl"},
       "--bank " + audits + ": an audit export (JSONL of audit records), not a bank"},
      {{"export", "--bank", bank, "--out", data}, "--out " + data + ": a crop directory"},
      {{"check", "--bank", manifest}, "--bank " + manifest + ": a crop manifest"},
      {{"merge", "--out", dir_ + "/m", "--bank-shards", "1", audits},
       "input bank " + audits +
           ": an audit export (JSONL of audit records), not a bank: read "
           "it into a bank with `visa import --in " +
           audits},
      {{"merge", "--out", data, "--bank-shards", "1", bank},
       "--out " + data + ": a crop directory"},
      {{"gallery", "--bank", bank, "--crops", data, "--out", bank},
       "--out " + bank +
           ": an audit bank directory (shard-*.sqlite files), not a directory for "
           "the page: it would be written into"},
      {{"gallery", "--bank", bank, "--crops", data, "--out", audits}, "--out " + audits},
      {{"compare", bank, audits}, "bank B " + audits + ": an audit export"},
      {{"compare", bank, bank, "--gallery", data}, "--gallery " + data + ": a crop directory"},
      {{"extract", "--dataroot", dir_, "--version", "v1.0-mini", "--split", "mini_train", "--out",
        bank},
       "--out " + bank +
           ": an audit bank directory (shard-*.sqlite files), not a directory for "
           "crops"},
      {{"stats", "--bank", nowhere}, "--bank " + nowhere + ": no such directory"},
      {{"gallery", "--bank", bank, "--crops", manifest, "--out", dir_ + "/g"},
       "--crops " + manifest +
           ": a crop manifest (crops, no audits), not a crop directory: give "
           "its directory, " +
           data},
      {{"gallery", "--bank", bank, "--crops", bank, "--out", dir_ + "/g"},
       "--crops " + bank +
           ": an audit bank directory (shard-*.sqlite files), not a crop "
           "directory: a bank keeps no crop images"},
      {{"compare", bank, bank, "--gallery", dir_ + "/g", "--crops", nowhere},
       "--crops " + nowhere + ": no such directory (give the directory `visa extract` wrote)"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> argv = {VISA_BIN};
    argv.insert(argv.end(), c.argv.begin(), c.argv.end());
    RunResult r = RunProcess(argv);
    const std::string what = c.argv[0] + " " + c.argv[c.argv.size() - 1];
    EXPECT_NE(r.exit_code, 0) << what;
    EXPECT_TRUE(Has(r.err, c.want)) << what << ":\n" << r.err;
    EXPECT_LE(std::count(r.err.begin(), r.err.end(), '\n'), 2) << what << ":\n" << r.err;
  }
  EXPECT_EQ(ReadFile(audits), export_text);
  EXPECT_EQ(ReadFile(manifest), manifest_text);
  for (const char* made : {"/b2", "/b3", "/m", "/x.jsonl", "/g"}) {
    EXPECT_FALSE(fs::exists(dir_ + made)) << made;
  }
  EXPECT_FALSE(fs::exists(data + "/shard-00000-of-00001.sqlite"));
  EXPECT_FALSE(fs::exists(bank + "/index.html"));
}

// `visa serve` on a port another process listens on: one line says so (no log line beside it,
// no raw gRPC line), and the bank it would have created is not there.
TEST_F(ErrorsTest, AServeThatCannotListenSaysSoOnceAndCreatesNoBank) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(fd, 1), 0);
  ASSERT_EQ(getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const std::string listen = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
  const std::string bank = dir_ + "/new-bank";
  RunResult r = RunProcess({VISA_BIN, "serve", "--server-listen", listen, "--bank", bank,
                            "--bank-shards", "1", "--auth-allow-unauthenticated"});
  close(fd);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(
      r.err, "visa serve: server.listen: cannot listen on " + listen + ": Address already in use"))
      << r.err;
  EXPECT_FALSE(Has(r.err, "chttp2")) << r.err;
  EXPECT_FALSE(Has(r.err, "serve.failed")) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 2)
      << r.err;  // + the unauthenticated note
  EXPECT_FALSE(fs::exists(bank)) << "no empty bank left behind";
}

// The log's numbers are written as a person writes them: drain_s=30, not 30.000000.
TEST_F(ErrorsTest, TheServerLogWritesNumbersAsWritten) {
  ServerProcess s = ServerProcess::Start(dir_, {"--reaudit-below", "0.25"});
  ASSERT_GT(s.port(), 0);
  s.child().Kill(SIGTERM);
  s.child().Wait();
  const std::string log = s.log();
  EXPECT_TRUE(Has(log, "event=serve.draining drain_s=30\n")) << log;
  EXPECT_FALSE(Has(log, ".000000")) << log;
}

TEST_F(ErrorsTest, ExportIntoAMissingDirectorySaysSo) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_ + "/data", 2);
  const std::string audits = dir_ + "/audits.jsonl", bank = dir_ + "/bank";
  {
    std::ofstream f(audits);
    for (int i = 0; i < 2; ++i)
      f << AuditRecordToJsonLine(storage::SampleAudit(crops[i], i)) << "\n";
  }
  RunResult in =
      RunProcess({VISA_BIN, "import", "--bank", bank, "--in", audits, "--bank-shards", "2"});
  ASSERT_EQ(in.exit_code, 0) << in.err;
  const std::string missing = dir_ + "/no/such/dir";
  RunResult r = RunProcess({VISA_BIN, "export", "--bank", bank, "--out", missing + "/a.jsonl"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "the directory " + missing + " does not exist")) << r.err;
}

TEST_F(ErrorsTest, AVlmUrlWithoutV1AsksAboutV1AndLeavesNoBank) {
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  WriteCropDataset(dir_ + "/data", 2);
  const std::string bank = dir_ + "/bank";
  const std::string no_v1 = "http://127.0.0.1:" + std::to_string(sim.port());
  RunResult r = RunProcess({VISA_BIN, "audit", "--manifest", dir_ + "/data/manifest.jsonl",
                            "--bank", bank, "--bank-shards", "1", "--vlm-endpoints", no_v1,
                            "--vlm-model", "Qwen/Qwen3-VL-8B-Instruct"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(Has(r.err, "answered HTTP 404 (does the URL end in /v1?")) << r.err;
  EXPECT_FALSE(Has(r.err, "rerun")) << r.err;
  EXPECT_FALSE(fs::exists(bank)) << "no empty bank left behind";
  // visa serve checks the same way before it opens its bank.
  WriteTokenFiles(dir_);
  RunResult serve =
      RunProcess({VISA_BIN, "serve", "--server-listen", "127.0.0.1:0", "--bank", bank,
                  "--vlm-endpoints", no_v1, "--auth-reader-tokens-file", dir_ + "/reader.tokens"});
  EXPECT_NE(serve.exit_code, 0);
  EXPECT_TRUE(Has(serve.err, "does the URL end in /v1?")) << serve.err;
  EXPECT_FALSE(fs::exists(bank)) << "no empty bank left behind";
}

// The lines of `err` that name `where` ("manifest.jsonl:2: "), each without its
// "visa <command>: " prefix.
std::vector<std::string> LinesNaming(const std::string& err, const std::string& where) {
  std::vector<std::string> out;
  std::istringstream in(err);
  for (std::string line; std::getline(in, line);) {
    const size_t at = line.find(where);
    if (at == std::string::npos) continue;
    out.push_back(line.substr(line.find(": ") + 2));
  }
  return out;
}

// One manifest rule for both commands (docs/service.md, "Crop manifests"): a bad line is
// named file:line with what to do, skipped, and fails the command; a torn last line (a write
// cut short) is dropped with a warning and fails nothing.
TEST_F(ErrorsTest, AuditAndSubmitReadABadManifestByTheSameRule) {
  std::vector<CropRecord> crops = WriteCropDataset(dir_ + "/data", 3);
  const std::string manifest = dir_ + "/data/manifest.jsonl";
  const std::string torn = CropRecordToJsonLine(crops[2]).substr(0, 40);  // no newline
  {
    std::ofstream m(manifest, std::ios::trunc);
    m << CropRecordToJsonLine(crops[0]) << "\n"
      << "{\"audit_key\": \"half a record\"\n"
      << CropRecordToJsonLine(crops[1]) << "\n"
      << CropRecordToJsonLine(crops[2]) << "\n"
      << torn;
  }
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {});
  ASSERT_TRUE(sim.ok()) << sim.error();
  const std::string bank = dir_ + "/audit-bank";
  RunResult audit =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--bank", bank, "--bank-shards", "1",
                  "--vlm-endpoints", sim.base_url(), "--vlm-model", "Qwen/Qwen3-VL-8B-Instruct"});
  ServerProcess s = ServerProcess::Start(dir_);
  ASSERT_GT(s.port(), 0);
  std::ofstream(dir_ + "/writer.token") << TokenOf(TestRole::kWriter) << "\n";
  RunResult submit = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                                 dir_ + "/writer.token", "--manifest", manifest});
  for (const RunResult* r : {&audit, &submit}) {
    EXPECT_EQ(r->exit_code, 1) << r->err;
    const std::vector<std::string> bad = LinesNaming(r->err, "manifest.jsonl:2: ");
    ASSERT_EQ(bad.size(), 1u) << r->err;
    EXPECT_TRUE(Has(bad[0], "fix or delete this line and rerun the command")) << bad[0];
    const std::vector<std::string> cut = LinesNaming(r->err, "manifest.jsonl:5: ");
    ASSERT_EQ(cut.size(), 1u) << r->err;
    EXPECT_TRUE(Has(cut[0], "the last line is cut short")) << cut[0];
  }
  EXPECT_EQ(LinesNaming(audit.err, "manifest.jsonl:2: "),
            LinesNaming(submit.err, "manifest.jsonl:2: "));
  EXPECT_EQ(LinesNaming(audit.err, "manifest.jsonl:5: "),
            LinesNaming(submit.err, "manifest.jsonl:5: "));
  EXPECT_TRUE(sim.Log().empty()) << "audit sends nothing while its manifest has a bad line";
  EXPECT_FALSE(fs::exists(bank)) << "the bank created for the run is removed";
  StatusOr<v1::Progress> queued = s.Client(TestRole::kReader)->GetProgress();
  ASSERT_TRUE(queued.ok()) << queued.status().ToString();
  EXPECT_EQ(queued->total(), 3) << "submit sends the good lines";

  // Only the torn last line left: both drop it, warn, and succeed.
  {
    std::ofstream m(manifest, std::ios::trunc);
    for (const CropRecord& c : crops) m << CropRecordToJsonLine(c) << "\n";
    m << torn;
  }
  audit =
      RunProcess({VISA_BIN, "audit", "--manifest", manifest, "--bank", bank, "--bank-shards", "1",
                  "--vlm-endpoints", sim.base_url(), "--vlm-model", "Qwen/Qwen3-VL-8B-Instruct"});
  submit = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                       dir_ + "/writer.token", "--manifest", manifest});
  for (const RunResult* r : {&audit, &submit}) {
    EXPECT_EQ(r->exit_code, 0) << r->err;
    EXPECT_EQ(LinesNaming(r->err, "manifest.jsonl:4: ").size(), 1u) << r->err;
  }
  EXPECT_TRUE(Has(audit.out, ": 3 crops; done 3, failed 0, pending 0")) << audit.out;
  EXPECT_TRUE(Has(submit.err, "0 bad manifest lines")) << submit.err;
}

}  // namespace
}  // namespace visa::testing
