// A protobuf message as plain JSON for `--json` output: every field by its proto name, defaults
// included (a count of 0 is printed, not left out), integers as JSON numbers (protobuf's own
// JSON mapping writes int64 as strings), enums by name, nested and repeated messages as objects
// and arrays.
//
//   std::cout << MessageToJson(progress).dump(2) << "\n";
#ifndef VISA_APP_MESSAGE_JSON_H_
#define VISA_APP_MESSAGE_JSON_H_

#include <google/protobuf/message.h>

#include <nlohmann/json.hpp>

namespace visa::app {

nlohmann::json MessageToJson(const google::protobuf::Message& m);

}  // namespace visa::app

#endif  // VISA_APP_MESSAGE_JSON_H_
