// Streams the elements of a top-level JSON array from a file without holding the file in
// memory: the file is read in chunks and each element's text is handed to a callback, with at
// least kJsonElementPadding readable bytes after it (what simdjson needs to parse it in place).
// Memory stays at about two chunks whatever the file size (a nuScenes trainval
// sample_annotation.json is several hundred MB).
//
//   Status s = StreamJsonArray(path, [&](std::string_view element) -> Status { ... });
//
// Errors: NOT_FOUND when the file cannot be opened; INVALID_ARGUMENT naming the file and the
// byte offset when it is not a JSON array of objects (or ends early); a callback's error is
// returned as is, with the element's index as context. Thread safety: none needed (no state).
#ifndef VISA_NUSCENES_JSON_ARRAY_STREAM_H_
#define VISA_NUSCENES_JSON_ARRAY_STREAM_H_

#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

#include "core/status.h"

namespace visa::nuscenes {

inline constexpr size_t kJsonElementPadding = 64;  // == SIMDJSON_PADDING

Status StreamJsonArray(const std::string& path,
                       const std::function<Status(std::string_view element)>& on_element,
                       size_t chunk_bytes = 4 << 20);

}  // namespace visa::nuscenes

#endif  // VISA_NUSCENES_JSON_ARRAY_STREAM_H_
