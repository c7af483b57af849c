// `visa canonicalize` as a user runs it: a raw answer on stdin, the canonical audit on stdout.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "tests/tooling/subprocess.h"

namespace {

using nlohmann::json;
using visa::testing::RunProcess;

const char* const kAnswer = R"(Here you go:
```json
{"nuScenes_class": "Lorry", "class_confidence": 85, "possible_confusions": ["trailer"],
 "subtype": "box truck", "attributes": ["vehicle-like", "large vehicle", "long body"],
 "motion_likelihood": 0.2, "visibility": "clear", "visual_reliability": 0.9,
 "reason": "Cargo box on a truck chassis."}
```)";

std::vector<json> Lines(const std::string& out) {
  std::vector<json> v;
  std::istringstream in(out);
  std::string line;
  while (std::getline(in, line)) v.push_back(json::parse(line));
  return v;
}

TEST(CanonicalizeCliTest, OneAnswerPrintsTheCanonicalAuditWithEveryRepair) {
  auto r = RunProcess({VISA_BIN, "canonicalize"}, kAnswer);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json out = json::parse(r.out);
  EXPECT_EQ(out["status"], "repaired");
  EXPECT_EQ(out["error"], "");
  EXPECT_EQ(out["prompt_version"].get<std::string>().size(), 16u);
  EXPECT_EQ(out["repairs"], json::parse(R"([
    "class 'Lorry' -> truck",
    "class_confidence 85 read as a percentage: 0.85",
    "possible_confusions[0] trailer has no confidence: 0.1 used",
    "attributes given as a list: the listed ones true, the others false"])"));
  EXPECT_EQ(out["audit"], json::parse(R"({"nuScenes_class": "truck", "class_confidence": 0.85,
    "possible_confusions": [{"class": "trailer", "confidence": 0.1}], "subtype": "box truck",
    "attributes": {"vehicle_like": true, "large_vehicle": true, "long_body": true,
      "box_shaped_object": false, "two_wheeler": false, "vulnerable_road_user": false,
      "traffic_control_object": false, "construction_like_object": false,
      "static_obstacle": false, "thin_vertical_object": false},
    "motion_likelihood": 0.2, "visibility": "clear", "visual_reliability": 0.9,
    "reason": "Cargo box on a truck chassis."})"));
}

TEST(CanonicalizeCliTest, FinishReasonLengthAndFlags) {
  auto r =
      RunProcess({VISA_BIN, "canonicalize", "--finish-reason", "length", "--compact"}, kAnswer);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.find('\n'), r.out.size() - 1) << "--compact prints one line";
  json out = json::parse(r.out);
  EXPECT_EQ(out["status"], "invalid");
  EXPECT_EQ(out["error"], "truncated: finish_reason=length (the answer was cut at max_tokens)");
  EXPECT_TRUE(out["audit"]["nuScenes_class"].is_null());

  r = RunProcess({VISA_BIN, "canonicalize", "--default-confusion-confidence", "0.3"}, kAnswer);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(json::parse(r.out)["audit"]["possible_confusions"][0]["confidence"], 0.3);

  r = RunProcess({VISA_BIN, "canonicalize", "--default-confusion-confidence", "3"}, kAnswer);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--default-confusion-confidence"), std::string::npos) << r.err;

  r = RunProcess({VISA_BIN, "canonicalize", "--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("Example:"), std::string::npos);
  EXPECT_NE(r.out.find("--jsonl"), std::string::npos);
}

TEST(CanonicalizeCliTest, JsonlReadsEveryInputShapeAndReportsBadLinesByNumber) {
  json plain = {{"content", kAnswer}, {"finish_reason", "stop"}};
  json cut = {{"content", "{\"nuScenes_class\": \"car\""}, {"finish_reason", "length"}};
  json exported = {{"audit_key", "inst-7"},
                   {"raw_response", R"({"nuScenes_class": "car", "visibility": "foggy"})"},
                   {"finish_reason", "stop"}};
  json completion = {{"choices",
                      {{{"message", {{"content", "```json\n{\"nuScenes_class\": \"bus\"}\n```"}}},
                        {"finish_reason", "stop"}}}}};
  std::string input = plain.dump() + "\n" + cut.dump() + "\nnot json\n\n" + exported.dump() + "\n" +
                      json{{"text", "x"}}.dump() + "\n" + completion.dump() + "\n";
  auto r = RunProcess({VISA_BIN, "canonicalize", "--jsonl"}, input);
  EXPECT_EQ(r.exit_code, 1) << "unreadable lines make the exit status 1";
  EXPECT_NE(r.err.find("stdin line 3: not JSON (skipped)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("stdin line 6: no answer: expected \"content\""), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("4 answers: 0 valid, 3 repaired, 1 invalid; 2 unreadable lines skipped"),
            std::string::npos)
      << r.err;
  std::vector<json> lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 4u) << r.out;
  EXPECT_EQ(lines[0]["line"], 1);
  EXPECT_EQ(lines[0]["audit"]["nuScenes_class"], "truck");
  EXPECT_EQ(lines[1]["line"], 2);
  EXPECT_EQ(lines[1]["status"], "invalid");
  EXPECT_EQ(lines[2]["line"], 5);
  EXPECT_EQ(lines[2]["audit_key"], "inst-7");
  EXPECT_EQ(lines[2]["status"], "repaired");
  EXPECT_TRUE(lines[2]["audit"]["visibility"].is_null());
  EXPECT_EQ(lines[3]["line"], 7);
  EXPECT_EQ(lines[3]["audit"]["nuScenes_class"], "bus");
}

TEST(CanonicalizeCliTest, SurvivesBinaryGarbage) {
  std::string garbage;
  for (int i = 0; i < 4096; ++i) garbage += static_cast<char>((i * 131 + 7) % 256);
  auto r = RunProcess({VISA_BIN, "canonicalize"}, garbage);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  json out = json::parse(r.out);  // valid JSON even for invalid UTF-8 input
  EXPECT_EQ(out["status"], "invalid");
  r = RunProcess({VISA_BIN, "canonicalize", "--jsonl"}, garbage);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(r.signal, 0);
}

}  // namespace
