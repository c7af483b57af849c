// A small reader of NumPy .npy arrays (format versions 1, 2 and 3): the header dictionary
// ('descr', 'fortran_order', 'shape') and the raw little-endian data, with typed access for the
// integer and boolean dtypes the occupancy labels use (|u1, |b1, |i1, <i2, <u2, <i4, <u4, <i8,
// <u8).
//
//   StatusOr<NpyArray> a = ParseNpy(bytes);
//   if (a->shape == std::vector<int64_t>{200, 200, 16}) ... a->IntAt(i) ...
//
// Errors: INVALID_ARGUMENT naming what is wrong (bad magic, header, dtype, truncated data).
// Thread safety: plain values and pure functions.
#ifndef VISA_TRAINER_NPY_H_
#define VISA_TRAINER_NPY_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace visa::trainer {

struct NpyArray {
  std::string descr;  // e.g. "|u1", "<i8"
  bool fortran_order = false;
  std::vector<int64_t> shape;
  int item_size = 0;
  bool is_signed = false;
  std::vector<uint8_t> data;  // element count * item_size bytes, little endian

  int64_t size() const;  // element count
  // Element i (C order when !fortran_order) as an integer.
  int64_t IntAt(int64_t i) const;
};

StatusOr<NpyArray> ParseNpy(std::string_view bytes);
// A version 1.0 .npy file of little-endian data in C order (descr e.g. "|u1", "<i8").
std::string EncodeNpy(std::string_view descr, const std::vector<int64_t>& shape,
                      std::string_view data);
// Writes EncodeNpy(...) to `path` (replaced atomically: a temporary file, then rename).
Status WriteNpyFile(const std::string& path, std::string_view descr,
                    const std::vector<int64_t>& shape, std::string_view data);
// Reads and parses a file; errors name the path.
StatusOr<NpyArray> ReadNpyFile(const std::string& path);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_NPY_H_
