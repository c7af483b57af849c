// libFuzzer target over the occupancy label readers (trainer/npy.h, trainer/occupancy_labels.h):
// any bytes as a .npy array (ParseNpy, then the dense and sparse label conversions) and as a
// file given to the .npz (zip, through libzip) and SurroundOcc readers. Beyond "no crash, no
// sanitizer report, no out-of-memory", it checks, and traps when it does not hold:
//   - a parsed array holds exactly size() * item_size bytes, and every element can be read;
//   - re-encoding a parsed C-order array parses back to the same array;
//   - dense labels are 200 x 200 x 16 values of 0..17, masks 0/1.
// Seeds: tests/fuzz/corpus/npy/ (Occ3D-style labels.npz, SurroundOcc sparse and dense .npy).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "trainer/grid.h"
#include "trainer/npy.h"
#include "trainer/occupancy_labels.h"

namespace {

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

const std::string& TempFile() {
  static const std::string* path = [] {
    std::string t = (std::filesystem::temp_directory_path() / "visa-fuzz-npy-XXXXXX").string();
    if (mkdtemp(t.data()) == nullptr) std::abort();
    return new std::string(t + "/input");
  }();
  return *path;
}

void CheckDense(const visa::StatusOr<std::vector<uint8_t>>& d, const visa::trainer::GridSpec& g) {
  if (!d.ok()) return;
  Check(d->size() == static_cast<size_t>(g.dims.prod()));
  for (uint8_t v : *d) Check(v <= 17);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace visa::trainer;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);

  visa::StatusOr<NpyArray> a = ParseNpy(bytes);
  if (a.ok()) {
    Check(a->item_size == 1 || a->item_size == 2 || a->item_size == 4 || a->item_size == 8);
    Check(a->data.size() == static_cast<size_t>(a->size()) * a->item_size);
    int64_t sum = 0;
    for (int64_t i = 0; i < a->size(); ++i) sum += a->IntAt(i) & 1;
    Check(sum <= a->size());
    if (!a->fortran_order) {
      const std::string data_bytes(a->data.begin(), a->data.end());
      visa::StatusOr<NpyArray> again = ParseNpy(EncodeNpy(a->descr, a->shape, data_bytes));
      Check(again.ok() && again->shape == a->shape && again->data == a->data &&
            again->descr == a->descr);
    }
    CheckDense(DenseLabelsFromArray(*a, Occ3dGrid(), "fuzz"), Occ3dGrid());
    CheckDense(SparseLabelsToDense(*a, SurroundOccGrid(), "fuzz"), SurroundOccGrid());
  }

  // The same bytes as files: an Occ3D labels.npz (masks optional) and a SurroundOcc .npy.
  std::ofstream(TempFile(), std::ios::binary | std::ios::trunc) << bytes;
  visa::StatusOr<Occ3dLabels> occ = ReadOcc3dLabels(TempFile(), /*require_masks=*/false);
  if (occ.ok()) {
    CheckDense(occ->semantics, Occ3dGrid());
    for (const std::vector<uint8_t>* m : {&occ->mask_lidar, &occ->mask_camera}) {
      Check(m->empty() || m->size() == occ->semantics.size());
      for (uint8_t v : *m) Check(v <= 1);
    }
  }
  CheckDense(ReadSurroundOccLabels(TempFile()), SurroundOccGrid());
  return 0;
}
