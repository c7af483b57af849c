// The synthetic nuScenes-format dataset: test tooling and the demo's input. Deterministic by
// seed. It writes
//   <out>/<version>/*.json           real v1.0 tables (nuscenes_tables.h), consistent tokens
//   <out>/samples/CAM_*/*.jpg        1600x900 camera images (unless images = false)
//   <out>/gts/<scene>/<sample>/labels.npz          Occ3D labels (ego frame, 0.4 m)
//   <out>/nuscenes_occ/samples/<lidar file>.npy    SurroundOcc labels (LIDAR_TOP frame, 0.5 m)
// The world: the ego drives a gently curving road (driveable surface, sidewalks, terrain,
// buildings and trees beside it); objects of all 10 classes and a few categories that are not
// audited (animal, debris, bicycle rack, police car) stand or move along it with nuScenes-like
// sizes; each object within 50 m of the ego is annotated, with lidar points and a visibility
// token falling with distance. Images use the six cameras of the real calibration; every box is
// painted as a shaded solid in its class colour (appearance.h), boxes far to near and faces
// far to near, so nearer boxes really hide farther ones. Backgrounds stay below
// kBackgroundMaxSaturation and objects that are not audited are grey, so any saturated pixel
// belongs to an audited object. Scene names are the devkit's train names, then val names for
// the last `val_scenes`, so `--split train` selects the first ones.
//
//   GeneratorOptions o;  o.out = dir;  o.scenes = 2;  o.samples_per_scene = 5;
//   StatusOr<GeneratedStats> s = GenerateDataset(o);
//
// Errors: INVALID_ARGUMENT for bad sizes; INTERNAL naming a file that could not be written.
// Thread safety: one call at a time per output directory; images use `threads` threads.
#ifndef VISA_SIM_SYNTHETIC_DATASET_H_
#define VISA_SIM_SYNTHETIC_DATASET_H_

#include <cstdint>
#include <string>

#include "core/status.h"

namespace visa::sim {

struct GeneratorOptions {
  std::string out;
  std::string version = "v1.0-trainval";
  int scenes = 2;
  int val_scenes = 0;  // the last ones get val names
  int samples_per_scene = 10;
  int objects_per_scene = 48;
  uint64_t seed = 1;
  bool images = true;
  bool occupancy = true;
  int jpeg_quality = 90;
  int threads = 2;
};

struct GeneratedStats {
  int64_t scenes = 0, samples = 0, annotations = 0, instances = 0, images = 0, labels = 0;
};

StatusOr<GeneratedStats> GenerateDataset(const GeneratorOptions& o);

}  // namespace visa::sim

#endif  // VISA_SIM_SYNTHETIC_DATASET_H_
