#include "core/records.h"

#include <array>

namespace visa {

namespace {
constexpr std::array<std::string_view, 4> kStatusNames = {"valid", "repaired", "invalid", "failed"};
}  // namespace

std::string_view AuditStatusName(AuditStatus s) { return kStatusNames[static_cast<int>(s)]; }

std::optional<AuditStatus> AuditStatusFromName(std::string_view name) {
  for (size_t i = 0; i < kStatusNames.size(); ++i) {
    if (kStatusNames[i] == name) return static_cast<AuditStatus>(i);
  }
  return std::nullopt;
}

std::string FallbackAuditKey(const std::string& scene_token, int frame_index, int box_index) {
  return scene_token + "/" + std::to_string(frame_index) + "/" + std::to_string(box_index);
}

}  // namespace visa
