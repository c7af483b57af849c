// Readers of the two occupancy label formats (docs/evaluation.md, "The protocols"), into dense
// grids of 200 x 200 x 16 values in [x, y, z] C order (GridSpec::Flat):
//   Occ3D-nuScenes  gts/<scene_name>/<sample_token>/labels.npz: a zip of semantics.npy,
//                   mask_lidar.npy, mask_camera.npy, each uint8 (200, 200, 16)
//   SurroundOcc     <LIDAR_TOP file basename>.npy: int64 (N, 4) rows of x, y, z index and
//                   label; absent voxels are empty (17)
//
//   StatusOr<Occ3dLabels> l = ReadOcc3dLabels(path);      // l->semantics.size() == 640000
//   StatusOr<std::vector<uint8_t>> s = ReadSurroundOccLabels(path);
//
// Errors: NOT_FOUND for a missing file, INVALID_ARGUMENT naming the file and what is wrong
// (not a zip, missing member, wrong dtype or shape, an index or label out of range).
// Thread safety: pure functions (each call opens its own file).
#ifndef VISA_TRAINER_OCCUPANCY_LABELS_H_
#define VISA_TRAINER_OCCUPANCY_LABELS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"
#include "core/taxonomy.h"
#include "trainer/grid.h"
#include "trainer/npy.h"

namespace visa::trainer {

struct Occ3dLabels {
  std::vector<uint8_t> semantics;    // 0..17
  std::vector<uint8_t> mask_lidar;   // 0 or 1
  std::vector<uint8_t> mask_camera;  // 0 or 1
};

// Reads every member of an .npz (zip) archive whose name ends in .npy, keyed without ".npy".
StatusOr<std::vector<std::pair<std::string, NpyArray>>> ReadNpz(const std::string& path);

// Writes an .npz archive (deflated) of the given members ("semantics" -> semantics.npy ...),
// each already encoded by EncodeNpy; replaced atomically.
Status WriteNpz(const std::string& path,
                const std::vector<std::pair<std::string, std::string>>& members);

// The Occ3D label file. The masks are optional in the file only when `require_masks` is false
// (a prediction saved as labels.npz with just `semantics`); absent masks are then empty.
StatusOr<Occ3dLabels> ReadOcc3dLabels(const std::string& path, bool require_masks = true);

// A dense (200, 200, 16) array of labels from any integer array of that shape.
StatusOr<std::vector<uint8_t>> DenseLabelsFromArray(const NpyArray& a, const GridSpec& grid,
                                                    const std::string& what);
// SurroundOcc (N, 4) rows -> dense, absent voxels `absent` (17, free; 0 where 0 is empty).
StatusOr<std::vector<uint8_t>> SparseLabelsToDense(const NpyArray& a, const GridSpec& grid,
                                                   const std::string& what,
                                                   uint8_t absent = kOccupancyFree);
// A SurroundOcc .npy file: (N, 4) sparse rows (absent voxels `absent`), or (200, 200, 16) dense.
StatusOr<std::vector<uint8_t>> ReadSurroundOccLabels(const std::string& path,
                                                     const GridSpec& grid = SurroundOccGrid(),
                                                     uint8_t absent = kOccupancyFree);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_OCCUPANCY_LABELS_H_
