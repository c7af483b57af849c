// A compact binary encoding for the record fields the bank never filters on (the `crop` and
// `audit` blobs of the items table; docs/storage.md lists their layout). Little-endian,
// length-prefixed, no field names: unsigned LEB128 varints for lengths and integers (signed
// ones zigzag-encoded), 8-byte IEEE doubles, strings as varint length + bytes.
//
//   PackWriter w;  w.Str("CAM_FRONT"); w.Int(-1); w.Double(0.5);
//   PackReader r(w.bytes());  std::string cam; int64_t i; double d;
//   bool ok = r.Str(&cam) && r.Int(&i) && r.Double(&d) && r.AtEnd();
//
// Readers never read past the end: a truncated or corrupt blob makes the read return false.
// Thread safety: plain values. Internal to storage/.
#ifndef VISA_STORAGE_PACKED_H_
#define VISA_STORAGE_PACKED_H_

#include <cstdint>
#include <string>
#include <string_view>

namespace visa::storage::internal {

class PackWriter {
 public:
  PackWriter() : out_(&own_) {}
  // Writes into *out (cleared first, its capacity reused): packing many records through one
  // buffer allocates only when a record is larger than every one before it.
  explicit PackWriter(std::string* out) : out_(out) { out_->clear(); }
  PackWriter(const PackWriter&) = delete;
  PackWriter& operator=(const PackWriter&) = delete;

  void UInt(uint64_t v);
  void Int(int64_t v);  // zigzag
  void Double(double v);
  void Str(std::string_view s);
  void Byte(uint8_t b) { out_->push_back(static_cast<char>(b)); }
  const std::string& bytes() const { return *out_; }

 private:
  std::string own_;
  std::string* out_;
};

class PackReader {
 public:
  explicit PackReader(std::string_view in) : p_(in.data()), end_(in.data() + in.size()) {}
  bool UInt(uint64_t* v);
  bool Int(int64_t* v);
  bool Int(int* v);  // also checks the int range
  bool Double(double* v);
  bool Str(std::string* s);
  bool Byte(uint8_t* b);
  bool AtEnd() const { return p_ == end_; }

 private:
  const char* p_;
  const char* end_;
};

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_PACKED_H_
