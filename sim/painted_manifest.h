// A crop manifest of painted crops (painted_crop.h), for end-to-end tests of the generation
// commands that need real JPEG files and a manifest but not a whole synthetic dataset:
// <dir>/manifest.jsonl and <dir>/img/<i>.jpg, keys "instance-<i>", classes in turn; or a
// manifest of instances with several views each (WritePaintedViewsManifest).
//
// Thread safety: writes files; one call per directory.
#ifndef VISA_SIM_PAINTED_MANIFEST_H_
#define VISA_SIM_PAINTED_MANIFEST_H_

#include <functional>
#include <string>
#include <vector>

#include "core/records.h"
#include "sim/painted_crop.h"

namespace visa::sim {

// Returns the manifest's path.
std::string WritePaintedManifest(const std::string& dir, int crops);

// The painting of view `view` of instance `instance`.
using ViewSpecFn = std::function<CropSpec(int instance, int view)>;

// A manifest of instances with `views` views each (core/view_key.h), for the re-audit tests:
// keys "<key_prefix><i>" and "<key_prefix><i>#v<k>", view k of instance i painted as
// spec_of(i, k) into <dir>/img/<i>_<k>.jpg (the crop size is the spec's), annotation class the
// spec's, scene "scene-<i % 3>", sample "sample-<(i + k) % 9>" (a track's views come from other
// samples). Returns the records in manifest order; the manifest is <dir>/manifest.jsonl.
std::vector<CropRecord> WritePaintedViewsManifest(const std::string& dir, int instances, int views,
                                                  const ViewSpecFn& spec_of,
                                                  const std::string& key_prefix);

}  // namespace visa::sim

#endif  // VISA_SIM_PAINTED_MANIFEST_H_
