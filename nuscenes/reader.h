// Loading a nuScenes v1.0 dataset from <dataroot>/<version>/*.json (v1.0-mini, v1.0-trainval,
// or a generated dataset in the same format). Each table is streamed element by element
// (json_array_stream.h) and parsed with simdjson, never as one DOM, so the trainval tables
// load in seconds with memory proportional to what is kept.
//
//   LoadOptions o("/data/nuscenes", "v1.0-trainval");
//   o.scene_names = *SplitScenes("train", o.version);   // optional: keep only these scenes
//   StatusOr<std::unique_ptr<Dataset>> ds = LoadDataset(o);
//
// Errors: NOT_FOUND naming a missing table file; INVALID_ARGUMENT naming the file, element and
// field for malformed JSON, a bad token, a dangling reference, or a scene name asked for that
// is not in the tables. Thread safety: LoadDataset may run on several threads at once.
#ifndef VISA_NUSCENES_READER_H_
#define VISA_NUSCENES_READER_H_

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/status.h"
#include "nuscenes/dataset.h"

namespace visa::nuscenes {

struct LoadOptions {
  LoadOptions() = default;
  LoadOptions(std::string root, std::string ver)
      : dataroot(std::move(root)), version(std::move(ver)) {}

  std::string dataroot;
  std::string version = "v1.0-trainval";
  // Keep only these scenes (by name); nullopt = all. Names not in the tables are an error
  // unless skip_missing_scenes (a split's list over a partial or generated dataset, as
  // mmdetection3d's "available scenes" does).
  std::optional<std::vector<std::string>> scene_names;
  bool skip_missing_scenes = false;
};

StatusOr<std::unique_ptr<Dataset>> LoadDataset(const LoadOptions& options);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_READER_H_
