// The faults the VLM simulator injects, each with a rate, and how an answer is written. Every
// draw is deterministic: the fault of a request depends on the seed, the image's hash and how
// many times this image has arrived before (its occurrence), so a retry of the same crop meets
// the next draw of a reproducible sequence; the answer itself depends only on seed and image
// (greedy decoding gives the same text every time).
//
//   FaultConfig cfg;  cfg.rate[Index(Fault::kHttp503)] = 0.2;
//   Decision d = Decide(cfg, seed, image_hash, occurrence);
//   std::string text = WriteAnswer(answer_json, d.fault, seed ^ image_hash, &finish_reason);
//
// Thread safety: pure functions.
#ifndef VISA_SIM_VLM_SIM_FAULTS_H_
#define VISA_SIM_VLM_SIM_FAULTS_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace visa::sim {

enum class Fault : uint8_t {
  kNone = 0,
  kHttp400,        // bad request (context too long)
  kHttp429,        // rate limited, with Retry-After
  kHttp500,        // internal error
  kHttp503,        // engine overloaded
  kStall,          // answers only after stall_ms (beyond the client's timeout)
  kDrop,           // closes the connection mid-answer
  kTruncated,      // answer cut at max_tokens, finish_reason "length"
  kInvalidJson,    // not parseable
  kWrongTypes,     // fields of the wrong JSON type
  kUnknownClass,   // a class outside the taxonomy
  kOutOfRange,     // numbers outside [0,1]
  kMissingFields,  // required fields left out
  kOversized,      // a 200 chat completion of SimOptions::oversized_bytes (chunked, sent as made)
};
inline constexpr int kNumFaults = 14;
inline constexpr int FaultIndex(Fault f) { return static_cast<int>(f); }
// "ok", "http_400", "http_429", "http_500", "http_503", "stall", "drop", "truncated",
// "invalid_json", "wrong_types", "unknown_class", "out_of_range", "missing_fields", "oversized".
std::string_view FaultName(Fault f);
std::optional<Fault> FaultFromName(std::string_view name);

enum class LatencyDist : uint8_t { kFixed, kUniform, kExponential, kLognormal };
std::optional<LatencyDist> LatencyDistFromName(std::string_view name);

struct FaultConfig {
  std::array<double, kNumFaults> rate{};  // by FaultIndex; kNone's slot unused; sum <= 1
  int max_faults_per_image = -1;          // faults only on the first N arrivals (-1: always)
  double latency_ms = 0;                  // mean added latency
  LatencyDist latency_dist = LatencyDist::kFixed;
  double fenced_rate = 0.3;  // answers wrapped in ```json fences
  double prose_rate = 0.1;   // answers with prose around the JSON
};

struct Decision {
  Fault fault = Fault::kNone;
  double latency_ms = 0;
};

Decision Decide(const FaultConfig& cfg, uint64_t seed, uint64_t image_hash, int occurrence);

// The assistant's text for `answer` (the model's JSON object), with a content fault applied
// when `fault` is one, in a plain / fenced / prose format drawn from `answer_seed`.
// *finish_reason is "length" for kTruncated, "stop" otherwise.
std::string WriteAnswer(const nlohmann::json& answer, Fault fault, const FaultConfig& cfg,
                        uint64_t answer_seed, std::string* finish_reason);

// SplitMix64 finalizer: mixes seeds.
uint64_t Mix64(uint64_t x);

}  // namespace visa::sim

#endif  // VISA_SIM_VLM_SIM_FAULTS_H_
