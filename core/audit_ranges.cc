#include "core/audit_ranges.h"

#include <cmath>
#include <sstream>
#include <string>

#include "core/utf8.h"

namespace visa {
namespace {

std::string FieldOf(std::string_view where, const std::string& field) {
  return where.empty() ? field : std::string(where) + "." + field;
}

Status UnitOrError(const std::optional<double>& v, std::string_view where, const char* field) {
  if (!v || (std::isfinite(*v) && *v >= 0 && *v <= 1)) return Status::Ok();
  std::ostringstream s;
  s << FieldOf(where, field) << ": " << *v << " is outside [0, 1]";
  return Status::InvalidArgument(s.str());
}

}  // namespace

Status CheckAuditRanges(const CanonicalAudit& a, std::string_view where) {
  VISA_RETURN_IF_ERROR(UnitOrError(a.confidence, where, "class_confidence"));
  VISA_RETURN_IF_ERROR(UnitOrError(a.motion_likelihood, where, "motion_likelihood"));
  VISA_RETURN_IF_ERROR(UnitOrError(a.reliability, where, "visual_reliability"));
  if (a.confusions) {
    if (a.confusions->size() > kMaxCanonicalConfusions) {
      return Status::InvalidArgument(FieldOf(where, "possible_confusions") + ": " +
                                     std::to_string(a.confusions->size()) + " entries, at most " +
                                     std::to_string(kMaxCanonicalConfusions));
    }
    for (size_t i = 0; i < a.confusions->size(); ++i) {
      const std::string field = "possible_confusions[" + std::to_string(i) + "]";
      const Confusion& c = (*a.confusions)[i];
      VISA_RETURN_IF_ERROR(UnitOrError(c.confidence, where, (field + ".confidence").c_str()));
      for (size_t j = 0; j < i; ++j) {
        if ((*a.confusions)[j].cls == c.cls) {
          return Status::InvalidArgument(FieldOf(where, field + ".class") + ": the class of " +
                                         "possible_confusions[" + std::to_string(j) + "] again");
        }
      }
    }
  }
  if (a.subtype && !IsValidUtf8(*a.subtype)) {
    return Status::InvalidArgument(FieldOf(where, "subtype") + ": not valid UTF-8");
  }
  if (a.reason && !IsValidUtf8(*a.reason)) {
    return Status::InvalidArgument(FieldOf(where, "reason") + ": not valid UTF-8");
  }
  return Status::Ok();
}

}  // namespace visa
