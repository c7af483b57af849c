#include "sim/vlm_sim_faults.h"

#include <gtest/gtest.h>

namespace visa::sim {
namespace {

nlohmann::json SampleAnswer() {
  return {{"nuScenes_class", "bus"},
          {"class_confidence", 0.9},
          {"possible_confusions", nlohmann::json::array()},
          {"subtype", "city bus"},
          {"attributes", {{"vehicle_like", true}}},
          {"motion_likelihood", 0.6},
          {"visibility", "clear"},
          {"visual_reliability", 0.95},
          {"reason", "A blue box."}};
}

// The JSON object inside an answer text (plain, fenced or prose).
nlohmann::json Inner(const std::string& text) {
  size_t b = text.find('{'), e = text.rfind('}');
  return nlohmann::json::parse(text.substr(b, e - b + 1), nullptr, false);
}

TEST(VlmSimFaults, NamesRoundTrip) {
  for (int i = 0; i < kNumFaults; ++i) {
    Fault f = static_cast<Fault>(i);
    EXPECT_EQ(FaultFromName(FaultName(f)), f);
  }
  EXPECT_EQ(FaultFromName("nope"), std::nullopt);
}

TEST(VlmSimFaults, RatesAreHonouredAndDrawsAreReproducible) {
  FaultConfig cfg;
  cfg.rate[FaultIndex(Fault::kHttp503)] = 0.3;
  cfg.rate[FaultIndex(Fault::kHttp429)] = 0.1;
  int n503 = 0, n429 = 0;
  for (uint64_t h = 0; h < 4000; ++h) {
    Decision d = Decide(cfg, 5, h, 0);
    EXPECT_EQ(d.fault, Decide(cfg, 5, h, 0).fault);
    n503 += d.fault == Fault::kHttp503;
    n429 += d.fault == Fault::kHttp429;
  }
  EXPECT_NEAR(n503 / 4000.0, 0.3, 0.03);
  EXPECT_NEAR(n429 / 4000.0, 0.1, 0.02);
}

TEST(VlmSimFaults, MaxFaultsPerImageLetsLaterArrivalsThrough) {
  FaultConfig cfg;
  cfg.rate[FaultIndex(Fault::kHttp500)] = 1.0;
  cfg.max_faults_per_image = 2;
  EXPECT_EQ(Decide(cfg, 1, 77, 0).fault, Fault::kHttp500);
  EXPECT_EQ(Decide(cfg, 1, 77, 1).fault, Fault::kHttp500);
  EXPECT_EQ(Decide(cfg, 1, 77, 2).fault, Fault::kNone);
}

TEST(VlmSimFaults, LatencyDistributionsHaveTheirMean) {
  for (LatencyDist dist : {LatencyDist::kFixed, LatencyDist::kUniform, LatencyDist::kExponential,
                           LatencyDist::kLognormal}) {
    FaultConfig cfg;
    cfg.latency_ms = 50;
    cfg.latency_dist = dist;
    double sum = 0;
    for (uint64_t h = 0; h < 4000; ++h) sum += Decide(cfg, 2, h, 0).latency_ms;
    EXPECT_NEAR(sum / 4000, 50, 4) << static_cast<int>(dist);
  }
}

TEST(VlmSimFaults, ContentFaultsBreakTheAnswerTheirWay) {
  FaultConfig cfg;
  std::string finish;
  nlohmann::json ok = Inner(WriteAnswer(SampleAnswer(), Fault::kNone, cfg, 1, &finish));
  EXPECT_EQ(ok, SampleAnswer());
  EXPECT_EQ(finish, "stop");

  std::string cut = WriteAnswer(SampleAnswer(), Fault::kTruncated, cfg, 1, &finish);
  EXPECT_EQ(finish, "length");
  EXPECT_TRUE(Inner(cut).is_discarded());

  EXPECT_TRUE(
      Inner(WriteAnswer(SampleAnswer(), Fault::kInvalidJson, cfg, 1, &finish)).is_discarded());
  nlohmann::json types = Inner(WriteAnswer(SampleAnswer(), Fault::kWrongTypes, cfg, 1, &finish));
  EXPECT_TRUE(types["class_confidence"].is_string());
  EXPECT_TRUE(types["attributes"].is_array());
  EXPECT_EQ(
      Inner(WriteAnswer(SampleAnswer(), Fault::kUnknownClass, cfg, 1, &finish))["nuScenes_class"],
      "hovercraft");
  EXPECT_GT(
      Inner(WriteAnswer(SampleAnswer(), Fault::kOutOfRange, cfg, 1, &finish))["class_confidence"],
      1.0);
  nlohmann::json missing =
      Inner(WriteAnswer(SampleAnswer(), Fault::kMissingFields, cfg, 1, &finish));
  EXPECT_FALSE(missing.contains("visual_reliability"));
  EXPECT_FALSE(missing.contains("attributes"));
}

TEST(VlmSimFaults, AnswersComeInEveryFormat) {
  FaultConfig cfg;
  cfg.fenced_rate = 0.4;
  cfg.prose_rate = 0.3;
  int fenced = 0, prose = 0, plain = 0;
  std::string finish;
  for (uint64_t s = 0; s < 300; ++s) {
    std::string t = WriteAnswer(SampleAnswer(), Fault::kNone, cfg, s, &finish);
    if (t.rfind("```json", 0) == 0) {
      ++fenced;
    } else if (t.front() != '{') {
      ++prose;
    } else {
      ++plain;
    }
    EXPECT_EQ(Inner(t), SampleAnswer());
  }
  EXPECT_GT(fenced, 80);
  EXPECT_GT(prose, 50);
  EXPECT_GT(plain, 50);
}

}  // namespace
}  // namespace visa::sim
