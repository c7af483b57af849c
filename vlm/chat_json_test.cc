#include "vlm/chat_json.h"

#include <gtest/gtest.h>

#include "vlm/base64.h"

namespace visa::vlm {
namespace {

using nlohmann::json;

TEST(ChatJson, BodyCarriesImagePromptAndGreedyDecoding) {
  ChatParams p;
  p.model = "Qwen/Qwen3-VL-8B-Instruct";
  p.seed = 7;
  const std::string jpeg("\xff\xd8\xff\xe0 jpeg bytes", 15);
  json body = json::parse(BuildChatBody(p, jpeg, "Audit this \"crop\"."));
  EXPECT_EQ(body["model"], "Qwen/Qwen3-VL-8B-Instruct");
  EXPECT_EQ(body["temperature"], 0.0);
  EXPECT_EQ(body["max_tokens"], 340);
  EXPECT_EQ(body["seed"], 7);
  EXPECT_FALSE(body.contains("response_format"));
  const json& content = body["messages"][0]["content"];
  ASSERT_EQ(body["messages"][0]["role"], "user");
  ASSERT_EQ(content.size(), 2u);
  EXPECT_EQ(content[0]["type"], "image_url");
  std::string url = content[0]["image_url"]["url"];
  const std::string prefix = "data:image/jpeg;base64,";
  ASSERT_EQ(url.rfind(prefix, 0), 0u);
  StatusOr<std::string> decoded = Base64Decode(url.substr(prefix.size()));
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(*decoded, jpeg);
  EXPECT_EQ(content[1]["type"], "text");
  EXPECT_EQ(content[1]["text"], "Audit this \"crop\".");
}

TEST(ChatJson, APngIsSentAsImagePng) {
  ChatParams p;
  p.model = "m";
  const std::string png("\x89PNG\r\n\x1A\n png bytes", 18);
  json body = json::parse(BuildChatBody(p, png, "Audit."));
  std::string url = body["messages"][0]["content"][0]["image_url"]["url"];
  const std::string prefix = "data:image/png;base64,";
  ASSERT_EQ(url.rfind(prefix, 0), 0u) << url;
  StatusOr<std::string> decoded = Base64Decode(url.substr(prefix.size()));
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(*decoded, png);
}

TEST(ChatJson, BodyCarriesTheSchemaAsResponseFormat) {
  ChatParams p;
  p.model = "m";
  p.json_schema = json::parse(R"({"type":"object","required":["nuScenes_class"]})");
  json body = json::parse(BuildChatBody(p, "x", "p"));
  EXPECT_EQ(body["response_format"]["type"], "json_schema");
  EXPECT_EQ(body["response_format"]["json_schema"]["name"], "visa_audit");
  EXPECT_EQ(body["response_format"]["json_schema"]["schema"]["required"][0], "nuScenes_class");
}

TEST(ChatJson, EachBodyHasItsOwnParametersAndPromptWhenTheyChange) {
  // The body's text is kept between calls for the same parameters and prompt: a change of
  // either, in any order, must show in the next body.
  ChatParams a, b;
  a.model = b.model = "m";
  a.seed = 1;
  b.seed = 2;
  ChatParams c = a;
  c.json_schema = json::parse(R"({"type":"object"})");
  struct Case {
    const ChatParams* p;
    const char* prompt;
  };
  for (const Case& k : {Case{&a, "first"}, Case{&a, "first"}, Case{&b, "first"}, Case{&b, "second"},
                        Case{&a, "second"}, Case{&c, "second"}, Case{&a, "second"}}) {
    json body = json::parse(BuildChatBody(*k.p, "\xff\xd8\xff jpeg", k.prompt));
    EXPECT_EQ(body["seed"], k.p->seed);
    EXPECT_EQ(body["messages"][0]["content"][1]["text"], k.prompt);
    EXPECT_EQ(body.contains("response_format"), !k.p->json_schema.is_null());
    EXPECT_EQ(body["messages"][0]["content"][0]["image_url"]["url"],
              "data:image/jpeg;base64,/9j/IGpwZWc=");
  }
}

TEST(ChatJson, ReadsContentFinishReasonAndUsage) {
  StatusOr<ChatCompletion> c = ParseChatCompletion(R"({"id":"chatcmpl-1","model":"qwen",
    "choices":[{"index":0,"message":{"role":"assistant","content":"{\"a\":1}"},
                "finish_reason":"length"}],
    "usage":{"prompt_tokens":512,"completion_tokens":340,"total_tokens":852}})");
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->content, R"({"a":1})");
  EXPECT_EQ(c->finish_reason, "length");
  EXPECT_EQ(c->model, "qwen");
  EXPECT_EQ(c->prompt_tokens, 512);
  EXPECT_EQ(c->completion_tokens, 340);
}

TEST(ChatJson, NullContentIsEmptyAndUsageIsOptional) {
  StatusOr<ChatCompletion> c =
      ParseChatCompletion(R"({"choices":[{"message":{"content":null},"finish_reason":"stop"}]})");
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->content, "");
  EXPECT_EQ(c->prompt_tokens, 0);
}

TEST(ChatJson, RejectsAnswersThatAreNoCompletion) {
  for (const char* body : {"", "not json", "[]", R"({"choices":[]})", R"({"choices":[1]})",
                           R"({"choices":[{"message":{"content":7}}]})"}) {
    StatusOr<ChatCompletion> c = ParseChatCompletion(body);
    EXPECT_FALSE(c.ok()) << body;
    EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument) << body;
  }
}

// Token counts a server may send that an int cannot hold: 1e300 made get<int> undefined, 2^32 + 5
// wrapped to 5. They read as 0 (unknown), like a missing count; the completion is kept.
TEST(ChatJson, TokenCountsAnIntCannotHoldReadAsUnknown) {
  for (const char* usage :
       {R"({"prompt_tokens": 1e300, "completion_tokens": 4294967301})",
        R"({"prompt_tokens": -3, "completion_tokens": 3.5})",
        R"({"prompt_tokens": 18446744073709551615, "completion_tokens": -1e300})"}) {
    const std::string body = std::string(R"({"choices":[{"message":{"content":"{}"},)") +
                             R"("finish_reason":"stop"}], "usage":)" + usage + "}";
    StatusOr<ChatCompletion> c = ParseChatCompletion(body);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    EXPECT_EQ(c->prompt_tokens, 0) << usage;
    EXPECT_EQ(c->completion_tokens, 0) << usage;
  }
  StatusOr<ChatCompletion> whole = ParseChatCompletion(
      R"({"choices":[{"message":{"content":"{}"}}],"usage":{"prompt_tokens":512.0}})");
  ASSERT_TRUE(whole.ok());
  EXPECT_EQ(whole->prompt_tokens, 512);
}

TEST(ChatJson, ReadsBothVllmErrorShapes) {
  EXPECT_EQ(ErrorMessageOf(R"({"error":{"message":"This model's maximum context length is 8192",
      "type":"BadRequestError","param":null,"code":400}})"),
            "This model's maximum context length is 8192");
  EXPECT_EQ(ErrorMessageOf(R"({"object":"error","message":"The model `x` does not exist.",
      "type":"NotFoundError","code":404})"),
            "The model `x` does not exist.");
  EXPECT_EQ(ErrorMessageOf(R"({"detail":"Not Found"})"), "Not Found");
  EXPECT_EQ(ErrorMessageOf(R"({"error":"rate limited"})"), "rate limited");
  EXPECT_EQ(ErrorMessageOf("<html>502 Bad Gateway</html>"), "");
}

TEST(ChatJson, ReadsTheModelList) {
  StatusOr<std::vector<std::string>> ids = ParseModelList(
      R"({"object":"list","data":[{"id":"Qwen/Qwen3-VL-8B-Instruct","object":"model"},{"id":"b"}]})");
  ASSERT_TRUE(ids.ok());
  EXPECT_EQ(*ids, (std::vector<std::string>{"Qwen/Qwen3-VL-8B-Instruct", "b"}));
  EXPECT_FALSE(ParseModelList(R"({"object":"list"})").ok());
  EXPECT_EQ(JoinNames({"a", "b", "c"}, 2), "a, b, ...");
}

}  // namespace
}  // namespace visa::vlm
