// Prints what the audit server sends the VLM with every crop, as JSON, for the Python
// generation baseline (bench/baselines/generate_aiohttp.py) to send the same requests:
//   {"model": ..., "prompt": ..., "prompt_version": ..., "temperature": 0, "max_tokens": 340,
//    "seed": 0}
// The values are the defaults of `visa serve` (vlm/vlm_client.h, core/prompt.h).
//
//   build/bench/print_audit_request > request.json
#include <iostream>

#include <nlohmann/json.hpp>

#include "core/prompt.h"
#include "vlm/vlm_client.h"

int main() {
  const visa::vlm::VlmClientOptions o;
  const visa::AuditPrompt& p = visa::AuditPrompt::Get();
  nlohmann::json j = {{"model", o.model},
                      {"prompt", p.text},
                      {"prompt_version", p.version},
                      {"temperature", o.temperature},
                      {"max_tokens", o.max_tokens},
                      {"seed", o.seed}};
  std::cout << j.dump(1) << "\n";
  return 0;
}
