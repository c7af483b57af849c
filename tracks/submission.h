// The nuScenes detection and tracking submission formats (a detector's or a tracker's
// `results.json`), as the devkit reads them (nuscenes/eval/common/loaders.py load_prediction,
// eval/detection/data_classes.py DetectionBox, eval/tracking/data_classes.py TrackingBox):
//
//   {"meta": {"use_camera": false, "use_lidar": true, ...},
//    "results": {"<sample token>": [
//        {"sample_token": "<the same token>", "translation": [x, y, z], "size": [w, l, h],
//         "rotation": [qw, qx, qy, qz], "velocity": [vx, vy],
//         detection: "detection_name": "car", "detection_score": 0.87, "attribute_name": ""
//         tracking:  "tracking_id": "17", "tracking_name": "car", "tracking_score": 0.87},
//        ...], ...},
//    tracking only: "visa_extra_results": {<the same shape>}}
//
// Boxes are global (metres, m/s). Detection names are the ten of the detection benchmark
// (the project's ten object classes); a tracking file's `results` holds only the seven classes
// of the tracking benchmark (bicycle, bus, car, motorcycle, pedestrian, trailer, truck): the
// devkit's TrackingBox refuses any other (its configuration's tracking_names). Boxes of the three
// others (barrier, traffic_cone, construction_vehicle) go under `visa_extra_results`, a key the
// devkit does not read (docs/tracks.md).
//
//   StatusOr<Submission> s = ReadSubmission(path, SubmissionKind::kTracking, dataset);
//   Status w = WriteSubmission(*s, dataset, out_path);
//
// Reading streams the file (nlohmann's SAX parser; the text is never held), so memory is what
// is kept: about 110 bytes a box. Every string, array, object and token is bounded
// (kMaxTokenBytes, kMaxBoxesPerSample, ...), so a hostile file is refused early.
// Errors (INVALID_ARGUMENT unless said): "<path>:<line>: results['<token>'][<i>].<field>: ...":
// malformed JSON (nlohmann's line and column), a token longer than kMaxTokenBytes, an unknown
// sample token (not in the dataset's sample table), a duplicate sample, a sample_token field
// unlike its key, a class outside the format's list, a non-unit quaternion, a score outside
// [0, 1], an array of the wrong size, a missing field, a non-finite number, a non-positive
// size, more than kMaxBoxesPerSample boxes in a sample, a tracking_id twice in one sample;
// NOT_FOUND when the file cannot be opened. Writing: INTERNAL when the file cannot be written.
// Thread safety: plain values and pure functions.
#ifndef VISA_TRACKS_SUBMISSION_H_
#define VISA_TRACKS_SUBMISSION_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "core/job_control.h"
#include "core/status.h"
#include "core/taxonomy.h"
#include "nuscenes/dataset.h"

namespace visa::tracks {

enum class SubmissionKind : uint8_t { kDetection, kTracking };

// The devkit's limits and lists.
inline constexpr int kMaxBoxesPerSample = 500;     // detection_cvpr_2019 / tracking_nips_2019
inline constexpr size_t kMaxTokenBytes = 1 << 20;  // one JSON token (a string, a number)
inline constexpr size_t kMaxTrackIdBytes = 64;
inline constexpr size_t kMaxMetaEntries = 64;
inline constexpr size_t kMaxMetaStringBytes = 1024;
inline constexpr double kUnitQuaternionTolerance = 1e-3;  // | |q| - 1 | at most this

// The eight attribute names of the detection benchmark (ATTRIBUTE_NAMES), in the devkit's
// order; a detection box's attribute_name is one of these or "".
inline constexpr int kNumAttributeNames = 8;
std::string_view AttributeName(int index);
std::optional<int> AttributeIndexOfName(std::string_view name);

// Whether a class is one of the tracking benchmark's seven (TRACKING_NAMES).
bool IsTrackingClass(ObjectClass c);

struct SubmissionBox {
  std::array<double, 3> translation{};           // global, metres
  std::array<double, 3> size{};                  // w, l, h, metres
  std::array<double, 4> rotation{};              // w, x, y, z (pyquaternion order), unit
  std::array<double, 2> velocity{};              // global vx, vy, m/s
  ObjectClass object_class = ObjectClass::kCar;  // detection_name / tracking_name
  double score = 0;                              // detection_score / tracking_score, in [0, 1]
  int8_t attribute = -1;  // detection: index into the attribute names, -1 = ""
  int32_t track = -1;     // tracking: index into Submission::track_ids
};

struct SampleBoxes {
  int sample = -1;  // index in the dataset's samples
  std::vector<SubmissionBox> boxes;
};

// The meta object: the devkit keeps it as it is (use_camera, use_lidar, use_radar, use_map,
// use_external are the documented keys); here, its entries as JSON scalars, in file order.
struct MetaEntry {
  std::string key;
  std::string json;  // the value's JSON text: true, false, null, a number or a string
};

struct Submission {
  SubmissionKind kind = SubmissionKind::kDetection;
  std::vector<MetaEntry> meta;
  // In file order (`results` first, then samples only in `visa_extra_results`); within a
  // sample, the boxes of `results` first, then those of `visa_extra_results`.
  std::vector<SampleBoxes> samples;
  std::vector<std::string> track_ids;  // tracking: distinct ids, in order of first appearance

  int64_t BoxCount() const;
};

// Reads and validates a submission file against the dataset's sample table; stops at the
// first error. `job` (optional, core/job_control.h) is told the MiB read; the read does not
// poll its stop request.
StatusOr<Submission> ReadSubmission(const std::string& path, SubmissionKind kind,
                                    const nuscenes::Dataset& dataset, JobControl* job = nullptr);

// Writes `s` in the canonical form: the keys in the order above, one box a line, numbers in
// their shortest round-trip form, so that reading a written file and writing it again gives
// the same bytes. A tracking file's boxes of the three classes outside the tracking benchmark
// go under `visa_extra_results`. Written to a temporary name, then renamed.
Status WriteSubmission(const Submission& s, const nuscenes::Dataset& dataset,
                       const std::string& path);

// The text WriteSubmission writes (for tests).
std::string SubmissionText(const Submission& s, const nuscenes::Dataset& dataset);

}  // namespace visa::tracks

#endif  // VISA_TRACKS_SUBMISSION_H_
