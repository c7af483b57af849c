// `visa track`: a detector's nuScenes detection submission -> a tracking submission, with the
// CenterPoint-style tracker of tracks/tracker.h.
//
//   visa track --dataroot /data/nuscenes --version v1.0-trainval --split val
//       --detections results.json --out tracks.json
//
// Loads the tables (the split's scenes, or all), reads and validates the detections against
// them, tracks every scene they touch with a progress bar, and writes the tracking file
// (docs/tracks.md).
#ifndef VISA_APP_TRACK_COMMAND_H_
#define VISA_APP_TRACK_COMMAND_H_

#include "cli/command.h"

namespace visa::app {

int RunTrack(const cli::Args& args);

}  // namespace visa::app

#endif  // VISA_APP_TRACK_COMMAND_H_
