// Security of the audit service with real processes: TLS and mutual TLS with
// certificates made by openssl in the test, oversize and undecodable input refused naming the
// limit, input paths kept under their root, secrets never in any log, loopback as the default
// bind. The auth matrix and the bad-input matrix are in service_query_e2e_test.cc; "no SQL from
// input" in storage/sql_text_test.cc.
#include <arpa/inet.h>
#include <dirent.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <ifaddrs.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/record_json.h"
#include "proto_convert/proto_convert.h"
#include "tests/service_harness.h"
#include "tests/tooling/sim_process.h"

namespace visa::testing {
namespace {

// Memory bounds on a `visa serve` of this build: a sanitizer adds its own memory to every
// allocation (shadow, redzones, ASan's quarantine), so the bound grows by this factor there. It
// stays below what the unbounded code took (+357 MiB for the streams, +504 MiB for the answers).
#if defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define VISA_SANITIZED_BUILD 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define VISA_SANITIZED_BUILD 1
#endif
#ifdef VISA_SANITIZED_BUILD
constexpr double kMemoryBoundMib = 3 * 64;
#else
constexpr double kMemoryBoundMib = 64;
#endif

namespace fs = std::filesystem;

void Openssl(const std::vector<std::string>& args) {
  std::vector<std::string> argv = {"/usr/bin/openssl"};
  argv.insert(argv.end(), args.begin(), args.end());
  RunResult r = RunProcess(argv);
  ASSERT_EQ(r.exit_code, 0) << "openssl " << args[0] << ":\n" << r.err;
}

// A CA (<name>-ca.pem/.key) in dir.
void MakeCa(const std::string& dir, const std::string& name) {
  Openssl({"req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
           "-keyout", dir + "/" + name + "-ca.key", "-out", dir + "/" + name + "-ca.pem", "-days",
           "2", "-subj", "/CN=" + name + " test CA", "-addext", "basicConstraints=critical,CA:TRUE",
           "-addext", "keyUsage=critical,keyCertSign,cRLSign"});
}

// A leaf certificate <leaf>.pem/.key signed by <ca>-ca, with the given extensions.
void MakeLeaf(const std::string& dir, const std::string& ca, const std::string& leaf,
              const std::string& cn, const std::string& extensions) {
  const std::string ext = dir + "/" + leaf + ".ext";
  std::ofstream(ext) << extensions;
  Openssl({"req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout",
           dir + "/" + leaf + ".key", "-out", dir + "/" + leaf + ".csr", "-subj", "/CN=" + cn});
  Openssl({"x509", "-req", "-in", dir + "/" + leaf + ".csr", "-CA", dir + "/" + ca + "-ca.pem",
           "-CAkey", dir + "/" + ca + "-ca.key", "-CAcreateserial", "-out",
           dir + "/" + leaf + ".pem", "-days", "2", "-extfile", ext});
}

class SecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(MakeTempDir("security"));
    const std::string& d = *dir_;
    MakeCa(d, "visa");
    MakeCa(d, "other");
    MakeLeaf(d, "visa", "server", "localhost",
             "subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n");
    MakeLeaf(d, "visa", "client", "trainer-1", "extendedKeyUsage=clientAuth\n");
    MakeLeaf(d, "other", "stranger", "trainer-1", "extendedKeyUsage=clientAuth\n");
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static std::string Path(const std::string& f) { return *dir_ + "/" + f; }
  static std::string* dir_;
};
std::string* SecurityTest::dir_;

// GetProgress as a reader over `o`; the status code.
grpc::StatusCode Probe(client::ClientOptions o, const ServerProcess& s, std::string* msg) {
  o.server = s.address();
  o.token = TokenOf(TestRole::kReader);
  o.timeout = std::chrono::seconds(5);
  auto c = client::AuditClient::Connect(o);
  if (!c.ok()) {
    *msg = c.status().ToString();
    return grpc::StatusCode::UNAVAILABLE;  // refused before any call
  }
  grpc::ClientContext ctx;
  (*c)->PrepareContext(&ctx, std::chrono::seconds(5));
  v1::GetProgressResponse p;
  grpc::Status st = (*c)->stub()->GetProgress(&ctx, v1::GetProgressRequest(), &p);
  *msg = st.error_message();
  return st.error_code();
}

TEST_F(SecurityTest, TlsServesOnlyClientsThatTrustItsCertificate) {
  const std::string dir = MakeTempDir("security_tls");
  ServerProcess s = ServerProcess::Start(
      dir, {"--tls-cert", Path("server.pem"), "--tls-key", Path("server.key")});
  ASSERT_GT(s.port(), 0);
  EXPECT_NE(s.log().find("tls=on"), std::string::npos) << s.log();
  std::string msg;
  client::ClientOptions tls;
  tls.tls_ca_file = Path("visa-ca.pem");
  EXPECT_EQ(Probe(tls, s, &msg), grpc::StatusCode::OK) << msg;
  tls.tls_server_name = "localhost";
  EXPECT_EQ(Probe(tls, s, &msg), grpc::StatusCode::OK) << msg;
  // A plaintext client, and a client that trusts another CA, get no service.
  EXPECT_EQ(Probe(client::ClientOptions(), s, &msg), grpc::StatusCode::UNAVAILABLE) << msg;
  client::ClientOptions wrong_ca;
  wrong_ca.tls_ca_file = Path("other-ca.pem");
  EXPECT_EQ(Probe(wrong_ca, s, &msg), grpc::StatusCode::UNAVAILABLE) << msg;
  // The name checked must be in the certificate.
  client::ClientOptions wrong_name = tls;
  wrong_name.tls_server_name = "audit.example.com";
  EXPECT_EQ(Probe(wrong_name, s, &msg), grpc::StatusCode::UNAVAILABLE) << msg;
  fs::remove_all(dir);
}

TEST_F(SecurityTest, MutualTlsServesOnlyClientsWithACertificateOfItsCa) {
  const std::string dir = MakeTempDir("security_mtls");
  ServerProcess s =
      ServerProcess::Start(dir, {"--tls-cert", Path("server.pem"), "--tls-key", Path("server.key"),
                                 "--tls-client-ca", Path("visa-ca.pem")});
  ASSERT_GT(s.port(), 0);
  std::string msg;
  client::ClientOptions with_cert;
  with_cert.tls_ca_file = Path("visa-ca.pem");
  with_cert.tls_cert_file = Path("client.pem");
  with_cert.tls_key_file = Path("client.key");
  EXPECT_EQ(Probe(with_cert, s, &msg), grpc::StatusCode::OK) << msg;
  client::ClientOptions no_cert;
  no_cert.tls_ca_file = Path("visa-ca.pem");
  EXPECT_EQ(Probe(no_cert, s, &msg), grpc::StatusCode::UNAVAILABLE) << msg;
  client::ClientOptions stranger = with_cert;
  stranger.tls_cert_file = Path("stranger.pem");
  stranger.tls_key_file = Path("stranger.key");
  EXPECT_EQ(Probe(stranger, s, &msg), grpc::StatusCode::UNAVAILABLE) << msg;
  EXPECT_EQ(Probe(client::ClientOptions(), s, &msg), grpc::StatusCode::UNAVAILABLE) << msg;
  // The certificate does not replace the token: with a certificate and no token,
  // UNAUTHENTICATED.
  with_cert.server = s.address();
  auto c = client::AuditClient::Connect(with_cert);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ((*c)->GetProgress().status().code(), StatusCode::kUnauthenticated);
  fs::remove_all(dir);
}

// ---- limits: oversize messages and oversize or undecodable images.

std::string PngHeaderClaiming(uint32_t w, uint32_t h) {
  std::string png = "\x89PNG\r\n\x1a\n";
  png += std::string("\0\0\0\x0dIHDR", 8);
  for (uint32_t v : {w, h}) {
    for (int b = 3; b >= 0; --b) png += static_cast<char>((v >> (8 * b)) & 0xff);
  }
  png += std::string("\x08\x02\0\0\0", 5);
  png += std::string(64, '\0');
  return png;
}

TEST_F(SecurityTest, OversizeAndUndecodableInputIsRefusedNamingTheLimit) {
  const std::string dir = MakeTempDir("security_limits");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 1);
  const std::string good = ReadFile(dir + "/" + crops[0].image_path);
  ServerProcess s =
      ServerProcess::Start(dir, {"--limits-max-image-bytes", "100000", "--limits-max-message-bytes",
                                 "300000", "--limits-max-image-pixels", "1000000"});
  ASSERT_GT(s.port(), 0);
  auto w = s.Client(TestRole::kWriter);
  ASSERT_NE(w, nullptr);

  struct Bad {
    const char* name;
    std::string image;
    std::vector<std::string> reason;  // the reason starts with [0] and holds the others
  };
  std::string jpeg_garbage = "\xff\xd8\xff\xe0" + std::string(5000, '\x5a') + "\xff\xd9";
  const Bad bad[] = {
      {"over max_image_bytes", good + std::string(150000, '\0'), {"image: ", "100000"}},
      {"over max_image_pixels", PngHeaderClaiming(40000, 40000), {"image: ", "1000000"}},
      {"JPEG that does not decode", jpeg_garbage, {"image: "}},
      {"empty image", "", {"image: empty"}},
  };
  auto sub = w->StartSubmit(std::chrono::seconds(30));
  int i = 0;
  for (const Bad& b : bad) {
    CropRecord c = crops[0];
    c.audit_key = "limit-" + std::to_string(i++);
    c.image_hash = "";
    c.crop_width = c.crop_height = 0;
    ASSERT_TRUE(sub->Write(c, b.image)) << b.name;
  }
  StatusOr<v1::SubmitCropsResponse> sum = sub->Finish();
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  ASSERT_EQ(sum->rejections_size(), static_cast<int>(std::size(bad)));
  for (int k = 0; k < sum->rejections_size(); ++k) {
    const std::string& reason = sum->rejections(k).reason();
    EXPECT_EQ(reason.rfind(bad[k].reason[0], 0), 0u) << bad[k].name << ": " << reason;
    for (const std::string& part : bad[k].reason) {
      EXPECT_NE(reason.find(part), std::string::npos) << bad[k].name << ": " << reason;
    }
  }
  EXPECT_EQ(sum->accepted(), 0);

  // A message over max_message_bytes ends the call with RESOURCE_EXHAUSTED naming the limit.
  auto big = w->StartSubmit(std::chrono::seconds(30));
  CropRecord c = crops[0];
  c.audit_key = "limit-message";
  big->Write(c, std::string(400000, 'x'));
  StatusOr<v1::SubmitCropsResponse> refused = big->Finish();
  EXPECT_EQ(refused.status().code(), StatusCode::kResourceExhausted) << refused.status().ToString();
  EXPECT_NE(refused.status().message().find("300000"), std::string::npos)
      << refused.status().ToString();
  // The server is still serving.
  EXPECT_TRUE(s.Client(TestRole::kReader)->GetProgress().ok());
  fs::remove_all(dir);
}

// ---- an endpoint's answer is read up to vlm.max_response_bytes, and no further.

// Bytes of the files under `dir`.
int64_t BytesUnder(const std::string& dir) {
  int64_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) n += static_cast<int64_t>(e.file_size());
  }
  return n;
}

// Every answer is a chat completion of 48 MiB (a model that never stops, or a hostile
// endpoint), 4 in flight at a time. Before the cap each was buffered whole (memory grew by
// hundreds of MiB), parsed and stored: the bank grew by 48 MiB a crop, and GetAudit of those
// keys failed with RESOURCE_EXHAUSTED for ever. Now the body is cut at 64 KiB (the default of
// vlm.max_response_bytes): the crop is invalid saying so, once (not retried), with at most the
// first 4 KiB of what came as its raw answer.
TEST_F(SecurityTest, OversizedAnswersAreCutAtTheLimitAndStoredBounded) {
  const std::string dir = MakeTempDir("security_oversized");
  constexpr int kCrops = 8;
  std::vector<CropRecord> crops = WriteCropDataset(dir, kCrops);
  SimProcess sim = SimProcess::Start(
      VISA_SIM_BIN, {"--rate-oversized", "1", "--oversized-bytes", std::to_string(48 << 20)}, 9);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(
      dir,
      {"--vlm-endpoints", sim.base_url(), "--vlm-max-in-flight", "4", "--workers-drain-s", "5"});
  ASSERT_GT(s.port(), 0);
  const double rss_at_start = ProcessMemoryMib(s.child().pid(), "VmRSS");
  auto w = s.Client(TestRole::kWriter);
  auto sub = w->StartSubmit(std::chrono::seconds(30));
  for (const CropRecord& c : crops) ASSERT_TRUE(sub->Write(c, ReadFile(dir + "/" + c.image_path)));
  StatusOr<v1::SubmitCropsResponse> sum = sub->Finish();
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  ASSERT_EQ(sum->accepted(), kCrops);
  auto reader = s.Client(TestRole::kReader);
  int64_t done = 0;
  for (auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
       std::chrono::steady_clock::now() < until && done < kCrops;) {
    StatusOr<v1::Progress> p = reader->GetProgress();
    if (p.ok()) done = p->done() + p->failed();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(done, kCrops) << s.log();
  const double peak = ProcessMemoryMib(s.child().pid());  // VmHWM
  std::cout << "server RSS at start " << rss_at_start << " MiB, peak " << peak << " MiB\n";
  EXPECT_LT(peak - rss_at_start, kMemoryBoundMib) << "an oversized answer was buffered";
  for (const CropRecord& c : crops) {
    StatusOr<AuditRecord> r = reader->GetAudit(c.audit_key);
    ASSERT_TRUE(r.ok()) << c.audit_key << ": " << r.status().ToString();
    EXPECT_EQ(r->status, AuditStatus::kInvalid);
    EXPECT_NE(r->error.find("longer than vlm.max_response_bytes (65536 bytes)"), std::string::npos)
        << r->error;
    EXPECT_FALSE(r->raw_response.empty());
    EXPECT_LE(r->raw_response.size(), 4096u);
    EXPECT_EQ(r->raw_response.rfind("{\"id\":\"chatcmpl-sim-", 0), 0u) << r->raw_response;
  }
  EXPECT_LT(BytesUnder(dir + "/bank"), int64_t{8} << 20) << "the bank holds oversized answers";
  // One request per crop: an oversized answer is not retried (greedy decoding repeats it).
  const std::vector<nlohmann::json> log = sim.Log();
  EXPECT_EQ(log.size(), static_cast<size_t>(kCrops));
  for (const nlohmann::json& e : log) EXPECT_EQ(e.value("outcome", ""), "oversized");
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0) << s.log();
  fs::remove_all(dir);
}

// ---- SubmitCrops streams: how many at once, and what an unfinished one may hold.

// A JPEG of noise (incompressible): about `side` x `side` x 1.5 bytes at quality 90.
std::string NoiseJpeg(int side, int seed) {
  cv::Mat m(side, side, CV_8UC3);
  cv::theRNG().state = static_cast<uint64_t>(seed);
  cv::randu(m, 0, 255);
  std::vector<unsigned char> buf;
  cv::imencode(".jpg", m, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
  return std::string(buf.begin(), buf.end());
}

// 50 writers open SubmitCrops streams that never finish, each sending ~7 MB of valid crops.
// Before: all were served, each holding its crops in memory until 8 MiB or the end (50 such
// streams took the server from 62 to 475 MB). Now: past limits.max_submit_streams (4 here) a
// stream is RESOURCE_EXHAUSTED naming the limit, and an open stream queues its crops whenever
// limits.max_stream_buffer_bytes (2 MB here) would be exceeded, so it holds no more.
TEST_F(SecurityTest, SubmitStreamsAreCappedAndAnUnfinishedStreamHoldsBoundedMemory) {
  const std::string dir = MakeTempDir("security_streams");
  std::vector<CropRecord> crops = WriteCropDataset(dir, 1);
  ServerProcess s = ServerProcess::Start(
      dir, {"--limits-max-submit-streams", "4", "--limits-max-stream-buffer-bytes", "2000000",
            "--limits-max-image-bytes", "2000000"});
  ASSERT_GT(s.port(), 0);
  const std::string image = NoiseJpeg(700, 1);
  ASSERT_GT(image.size(), 400000u);
  ASSERT_LT(image.size(), 2000000u);
  const int per_stream = static_cast<int>(7000000 / image.size());
  CropRecord base = crops[0];
  base.image_hash = "";
  base.crop_width = base.crop_height = 0;
  auto channel = grpc::CreateChannel(s.address(), grpc::InsecureChannelCredentials());
  auto stub = v1::AuditService::NewStub(channel);
  struct Stream {
    std::unique_ptr<grpc::ClientContext> ctx = std::make_unique<grpc::ClientContext>();
    v1::SubmitCropsResponse sum;
    std::unique_ptr<grpc::ClientWriter<v1::SubmitCropsRequest>> w;
  };
  const double rss_at_start = ProcessMemoryMib(s.child().pid(), "VmRSS");
  auto reader = s.Client(TestRole::kReader);
  std::vector<Stream> streams(50);
  for (size_t i = 0; i < streams.size(); ++i) {
    Stream& st = streams[i];
    st.ctx->AddMetadata("authorization", "Bearer " + TokenOf(TestRole::kWriter));
    st.ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    st.w = stub->SubmitCrops(st.ctx.get(), &st.sum);
    for (int k = 0; k < per_stream; ++k) {
      v1::SubmitCropsRequest c;
      CropRecord r = base;
      r.audit_key = r.instance_token = "stream" + std::to_string(i) + "-crop" + std::to_string(k);
      proto_convert::ToProto(r, c.mutable_record());
      c.set_image(image);
      if (!st.w->Write(c)) break;  // refused: the server has ended the stream
    }
    if (i == 3) {
      // The four open streams, unfinished, hold at most a buffer each: the rest of what they
      // sent is queued already (before, nothing was until 8 MiB or the end).
      const int64_t held = 2000000 / static_cast<int64_t>(image.size());
      int64_t queued = 0;
      for (auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
           std::chrono::steady_clock::now() < until && queued < 4 * (per_stream - held);) {
        StatusOr<v1::Progress> p = reader->GetProgress();
        if (p.ok()) queued = p->total();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      EXPECT_GE(queued, 4 * (per_stream - held)) << "unfinished streams hold their crops";
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the server reads what came
  // 50 streams of ~7 MB held whole would be 350 MB; a refused stream that goes on sending
  // gets no more than gRPC's initial flow-control window into the server.
  const double rss = ProcessMemoryMib(s.child().pid(), "VmRSS");
  std::cout << "server RSS at start " << rss_at_start << " MiB, with 50 unfinished streams " << rss
            << " MiB (" << per_stream << " crops of " << image.size() << " bytes each)\n";
  EXPECT_LT(rss - rss_at_start, kMemoryBoundMib) << "unfinished streams hold their crops";
  for (size_t i = 4; i < streams.size(); ++i) {
    streams[i].w->WritesDone();
    grpc::Status st = streams[i].w->Finish();
    EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
        << i << ": " << st.error_message();
    EXPECT_NE(st.error_message().find("limits.max_submit_streams"), std::string::npos)
        << st.error_message();
  }
  for (size_t i = 0; i < 4; ++i) {
    streams[i].w->WritesDone();
    grpc::Status st = streams[i].w->Finish();
    ASSERT_TRUE(st.ok()) << i << ": " << st.error_message();
    EXPECT_EQ(streams[i].sum.accepted(), per_stream);
  }
  StatusOr<v1::Progress> p = reader->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->total(), 4 * per_stream);
  // A slot is free again once a stream has finished.
  auto w = s.Client(TestRole::kWriter)->StartSubmit(std::chrono::seconds(30));
  CropRecord again = base;
  again.audit_key = again.instance_token = "after-the-streams";
  ASSERT_TRUE(w->Write(again, image));
  StatusOr<v1::SubmitCropsResponse> sum = w->Finish();
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  EXPECT_EQ(sum->accepted(), 1);
  fs::remove_all(dir);
}

// ---- paths from input stay under their root.

TEST_F(SecurityTest, ManifestImagePathsThatLeaveTheManifestDirectoryAreRefused) {
  const std::string dir = MakeTempDir("security_paths");
  std::vector<CropRecord> crops = WriteCropDataset(dir + "/data", 3);
  // A real JPEG outside the manifest's directory: reachable only by climbing out.
  fs::copy_file(dir + "/data/" + crops[0].image_path, dir + "/outside.jpg");
  std::vector<CropRecord> hostile = crops;
  hostile[0].audit_key = "climbs-out";
  hostile[0].image_path = "../outside.jpg";
  hostile[1].audit_key = "absolute";
  hostile[1].image_path = dir + "/outside.jpg";
  {
    std::ofstream m(dir + "/data/manifest.jsonl");
    for (const CropRecord& r : hostile) m << CropRecordToJsonLine(r) << "\n";
  }
  ServerProcess s = ServerProcess::Start(dir);
  ASSERT_GT(s.port(), 0);
  std::ofstream(dir + "/writer.token") << TokenOf(TestRole::kWriter) << "\n";
  RunResult r = RunProcess({VISA_BIN, "submit", "--server", s.address(), "--token-file",
                            dir + "/writer.token", "--manifest", dir + "/data/manifest.jsonl"});
  EXPECT_NE(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.err.find("image_path: '../outside.jpg' leaves its root"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("is absolute"), std::string::npos) << r.err;
  auto reader = s.Client(TestRole::kReader);
  StatusOr<v1::Progress> p = reader->GetProgress();
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->total(), 1) << "only the crop under the manifest's directory is queued";

  // visa audit reads the same manifests: it refuses the line and names it.
  r = RunProcess({VISA_BIN, "audit", "--manifest", dir + "/data/manifest.jsonl", "--bank",
                  dir + "/audit-bank", "--vlm-endpoints", "http://127.0.0.1:9/v1", "--bank-shards",
                  "1"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("manifest.jsonl:1"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("leaves its root"), std::string::npos) << r.err;
  fs::remove_all(dir);
}

// ---- secrets: no token and no VLM API key in any log or output the tests produce.

TEST_F(SecurityTest, SecretsAreAbsentFromEveryLogAndOutput) {
  const std::string dir = MakeTempDir("security_secrets");
  const std::string api_key = "sk-visa-secret-api-key-5c1d7e3f9a2b";
  std::ofstream(dir + "/vlm.key") << api_key << "\n";
  std::vector<CropRecord> crops = WriteCropDataset(dir, 12);
  SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--api-key-file", dir + "/vlm.key"}, 3);
  ASSERT_TRUE(sim.ok()) << sim.error();
  ServerProcess s = ServerProcess::Start(
      dir, {"--vlm-endpoints", sim.base_url(), "--vlm-api-key-file", dir + "/vlm.key",
            "--server-log-level", "debug", "--workers-drain-s", "5"});
  ASSERT_GT(s.port(), 0);
  for (TestRole role : {TestRole::kReader, TestRole::kWriter, TestRole::kAdmin}) {
    std::ofstream(dir + "/" + TestRoleName(role) + ".token") << TokenOf(role) << "\n";
  }
  auto cli = [&](const char* role, std::vector<std::string> args) {
    std::vector<std::string> argv = {VISA_BIN};
    argv.insert(argv.end(), args.begin(), args.end());
    argv.insert(argv.end(), {"--server", s.address(), "--token-file", dir + "/" + role + ".token"});
    return RunProcess(argv);
  };
  std::vector<RunResult> outputs;
  outputs.push_back(cli("writer", {"submit", "--manifest", dir + "/manifest.jsonl"}));
  EXPECT_EQ(outputs.back().exit_code, 0) << outputs.back().err;
  auto reader = s.Client(TestRole::kReader);
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  int64_t done = 0;
  while (std::chrono::steady_clock::now() < until) {
    StatusOr<v1::Progress> p = reader->GetProgress();
    ASSERT_TRUE(p.ok()) << p.status().ToString();
    done = p->done();
    if (done == 12) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  // Every crop audited: the key reached the simulator, which answers 401 without it.
  ASSERT_EQ(done, 12) << s.log();
  outputs.push_back(cli("reader", {"stats"}));
  outputs.push_back(cli("reader", {"get", crops[0].audit_key}));
  outputs.push_back(cli("writer", {"stats"}));
  outputs.push_back(cli("admin", {"progress", "--once"}));
  // A refused token is not echoed either.
  std::ofstream(dir + "/unknown.token") << "unknown-token-0123456789abcdef\n";
  outputs.push_back(cli("unknown", {"stats"}));
  EXPECT_NE(outputs.back().exit_code, 0);
  s.child().Kill(SIGTERM);
  EXPECT_EQ(s.child().Wait(), 0) << s.log();

  std::vector<std::pair<std::string, std::string>> logs = {
      {"server log", s.log()},
      {"simulator request log", ReadFile(sim.log_path())},
      {"simulator stderr", ReadFile(sim.stderr_path())}};
  for (size_t i = 0; i < outputs.size(); ++i) {
    logs.push_back({"client " + std::to_string(i) + " stdout", outputs[i].out});
    logs.push_back({"client " + std::to_string(i) + " stderr", outputs[i].err});
  }
  for (const auto& e : fs::recursive_directory_iterator(dir)) {  // any file a process left
    const std::string p = e.path().string();
    if (e.is_regular_file() && (p.ends_with(".log") || p.ends_with(".jsonl"))) {
      logs.push_back({p, ReadFile(p)});
    }
  }
  EXPECT_FALSE(sim.Log().empty());
  const std::vector<std::string> secrets = {api_key, TokenOf(TestRole::kReader),
                                            TokenOf(TestRole::kWriter), TokenOf(TestRole::kAdmin),
                                            "unknown-token-0123456789abcdef"};
  for (const auto& [what, text] : logs) {
    for (const std::string& secret : secrets) {
      EXPECT_EQ(text.find(secret), std::string::npos) << what << " holds a secret";
      // Nor a long piece of it.
      EXPECT_EQ(text.find(secret.substr(4, 16)), std::string::npos) << what << " holds a piece";
    }
  }
  fs::remove_all(dir);
}

// ---- the default bind is loopback.

// The inodes of the sockets process `pid` holds.
std::set<std::string> SocketInodes(pid_t pid) {
  std::set<std::string> out;
  const std::string fd_dir = "/proc/" + std::to_string(pid) + "/fd";
  for (const auto& e : fs::directory_iterator(fd_dir)) {
    std::error_code ec;
    std::string target = fs::read_symlink(e.path(), ec).string();
    if (!ec && target.rfind("socket:[", 0) == 0) out.insert(target.substr(8, target.size() - 9));
  }
  return out;
}

// Local addresses (hex, as /proc/net/tcp{,6} shows them) of the LISTEN sockets among `inodes`.
std::vector<std::string> ListeningAddresses(const std::string& table,
                                            const std::set<std::string>& inodes) {
  std::vector<std::string> out;
  std::istringstream in(ReadFile(table));
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::istringstream f(line);
    std::string sl, local, remote, st, queues, tr, retr, uid, timeout, inode;
    f >> sl >> local >> remote >> st >> queues >> tr >> retr >> uid >> timeout >> inode;
    if (st == "0A" && inodes.count(inode)) out.push_back(local);
  }
  return out;
}

TEST_F(SecurityTest, ServeWithoutAListenFlagListensOnLoopbackOnly) {
  const std::string dir = MakeTempDir("security_bind");
  WriteTokenFiles(dir);
  Child c =
      Child::Start({VISA_BIN, "serve", "--server-port-file", dir + "/port", "--bank", dir + "/bank",
                    "--bank-shards", "1", "--auth-reader-tokens-file", dir + "/reader.tokens"},
                   dir + "/serve.log");
  int port = 0;
  for (int i = 0; i < 500 && port == 0 && c.running(); ++i) {
    std::string p = ReadFile(dir + "/port");
    if (!p.empty()) port = std::stoi(p);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_EQ(port, 50051) << ReadFile(dir + "/serve.log");
  EXPECT_NE(ReadFile(dir + "/serve.log").find("listen=127.0.0.1:50051"), std::string::npos);
  std::set<std::string> inodes = SocketInodes(c.pid());
  std::vector<std::string> v4 = ListeningAddresses("/proc/net/tcp", inodes);
  std::vector<std::string> v6 = ListeningAddresses("/proc/net/tcp6", inodes);
  // gRPC may bind 127.0.0.1 on an IPv6 socket as the v4-mapped ::ffff:127.0.0.1.
  const std::string loopback4 = "0100007F:C383";  // 127.0.0.1:50051
  const std::string mapped = "0000000000000000FFFF0000" + loopback4;
  ASSERT_EQ(v4.size() + v6.size(), 1u) << "one listening socket";
  for (const std::string& a : v4) EXPECT_EQ(a, loopback4);
  for (const std::string& a : v6) EXPECT_EQ(a, mapped) << "not even :: or another address";

  // And from the outside: the machine's other addresses refuse the connection.
  ifaddrs* ifs = nullptr;
  ASSERT_EQ(getifaddrs(&ifs), 0);
  int tried = 0;
  for (ifaddrs* a = ifs; a != nullptr; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    sockaddr_in addr = *reinterpret_cast<sockaddr_in*>(a->ifa_addr);
    if ((ntohl(addr.sin_addr.s_addr) >> 24) == 127) continue;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    EXPECT_NE(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0)
        << "connected to " << inet_ntoa(addr.sin_addr) << ":" << port;
    close(fd);
    ++tried;
  }
  freeifaddrs(ifs);
  std::cout << "non-loopback IPv4 addresses tried: " << tried << "\n";
  c.Kill(SIGTERM);
  EXPECT_EQ(c.Wait(), 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::testing
