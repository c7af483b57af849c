// Test harness for the audit service end-to-end tests: a real `visa serve` process on a
// loopback port chosen by the kernel, with reader/writer/admin token files, and crop datasets
// painted as real JPEG files (sim/painted_crop.h) with a manifest.
//
//   ServerProcess s = ServerProcess::Start(dir, {"--bank-shards", "2"});
//   auto c = s.Client(Role::kReader);               // an AuditClient with the reader token
//   s.Kill(SIGKILL); s = ServerProcess::Start(dir); // restart on the same bank
//
// Not thread safe.
#ifndef VISA_TESTS_SERVICE_HARNESS_H_
#define VISA_TESTS_SERVICE_HARNESS_H_

#include <memory>
#include <string>
#include <vector>

#include "client/audit_client.h"
#include "core/records.h"
#include "tests/tooling/subprocess.h"

namespace visa::testing {

enum class TestRole { kNone, kReader, kWriter, kAdmin };
const char* TestRoleName(TestRole r);
// The token of a role ("" for kNone).
std::string TokenOf(TestRole r);
// Writer tokens apart from TokenOf(kWriter) (i = 1, 2; 0 is that one), for limits per token.
std::string WriterTokenOf(int i);

class ServerProcess {
 public:
  // Starts `visa serve` with its bank in <dir>/bank (created with one shard when absent and
  // `extra` gives no --bank-shards), tokens in <dir>, logging to
  // <dir>/serve-N.log, plus `extra` flags; waits until it listens (fails the test otherwise).
  static ServerProcess Start(const std::string& dir, const std::vector<std::string>& extra = {});
  ServerProcess() = default;
  ServerProcess(ServerProcess&&) = default;
  ServerProcess& operator=(ServerProcess&&) = default;

  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  std::string log() const { return ReadFile(log_path_); }
  Child& child() { return child_; }
  std::unique_ptr<client::AuditClient> Client(TestRole role) const;

 private:
  Child child_;
  int port_ = 0;
  std::string log_path_;
};

// Writes the three token files into dir (idempotent).
void WriteTokenFiles(const std::string& dir);

// n crops over a few scenes, their JPEGs in <dir>/crops, and a manifest <dir>/manifest.jsonl.
// Returns the records (image_hash filled).
std::vector<CropRecord> WriteCropDataset(const std::string& dir, int n, int seed = 1);

// `r` as a read in `view` returns it (proto_convert/audit_view.h: ToProto, InView, FromProto).
AuditRecord InView(const AuditRecord& r, v1::AuditView view);

// A figure of /proc/<pid>/status in MiB: "VmHWM" (peak resident set, the default) or "VmRSS";
// -1 when unreadable.
double ProcessMemoryMib(pid_t pid, const std::string& field = "VmHWM");

// The q-quantile (0..1, nearest rank below) of latencies, 0 for none (benchmarks, load runs).
double Percentile(std::vector<double> v, double q);

}  // namespace visa::testing

#endif  // VISA_TESTS_SERVICE_HARNESS_H_
