// A tracker's boxes in place of a dataset's annotations: a tracking submission (submission.h)
// becomes a nuscenes::Dataset with the same scenes, samples, cameras and poses, one instance per
// track and one annotation per tracked box, so view selection and crop extraction (extract/)
// and grounding (trainer/) run on tracks exactly as on annotations.
//
//   StatusOr<std::unique_ptr<Dataset>> t = ReadTrackedDataset("tracks.json", *dataset);
//   PlanCrops(**t, options);                  // one crop per track, the paper's view rule
//
// A track is the boxes of one tracking_id within one scene (the devkit's tracks are per scene).
// Its audit key (and crop record instance_token) is TrackKey(scene token, tracking id):
// "track-<scene token>-<id>" (an id outside [A-Za-z0-9_.-] is written ":<16 hex digits of its
// hash>"), which no annotation key can equal (those are 32 hex digits, or scene/frame/box). Its
// class is the class of most of its boxes (the first among equals); its category name is
// "tracker.<class>", so the crop record says where the box came from; lidar points and
// visibility are unknown (0, ""). Errors: INVALID_ARGUMENT for a submission that is not a
// tracking one or holds no box; ReadTrackedDataset adds ReadSubmission's. Thread safety: pure.
#ifndef VISA_TRACKS_TRACKED_DATASET_H_
#define VISA_TRACKS_TRACKED_DATASET_H_

#include <memory>
#include <string>
#include <string_view>

#include "core/status.h"
#include "nuscenes/dataset.h"
#include "tracks/submission.h"

namespace visa::tracks {

inline constexpr std::string_view kTrackKeyPrefix = "track-";
inline constexpr std::string_view kTrackerCategoryPrefix = "tracker.";

std::string TrackKey(const std::string& scene_token, std::string_view tracking_id);
bool IsTrackKey(std::string_view audit_key);

StatusOr<std::unique_ptr<nuscenes::Dataset>> TrackedDataset(const nuscenes::Dataset& ds,
                                                            const Submission& tracks);
StatusOr<std::unique_ptr<nuscenes::Dataset>> ReadTrackedDataset(const std::string& path,
                                                                const nuscenes::Dataset& ds);

}  // namespace visa::tracks

#endif  // VISA_TRACKS_TRACKED_DATASET_H_
