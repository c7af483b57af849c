#include "core/utf8.h"

#include <cstdint>

namespace visa {
namespace {

// Bytes that may follow the lead byte at position 1 (Unicode Table 3-7); later ones are 80..BF.
bool SecondByteOk(uint8_t lead, uint8_t b) {
  switch (lead) {
    case 0xE0:
      return b >= 0xA0 && b <= 0xBF;  // no overlong 3-byte forms
    case 0xED:
      return b >= 0x80 && b <= 0x9F;  // no surrogates
    case 0xF0:
      return b >= 0x90 && b <= 0xBF;  // no overlong 4-byte forms
    case 0xF4:
      return b >= 0x80 && b <= 0x8F;  // nothing above U+10FFFF
    default:
      return b >= 0x80 && b <= 0xBF;
  }
}

size_t ExpectedLength(uint8_t lead) {
  if (lead < 0x80) return 1;
  if (lead >= 0xC2 && lead <= 0xDF) return 2;
  if (lead >= 0xE0 && lead <= 0xEF) return 3;
  if (lead >= 0xF0 && lead <= 0xF4) return 4;
  return 0;  // 80..C1 and F5..FF never start a character
}

// How many bytes of s form a valid prefix of a character (the "maximal subpart"); at least 1.
size_t MaximalSubpart(std::string_view s) {
  const uint8_t lead = static_cast<uint8_t>(s[0]);
  const size_t want = ExpectedLength(lead);
  if (want == 0) return 1;
  size_t n = 1;
  while (n < want && n < s.size()) {
    const uint8_t b = static_cast<uint8_t>(s[n]);
    const bool ok = n == 1 ? SecondByteOk(lead, b) : (b >= 0x80 && b <= 0xBF);
    if (!ok) break;
    ++n;
  }
  return n;
}

}  // namespace

size_t Utf8SequenceLength(std::string_view s) {
  if (s.empty()) return 0;
  const size_t want = ExpectedLength(static_cast<uint8_t>(s[0]));
  if (want == 0 || want > s.size()) return 0;
  return MaximalSubpart(s) == want ? want : 0;
}

bool IsValidUtf8(std::string_view s) {
  size_t i = 0;
  while (i < s.size()) {
    // ASCII fast path.
    if (static_cast<uint8_t>(s[i]) < 0x80) {
      ++i;
      continue;
    }
    const size_t n = Utf8SequenceLength(s.substr(i));
    if (n == 0) return false;
    i += n;
  }
  return true;
}

std::string RepairUtf8(std::string_view s, int* replaced) {
  std::string out;
  out.reserve(s.size() + 8);
  int count = 0;
  size_t i = 0;
  while (i < s.size()) {
    const size_t n = Utf8SequenceLength(s.substr(i));
    if (n > 0) {
      out.append(s.data() + i, n);
      i += n;
    } else {
      out += "\xEF\xBF\xBD";  // U+FFFD
      ++count;
      i += MaximalSubpart(s.substr(i));
    }
  }
  if (replaced != nullptr) *replaced = count;
  return out;
}

std::string_view Utf8Prefix(std::string_view s, size_t max_bytes) {
  if (s.size() <= max_bytes) return s;
  size_t end = max_bytes;
  // Step back over continuation bytes to the start of the character that would be split.
  while (end > 0 && (static_cast<uint8_t>(s[end]) & 0xC0) == 0x80) --end;
  return s.substr(0, end);
}

}  // namespace visa
