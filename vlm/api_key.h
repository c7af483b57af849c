// Where the VLM API key comes from: an environment variable or a file. The key itself never
// appears in a Status message, a log line or a result; messages name only its source.
//
//   StatusOr<std::string> k = LoadApiKey("VISA_VLM_API_KEY", "");  // "" source = no key
//
// Thread safety: reads the environment (getenv) and the file system; safe to call concurrently
// with other readers.
#ifndef VISA_VLM_API_KEY_H_
#define VISA_VLM_API_KEY_H_

#include <string>

#include "core/status.h"

namespace visa::vlm {

// From `env_name` (when not "") or the first line of `file_path` (when not ""), surrounding
// whitespace trimmed. Both "" -> "" (no key). INVALID_ARGUMENT when both are given, the
// variable is unset or empty, the file cannot be read or holds no key, or the key has
// characters that cannot go in an HTTP header (control characters).
StatusOr<std::string> LoadApiKey(const std::string& env_name, const std::string& file_path);

// `url` without any "user:password@" part (for results, stats and log lines).
std::string RedactUrl(const std::string& url);

}  // namespace visa::vlm

#endif  // VISA_VLM_API_KEY_H_
