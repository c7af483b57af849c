// nuScenes tokens: 32 lowercase hex digits (a UUID4), held as 16 bytes so that a table of a
// million annotations and its index stay small. The empty string ("" at the ends of prev/next
// chains) is the all-zero token.
//
//   StatusOr<Token> t = ParseToken("e93e98b63d3b40209056d129dc53ceee");
//   t->Hex() -> "e93e98b63d3b40209056d129dc53ceee"
//
// Thread safety: plain values.
#ifndef VISA_NUSCENES_TOKEN_H_
#define VISA_NUSCENES_TOKEN_H_

#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "core/status.h"

namespace visa::nuscenes {

struct Token {
  std::array<uint8_t, 16> bytes{};
  bool empty() const { return bytes == std::array<uint8_t, 16>{}; }
  std::string Hex() const;  // "" for the empty token
  friend bool operator==(const Token&, const Token&) = default;
  friend auto operator<=>(const Token&, const Token&) = default;
};

// "" -> the empty token; 32 hex digits (either case) -> the token; anything else is
// INVALID_ARGUMENT naming the text.
StatusOr<Token> ParseToken(std::string_view text);

struct TokenHash {
  size_t operator()(const Token& t) const {
    uint64_t h;
    std::memcpy(&h, t.bytes.data(), sizeof h);  // tokens are random: their bytes are a hash
    return static_cast<size_t>(h ^ (h >> 29));
  }
};

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_TOKEN_H_
