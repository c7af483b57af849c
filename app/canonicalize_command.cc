#include "app/canonicalize_command.h"

#include <iostream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/errors.h"
#include "cli/flags.h"
#include "core/answer_vocabulary.h"
#include "core/canonicalize.h"
#include "core/prompt.h"
#include "core/record_json.h"

namespace visa::app {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;  // output keys in a reading order

// Adds status, error, repairs and the canonical audit (fields in the prompt's order) to *out.
void AddResult(const Canonicalized& c, ordered_json* out) {
  (*out)["status"] = AuditStatusName(c.status);
  (*out)["error"] = c.error;
  (*out)["repairs"] = c.repairs;
  const json audit = CanonicalAuditToJson(c.audit);
  ordered_json fields = ordered_json::object();
  for (const char* f : kAnswerFields) fields[f] = ordered_json(audit.at(f));
  (*out)["audit"] = std::move(fields);
}

std::string Dump(const ordered_json& j, int indent) {
  return j.dump(indent, ' ', false, json::error_handler_t::replace);
}

// The answer text, finish reason and key of one --jsonl input line.
struct Input {
  std::string content;
  std::string finish_reason;
  std::string audit_key;  // "" unless the line is an export line
};

Status ParseLine(const std::string& line, const std::string& default_finish, Input* in) {
  json j = json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return Status::InvalidArgument("not JSON");
  if (!j.is_object()) return Status::InvalidArgument("not a JSON object");
  in->finish_reason = default_finish;
  const json* content = nullptr;
  const json* finish = nullptr;
  if (j.contains("content")) {
    content = &j["content"];
    if (j.contains("finish_reason")) finish = &j["finish_reason"];
  } else if (j.contains("raw_response")) {
    content = &j["raw_response"];
    if (j.contains("finish_reason")) finish = &j["finish_reason"];
    if (j.contains("audit_key") && j["audit_key"].is_string()) in->audit_key = j["audit_key"];
  } else if (j.contains("choices") && j["choices"].is_array() && !j["choices"].empty() &&
             j["choices"][0].is_object()) {
    json& choice = j["choices"][0];
    if (choice.contains("message") && choice["message"].is_object() &&
        choice["message"].contains("content")) {
      content = &choice["message"]["content"];
    }
    if (choice.contains("finish_reason")) finish = &choice["finish_reason"];
  }
  if (content == nullptr) {
    return Status::InvalidArgument(
        "no answer: expected \"content\", \"raw_response\" or \"choices\"[0].message.content");
  }
  if (!content->is_string()) return Status::InvalidArgument("the answer is not a string");
  in->content = content->get<std::string>();
  if (finish != nullptr && !finish->is_null()) {
    if (!finish->is_string()) return Status::InvalidArgument("finish_reason is not a string");
    in->finish_reason = finish->get<std::string>();
  }
  return Status::Ok();
}

}  // namespace

int RunCanonicalize(const cli::Args& args) {
  cli::FlagSet flags(
      "visa canonicalize",
      "Reads a raw VLM answer on stdin and prints its canonical audit, status, repairs and error "
      "as JSON (the rules of docs/canonicalization.md). With --jsonl, reads one JSON object per "
      "line ({\"content\": ..., \"finish_reason\": ...}, an audit export line, or a chat "
      "completion) and prints one JSON line per input line.",
      "echo '```json {\"nuScenes_class\": \"Lorry\", \"class_confidence\": 85}```' | "
      "visa canonicalize");
  bool jsonl = false;
  bool compact = false;
  std::string finish_reason = "stop";
  double default_conf = CanonicalizeOptions{}.default_confusion_confidence;
  flags.Bool("jsonl", &jsonl, "stdin is JSONL, one answer object per line");
  flags.String("finish-reason", &finish_reason,
               "finish_reason of the answer (\"length\" = cut at max_tokens: invalid); with "
               "--jsonl, for lines that give none");
  flags.Double("default-confusion-confidence", &default_conf,
               "confidence given to a confusion named without one, in [0, 1]");
  flags.Bool("compact", &compact, "one line of JSON instead of indented (single answer)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (!(default_conf >= 0 && default_conf <= 1)) {
    std::ostringstream got;
    got << default_conf;
    return cli::Fail(
        "visa canonicalize",
        "--default-confusion-confidence: expected a number in [0, 1], got " + got.str(),
        cli::kExitUsage);
  }
  CanonicalizeOptions options;
  options.default_confusion_confidence = default_conf;

  if (!jsonl) {
    std::string content((std::istreambuf_iterator<char>(std::cin)),
                        std::istreambuf_iterator<char>());
    ordered_json out = ordered_json::object();
    AddResult(Canonicalize(content, finish_reason, options), &out);
    out["prompt_version"] = AuditPrompt::Get().version;
    std::cout << Dump(out, compact ? -1 : 2) << "\n";
    return 0;
  }

  std::string line;
  long line_no = 0;
  long bad = 0;
  long counts[3] = {0, 0, 0};  // valid, repaired, invalid
  while (std::getline(std::cin, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    Input in;
    if (Status s = ParseLine(line, finish_reason, &in); !s.ok()) {
      cli::Error("visa canonicalize",
                 "stdin line " + std::to_string(line_no) + ": " + s.message() + " (skipped)");
      ++bad;
      continue;
    }
    Canonicalized c = Canonicalize(in.content, in.finish_reason, options);
    if (static_cast<int>(c.status) < 3) ++counts[static_cast<int>(c.status)];
    ordered_json out = {{"line", line_no}};
    if (!in.audit_key.empty()) out["audit_key"] = in.audit_key;
    AddResult(c, &out);
    std::cout << Dump(out, -1) << "\n";
  }
  std::string summary = std::to_string(counts[0] + counts[1] + counts[2]) +
                        " answers: " + std::to_string(counts[0]) + " valid, " +
                        std::to_string(counts[1]) + " repaired, " + std::to_string(counts[2]) +
                        " invalid";
  if (bad > 0) summary += "; " + std::to_string(bad) + " unreadable lines skipped";
  cli::Note("visa canonicalize", summary);
  return bad > 0 ? 1 : 0;
}

}  // namespace visa::app
