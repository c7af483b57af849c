// Detections into tracks: the tracker of CenterPoint (Yin et al., CVPR 2021;
// tools/nusc_tracking/pub_tracker.py), the baseline the field compares against, over all ten
// detection classes. Per scene, frame by frame in time order:
//   1. each detection is moved back to the previous frame with its own velocity
//      (centre - velocity * dt, in the ground plane);
//   2. detections are visited by decreasing score (then file order) and each takes the nearest
//      live track of its class whose last centre is within the class's gate (metres), greedily;
//   3. a matched track continues with the detection's box; an unmatched detection with a score
//      of at least min_score starts a track (new id); an unmatched track is kept, moved on by
//      its velocity, for up to max_age - 1 frames without a detection, and is not written in
//      those frames.
// The defaults and where they come from are in docs/tracks.md. Deterministic: the same
// detections give the same file, byte for byte.
//
//   TrackerOptions o;                         // CenterPoint's defaults
//   StatusOr<Submission> t = TrackDetections(*detections, dataset, o, &progress, &stats);
//
// `job` (core/job_control.h; nullptr: none) is told the samples done; the tracker does not
// poll its stop request.
// The result is a tracking submission holding every sample of each scene the detections
// touch (an empty list where nothing is tracked: the devkit's evaluation wants every sample of
// the split), with the detections' meta; ids are "1", "2", ... over the whole file.
// Errors: INVALID_ARGUMENT for options out of range, a detections file of the wrong kind, or
// one with no sample in the dataset's scenes. Thread safety: a function of its arguments.
#ifndef VISA_TRACKS_TRACKER_H_
#define VISA_TRACKS_TRACKER_H_

#include <array>
#include <cstdint>

#include "core/job_control.h"
#include "core/status.h"
#include "core/taxonomy.h"
#include "nuscenes/dataset.h"
#include "tracks/submission.h"

namespace visa::tracks {

// CenterPoint's NUSCENE_CLS_VELOCITY_ERROR (metres per frame step) for its seven classes;
// construction_vehicle as truck, barrier and traffic_cone as pedestrian (ours: CenterPoint
// does not track them).
std::array<double, kNumObjectClasses> DefaultGates();

struct TrackerOptions {
  std::array<double, kNumObjectClasses> gate_m = DefaultGates();  // by ObjectClass index
  double min_score = 0.1;  // a detection below it continues a track but never starts one
  int max_age = 3;         // pub_test.py's --max_age
};

struct TrackStats {
  int64_t scenes = 0;
  int64_t samples = 0;          // samples written (every sample of the tracked scenes)
  int64_t missing_samples = 0;  // of those, samples the detections file has no entry for
  int64_t detections = 0;       // boxes read
  int64_t tracked_boxes = 0;    // boxes written
  int64_t tracks = 0;           // ids given
  int64_t unborn = 0;           // detections under min_score that matched no track
};

StatusOr<Submission> TrackDetections(const Submission& detections, const nuscenes::Dataset& dataset,
                                     const TrackerOptions& options, JobControl* job,
                                     TrackStats* stats);

}  // namespace visa::tracks

#endif  // VISA_TRACKS_TRACKER_H_
