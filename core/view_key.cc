#include "core/view_key.h"

namespace visa {
namespace {

constexpr std::string_view kSuffix = "#v";

}  // namespace

std::string ViewKey(std::string_view instance_key, int rank) {
  std::string key(instance_key);
  if (rank > 0) key += std::string(kSuffix) + std::to_string(rank);
  return key;
}

int ViewRankOfKey(std::string_view audit_key) {
  // One digit 1..kMaxViews-1 after "#v", at the very end, with something before it.
  if (audit_key.size() < kSuffix.size() + 2) return 0;
  const char digit = audit_key.back();
  if (digit < '1' || digit > '0' + (kMaxViews - 1)) return 0;
  if (audit_key.substr(audit_key.size() - 1 - kSuffix.size(), kSuffix.size()) != kSuffix) return 0;
  return digit - '0';
}

std::string_view InstanceKeyOfKey(std::string_view audit_key) {
  if (ViewRankOfKey(audit_key) == 0) return audit_key;
  return audit_key.substr(0, audit_key.size() - kSuffix.size() - 1);
}

Status CheckViewFields(const CropRecord& crop, std::string_view field_prefix) {
  const std::string p(field_prefix);
  if (crop.view_rank < 0 || crop.view_rank >= kMaxViews) {
    return Status::InvalidArgument(p + "view_rank: " + std::to_string(crop.view_rank) +
                                   " is outside [0, " + std::to_string(kMaxViews - 1) + "]");
  }
  if (crop.view_rank == 0) {
    if (!crop.instance_key.empty()) {
      return Status::InvalidArgument(p + "instance_key: '" + crop.instance_key +
                                     "' given for view_rank 0 (view 0 is the instance's own key;"
                                     " set view_rank for a further view)");
    }
    if (ViewRankOfKey(crop.audit_key) != 0) {
      return Status::InvalidArgument(
          p + "audit_key: '" + crop.audit_key + "' ends in a view suffix (#v1..#v" +
          std::to_string(kMaxViews - 1) + ") but view_rank is 0; give view_rank and instance_key");
    }
    return Status::Ok();
  }
  if (crop.instance_key.empty()) {
    return Status::InvalidArgument(p + "instance_key: empty for view_rank " +
                                   std::to_string(crop.view_rank) +
                                   " (a further view names its instance's audit key)");
  }
  if (ViewRankOfKey(crop.instance_key) != 0) {
    return Status::InvalidArgument(p + "instance_key: '" + crop.instance_key +
                                   "' is itself a view key");
  }
  const std::string want = ViewKey(crop.instance_key, crop.view_rank);
  if (crop.audit_key != want) {
    return Status::InvalidArgument(p + "audit_key: '" + crop.audit_key + "' should be '" + want +
                                   "' for view_rank " + std::to_string(crop.view_rank) +
                                   " of instance '" + crop.instance_key + "'");
  }
  return Status::Ok();
}

}  // namespace visa
