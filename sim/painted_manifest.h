// A crop manifest of painted crops (painted_crop.h), for end-to-end tests of the generation
// commands that need real JPEG files and a manifest but not a whole synthetic dataset:
// <dir>/manifest.jsonl and <dir>/img/<i>.jpg, keys "instance-<i>", classes in turn.
//
// Thread safety: writes files; one call per directory.
#ifndef VISA_SIM_PAINTED_MANIFEST_H_
#define VISA_SIM_PAINTED_MANIFEST_H_

#include <string>

namespace visa::sim {

// Returns the manifest's path.
std::string WritePaintedManifest(const std::string& dir, int crops);

}  // namespace visa::sim

#endif  // VISA_SIM_PAINTED_MANIFEST_H_
