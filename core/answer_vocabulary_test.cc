#include "core/answer_vocabulary.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>
#include <sstream>

#include "tests/tooling/subprocess.h"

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
  const std::string doc = visa::testing::ReadFile(VISA_CANONICALIZATION_DOC);
  ASSERT_FALSE(doc.empty()) << VISA_CANONICALIZATION_DOC << " missing";
  auto listed = [&doc](std::string_view w) {
    return doc.find("`" + std::string(w) + "`") != std::string::npos;
  };
  for (const ClassSynonym& s : ClassSynonyms()) EXPECT_TRUE(listed(s.word)) << s.word;
  for (const AttributeSpelling& s : AttributeSpellings()) EXPECT_TRUE(listed(s.word)) << s.word;
  for (const VisibilitySynonym& s : VisibilitySynonyms()) EXPECT_TRUE(listed(s.word)) << s.word;
  for (const FieldAlias& s : FieldAliases()) EXPECT_TRUE(listed(s.word)) << s.word;
}

// The doc's tables, parsed: for the table whose header row starts with `| <header> |`, each
// row's first cell (the canonical name) -> the backticked words of its second cell.
std::map<std::string, std::vector<std::string>> DocTable(const std::string& doc,
                                                         const std::string& header) {
  std::map<std::string, std::vector<std::string>> rows;
  size_t at = doc.find("| " + header + " |");
  if (at == std::string::npos) return rows;
  std::istringstream lines(doc.substr(at));
  std::string line;
  std::getline(lines, line);  // header
  std::getline(lines, line);  // | --- | --- |
  while (std::getline(lines, line) && line.rfind("|", 0) == 0) {
    const size_t a = line.find('|', 1);
    std::string name = line.substr(1, a - 1);
    name.erase(0, name.find_first_not_of(' '));
    name.erase(name.find_last_not_of(' ') + 1);
    if (!name.empty() && name.front() == '`') name = name.substr(1, name.size() - 2);
    std::vector<std::string>& words = rows[name];
    for (size_t p = line.find('`', a); p != std::string::npos; p = line.find('`', p + 1)) {
      const size_t q = line.find('`', p + 1);
      if (q == std::string::npos) break;
      words.push_back(line.substr(p + 1, q - p - 1));
      p = q;
    }
  }
  return rows;
}

std::string ReadDoc() { return visa::testing::ReadFile(VISA_CANONICALIZATION_DOC); }

// Each word maps to the class (attribute, visibility) of its own row, and each word of the code
// stands in the row of its class: a synonym moved to another class fails here.
TEST(AnswerVocabularyTest, EveryDocumentedWordMapsToTheValueOfItsRow) {
  const std::string doc = ReadDoc();
  auto classes = DocTable(doc, "class | words (normalized)");
  ASSERT_EQ(classes.size(), static_cast<size_t>(kNumObjectClasses));
  size_t class_words = 0;
  for (const auto& [name, words] : classes) {
    std::optional<ObjectClass> row = ObjectClassFromName(name);
    ASSERT_TRUE(row.has_value()) << name;
    for (const std::string& w : words) {
      EXPECT_EQ(ClassFromAnyName(w), row) << "'" << w << "' in the row of " << name;
      ++class_words;
    }
  }
  EXPECT_EQ(class_words, ClassSynonyms().size());
  for (const ClassSynonym& s : ClassSynonyms()) {
    const auto& words = classes[std::string(ObjectClassName(s.cls))];
    EXPECT_NE(std::find(words.begin(), words.end(), s.word), words.end())
        << s.word << " is not in the row of " << ObjectClassName(s.cls);
  }

  auto attributes = DocTable(doc, "attribute | words (normalized)");
  ASSERT_EQ(attributes.size(), static_cast<size_t>(kNumAttributes));
  for (const auto& [name, words] : attributes) {
    for (const std::string& w : words) {
      std::optional<Attribute> a = AttributeFromAnyName(w);
      ASSERT_TRUE(a.has_value()) << w;
      EXPECT_EQ(AttributeKey(*a), name) << "'" << w << "' in the row of " << name;
    }
  }
  for (const AttributeSpelling& s : AttributeSpellings()) {
    const auto& words = attributes[std::string(AttributeKey(s.attribute))];
    EXPECT_NE(std::find(words.begin(), words.end(), s.word), words.end()) << s.word;
  }

  auto visibility = DocTable(doc, "visibility | words (normalized)");
  ASSERT_EQ(visibility.size(), 3u);
  for (const auto& [name, words] : visibility) {
    for (const std::string& w : words) {
      EXPECT_EQ(VisibilityFromAnyName(w), VisibilityFromName(name)) << "'" << w << "'";
    }
  }
  for (const VisibilitySynonym& s : VisibilitySynonyms()) {
    const auto& words = visibility[std::string(VisibilityName(s.visibility))];
    EXPECT_NE(std::find(words.begin(), words.end(), s.word), words.end()) << s.word;
  }

  auto fields = DocTable(doc, "field | also read from (normalized)");
  for (const auto& [name, words] : fields) {
    for (const std::string& w : words) {
      std::optional<AnswerField> f = AnswerFieldFromAnyName(w);
      ASSERT_TRUE(f.has_value()) << w;
      EXPECT_EQ(AnswerFieldName(*f), name) << "'" << w << "' in the row of " << name;
    }
  }
  for (const FieldAlias& s : FieldAliases()) {
    const auto& words = fields[std::string(AnswerFieldName(s.field))];
    EXPECT_NE(std::find(words.begin(), words.end(), s.word), words.end()) << s.word;
  }
}

}  // namespace
}  // namespace visa
