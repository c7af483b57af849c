// UTF-8 helpers for model text: validation, repair, and truncation at a character boundary.
//
//   int replaced = 0;
//   std::string fixed = RepairUtf8("caf\xe9", &replaced);  // "caf\uFFFD", replaced == 1
//   Utf8Prefix("h\xc3\xa9llo", 2)                          // "h" (never splits a character)
//
// Validity follows the Unicode standard (Table 3-7): no overlong forms, no surrogates
// (U+D800..U+DFFF), nothing above U+10FFFF. Thread safety: pure functions.
#ifndef VISA_CORE_UTF8_H_
#define VISA_CORE_UTF8_H_

#include <cstddef>
#include <string>
#include <string_view>

namespace visa {

// The length of the valid UTF-8 sequence starting at s[0], or 0 when it is not valid there.
size_t Utf8SequenceLength(std::string_view s);

bool IsValidUtf8(std::string_view s);

// `s` with every maximal invalid subpart replaced by U+FFFD (the W3C/Unicode "substitution of
// maximal subparts" practice). *replaced counts the replacement characters written.
std::string RepairUtf8(std::string_view s, int* replaced);

// The longest prefix of valid UTF-8 `s` that has at most max_bytes bytes and does not end inside
// a character.
std::string_view Utf8Prefix(std::string_view s, size_t max_bytes);

}  // namespace visa

#endif  // VISA_CORE_UTF8_H_
