#include "trainer/visa_options.h"

#include <array>

namespace visa::trainer {
namespace {

constexpr std::array<std::string_view, 3> kFilterNames = {"same_class", "occupied", "none"};
constexpr std::array<std::string_view, 5> kPriorNames = {"vlm_audits", "hand_crafted_neighbours",
                                                         "gt_class_attributes", "dataset_confusion",
                                                         "random_confusion"};

}  // namespace

std::string_view LabelFilterName(LabelFilter f) { return kFilterNames[static_cast<int>(f)]; }

std::optional<LabelFilter> LabelFilterFromName(std::string_view name) {
  for (size_t i = 0; i < kFilterNames.size(); ++i) {
    if (kFilterNames[i] == name) return static_cast<LabelFilter>(i);
  }
  return std::nullopt;
}

std::string_view PriorName(Prior p) { return kPriorNames[static_cast<int>(p)]; }

std::optional<Prior> PriorFromName(std::string_view name) {
  for (size_t i = 0; i < kPriorNames.size(); ++i) {
    if (kPriorNames[i] == name) return static_cast<Prior>(i);
  }
  return std::nullopt;
}

std::string_view AttributeProjectionName(AttributeProjection p) {
  return p == AttributeProjection::kNormalized ? "normalized" : "raw";
}

std::optional<AttributeProjection> AttributeProjectionFromName(std::string_view name) {
  if (name == "normalized") return AttributeProjection::kNormalized;
  if (name == "raw") return AttributeProjection::kRaw;
  return std::nullopt;
}

}  // namespace visa::trainer
