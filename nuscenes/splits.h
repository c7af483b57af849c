// The scene splits of nuScenes, as the devkit defines them (nuscenes/utils/splits.py):
// train (700 scenes) and val (150) of v1.0-trainval, test (150) of v1.0-test, mini_train (8)
// and mini_val (2) of v1.0-mini. For v1.0-mini, "train" and "val" mean mini_train and
// mini_val (as mmdetection3d does). A split can also come from a file of scene names.
//
//   StatusOr<std::vector<std::string>> s = SplitScenes("train", "v1.0-trainval");
//   s->size() -> 700; (*s)[0] -> "scene-0001"
//
// Errors: INVALID_ARGUMENT for an unknown split or a split that does not belong to the
// version (e.g. "mini_train" with v1.0-trainval); ReadSceneList: NOT_FOUND / INVALID_ARGUMENT
// naming the file and line. Thread safety: pure functions.
#ifndef VISA_NUSCENES_SPLITS_H_
#define VISA_NUSCENES_SPLITS_H_

#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace visa::nuscenes {

StatusOr<std::vector<std::string>> SplitScenes(std::string_view split, std::string_view version);

// A file with one scene name per line ("scene-0061"); blank lines and lines starting with '#'
// are ignored; names must be unique.
StatusOr<std::vector<std::string>> ReadSceneList(const std::string& path);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_SPLITS_H_
