#include "storage/packed.h"

#include <bit>
#include <climits>
#include <cstring>

namespace visa::storage::internal {

void PackWriter::UInt(uint64_t v) {
  char buf[10];
  size_t n = 0;
  while (v >= 0x80) {
    buf[n++] = static_cast<char>((v & 0x7f) | 0x80);
    v >>= 7;
  }
  buf[n++] = static_cast<char>(v);
  out_->append(buf, n);
}

void PackWriter::Int(int64_t v) {
  UInt((static_cast<uint64_t>(v) << 1) ^ static_cast<uint64_t>(v >> 63));
}

void PackWriter::Double(double v) {
  uint64_t bits = std::bit_cast<uint64_t>(v);
  char buf[8];
  for (int i = 0; i < 8; ++i) buf[i] = static_cast<char>((bits >> (8 * i)) & 0xff);
  out_->append(buf, 8);
}

void PackWriter::Str(std::string_view s) {
  UInt(s.size());
  out_->append(s.data(), s.size());
}

bool PackReader::UInt(uint64_t* v) {
  uint64_t r = 0;
  for (int shift = 0; shift < 64; shift += 7) {
    if (p_ == end_) return false;
    uint8_t b = static_cast<uint8_t>(*p_++);
    r |= uint64_t{b & 0x7fu} << shift;
    if (!(b & 0x80)) {
      *v = r;
      return true;
    }
  }
  return false;
}

bool PackReader::Int(int64_t* v) {
  uint64_t u = 0;
  if (!UInt(&u)) return false;
  *v = static_cast<int64_t>((u >> 1) ^ (~(u & 1) + 1));
  return true;
}

bool PackReader::Int(int* v) {
  int64_t w = 0;
  if (!Int(&w) || w < INT_MIN || w > INT_MAX) return false;
  *v = static_cast<int>(w);
  return true;
}

bool PackReader::Double(double* v) {
  if (end_ - p_ < 8) return false;
  uint64_t bits = 0;
  for (int i = 0; i < 8; ++i) bits |= uint64_t{static_cast<uint8_t>(p_[i])} << (8 * i);
  p_ += 8;
  *v = std::bit_cast<double>(bits);
  return true;
}

bool PackReader::Str(std::string* s) {
  uint64_t n = 0;
  if (!UInt(&n) || n > static_cast<uint64_t>(end_ - p_)) return false;
  s->assign(p_, n);
  p_ += n;
  return true;
}

bool PackReader::Byte(uint8_t* b) {
  if (p_ == end_) return false;
  *b = static_cast<uint8_t>(*p_++);
  return true;
}

}  // namespace visa::storage::internal
