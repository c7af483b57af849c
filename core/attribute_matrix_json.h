// The class->attribute matrix M as JSON, so a user can override the default of core/taxonomy.h from
// a file (core does no I/O: the caller reads the file and passes its text).
//
// The format: an object with each of the 10 object classes exactly once, each a list of the
// canonical attribute keys that hold for it (the other attributes are false):
//   {"barrier": ["traffic_control_object", "static_obstacle"],
//    "bicycle": ["two_wheeler", "vulnerable_road_user", "thin_vertical_object"], ...,
//    "truck": ["vehicle_like", "large_vehicle", "long_body", "box_shaped_object"]}
//
//   StatusOr<AttributeMatrix> m = AttributeMatrixFromJsonText(file_text);
//   if (!m.ok()) return m.status();   // e.g. "attribute matrix: class 'lorry' is not one of ..."
//
// Errors (INVALID_ARGUMENT, message starting "attribute matrix: "): not JSON, not an object, an
// unknown or repeated class, a missing class, a value that is not a list, an unknown or repeated
// attribute key. Thread safety: pure functions.
#ifndef VISA_CORE_ATTRIBUTE_MATRIX_JSON_H_
#define VISA_CORE_ATTRIBUTE_MATRIX_JSON_H_

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "core/status.h"
#include "core/taxonomy.h"

namespace visa {

StatusOr<AttributeMatrix> AttributeMatrixFromJsonText(std::string_view text);
StatusOr<AttributeMatrix> AttributeMatrixFromJson(const nlohmann::json& j);

// The format above, classes and attributes in the fixed order.
nlohmann::json AttributeMatrixToJson(const AttributeMatrix& m);

}  // namespace visa

#endif  // VISA_CORE_ATTRIBUTE_MATRIX_JSON_H_
