#include "core/extract_json.h"

#include <gtest/gtest.h>

#include <string>

namespace visa {
namespace {

std::string Span(std::string_view text, std::string_view finish = "stop") {
  StatusOr<ExtractedJson> e = ExtractJsonObject(text, finish);
  if (!e.ok()) return "ERROR " + e.status().message();
  return std::string(text.substr(e->begin, e->end - e->begin));
}

TEST(ExtractJsonTest, FindsTheObjectInEachShape) {
  EXPECT_EQ(Span(R"({"a": 1})"), R"({"a": 1})");
  EXPECT_EQ(Span("```json\n{\"a\": {\"b\": [1, 2]}}\n```"), R"({"a": {"b": [1, 2]}})");
  EXPECT_EQ(Span("Sure! {\"a\": \"}\"} and more"), R"({"a": "}"})");
  EXPECT_EQ(Span(R"({"a": "\"{"} {"b": 2})"), R"({"a": "\"{"})");
  EXPECT_EQ(Span("<think>{\"x\": 1}</think><think>{\"y\": 2}</think>{\"z\": 3}"), R"({"z": 3})");
  EXPECT_EQ(Span("use {braces} like {this}. {\"ok\": true}"), R"({"ok": true})");
}

TEST(ExtractJsonTest, ParsedObjectKeepsDocumentOrder) {
  StatusOr<ExtractedJson> e = ExtractJsonObject(R"({"z": 1, "a": 2, "m": 3})", "stop");
  ASSERT_TRUE(e.ok());
  std::string keys;
  for (auto it = e->object.begin(); it != e->object.end(); ++it) keys += it.key();
  EXPECT_EQ(keys, "zam");
}

TEST(ExtractJsonTest, RefusesWhatItWouldHaveToGuess) {
  EXPECT_EQ(Span(R"({"a": 1})", "length"),
            "ERROR truncated: finish_reason=length (the answer was cut at max_tokens)");
  EXPECT_EQ(Span(R"({"a": {"b": 1})"),
            "ERROR truncated: the JSON object opened at byte 0 never closes");
  EXPECT_EQ(Span(R"({"a": "})"), "ERROR truncated: the JSON object opened at byte 0 never closes");
  EXPECT_EQ(Span(""), "ERROR empty answer");
  EXPECT_EQ(Span("no json"), "ERROR no JSON object in the answer");
  EXPECT_EQ(Span("{1}").substr(0, 40), "ERROR no valid JSON object in the answer");
  EXPECT_EQ(Span("{\"a\": [1,]}").substr(0, 40), "ERROR no valid JSON object in the answer");
}

TEST(ExtractJsonTest, RawControlCharactersInStringsBecomeSpaces) {
  StatusOr<ExtractedJson> e = ExtractJsonObject("{\"r\": \"a\nb\tc\"}\n", "stop");
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->control_chars_replaced, 2);
  EXPECT_EQ(e->object["r"], "a b c");
  // Outside strings, newlines are ordinary whitespace and not counted.
  e = ExtractJsonObject("{\n\"r\":\n1}", "stop");
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->control_chars_replaced, 0);
}

TEST(ExtractJsonTest, DeepNestingIsRefusedNotRecursed) {
  std::string deep = "{\"a\":" + std::string(100000, '[');
  EXPECT_EQ(Span(deep), "ERROR JSON nested deeper than 32 levels at byte 0");
  std::string ok = "{\"a\":" + std::string(31, '[') + std::string(31, ']') + "}";
  EXPECT_EQ(Span(ok), ok);
}

TEST(ExtractJsonTest, ManyUnparsableSpansStayLinear) {
  // 200k stray "{x}" spans then an object: found (each span is scanned once).
  std::string s;
  for (int i = 0; i < 200000; ++i) s += "{x}";
  s += R"({"a": 1})";
  EXPECT_EQ(Span(s), R"({"a": 1})");
}

}  // namespace
}  // namespace visa
