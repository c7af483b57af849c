#include "core/extract_json.h"

#include <string>

namespace visa {
namespace {

using nlohmann::ordered_json;

constexpr std::string_view kThinkClose = "</think>";

enum class ScanResult { kClosed, kNeverCloses, kTooDeep };

struct Span {
  ScanResult result = ScanResult::kNeverCloses;
  size_t end = 0;  // one past the closing brace when kClosed
  int control_chars = 0;
};

// Scans the balanced span that opens with text[begin] == '{'.
Span ScanObject(std::string_view text, size_t begin) {
  Span span;
  int depth = 0;
  bool in_string = false;
  bool escaped = false;
  for (size_t i = begin; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      } else if (c < 0x20) {
        ++span.control_chars;
      }
      continue;
    }
    switch (c) {
      case '"':
        in_string = true;
        break;
      case '{':
      case '[':
        if (++depth > kMaxJsonDepth) {
          span.result = ScanResult::kTooDeep;
          return span;
        }
        break;
      case '}':
      case ']':
        if (--depth == 0) {
          span.result = ScanResult::kClosed;
          span.end = i + 1;
          return span;
        }
        break;
      default:
        break;
    }
  }
  return span;
}

// The span with every control character replaced by a space: inside strings that is the repair;
// outside them, JSON whitespace (tab, CR, LF) stays whitespace. Only called when a string holds
// one, as ScanObject counted.
std::string WithoutControlChars(std::string_view s) {
  std::string out(s);
  for (char& ch : out) {
    if (static_cast<unsigned char>(ch) < 0x20) ch = ' ';
  }
  return out;
}

// Parses strictly; on failure stores a one-line reason in *why (when why is not null).
bool Parse(std::string_view s, ordered_json* out, std::string* why) {
  *out = ordered_json::parse(s.begin(), s.end(), nullptr, /*allow_exceptions=*/false);
  if (!out->is_discarded()) return true;
  if (why == nullptr) return false;
  // Slow path, only to say why (nlohmann reports the position and the token).
  try {
    ordered_json unused = ordered_json::parse(s.begin(), s.end());
    (void)unused;
    *why = "parse error";
  } catch (const ordered_json::exception& e) {  // parse_error, or out_of_range for 1e999
    // "[json.exception.parse_error.101] parse error at line 1, column 2: ..." without the tag.
    std::string_view what = e.what();
    if (size_t tag_end = what.find("] "); what.starts_with("[json.") && tag_end != what.npos) {
      what.remove_prefix(tag_end + 2);
    }
    *why = what;
  }
  return false;
}

}  // namespace

StatusOr<ExtractedJson> ExtractJsonObject(std::string_view text, std::string_view finish_reason) {
  if (finish_reason == "length") {
    return Status::InvalidArgument(
        "truncated: finish_reason=length (the answer was cut at max_tokens)");
  }
  size_t start = 0;
  if (size_t think = text.rfind(kThinkClose); think != std::string_view::npos) {
    start = think + kThinkClose.size();
  }
  if (text.find_first_not_of(" \t\r\n") == std::string_view::npos) {
    return Status::InvalidArgument("empty answer");
  }
  std::string first_error;
  size_t pos = text.find('{', start);
  if (pos == std::string_view::npos) {
    return Status::InvalidArgument(start > 0 ? "no JSON object after </think>"
                                             : "no JSON object in the answer");
  }
  while (pos != std::string_view::npos) {
    Span span = ScanObject(text, pos);
    if (span.result == ScanResult::kNeverCloses) {
      return Status::InvalidArgument("truncated: the JSON object opened at byte " +
                                     std::to_string(pos) + " never closes");
    }
    if (span.result == ScanResult::kTooDeep) {
      return Status::InvalidArgument("JSON nested deeper than " + std::to_string(kMaxJsonDepth) +
                                     " levels at byte " + std::to_string(pos));
    }
    std::string_view candidate = text.substr(pos, span.end - pos);
    ExtractedJson out;
    std::string why;
    std::string* want_why = first_error.empty() ? &why : nullptr;  // only the first is reported
    bool ok = span.control_chars == 0
                  ? Parse(candidate, &out.object, want_why)
                  : Parse(WithoutControlChars(candidate), &out.object, want_why);
    if (ok) {
      out.begin = pos;
      out.end = span.end;
      out.control_chars_replaced = span.control_chars;
      return out;
    }
    if (first_error.empty()) {
      first_error = "at byte " + std::to_string(pos) + ": " + why;
    }
    pos = text.find('{', span.end);
  }
  return Status::InvalidArgument("no valid JSON object in the answer (" + first_error + ")");
}

}  // namespace visa
