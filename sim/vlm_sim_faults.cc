#include "sim/vlm_sim_faults.h"

#include <cmath>
#include <random>

namespace visa::sim {
namespace {

constexpr std::string_view kNames[kNumFaults] = {"ok",
                                                 "http_400",
                                                 "http_429",
                                                 "http_500",
                                                 "http_503",
                                                 "stall",
                                                 "drop",
                                                 "truncated",
                                                 "invalid_json",
                                                 "wrong_types",
                                                 "unknown_class",
                                                 "out_of_range",
                                                 "missing_fields",
                                                 "oversized"};

}  // namespace

uint64_t Mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

std::string_view FaultName(Fault f) { return kNames[FaultIndex(f)]; }

std::optional<Fault> FaultFromName(std::string_view name) {
  for (int i = 0; i < kNumFaults; ++i) {
    if (kNames[i] == name) return static_cast<Fault>(i);
  }
  return std::nullopt;
}

std::optional<LatencyDist> LatencyDistFromName(std::string_view name) {
  if (name == "fixed") return LatencyDist::kFixed;
  if (name == "uniform") return LatencyDist::kUniform;
  if (name == "exponential") return LatencyDist::kExponential;
  if (name == "lognormal") return LatencyDist::kLognormal;
  return std::nullopt;
}

Decision Decide(const FaultConfig& cfg, uint64_t seed, uint64_t image_hash, int occurrence) {
  std::mt19937_64 rng(
      Mix64(seed ^ Mix64(image_hash) ^ Mix64(static_cast<uint64_t>(occurrence) + 1)));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Decision d;
  const double draw = u(rng);
  if (cfg.max_faults_per_image < 0 || occurrence < cfg.max_faults_per_image) {
    double acc = 0;
    for (int i = 1; i < kNumFaults; ++i) {
      acc += cfg.rate[static_cast<size_t>(i)];
      if (draw < acc) {
        d.fault = static_cast<Fault>(i);
        break;
      }
    }
  }
  const double mean = cfg.latency_ms;
  if (mean > 0) {
    switch (cfg.latency_dist) {
      case LatencyDist::kFixed:
        d.latency_ms = mean;
        break;
      case LatencyDist::kUniform:
        d.latency_ms = 2 * mean * u(rng);
        break;
      case LatencyDist::kExponential:
        d.latency_ms = std::exponential_distribution<double>(1.0 / mean)(rng);
        break;
      case LatencyDist::kLognormal: {
        constexpr double kSigma = 0.5;  // mean = exp(mu + sigma^2 / 2)
        d.latency_ms =
            std::lognormal_distribution<double>(std::log(mean) - kSigma * kSigma / 2, kSigma)(rng);
        break;
      }
    }
  }
  return d;
}

std::string WriteAnswer(const nlohmann::json& answer, Fault fault, const FaultConfig& cfg,
                        uint64_t answer_seed, std::string* finish_reason) {
  std::mt19937_64 rng(Mix64(answer_seed));
  std::uniform_real_distribution<double> u(0.0, 1.0);
  nlohmann::json a = answer;
  *finish_reason = "stop";
  switch (fault) {
    case Fault::kWrongTypes:
      a["class_confidence"] = "high";
      a["visibility"] = 2;
      a["possible_confusions"] = "none";
      a["attributes"] = nlohmann::json::array({"vehicle_like"});
      break;
    case Fault::kUnknownClass:
      a["nuScenes_class"] = "hovercraft";
      break;
    case Fault::kOutOfRange:
      a["class_confidence"] = 1.4;
      a["visual_reliability"] = -0.3;
      a["motion_likelihood"] = 7;
      break;
    case Fault::kMissingFields:
      a.erase("visual_reliability");
      a.erase("attributes");
      a.erase("visibility");
      break;
    default:
      break;
  }
  std::string json = a.dump(u(rng) < 0.5 ? 2 : -1);
  if (fault == Fault::kInvalidJson) {
    // A missing colon and no closing brace: what a derailed model writes.
    size_t colon = json.find("\":");
    if (colon != std::string::npos) json.replace(colon, 2, "\" ");
    json.pop_back();
  }
  const double style = u(rng);
  std::string text;
  if (style < cfg.fenced_rate) {
    text = "```json\n" + json + "\n```";
  } else if (style < cfg.fenced_rate + cfg.prose_rate) {
    text = "Here is the audit of the object in the crop:\n" + json +
           "\nThe answer is based only on what is visible.";
  } else {
    text = json;
  }
  if (fault == Fault::kTruncated) {
    text.resize(text.size() * (4 + rng() % 4) / 10);
    *finish_reason = "length";
  }
  return text;
}

}  // namespace visa::sim
