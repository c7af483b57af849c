// Base64 (RFC 4648, standard alphabet, with padding): the crop travels to the VLM as a
// `data:image/jpeg;base64,...` (or image/png) URL, and the simulator decodes it back.
//
//   std::string b = Base64Encode("hi");   // "aGk="
//   StatusOr<std::string> s = Base64Decode(b);
//
// Thread safety: pure functions.
#ifndef VISA_VLM_BASE64_H_
#define VISA_VLM_BASE64_H_

#include <string>
#include <string_view>

#include "core/status.h"

namespace visa::vlm {

std::string Base64Encode(std::string_view bytes);
// Appends the encoding of `bytes` to *out (no intermediate copy).
void Base64EncodeTo(std::string_view bytes, std::string* out);
// Decodes padded or unpadded base64; INVALID_ARGUMENT naming the offset of the first bad
// character. ASCII whitespace is skipped.
StatusOr<std::string> Base64Decode(std::string_view text);

}  // namespace visa::vlm

#endif  // VISA_VLM_BASE64_H_
