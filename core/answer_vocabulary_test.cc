#include "core/answer_vocabulary.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>

namespace visa {
namespace {

TEST(AnswerVocabularyTest, NormalizeFoldsCaseAndSeparators) {
  EXPECT_EQ(NormalizeName("Traffic-Cone "), "traffic_cone");
  EXPECT_EQ(NormalizeName("  vehicle__like"), "vehicle_like");
  EXPECT_EQ(NormalizeName("Box-Shaped  Object"), "box_shaped_object");
  EXPECT_EQ(NormalizeName("vehicle.bus.rigid"), "vehicle.bus.rigid");
  EXPECT_EQ(NormalizeName("Car."), "car");
  EXPECT_EQ(NormalizeName("\"car\""), "car");
  EXPECT_EQ(NormalizeName(""), "");
  EXPECT_EQ(NormalizeName(std::string(65, 'a')), "");  // too long to be any word
}

TEST(AnswerVocabularyTest, EveryCanonicalNameMapsToItself) {
  for (int i = 0; i < kNumObjectClasses; ++i) {
    ObjectClass c = ObjectClassAt(i);
    EXPECT_EQ(ClassFromAnyName(ObjectClassName(c)), c);
  }
  for (int i = 0; i < kNumAttributes; ++i) {
    Attribute a = AttributeAt(i);
    EXPECT_EQ(AttributeFromAnyName(AttributeKey(a)), a);
    EXPECT_EQ(AttributeFromAnyName(AttributePromptName(a)), a);
  }
  for (int i = 0; i < kNumAnswerFields; ++i) {
    EXPECT_EQ(AnswerFieldFromAnyName(kAnswerFields[i]), static_cast<AnswerField>(i));
  }
  for (Visibility v : {Visibility::kClear, Visibility::kPartial, Visibility::kPoor}) {
    EXPECT_EQ(VisibilityFromAnyName(VisibilityName(v)), v);
  }
}

TEST(AnswerVocabularyTest, TablesAreNormalizedAndUnambiguous) {
  std::set<std::string_view> words;
  for (const ClassSynonym& s : ClassSynonyms()) {
    EXPECT_EQ(NormalizeName(s.word), s.word) << "not normalized: " << s.word;
    EXPECT_TRUE(words.insert(s.word).second) << "listed twice: " << s.word;
  }
  words.clear();
  for (const AttributeSpelling& s : AttributeSpellings()) {
    EXPECT_EQ(NormalizeName(s.word), s.word);
    EXPECT_TRUE(words.insert(s.word).second) << s.word;
  }
  words.clear();
  for (const VisibilitySynonym& s : VisibilitySynonyms()) {
    EXPECT_EQ(NormalizeName(s.word), s.word);
    EXPECT_TRUE(words.insert(s.word).second) << s.word;
  }
  words.clear();
  for (const FieldAlias& s : FieldAliases()) {
    EXPECT_EQ(NormalizeName(s.word), s.word);
    EXPECT_TRUE(words.insert(s.word).second) << s.word;
  }
}

TEST(AnswerVocabularyTest, PluralsAndNonWords) {
  EXPECT_EQ(ClassFromAnyName("Buses"), ObjectClass::kBus);
  EXPECT_EQ(ClassFromAnyName("traffic cones"), ObjectClass::kTrafficCone);
  EXPECT_EQ(ClassFromAnyName("lorries"), ObjectClass::kTruck);
  EXPECT_EQ(ClassFromAnyName("police officers"), ObjectClass::kPedestrian);
  EXPECT_EQ(ClassFromAnyName("bu"), std::nullopt);
  EXPECT_EQ(ClassFromAnyName("s"), std::nullopt);
  EXPECT_EQ(ClassFromAnyName(""), std::nullopt);
  EXPECT_EQ(ClassFromAnyName("animal"), std::nullopt);
  EXPECT_EQ(ClassFromAnyName("vehicle.emergency.police"), std::nullopt);
}

// docs/canonicalization.md lists every word of every table (so the documentation is the code).
TEST(AnswerVocabularyTest, DocumentationListsEveryWord) {
  std::ifstream in(VISA_CANONICALIZATION_DOC);
  ASSERT_TRUE(in) << VISA_CANONICALIZATION_DOC << " missing";
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string doc = buf.str();
  auto listed = [&doc](std::string_view w) {
    return doc.find("`" + std::string(w) + "`") != std::string::npos;
  };
  for (const ClassSynonym& s : ClassSynonyms()) EXPECT_TRUE(listed(s.word)) << s.word;
  for (const AttributeSpelling& s : AttributeSpellings()) EXPECT_TRUE(listed(s.word)) << s.word;
  for (const VisibilitySynonym& s : VisibilitySynonyms()) EXPECT_TRUE(listed(s.word)) << s.word;
  for (const FieldAlias& s : FieldAliases()) EXPECT_TRUE(listed(s.word)) << s.word;
}

}  // namespace
}  // namespace visa
