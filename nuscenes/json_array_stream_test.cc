#include "nuscenes/json_array_stream.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/tooling/subprocess.h"

namespace visa::nuscenes {
namespace {

std::string Write(const std::string& text) {
  static int n = 0;
  std::string path = testing::MakeTempDir("jas") + "/t" + std::to_string(n++) + ".json";
  std::ofstream(path) << text;
  return path;
}

std::vector<std::string> Elements(const std::string& path, size_t chunk, Status* st) {
  std::vector<std::string> out;
  *st = StreamJsonArray(
      path,
      [&](std::string_view e) {
        out.emplace_back(e);
        return Status::Ok();
      },
      chunk);
  return out;
}

TEST(JsonArrayStream, SplitsElementsAcrossAnyChunkSize) {
  const std::string text =
      " [ {\"a\": \"x}{\\\"]\", \"b\": [1, {\"c\": 2}]},\n{\"d\": \"\\\\\"}, {} ]\n";
  for (size_t chunk : {1, 2, 3, 7, 64, 4096}) {
    Status st;
    auto els = Elements(Write(text), chunk, &st);
    ASSERT_TRUE(st.ok()) << st.ToString() << " chunk " << chunk;
    ASSERT_EQ(els.size(), 3u) << chunk;
    EXPECT_EQ(els[0], "{\"a\": \"x}{\\\"]\", \"b\": [1, {\"c\": 2}]}");
    EXPECT_EQ(els[1], "{\"d\": \"\\\\\"}");
    EXPECT_EQ(els[2], "{}");
  }
  Status st;
  EXPECT_TRUE(Elements(Write("[]"), 4, &st).empty());
  EXPECT_TRUE(st.ok());
}

TEST(JsonArrayStream, MalformedInputIsAnErrorNamingTheFile) {
  for (const char* bad : {"", "{}", "[{\"a\": 1}", "[{\"a\": 1} {\"b\": 2}]", "[1, 2]",
                          "[{\"a\": \"unterminated}]"}) {
    Status st;
    std::string path = Write(bad);
    Elements(path, 3, &st);
    EXPECT_EQ(st.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(st.message().find(path), std::string::npos) << st.ToString();
  }
  Status st;
  Elements("/nonexistent/x.json", 16, &st);
  EXPECT_EQ(st.code(), StatusCode::kNotFound);
}

TEST(JsonArrayStream, CallbackErrorsStopTheStream) {
  int seen = 0;
  Status st = StreamJsonArray(Write("[{}, {}, {}]"), [&](std::string_view) {
    return ++seen == 2 ? Status::InvalidArgument("bad row") : Status::Ok();
  });
  EXPECT_EQ(seen, 2);
  EXPECT_NE(st.message().find("element 1"), std::string::npos) << st.ToString();
}

}  // namespace
}  // namespace visa::nuscenes
