#include "trainer/occupancy_labels.h"

#include <zip.h>

#include <filesystem>
#include <memory>

#include "core/taxonomy.h"

namespace visa::trainer {
namespace {

struct ZipCloser {
  void operator()(zip_t* z) const { zip_discard(z); }
};
struct ZipFileCloser {
  void operator()(zip_file_t* f) const { zip_fclose(f); }
};

bool ShapeIs(const NpyArray& a, const GridSpec& g) {
  return a.shape.size() == 3 && a.shape[0] == g.dims.x() && a.shape[1] == g.dims.y() &&
         a.shape[2] == g.dims.z();
}

constexpr zip_uint64_t kMaxNpzMemberBytes = zip_uint64_t{64} << 20;

}  // namespace

StatusOr<std::vector<std::pair<std::string, NpyArray>>> ReadNpz(const std::string& path) {
  if (!std::filesystem::exists(path)) return Status::NotFound(path + ": no such file");
  int err = 0;
  std::unique_ptr<zip_t, ZipCloser> z(zip_open(path.c_str(), ZIP_RDONLY, &err));
  if (!z) {
    zip_error_t e;
    zip_error_init_with_code(&e, err);
    std::string why = zip_error_strerror(&e);
    zip_error_fini(&e);
    return Status::InvalidArgument(path + ": not a readable .npz (zip) file: " + why);
  }
  std::vector<std::pair<std::string, NpyArray>> out;
  zip_int64_t n = zip_get_num_entries(z.get(), 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    zip_stat_t st;
    if (zip_stat_index(z.get(), i, 0, &st) != 0) continue;
    std::string name = st.name ? st.name : "";
    if (name.size() < 4 || name.substr(name.size() - 4) != ".npy") continue;
    // The size is the archive's claim: bounded before allocating (a dense int64 label grid is
    // 5 MiB; 64 MiB is far above any label file).
    if (!(st.valid & ZIP_STAT_SIZE) || st.size > kMaxNpzMemberBytes) {
      return Status::InvalidArgument(path + ": member " + name + " has no usable size (at most " +
                                     std::to_string(kMaxNpzMemberBytes) + " bytes)");
    }
    std::unique_ptr<zip_file_t, ZipFileCloser> f(zip_fopen_index(z.get(), i, 0));
    if (!f) return Status::InvalidArgument(path + ": cannot open member " + name);
    std::string bytes(st.size, '\0');
    zip_int64_t got = zip_fread(f.get(), bytes.data(), st.size);
    if (got < 0 || static_cast<zip_uint64_t>(got) != st.size) {
      return Status::DataLoss(path + ": member " + name + " is truncated or corrupt");
    }
    StatusOr<NpyArray> a = ParseNpy(bytes);
    if (!a.ok()) return a.status().WithContext(path + ": " + name);
    out.emplace_back(name.substr(0, name.size() - 4), std::move(a).value());
  }
  return out;
}

Status WriteNpz(const std::string& path,
                const std::vector<std::pair<std::string, std::string>>& members) {
  const std::string tmp = path + ".tmp";
  std::filesystem::remove(tmp);
  int err = 0;
  zip_t* z = zip_open(tmp.c_str(), ZIP_CREATE | ZIP_TRUNCATE, &err);
  if (z == nullptr) return Status::Unavailable(path + ": cannot create the archive");
  for (const auto& [name, bytes] : members) {
    zip_source_t* src = zip_source_buffer(z, bytes.data(), bytes.size(), 0);
    if (src == nullptr) {
      zip_discard(z);
      return Status::Internal(path + ": zip_source_buffer failed");
    }
    zip_int64_t idx = zip_file_add(z, (name + ".npy").c_str(), src, ZIP_FL_OVERWRITE);
    if (idx < 0) {
      zip_source_free(src);
      zip_discard(z);
      return Status::Internal(path + ": cannot add " + name);
    }
    zip_set_file_compression(z, idx, ZIP_CM_DEFLATE, 1);
  }
  if (zip_close(z) != 0) {  // writes the archive; the buffers must live until here
    std::string why = zip_strerror(z);
    zip_discard(z);
    return Status::Unavailable(path + ": cannot write: " + why);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return Status::Unavailable(path + ": cannot rename: " + ec.message());
  return Status::Ok();
}

StatusOr<std::vector<uint8_t>> DenseLabelsFromArray(const NpyArray& a, const GridSpec& g,
                                                    const std::string& what) {
  if (!ShapeIs(a, g)) {
    std::string s;
    for (int64_t d : a.shape) s += (s.empty() ? "" : ", ") + std::to_string(d);
    return Status::InvalidArgument(what + ": shape (" + s + "), expected (" +
                                   std::to_string(g.dims.x()) + ", " + std::to_string(g.dims.y()) +
                                   ", " + std::to_string(g.dims.z()) + ")");
  }
  if (a.fortran_order) return Status::InvalidArgument(what + ": Fortran order is not supported");
  std::vector<uint8_t> out(a.size());
  for (int64_t i = 0; i < a.size(); ++i) {
    int64_t v = a.IntAt(i);
    if (v < 0 || v >= kNumOccupancyValues) {
      return Status::InvalidArgument(what + ": value " + std::to_string(v) + " at index " +
                                     std::to_string(i) + " is not an occupancy label 0..17");
    }
    out[i] = static_cast<uint8_t>(v);
  }
  return out;
}

StatusOr<std::vector<uint8_t>> SparseLabelsToDense(const NpyArray& a, const GridSpec& g,
                                                   const std::string& what, uint8_t absent) {
  if (a.shape.size() != 2 || a.shape[1] != 4) {
    return Status::InvalidArgument(what + ": expected an (N, 4) array of x, y, z, label");
  }
  if (a.fortran_order) return Status::InvalidArgument(what + ": Fortran order is not supported");
  std::vector<uint8_t> out(g.VoxelCount(), absent);
  for (int64_t r = 0; r < a.shape[0]; ++r) {
    int64_t x = a.IntAt(4 * r), y = a.IntAt(4 * r + 1), z = a.IntAt(4 * r + 2),
            l = a.IntAt(4 * r + 3);
    if (x < 0 || y < 0 || z < 0 || x >= g.dims.x() || y >= g.dims.y() || z >= g.dims.z()) {
      return Status::InvalidArgument(what + ": row " + std::to_string(r) + " index (" +
                                     std::to_string(x) + ", " + std::to_string(y) + ", " +
                                     std::to_string(z) + ") is outside the grid");
    }
    if (l < 0 || l >= kNumOccupancyValues) {
      return Status::InvalidArgument(what + ": row " + std::to_string(r) + " label " +
                                     std::to_string(l) + " is not 0..17");
    }
    out[g.Flat(static_cast<int>(x), static_cast<int>(y), static_cast<int>(z))] =
        static_cast<uint8_t>(l);
  }
  return out;
}

StatusOr<Occ3dLabels> ReadOcc3dLabels(const std::string& path, bool require_masks) {
  StatusOr<std::vector<std::pair<std::string, NpyArray>>> members = ReadNpz(path);
  if (!members.ok()) return members.status();
  const GridSpec& g = Occ3dGrid();
  Occ3dLabels out;
  bool have_sem = false;
  for (const auto& [name, arr] : *members) {
    std::vector<uint8_t>* dst = name == "semantics"     ? &out.semantics
                                : name == "mask_lidar"  ? &out.mask_lidar
                                : name == "mask_camera" ? &out.mask_camera
                                                        : nullptr;
    if (dst == nullptr) continue;
    StatusOr<std::vector<uint8_t>> d = DenseLabelsFromArray(arr, g, path + ": " + name);
    if (!d.ok()) return d.status();
    *dst = std::move(d).value();
    if (dst != &out.semantics) {
      for (uint8_t& v : *dst) {
        if (v > 1) return Status::InvalidArgument(path + ": " + name + " is not a 0/1 mask");
      }
    }
    have_sem |= dst == &out.semantics;
  }
  if (!have_sem) return Status::InvalidArgument(path + ": no 'semantics' array in the archive");
  if (require_masks && (out.mask_lidar.empty() || out.mask_camera.empty())) {
    return Status::InvalidArgument(path + ": 'mask_lidar' and 'mask_camera' are required");
  }
  return out;
}

StatusOr<std::vector<uint8_t>> ReadSurroundOccLabels(const std::string& path, const GridSpec& grid,
                                                     uint8_t absent) {
  StatusOr<NpyArray> a = ReadNpyFile(path);
  if (!a.ok()) return a.status();
  if (a->shape.size() == 2) return SparseLabelsToDense(*a, grid, path, absent);
  return DenseLabelsFromArray(*a, grid, path);
}

}  // namespace visa::trainer
