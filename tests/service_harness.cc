#include "tests/service_harness.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "core/record_json.h"
#include "core/shard.h"
#include "proto_convert/audit_view.h"
#include "proto_convert/proto_convert.h"
#include "sim/painted_crop.h"

namespace visa::testing {

const char* TestRoleName(TestRole r) {
  switch (r) {
    case TestRole::kNone:
      return "none";
    case TestRole::kReader:
      return "reader";
    case TestRole::kWriter:
      return "writer";
    case TestRole::kAdmin:
      return "admin";
  }
  return "?";
}

std::string TokenOf(TestRole r) {
  switch (r) {
    case TestRole::kNone:
      return "";
    case TestRole::kReader:
      return "test-reader-token-6f1c2a9d";
    case TestRole::kWriter:
      return "test-writer-token-0b8e44f1";
    case TestRole::kAdmin:
      return "test-admin-token-93d7c5e2a";
  }
  return "";
}

std::string WriterTokenOf(int i) {
  return i == 0 ? TokenOf(TestRole::kWriter) : "test-writer-token-" + std::to_string(i) + "-5a7c";
}

void WriteTokenFiles(const std::string& dir) {
  std::ofstream(dir + "/reader.tokens") << "# reader tokens\n"
                                        << TokenOf(TestRole::kReader) << "\n";
  std::ofstream(dir + "/writer.tokens") << WriterTokenOf(0) << "\n"
                                        << WriterTokenOf(1) << "\n"
                                        << WriterTokenOf(2) << "\n";
  std::ofstream(dir + "/admin.tokens") << TokenOf(TestRole::kAdmin) << "\n";
}

ServerProcess ServerProcess::Start(const std::string& dir, const std::vector<std::string>& extra) {
  WriteTokenFiles(dir);
  static int n = 0;
  ServerProcess s;
  std::string port_file = dir + "/port";
  std::filesystem::remove(port_file);
  s.log_path_ = dir + "/serve-" + std::to_string(getpid()) + "-" + std::to_string(n++) + ".log";
  std::vector<std::string> argv = {VISA_BIN,
                                   "serve",
                                   "--server-listen",
                                   "127.0.0.1:0",
                                   "--server-port-file",
                                   port_file,
                                   "--bank",
                                   dir + "/bank",
                                   "--auth-reader-tokens-file",
                                   dir + "/reader.tokens",
                                   "--auth-writer-tokens-file",
                                   dir + "/writer.tokens",
                                   "--auth-admin-tokens-file",
                                   dir + "/admin.tokens"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  // A bank is created only when asked: a first start without a shard count asks for one shard.
  bool has_bank = false;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/bank", ec)) {
    has_bank = has_bank || e.path().filename().string().rfind("shard-", 0) == 0;
  }
  if (!has_bank && std::find(extra.begin(), extra.end(), "--bank-shards") == extra.end()) {
    argv.insert(argv.end(), {"--bank-shards", "1"});
  }
  s.child_ = Child::Start(argv, s.log_path_);
  auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < until) {
    std::string p = ReadFile(port_file);
    if (!p.empty()) {
      s.port_ = std::stoi(p);
      return s;
    }
    if (!s.child_.running()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ADD_FAILURE() << "visa serve did not start:\n" << ReadFile(s.log_path_);
  return s;
}

std::unique_ptr<client::AuditClient> ServerProcess::Client(TestRole role) const {
  client::ClientOptions o;
  o.server = address();
  o.token = TokenOf(role);
  o.timeout = std::chrono::seconds(20);
  auto c = client::AuditClient::Connect(o);
  EXPECT_TRUE(c.ok()) << c.status().ToString();
  return c.ok() ? std::move(*c) : nullptr;
}

std::vector<CropRecord> WriteCropDataset(const std::string& dir, int n, int seed) {
  std::filesystem::create_directories(dir + "/crops");
  std::ofstream manifest(dir + "/manifest.jsonl");
  std::vector<CropRecord> out;
  for (int i = 0; i < n; ++i) {
    ObjectClass cls = ObjectClassAt((i * 7 + seed) % kNumObjectClasses);
    CropRecord c;
    char token[40];
    std::snprintf(token, sizeof token, "%08x%08x%016x", seed, i, i * 2654435761u);
    c.audit_key = token;
    c.instance_token = token;
    c.annotation_token = "ann" + std::to_string(i);
    c.scene_token = "scene" + std::to_string(i % 3);
    c.scene_name = "scene-000" + std::to_string(i % 3);
    c.sample_token = "sample" + std::to_string(i % 7);
    c.frame_index = i % 7;
    c.box_index = i;
    c.camera = "CAM_FRONT";
    c.category_name = "test.category";
    c.annotation_class = cls;
    int w = 48 + (i * 13) % 64, h = 40 + (i * 29) % 72;
    c.tight_box = {10, 10, 10.0 + w, 10.0 + h};
    c.padded_box = {5, 5, 15.0 + w, 15.0 + h};
    c.depth = 5 + i % 30;
    c.visibility_ratio = 1;
    c.lidar_points = 20 + i;
    c.source_width = 1600;
    c.source_height = 900;
    sim::CropSpec spec;
    spec.cls = cls;
    spec.width = w;
    spec.height = h;
    spec.shade = 0.55 + 0.04 * (i % 10);
    spec.seed = static_cast<uint64_t>(seed * 100003 + i);
    std::string jpeg = sim::PaintCropJpeg(spec);
    c.crop_width = w;
    c.crop_height = h;
    c.image_path = "crops/" + c.audit_key + ".jpg";
    c.image_hash = Hex64(Fnv1a64(jpeg));
    std::ofstream(dir + "/" + c.image_path, std::ios::binary) << jpeg;
    manifest << CropRecordToJsonLine(c) << "\n";
    out.push_back(c);
  }
  return out;
}

AuditRecord InView(const AuditRecord& r, v1::AuditView view) {
  v1::AuditRecord pb;
  proto_convert::ToProto(r, &pb);
  StatusOr<AuditRecord> back = proto_convert::FromProto(proto_convert::InView(pb, view));
  if (!back.ok()) {
    ADD_FAILURE() << "the view of " << r.key()
                  << " does not convert back: " << back.status().ToString();
    return AuditRecord();
  }
  return std::move(back).value();
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

double ProcessMemoryMib(pid_t pid, const std::string& field) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(field + ":", 0) == 0) return std::stod(line.substr(field.size() + 1)) / 1024.0;
  }
  return -1;
}

}  // namespace visa::testing
