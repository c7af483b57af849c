// VisaOptions as JSON, for `visa loss` and for configuration files: one key per field with the
// field's name ("lambda_tax", "use_graph", "label_filter": "same_class", "prior":
// "dataset_confusion", "object_channels": [1, ..., 10], "attribute_matrix": {"bus":
// ["vehicle_like", ...], ...}). Absent keys keep their defaults.
//
//   StatusOr<VisaOptions> o = VisaOptionsFromJson(j);   // unknown key -> INVALID_ARGUMENT
//
// Thread safety: pure functions.
#ifndef VISA_TRAINER_VISA_OPTIONS_JSON_H_
#define VISA_TRAINER_VISA_OPTIONS_JSON_H_

#include <nlohmann/json.hpp>

#include "core/status.h"
#include "trainer/visa_options.h"

namespace visa::trainer {

// Errors name the key ("options.lambda_tax: expected a number").
StatusOr<VisaOptions> VisaOptionsFromJson(const nlohmann::json& j,
                                          const VisaOptions& defaults = VisaOptions());
nlohmann::json VisaOptionsToJson(const VisaOptions& o);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_VISA_OPTIONS_JSON_H_
