#include "trainer/loss_json.h"
#include "trainer/visa_options_json.h"

#include <gtest/gtest.h>

#include <map>

#include "core/record_json.h"
#include "trainer/grounding.h"
#include "trainer/test_util.h"
#include "trainer/visa_frame.h"

namespace visa::trainer {
namespace {

using nlohmann::json;
using C = ObjectClass;

const GridSpec& Grid() {
  static const GridSpec g{
      "small", {16, 16, 8}, {-4, -4, -2}, {0.5, 0.5, 0.5}, OccupancyFrame::kEgo};
  return g;
}

AuditRecord Rec(const std::string& key, CanonicalAudit a) {
  AuditRecord r;
  r.crop.audit_key = key;
  r.status = AuditStatus::kValid;
  r.audit = std::move(a);
  return r;
}

// The same frame through the dense path and through `visa loss` JSON (with the grounded
// voxels as ids) gives the same losses and the same per-voxel gradient.
TEST(LossJsonTest, AgreesWithTheDenseFramePath) {
  const GridSpec& g = Grid();
  std::vector<uint8_t> labels(g.VoxelCount(), kOccupancyFree);
  for (int i = 2; i < 7; ++i)
    for (int j = 2; j < 6; ++j)
      for (int k = 1; k < 4; ++k) labels[g.Flat(i, j, k)] = OccupancyLabel(C::kBus);
  for (int i = 9; i < 12; ++i)
    for (int j = 9; j < 12; ++j)
      for (int k = 1; k < 4; ++k) labels[g.Flat(i, j, k)] = OccupancyLabel(C::kBicycle);
  std::vector<double> logits = testing::RandomLogits(static_cast<int>(g.VoxelCount()), 18, 5);
  Frame f;
  f.scene_token = "sc";
  f.sample_token = "sa";
  f.frame_index = 1;
  f.boxes = {{"bus-1",
              0,
              C::kBus,
              {g.VoxelCenter(4, 3, 2) + Eigen::Vector3d(0.25, 0.25, 0), {2.5, 3, 1.6}, {}}},
             {"", 1, C::kBicycle, {g.VoxelCenter(10, 10, 2), {1.5, 1.5, 1.5}, {}}}};
  const auto& m = DefaultAttributeMatrix();
  std::map<std::string, AuditRecord> bank;
  bank["bus-1"] =
      Rec("bus-1", testing::MakeAudit(C::kTruck, 0.7, 0.8, {{C::kBus, 0.3}}, m.Row(C::kBus)));
  bank["sc/1/1"] = Rec("sc/1/1", testing::MakeAudit(C::kMotorcycle, 0.5, 0.6, {{C::kBicycle, 0.4}},
                                                    m.Row(C::kBicycle)));
  AuditLookup lookup = [&](const std::string& k) -> const AuditRecord* {
    auto it = bank.find(k);
    return it == bank.end() ? nullptr : &it->second;
  };
  VisaOptions o;
  o.seed = 11;
  StatusOr<FrameResult> dense = ComputeVisaFrame(
      f, g, labels, LogitsView::ChannelsLast(logits.data(), g.VoxelCount(), 18), lookup, o);
  ASSERT_TRUE(dense.ok()) << dense.status().ToString();
  ASSERT_EQ(dense->losses.tax_boxes, 2);

  json in = {{"scene_token", "sc"},       {"sample_token", "sa"},   {"frame_index", 1},
             {"options", {{"seed", 11}}}, {"boxes", json::array()}, {"audits", json::array()}};
  for (const auto& [k, r] : bank) in["audits"].push_back(AuditRecordToJson(r));
  for (const FrameBox& b : f.boxes) {
    GroundedBox gb = GroundBox(g, labels, b.box, b.cls, VisaOptions(), 0);  // all voxels, sorted
    json rows = json::array();
    for (int64_t v : gb.voxels) {
      rows.push_back(std::vector<double>(logits.begin() + v * 18, logits.begin() + (v + 1) * 18));
    }
    json jb = {{"box_index", b.box_index},
               {"class", ObjectClassName(b.cls)},
               {"logits", rows},
               {"voxels", gb.voxels}};
    if (!b.instance_token.empty()) jb["instance_token"] = b.instance_token;
    in["boxes"].push_back(jb);
  }
  StatusOr<json> out = ComputeLossJson(in);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  EXPECT_NEAR((*out)["losses"]["total"].get<double>(), dense->losses.total, 1e-15);
  EXPECT_NEAR((*out)["losses"]["tax"].get<double>(), dense->losses.tax, 1e-15);
  EXPECT_EQ(
      (*out)["counts"]["positive_edges"].get<int>() + (*out)["counts"]["negative_edges"].get<int>(),
      dense->losses.positive_edges + dense->losses.negative_edges);
  std::map<int64_t, std::vector<double>> json_grad;
  for (const json& e : (*out)["voxel_gradient"]) {
    json_grad[e["voxel"].get<int64_t>()] = e["grad"].get<std::vector<double>>();
  }
  ASSERT_EQ(json_grad.size(), dense->grad.voxels.size());
  for (size_t n = 0; n < dense->grad.voxels.size(); ++n) {
    const auto& jg = json_grad[dense->grad.voxels[n]];
    for (int c = 0; c < 18; ++c) EXPECT_NEAR(jg[c], dense->grad.Row(n)[c], 1e-15);
  }
  EXPECT_EQ((*out)["boxes"][1]["audit_key"], "sc/1/1");
}

TEST(LossJsonTest, ErrorsNameTheField) {
  auto err = [](const json& in) { return ComputeLossJson(in).status().message(); };
  EXPECT_NE(err(json::array()).find("input"), std::string::npos);
  EXPECT_NE(err({{"boxes", 3}}).find("boxes"), std::string::npos);
  json box = {{"class", "bus"}, {"logits", {{0, 1, 2}, {0, 1}}}};
  EXPECT_NE(err({{"boxes", {box}}}).find("boxes[0].logits[1]"), std::string::npos);
  box = {{"class", "spaceship"}, {"logits", {{0, 1, 2}}}};
  EXPECT_NE(err({{"boxes", {box}}}).find("boxes[0].class"), std::string::npos);
  box = {{"class", "bus"}, {"logits", {{0, "x", 2}}}};
  EXPECT_NE(err({{"boxes", {box}}}).find("finite"), std::string::npos);
  EXPECT_NE(err({{"boxes", json::array()}, {"options", {{"lambda_taxx", 1}}}}).find("lambda_taxx"),
            std::string::npos);
  EXPECT_NE(err({{"boxes", json::array()}, {"options", {{"alpha", 2}}}}).find("options.alpha"),
            std::string::npos);
  EXPECT_NE(err({{"boxes", json::array()}, {"audits", {{{"crop", 1}}}}}).find("audits[0]"),
            std::string::npos);
}

// Integers of `visa loss` input and its options that a field cannot hold are refused naming
// the field, never wrapped: frame_index 2^32 + 3 would have become 3 (another frame's sampling
// seed and fallback key), an unsigned min_voxels of 2^64 - 1 would have become -1, a seed of -1
// the seed 2^64 - 1.
TEST(LossJsonTest, IntegersOutsideTheirRangeAreRefusedNotWrapped) {
  auto err = [](const json& in) { return ComputeLossJson(in).status().message(); };
  const json box = {{"class", "bus"}, {"logits", {{0, 1, 2}}}};
  EXPECT_NE(err({{"frame_index", (int64_t{1} << 32) + 3}, {"boxes", {box}}}).find("frame_index"),
            std::string::npos);
  EXPECT_NE(err({{"frame_index", 1.5e47}, {"boxes", {box}}}).find("frame_index"),
            std::string::npos);
  json far = box;
  far["box_index"] = -(int64_t{1} << 40);
  EXPECT_NE(err({{"boxes", {far}}}).find("boxes[0].box_index"), std::string::npos);

  StatusOr<VisaOptions> huge =
      VisaOptionsFromJson(json::parse(R"({"min_voxels": 18446744073709551615})"));
  ASSERT_FALSE(huge.ok());
  EXPECT_NE(huge.status().message().find("min_voxels"), std::string::npos);
  EXPECT_NE(huge.status().message().find("18446744073709551615"), std::string::npos)
      << huge.status().message();
  // Numbers as written, not printf's "%f" ("-1.000000 is outside [0.000000, ...]").
  StatusOr<VisaOptions> negative_lambda = VisaOptionsFromJson({{"lambda_tax", -1}});
  ASSERT_FALSE(negative_lambda.ok());
  EXPECT_NE(negative_lambda.status().message().find("-1.0 is outside [0.0, "), std::string::npos)
      << negative_lambda.status().message();
  EXPECT_EQ(negative_lambda.status().message().find(".000000"), std::string::npos)
      << negative_lambda.status().message();
  StatusOr<VisaOptions> negative_seed = VisaOptionsFromJson(json::parse(R"({"seed": -1})"));
  ASSERT_FALSE(negative_seed.ok());
  EXPECT_NE(negative_seed.status().message().find("seed"), std::string::npos);
  StatusOr<VisaOptions> big_seed =
      VisaOptionsFromJson(json::parse(R"({"seed": 18446744073709551615})"));
  ASSERT_TRUE(big_seed.ok()) << big_seed.status().message();
  EXPECT_EQ(big_seed->seed, UINT64_MAX);
  StatusOr<VisaOptions> channel = VisaOptionsFromJson(
      json::parse(R"({"object_channels": [1, 2, 3, 4, 5, 6, 7, 8, 9, 18446744073709551615]})"));
  ASSERT_FALSE(channel.ok());
  EXPECT_NE(channel.status().message().find("entry 9"), std::string::npos);
}

TEST(LossJsonTest, AttributeProjectionIsAnOption) {
  StatusOr<VisaOptions> raw = VisaOptionsFromJson({{"attribute_projection", "raw"}});
  ASSERT_TRUE(raw.ok()) << raw.status().message();
  EXPECT_EQ(raw->attribute_projection, AttributeProjection::kRaw);
  EXPECT_EQ(VisaOptions().attribute_projection, AttributeProjection::kNormalized);
  EXPECT_EQ(VisaOptionsToJson(*raw)["attribute_projection"], "raw");
  StatusOr<VisaOptions> bad = VisaOptionsFromJson({{"attribute_projection", "softmax"}});
  EXPECT_NE(bad.status().message().find("\"normalized\" or \"raw\""), std::string::npos);
}

TEST(LossJsonTest, PriorsNeedNoAuditsAndSwitchesApply) {
  json rows = json::array();
  for (int v = 0; v < 6; ++v) rows.push_back(std::vector<double>(18, 0.1 * v));
  json in = {
      {"boxes", {{{"class", "car"}, {"logits", rows}}, {{"class", "bus"}, {"logits", rows}}}}};
  StatusOr<json> none = ComputeLossJson(in);
  ASSERT_TRUE(none.ok());
  EXPECT_EQ((*none)["losses"]["total"], 0.0);
  in["options"] = {{"prior", "gt_class_attributes"}};
  StatusOr<json> prior = ComputeLossJson(in);
  ASSERT_TRUE(prior.ok()) << prior.status().ToString();
  EXPECT_EQ((*prior)["counts"]["tax_boxes"], 2);
  EXPECT_GT((*prior)["losses"]["total"].get<double>(), 0);
  in["options"]["use_tax"] = false;
  StatusOr<json> notax = ComputeLossJson(in);
  EXPECT_EQ((*notax)["counts"]["tax_boxes"], 0);
  EXPECT_EQ((*notax)["losses"]["attr"], (*prior)["losses"]["attr"]);
}

}  // namespace
}  // namespace visa::trainer
