#include "core/prompt.h"

#include <gtest/gtest.h>

#include "core/answer_vocabulary.h"
#include "core/record_json.h"
#include "core/shard.h"

namespace visa {
namespace {

TEST(PromptTest, StartsWithThePapersCorePromptVerbatim) {
  const std::string& t = AuditPrompt::Get().text;
  EXPECT_EQ(t.rfind("You are auditing a small crop from a vehicle surround-view camera.\n"
                    "Choose only from this closed-set class list:\n"
                    "barrier, bicycle, bus, car, construction_vehicle, motorcycle, pedestrian, "
                    "traffic_cone, trailer, truck.\n"
                    "Your task is not to write a caption.\n",
                    0),
            0u);
  EXPECT_NE(t.find("Do not use scene context.\n"), std::string::npos);
  EXPECT_NE(t.find("poor when the crop is too ambiguous to identify from visual evidence.\n"
                   "Output only one JSON object with the required fields.\n"),
            std::string::npos);
}

TEST(PromptTest, ListsEveryFieldAndAttributeKeyExactly) {
  const std::string& t = AuditPrompt::Get().text;
  for (const char* f : kAnswerFields) {
    EXPECT_NE(t.find("- \"" + std::string(f) + "\": "), std::string::npos) << f;
  }
  for (int i = 0; i < kNumAttributes; ++i) {
    std::string key = "\"" + std::string(AttributePromptName(AttributeAt(i))) + "\"";
    EXPECT_NE(t.find(key), std::string::npos) << key;
  }
  EXPECT_NE(t.find("\"clear\", \"partial\", \"poor\""), std::string::npos);
}

TEST(PromptTest, NeverNamesAGroundTruthClassOfACrop) {
  // A blind audit: the text is fixed (no placeholders to fill with the annotation).
  const std::string& t = AuditPrompt::Get().text;
  EXPECT_EQ(t.find("{{"), std::string::npos);
  EXPECT_EQ(t.find("%s"), std::string::npos);
  EXPECT_EQ(t.find("annotation"), std::string::npos);
}

TEST(PromptTest, VersionIsTheHashOfTheTextAndPinned) {
  const AuditPrompt& p = AuditPrompt::Get();
  EXPECT_EQ(p.version, Hex64(Fnv1a64(p.text)));
  // Pinned: a change to the prompt must be deliberate (update this and say so in the commit).
  EXPECT_EQ(p.version, "1bd74d1f6f5f9d7d");
}

TEST(PromptTest, SchemaCoversTheTaxonomy) {
  nlohmann::json s = AuditPrompt::Get().JsonSchema();
  EXPECT_EQ(s["type"], "object");
  EXPECT_EQ(s["additionalProperties"], false);
  ASSERT_EQ(s["required"].size(), static_cast<size_t>(kNumAnswerFields));
  for (const char* f : kAnswerFields) EXPECT_TRUE(s["properties"].contains(f)) << f;
  const auto& cls = s["properties"]["nuScenes_class"]["enum"];
  ASSERT_EQ(cls.size(), static_cast<size_t>(kNumObjectClasses));
  EXPECT_EQ(cls[0], "barrier");
  EXPECT_EQ(cls[9], "truck");
  const auto& conf = s["properties"]["possible_confusions"];
  EXPECT_EQ(conf["maxItems"], 3);
  EXPECT_EQ(conf["items"]["properties"]["class"]["enum"], cls);
  const auto& attrs = s["properties"]["attributes"];
  ASSERT_EQ(attrs["required"].size(), static_cast<size_t>(kNumAttributes));
  EXPECT_EQ(attrs["properties"]["vehicle-like"]["type"], "boolean");
  EXPECT_EQ(attrs["properties"]["thin vertical object"]["type"], "boolean");
  EXPECT_EQ(s["properties"]["visual_reliability"]["maximum"], 1);
  EXPECT_EQ(s["properties"]["visibility"]["enum"],
            nlohmann::json::array({"clear", "partial", "poor"}));
}

}  // namespace
}  // namespace visa
