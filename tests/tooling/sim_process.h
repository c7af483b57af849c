// Runs the VLM simulator binary (visa_vlm_sim) as a real process for end-to-end tests and
// benchmarks: starts it on a free loopback port, waits until it listens, and reads its JSONL
// request log.
//
//   SimProcess sim = SimProcess::Start(VISA_SIM_BIN, {"--rate-503", "0.2"}, /*seed=*/7);
//   ASSERT_TRUE(sim.ok()) << sim.error();
//   client_options.endpoints = {{sim.base_url(), 8}};   // "http://127.0.0.1:<port>/v1"
//   for (const nlohmann::json& line : sim.Log()) ...
//
// The destructor kills the process (SIGKILL). Not thread safe.
#ifndef VISA_TESTS_TOOLING_SIM_PROCESS_H_
#define VISA_TESTS_TOOLING_SIM_PROCESS_H_

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/tooling/subprocess.h"

namespace visa::testing {

class SimProcess {
 public:
  // `extra_args` are fault and limit flags; the port, port file, seed and log are set here.
  // Waits up to 10 s for the port file.
  static SimProcess Start(const std::string& binary, const std::vector<std::string>& extra_args,
                          uint64_t seed = 1);

  bool ok() const { return port_ > 0; }
  const std::string& error() const { return error_; }
  int port() const { return port_; }
  std::string base_url() const { return "http://127.0.0.1:" + std::to_string(port_) + "/v1"; }
  const std::string& log_path() const { return log_path_; }
  const std::string& stderr_path() const { return stderr_path_; }
  Child& child() { return child_; }

  // Every line of the request log so far, parsed; chat_only keeps POST /v1/chat/completions.
  std::vector<nlohmann::json> Log(bool chat_only = true) const;

 private:
  Child child_;
  int port_ = -1;
  std::string error_;
  std::string log_path_;
  std::string stderr_path_;
};

}  // namespace visa::testing

#endif  // VISA_TESTS_TOOLING_SIM_PROCESS_H_
