# visa::vlm: the VLM client over libcurl's multi interface (OpenAI-compatible chat endpoints),
# with its wire format, retry policy, circuit breaker and API-key loading. A component of its own;
# linked into visa::server, and usable alone (the VLM simulator decodes with its base64).
visa_library(NAME visa_vlm ALIAS vlm SOURCES
  api_key.cc
  base64.cc
  chat_json.cc
  circuit_breaker.cc
  curl_events.cc
  endpoint_pool.cc
  retry_policy.cc
  transfer.cc
  vlm_client.cc
  vlm_stats.cc
  PUBLIC visa::core visa::fileio nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE CURL::libcurl)

# What libcurl alone does with the client's traffic (bench/generation_floor's HTTP part).
visa_library(NAME visa_vlm_floor ALIAS vlm_floor SOURCES http_floor.cc
  PUBLIC visa::core PRIVATE visa::vlm CURL::libcurl)

visa_test(NAME vlm_test
  SOURCES api_key_test.cc base64_test.cc chat_json_test.cc circuit_breaker_test.cc
          retry_policy_test.cc
  LIBS visa::vlm LABELS unit server)
