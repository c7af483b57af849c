#include "nuscenes/token.h"

namespace visa::nuscenes {
namespace {

int HexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

std::string Token::Hex() const {
  if (empty()) return "";
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string s(32, '0');
  for (int i = 0; i < 16; ++i) {
    s[2 * i] = kDigits[bytes[i] >> 4];
    s[2 * i + 1] = kDigits[bytes[i] & 15];
  }
  return s;
}

StatusOr<Token> ParseToken(std::string_view text) {
  Token t;
  if (text.empty()) return t;
  if (text.size() != 32) {
    return Status::InvalidArgument("token '" + std::string(text.substr(0, 64)) +
                                   "' is not 32 hex digits");
  }
  for (int i = 0; i < 16; ++i) {
    int hi = HexValue(text[2 * i]), lo = HexValue(text[2 * i + 1]);
    if (hi < 0 || lo < 0) {
      return Status::InvalidArgument("token '" + std::string(text) + "' is not 32 hex digits");
    }
    t.bytes[i] = static_cast<uint8_t>(hi * 16 + lo);
  }
  return t;
}

}  // namespace visa::nuscenes
