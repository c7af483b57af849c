#include "tests/tooling/sim_process.h"

#include <chrono>
#include <sstream>
#include <thread>

namespace visa::testing {

SimProcess SimProcess::Start(const std::string& binary, const std::vector<std::string>& extra_args,
                             uint64_t seed) {
  SimProcess p;
  const std::string dir = MakeTempDir("visa_vlm_sim");
  const std::string port_file = dir + "/port";
  p.log_path_ = dir + "/requests.jsonl";
  p.stderr_path_ = dir + "/stderr.log";
  std::vector<std::string> argv = {
      binary,  "--port",   "0", "--port-file", port_file, "--seed", std::to_string(seed),
      "--log", p.log_path_};
  argv.insert(argv.end(), extra_args.begin(), extra_args.end());
  p.child_ = Child::Start(argv, p.stderr_path_);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (std::chrono::steady_clock::now() < deadline) {
    std::string text = ReadFile(port_file);
    if (!text.empty()) {
      p.port_ = std::stoi(text);
      return p;
    }
    if (!p.child_.running()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  p.error_ = "visa_vlm_sim did not start: " + ReadFile(p.stderr_path_);
  return p;
}

std::vector<nlohmann::json> SimProcess::Log(bool chat_only) const {
  std::vector<nlohmann::json> out;
  std::istringstream in(ReadFile(log_path_));
  std::string line;
  while (std::getline(in, line)) {
    nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    if (j.is_discarded()) continue;  // a line being written
    if (chat_only && j.value("path", "") != "/v1/chat/completions") continue;
    out.push_back(std::move(j));
  }
  return out;
}

}  // namespace visa::testing
