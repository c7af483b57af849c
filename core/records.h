// The records several components share: the crop record (what extraction produces and the
// queue holds), the canonical audit (what canonicalization produces from a model answer), and
// the audit record (a bank row and a JSONL line: the same fields). Field list: docs/audit_model.md.
//
// A field that the model did not give usably is "unknown" (std::nullopt), never a default
// value: a trainer must be able to tell "false" from "not said".
//
// JSON forms are in core/record_json.h. Thread safety: plain values.
#ifndef VISA_CORE_RECORDS_H_
#define VISA_CORE_RECORDS_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/taxonomy.h"

namespace visa {

// An axis-aligned pixel box [x0, x1] x [y0, y1] in image coordinates.
struct Box2D {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  double width() const { return x1 - x0; }
  double height() const { return y1 - y0; }
  friend bool operator==(const Box2D&, const Box2D&) = default;
};

// One crop of one object, as extraction writes it into the manifest (JSONL, one per line).
struct CropRecord {
  // Audit key: the instance token; when there is none, "<scene_token>/<frame_index>/<box_index>".
  std::string audit_key;
  std::string instance_token;    // "" when the dataset has none
  std::string annotation_token;  // the sample_annotation token of the chosen frame
  std::string scene_token;
  std::string scene_name;
  std::string sample_token;
  int frame_index = -1;       // index of the sample within its scene
  int box_index = -1;         // index of the box within its sample
  std::string camera;         // "CAM_FRONT", ...
  std::string category_name;  // nuScenes category, e.g. "vehicle.bus.rigid"
  // Object class of the annotation: diagnostics only, never sent to the VLM.
  std::optional<ObjectClass> annotation_class;
  Box2D tight_box;              // devkit tight box in the source image
  Box2D padded_box;             // after 10% / >= 8 px padding and clipping
  double depth = 0;             // box center depth in the camera frame, metres
  double visibility_ratio = 1;  // share of the tight box not covered by nearer boxes
  bool occluded = false;        // visibility_ratio below the threshold (0.3)
  int lidar_points = 0;
  std::string visibility_token;             // nuScenes "1".."4", or ""
  int source_width = 0, source_height = 0;  // the camera image
  int crop_width = 0, crop_height = 0;      // the saved crop
  std::string image_path;                   // crop file, relative to the manifest's directory
  std::string image_hash;                   // 16 hex digits: Fnv1a64 of the JPEG bytes
  // Views (core/view_key.h): 0 = the track's first view (the paper's crop, keyed by the
  // instance); k >= 1 = its k-th next-best view, keyed ViewKey(instance_key, k).
  int view_rank = 0;
  std::string instance_key;  // "" for view 0; the instance's audit key for a view k >= 1
  // Queue order: larger is leased first; equal priorities in enqueue order.
  int priority = 0;
  friend bool operator==(const CropRecord&, const CropRecord&) = default;
};

struct Confusion {
  ObjectClass cls = ObjectClass::kBarrier;
  double confidence = 0;  // in [0, 1]
  friend bool operator==(const Confusion&, const Confusion&) = default;
};

// The audit tuple of the paper, with validity per field (nullopt = invalid or missing).
struct CanonicalAudit {
  std::optional<ObjectClass> cls;                    // nuScenes_class
  std::optional<double> confidence;                  // class_confidence q, [0,1]
  std::optional<std::vector<Confusion>> confusions;  // C: <= 3, no duplicates, not cls
  std::optional<std::string> subtype;
  std::optional<std::array<bool, kNumAttributes>> attributes;  // u, in Attribute order
  std::optional<double> motion_likelihood;                     // [0,1]
  std::optional<Visibility> visibility;
  std::optional<double> reliability;  // visual_reliability r, [0,1]
  std::optional<std::string> reason;
  friend bool operator==(const CanonicalAudit&, const CanonicalAudit&) = default;
};

enum class AuditStatus : uint8_t {
  kValid = 0,     // every field usable as given
  kRepaired = 1,  // usable after the repairs listed
  kInvalid = 2,   // the answer could not be used (reason in `error`, raw text kept)
  kFailed = 3,    // no answer: the endpoint failed permanently (reason in `error`)
};
std::string_view AuditStatusName(AuditStatus s);  // "valid", "repaired", "invalid", "failed"
std::optional<AuditStatus> AuditStatusFromName(std::string_view name);

// One bank row / one JSONL line.
struct AuditRecord {
  CropRecord crop;
  CanonicalAudit audit;
  AuditStatus status = AuditStatus::kInvalid;
  std::vector<std::string> repairs;  // e.g. "class 'Construction Vehicle' -> construction_vehicle"
  std::string error;                 // why invalid or failed; "" otherwise
  std::string raw_response;          // the model's text, always kept
  std::string finish_reason;         // "stop", "length", ...
  std::string model;
  std::string prompt_version;
  std::string endpoint;  // base URL that answered (never with credentials)
  int attempts = 0;
  double latency_ms = 0;  // of the successful (last) attempt
  int prompt_tokens = 0;
  int completion_tokens = 0;
  int64_t created_unix_ms = 0;    // when the crop was first queued
  int64_t completed_unix_ms = 0;  // when this audit was committed

  const std::string& key() const { return crop.audit_key; }
  friend bool operator==(const AuditRecord&, const AuditRecord&) = default;
};

// The audit key of a box without an instance token.
std::string FallbackAuditKey(const std::string& scene_token, int frame_index, int box_index);

}  // namespace visa

#endif  // VISA_CORE_RECORDS_H_
