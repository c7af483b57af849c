// Properties of Canonicalize beyond the rule table: idempotence over many audits, the record
// helper, options, and the invariants every output keeps.
#include "core/canonicalize.h"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <thread>

#include "core/record_json.h"
#include "core/utf8.h"

namespace visa {
namespace {

// A canonical audit with every field drawn at random, some fields invalid.
CanonicalAudit RandomAudit(std::mt19937& rng) {
  std::uniform_int_distribution<int> cls(0, kNumObjectClasses - 1);
  std::uniform_real_distribution<double> unit(0, 1);
  std::bernoulli_distribution coin(0.5), rare(0.1);
  CanonicalAudit a;
  a.cls = ObjectClassAt(cls(rng));
  if (!rare(rng)) a.confidence = unit(rng);
  if (!rare(rng)) {
    std::vector<Confusion> list;
    for (int i = 0; i < kNumObjectClasses && list.size() < 3; ++i) {
      if (ObjectClassAt(i) != *a.cls && coin(rng)) list.push_back({ObjectClassAt(i), unit(rng)});
    }
    a.confusions = list;
  }
  if (!rare(rng)) a.subtype = coin(rng) ? "box truck" : "caf\xc3\xa9 van \xe2\x9c\x93";
  if (!rare(rng)) {
    std::array<bool, kNumAttributes> u{};
    for (bool& b : u) b = coin(rng);
    a.attributes = u;
  }
  if (!rare(rng)) a.motion_likelihood = coin(rng) ? 0.0 : unit(rng);
  if (!rare(rng)) a.visibility = static_cast<Visibility>(cls(rng) % 3);
  if (!rare(rng)) a.reliability = coin(rng) ? 1.0 : unit(rng);
  if (!rare(rng)) a.reason = "The \"cargo\" body is visible.";
  return a;
}

TEST(CanonicalizeTest, CanonicalJsonOfACanonicalAuditGivesTheSameAudit) {
  std::mt19937 rng(7);
  for (int i = 0; i < 500; ++i) {
    CanonicalAudit a = RandomAudit(rng);
    const std::string text = CanonicalAuditToJson(a).dump();
    Canonicalized c = Canonicalize(text, "stop");
    ASSERT_EQ(c.audit, a) << text;
    ASSERT_NE(c.status, AuditStatus::kInvalid) << text;
    // Only the fields that are null need a note; a complete audit is valid as it stands.
    const bool complete = a.confidence && a.confusions && a.subtype && a.attributes &&
                          a.motion_likelihood && a.visibility && a.reliability && a.reason;
    EXPECT_EQ(c.status == AuditStatus::kValid, complete) << text;
  }
}

TEST(CanonicalizeTest, CanonicalizingTwiceChangesNothing) {
  // Messy answers: after one pass, the canonical JSON is a fixed point.
  const std::vector<std::string> answers = {
      R"(```json
{"class": "Lorries", "confidence": "85%", "possible_confusions": {"Trailer": 40, "truck": 0.3,
 "van": null, "dog": 1}, "subtype": "box\ttruck", "attributes": ["vehicle like", "LONG BODY"],
 "motion_likelihood": -3, "visibility": "partly visible", "visual_reliability": "0.6",
 "reason": "x"}
```)",
      R"({"nuScenes_class": "person", "possible_confusions": ["bicycle", "bicycle", "pedestrian"],
 "attributes": {"VRU": "yes", "thin vertical": 1}, "visibility": "bad"})",
  };
  for (const std::string& answer : answers) {
    Canonicalized first = Canonicalize(answer, "stop");
    ASSERT_EQ(first.status, AuditStatus::kRepaired) << answer;
    Canonicalized second = Canonicalize(CanonicalAuditToJson(first.audit).dump(), "stop");
    EXPECT_EQ(second.audit, first.audit) << answer;
  }
}

TEST(CanonicalizeTest, CanonicalizeIntoFillsTheRecordAndKeepsTheRawBytes) {
  AuditRecord r;
  r.crop.audit_key = "k1";
  r.model = "Qwen/Qwen3-VL-8B-Instruct";
  const std::string raw = "```json\n{\"nuScenes_class\": \"Bus\", \"subtype\": \"\xff\"}\n```";
  CanonicalizeInto(raw, "stop", CanonicalizeOptions{}, &r);
  EXPECT_EQ(r.status, AuditStatus::kRepaired);
  EXPECT_EQ(r.audit.cls, ObjectClass::kBus);
  EXPECT_EQ(r.audit.subtype, "\xEF\xBF\xBD");
  EXPECT_EQ(r.raw_response, raw);  // byte for byte, invalid UTF-8 included
  EXPECT_EQ(r.finish_reason, "stop");
  EXPECT_EQ(r.error, "");
  ASSERT_FALSE(r.repairs.empty());
  EXPECT_EQ(r.repairs.front(), "invalid UTF-8: 1 sequences replaced by U+FFFD");
  EXPECT_EQ(r.crop.audit_key, "k1");  // untouched
  EXPECT_EQ(r.model, "Qwen/Qwen3-VL-8B-Instruct");

  CanonicalizeInto("{\"nuScenes_class\": \"car\"", "length", CanonicalizeOptions{}, &r);
  EXPECT_EQ(r.status, AuditStatus::kInvalid);
  EXPECT_EQ(r.audit, CanonicalAudit{});
  EXPECT_TRUE(r.repairs.empty());
  EXPECT_NE(r.error.find("finish_reason=length"), std::string::npos);
  EXPECT_EQ(r.raw_response, "{\"nuScenes_class\": \"car\"");
  EXPECT_EQ(r.finish_reason, "length");
}

TEST(CanonicalizeTest, StringLimitsAreOptions) {
  CanonicalizeOptions o;
  o.max_subtype_bytes = 3;
  o.max_reason_bytes = 5;
  Canonicalized c = Canonicalize(
      R"({"nuScenes_class": "car", "subtype": "sedan", "reason": "a white sedan"})", "", o);
  EXPECT_EQ(c.audit.subtype, "sed");
  EXPECT_EQ(c.audit.reason, "a whi");
}

TEST(CanonicalizeTest, DefaultConfusionConfidenceIsKeptInUnitRange) {
  CanonicalizeOptions o;
  o.default_confusion_confidence = 7;
  Canonicalized c = Canonicalize(R"({"nuScenes_class": "car", "possible_confusions": ["van",
      "truck"]})",
                                 "", o);
  // "van" is a car, the audited class: kept, so that the taxonomy target adds its confidence to
  // car; both get the default, held to 1.
  ASSERT_TRUE(c.audit.confusions.has_value());
  ASSERT_EQ(c.audit.confusions->size(), 2u);
  EXPECT_EQ((*c.audit.confusions)[0], (Confusion{ObjectClass::kCar, 1.0}));
  EXPECT_EQ((*c.audit.confusions)[1], (Confusion{ObjectClass::kTruck, 1.0}));
}

TEST(CanonicalizeTest, ConcurrentCallsAgreeWithASerialCall) {
  // Pure functions over immutable tables (built on first use): threads racing on the first
  // lookups must get what one thread gets.
  const std::string answer =
      R"({"class": "Lorries", "confidence": "85%", "possible_confusions": {"Trailer": 40},
          "attributes": ["vehicle like"], "visibility": "partly visible"})";
  std::vector<Canonicalized> got(4);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < got.size(); ++t) {
    threads.emplace_back([&, t] {
      for (int i = 0; i < 200; ++i) got[t] = Canonicalize(answer, "stop");
    });
  }
  for (std::thread& t : threads) t.join();
  const Canonicalized serial = Canonicalize(answer, "stop");
  for (const Canonicalized& c : got) {
    EXPECT_EQ(c.audit, serial.audit);
    EXPECT_EQ(c.repairs, serial.repairs);
  }
}

TEST(CanonicalizeTest, AnswerThatIsNotAnObject) {
  Canonicalized c = CanonicalizeAnswer(nlohmann::ordered_json::array({1, 2}));
  EXPECT_EQ(c.status, AuditStatus::kInvalid);
  EXPECT_EQ(c.error, "the answer is not a JSON object");
}

TEST(CanonicalizeTest, OutputInvariantsHoldOnNoisyAnswers) {
  // Random mutations of a real-looking answer: never a crash, and every output is canonical.
  const std::string base =
      R"({"nuScenes_class": "truck", "class_confidence": 0.82, "possible_confusions": [{"class":
 "trailer", "confidence": 0.35}], "subtype": "box truck", "attributes": {"vehicle-like": true},
 "motion_likelihood": 0.4, "visibility": "partial", "visual_reliability": 0.7, "reason": "ok"})";
  const std::string alphabet =
      "{}[]\":,0123456789.-%e \\\n\x01\xc3\xa9\xff"
      "abcnul";
  std::mt19937 rng(11);
  for (int i = 0; i < 3000; ++i) {
    std::string s = base;
    std::uniform_int_distribution<int> edits(1, 6);
    for (int e = edits(rng); e > 0; --e) {
      size_t pos = std::uniform_int_distribution<size_t>(0, s.size() - 1)(rng);
      char ch = alphabet[std::uniform_int_distribution<size_t>(0, alphabet.size() - 1)(rng)];
      if (rng() % 2)
        s[pos] = ch;
      else
        s.insert(pos, 1, ch);
    }
    Canonicalized c = Canonicalize(s, "stop");
    const CanonicalAudit& a = c.audit;
    for (const std::optional<double>* x : {&a.confidence, &a.motion_likelihood, &a.reliability}) {
      if (*x) {
        ASSERT_TRUE(**x >= 0 && **x <= 1) << s;
      }
    }
    if (a.confusions) {
      ASSERT_LE(a.confusions->size(), 3u) << s;
      for (const Confusion& k : *a.confusions) {
        ASSERT_TRUE(k.confidence >= 0 && k.confidence <= 1) << s;
        if (a.cls) {
          ASSERT_NE(k.cls, *a.cls) << s;
        }
      }
    }
    if (a.subtype) {
      ASSERT_TRUE(IsValidUtf8(*a.subtype) && a.subtype->size() <= 64) << s;
    }
    if (a.reason) {
      ASSERT_TRUE(IsValidUtf8(*a.reason) && a.reason->size() <= 300) << s;
    }
    ASSERT_EQ(c.status == AuditStatus::kInvalid, !c.error.empty()) << s;
    ASSERT_EQ(c.status == AuditStatus::kValid, c.repairs.empty() && c.error.empty()) << s;
    if (c.status != AuditStatus::kInvalid) {
      Canonicalized again = Canonicalize(CanonicalAuditToJson(a).dump(), "stop");
      ASSERT_EQ(again.audit, a) << s;
    }
  }
}

}  // namespace
}  // namespace visa
