// Writers of NumPy .npy arrays and .npz archives (a zip of .npy members, as numpy.savez_compressed
// writes them), for the synthetic occupancy labels: Occ3D labels.npz (uint8 200x200x16 arrays
// semantics, mask_lidar, mask_camera) and SurroundOcc .npy (int64 (N, 4)). Format 1.0, C order,
// little endian. The readers are the trainer's; tests check these files byte by byte.
//
//   std::string a = NpyBytes("|u1", {200, 200, 16}, data.data(), data.size());
//   Status s = WriteNpz(path, {{"semantics", a}, ...});
//
// Errors: INTERNAL naming the path when a file cannot be written. Thread safety: pure / one
// file per call.
#ifndef VISA_SIM_NPY_WRITER_H_
#define VISA_SIM_NPY_WRITER_H_

#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "core/status.h"

namespace visa::sim {

// descr: "|u1" (uint8) or "<i8" (int64); `bytes` raw little-endian elements in C order.
std::string NpyBytes(const std::string& descr, const std::vector<int64_t>& shape, const void* bytes,
                     size_t size);

Status WriteFile(const std::string& path, const std::string& bytes);
// Members are stored as "<name>.npy", deflate-compressed.
Status WriteNpz(const std::string& path,
                const std::vector<std::pair<std::string, std::string>>& members);

}  // namespace visa::sim

#endif  // VISA_SIM_NPY_WRITER_H_
