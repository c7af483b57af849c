// The OpenAI-compatible wire format of the VLM client (vLLM's /v1/chat/completions): the chat
// request body, the completion answer, both vLLM error shapes and the model list.
//
//   std::string body = BuildChatBody(params, jpeg, prompt);
//   StatusOr<ChatCompletion> c = ParseChatCompletion(http_body);
//   std::string why = ErrorMessageOf(http_body);  // "" when the body is no error object
//
// Thread safety: pure functions.
#ifndef VISA_VLM_CHAT_JSON_H_
#define VISA_VLM_CHAT_JSON_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/status.h"

namespace visa::vlm {

struct ChatParams {
  std::string model;
  double temperature = 0;
  int max_tokens = 340;
  int64_t seed = 0;
  // A parsed JSON schema, or null for no structured output.
  nlohmann::json json_schema;
  std::string schema_name = "visa_audit";
};

// {"model", "messages": [{"role": "user", "content": [image_url (data:image/jpeg;base64,... or
// data:image/png;base64,..., by the image's signature), text]}], "temperature", "max_tokens",
// "seed"[, "response_format"]}.
std::string BuildChatBody(const ChatParams& params, std::string_view jpeg, std::string_view prompt);

struct ChatCompletion {
  std::string content;
  std::string finish_reason;
  std::string model;
  int prompt_tokens = 0;
  int completion_tokens = 0;
};

// Reads a 200 answer. content null (some servers send it for empty answers) reads as "".
// INVALID_ARGUMENT naming what is missing when the body is no chat completion.
StatusOr<ChatCompletion> ParseChatCompletion(std::string_view body);

// The "message" of an error body in either vLLM shape: {"error": {"message": ...}} (>= 0.10.1)
// or the flat {"object": "error", "message": ...}; also {"detail": ...} (FastAPI) and a plain
// string error. "" when the body has none.
std::string ErrorMessageOf(std::string_view body);

// The model ids of a GET /models answer ({"object": "list", "data": [{"id": ...}]}).
StatusOr<std::vector<std::string>> ParseModelList(std::string_view body);

// "a, b, c" (at most `max` names, then ", ...").
std::string JoinNames(const std::vector<std::string>& names, size_t max = 10);

}  // namespace visa::vlm

#endif  // VISA_VLM_CHAT_JSON_H_
