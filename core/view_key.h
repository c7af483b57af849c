// The views of an instance. An instance (one track) may be cropped from up to kMaxViews views,
// ranked by extraction (extract/): view 0 is the paper's crop and keeps the instance's audit key;
// view k >= 1 has the key "<instance key>#v<k>" and names its instance in
// CropRecord::instance_key. Every view of an instance lives in the instance's shard
// (core/shard.h ShardOfAuditKey), so the bank chooses among them in one transaction.
//
//   ViewKey("e93e98b6", 2)            -> "e93e98b6#v2"
//   InstanceKeyOfKey("e93e98b6#v2")   -> "e93e98b6"
//   InstanceKeyOfKey("e93e98b6")      -> "e93e98b6"
//
// Thread safety: pure functions.
#ifndef VISA_CORE_VIEW_KEY_H_
#define VISA_CORE_VIEW_KEY_H_

#include <string>
#include <string_view>

#include "core/records.h"
#include "core/status.h"

namespace visa {

// Views per instance: ranks 0 .. kMaxViews - 1.
inline constexpr int kMaxViews = 8;

// The audit key of view `rank` (0 <= rank < kMaxViews) of the instance `instance_key`.
std::string ViewKey(std::string_view instance_key, int rank);

// The view rank a key's suffix names ("#v1" .. "#v7", no leading zero); 0 without a suffix.
int ViewRankOfKey(std::string_view audit_key);

// The instance's key of an audit key: the key without its view suffix.
std::string_view InstanceKeyOfKey(std::string_view audit_key);

// The instance's key of a crop: instance_key for a view k >= 1, audit_key for view 0.
inline const std::string& InstanceKeyOf(const CropRecord& crop) {
  return crop.view_rank > 0 ? crop.instance_key : crop.audit_key;
}

// Whether a crop's view fields agree: view_rank in [0, kMaxViews); view 0 has an empty
// instance_key and a key without a view suffix; view k has a non-empty instance_key and
// audit_key == ViewKey(instance_key, k). INVALID_ARGUMENT naming the field (prefixed by
// `field_prefix`, e.g. "crops[3].") otherwise.
Status CheckViewFields(const CropRecord& crop, std::string_view field_prefix = "");

}  // namespace visa

#endif  // VISA_CORE_VIEW_KEY_H_
