#include "vlm/chat_json.h"

#include "core/checked_number.h"
#include "core/image_header.h"
#include "vlm/base64.h"

namespace visa::vlm {
namespace {

using nlohmann::json;

std::optional<json> ParseJson(std::string_view body) {
  json j = json::parse(body.begin(), body.end(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return std::nullopt;
  return j;
}

// A token count of the answer's usage; 0 (unknown) unless it is a whole number an int holds
// (a server may send 1e300 or 3.5: get<int> of those is undefined behaviour or a wrong count).
int IntOr0(const json& obj, const char* name) {
  auto it = obj.find(name);
  if (it == obj.end() || !it->is_number()) return 0;
  std::optional<int64_t> v =
      it->is_number_float() ? Int64OfDouble(it->get<double>()) : Int64OfJson(*it);
  std::optional<int> n = v ? NarrowInt<int>(*v) : std::nullopt;
  return n && *n >= 0 ? *n : 0;
}

std::string Snippet(std::string_view body) {
  constexpr size_t kMax = 200;
  std::string s(body.substr(0, kMax));
  if (body.size() > kMax) s += "...";
  return s;
}

}  // namespace

namespace {

// The body without the image: the text before and after the data URL's base64. Every request
// of a client has the same parameters and prompt, so the last one's is kept per thread (the
// JSON dump with the prompt's escaping cost more than the base64 of a crop).
struct BodyTemplate {
  ChatParams params;
  std::string prompt;
  std::string head;  // up to the url's opening quote (the media type follows)
  std::string tail;  // from the url's closing quote on
  bool valid = false;
};

bool SameParams(const ChatParams& a, const ChatParams& b) {
  return a.model == b.model && a.temperature == b.temperature && a.max_tokens == b.max_tokens &&
         a.seed == b.seed && a.schema_name == b.schema_name && a.json_schema == b.json_schema;
}

const BodyTemplate& TemplateFor(const ChatParams& params, std::string_view prompt) {
  thread_local BodyTemplate t;
  if (t.valid && t.prompt == prompt && SameParams(t.params, params)) return t;
  json body = {
      {"model", params.model},
      {"messages",
       json::array({{{"role", "user"},
                     {"content", json::array({{{"type", "image_url"}, {"image_url", {{"url", ""}}}},
                                              {{"type", "text"}, {"text", prompt}}})}}})},
      {"temperature", params.temperature},
      {"max_tokens", params.max_tokens},
      {"seed", params.seed},
  };
  if (!params.json_schema.is_null()) {
    body["response_format"] = {
        {"type", "json_schema"},
        {"json_schema", {{"name", params.schema_name}, {"schema", params.json_schema}}}};
  }
  const std::string text = body.dump();
  // Keys are dumped in order ("max_tokens", "messages", ...; in a message "content" before
  // "role", in a part "image_url" before "type"), so the first {"url":"" is the image's: no
  // string value can contain it, since a quote inside a value is escaped.
  constexpr std::string_view kSlot = R"({"url":"")";
  const size_t at = text.find(kSlot) + kSlot.size() - 1;
  t.params = params;
  t.prompt.assign(prompt);
  t.head.assign(text, 0, at);
  t.tail.assign(text, at, std::string::npos);
  t.valid = true;
  return t;
}

}  // namespace

std::string BuildChatBody(const ChatParams& params, std::string_view jpeg,
                          std::string_view prompt) {
  // The image, base64 (no character of it needs escaping), is spliced into the dumped JSON
  // rather than escaped character by character: it is most of the body.
  const BodyTemplate& t = TemplateFor(params, prompt);
  // The media type is the image's own (a PNG crop is sent as image/png).
  const ImageFormat format = ImageFormatOf(jpeg);
  const char* media = MediaTypeOf(format == ImageFormat::kUnknown ? ImageFormat::kJpeg : format);
  std::string out;
  out.reserve(t.head.size() + t.tail.size() + 32 + (jpeg.size() + 2) / 3 * 4);
  out.append(t.head);
  out.append("data:").append(media).append(";base64,");
  Base64EncodeTo(jpeg, &out);
  out.append(t.tail);
  return out;
}

StatusOr<ChatCompletion> ParseChatCompletion(std::string_view body) {
  std::optional<json> j = ParseJson(body);
  if (!j || !j->is_object()) {
    return Status::InvalidArgument("answer is not a JSON object: " + Snippet(body));
  }
  auto choices = j->find("choices");
  if (choices == j->end() || !choices->is_array() || choices->empty() ||
      !(*choices)[0].is_object()) {
    return Status::InvalidArgument("answer has no choices: " + Snippet(body));
  }
  const json& choice = (*choices)[0];
  auto message = choice.find("message");
  if (message == choice.end() || !message->is_object()) {
    return Status::InvalidArgument("answer has no choices[0].message: " + Snippet(body));
  }
  ChatCompletion c;
  auto content = message->find("content");
  if (content != message->end() && content->is_string()) {
    c.content = content->get<std::string>();
  } else if (content != message->end() && !content->is_null()) {
    return Status::InvalidArgument("choices[0].message.content is not a string");
  }
  auto finish = choice.find("finish_reason");
  if (finish != choice.end() && finish->is_string()) c.finish_reason = finish->get<std::string>();
  auto model = j->find("model");
  if (model != j->end() && model->is_string()) c.model = model->get<std::string>();
  auto usage = j->find("usage");
  if (usage != j->end() && usage->is_object()) {
    c.prompt_tokens = IntOr0(*usage, "prompt_tokens");
    c.completion_tokens = IntOr0(*usage, "completion_tokens");
  }
  return c;
}

std::string ErrorMessageOf(std::string_view body) {
  std::optional<json> j = ParseJson(body);
  if (!j || !j->is_object()) return "";
  auto err = j->find("error");
  if (err != j->end()) {
    if (err->is_object()) {
      auto m = err->find("message");
      if (m != err->end() && m->is_string()) return m->get<std::string>();
    }
    if (err->is_string()) return err->get<std::string>();
  }
  auto m = j->find("message");
  if (m != j->end() && m->is_string()) return m->get<std::string>();
  auto d = j->find("detail");
  if (d != j->end()) return d->is_string() ? d->get<std::string>() : d->dump();
  return "";
}

StatusOr<std::vector<std::string>> ParseModelList(std::string_view body) {
  std::optional<json> j = ParseJson(body);
  if (!j || !j->is_object()) {
    return Status::InvalidArgument("model list is not a JSON object: " + Snippet(body));
  }
  auto data = j->find("data");
  if (data == j->end() || !data->is_array()) {
    return Status::InvalidArgument("model list has no \"data\" array: " + Snippet(body));
  }
  std::vector<std::string> ids;
  for (const json& m : *data) {
    if (!m.is_object()) continue;
    auto id = m.find("id");
    if (id != m.end() && id->is_string()) ids.push_back(id->get<std::string>());
  }
  return ids;
}

std::string JoinNames(const std::vector<std::string>& names, size_t max) {
  std::string s;
  for (size_t i = 0; i < names.size() && i < max; ++i) {
    if (i > 0) s += ", ";
    s += names[i];
  }
  if (names.size() > max) s += ", ...";
  return s;
}

}  // namespace visa::vlm
