// Paths that come from input (a manifest's image_path, a table's sample_data filename, a scene
// name used as a directory) are resolved under a root the caller chose and must never leave it.
// The check is lexical (no file system access, so it also holds for files not yet written):
// the path must be non-empty, relative, free of NUL bytes and backslashes, and must not climb
// above the root with "..". Symbolic links inside the root are the operator's own and are
// followed as usual.
//
//   StatusOr<std::string> p = PathUnderRoot(dataroot, sd.filename, "sample_data.filename");
//   // INVALID_ARGUMENT "sample_data.filename: '../../etc/passwd' leaves its root ..."
//
// Thread safety: pure functions.
#ifndef VISA_CORE_RELATIVE_PATH_H_
#define VISA_CORE_RELATIVE_PATH_H_

#include <string>
#include <string_view>

#include "core/status.h"

namespace visa {

// OK when `relative` stays under any root; INVALID_ARGUMENT starting with `field` otherwise.
Status CheckRelativePath(std::string_view relative, std::string_view field);

// root + "/" + relative, after CheckRelativePath.
StatusOr<std::string> PathUnderRoot(std::string_view root, std::string_view relative,
                                    std::string_view field);

// One path component: non-empty, not "." or "..", no '/', '\\' or NUL (a scene name used as
// a directory name).
Status CheckPathComponent(std::string_view name, std::string_view field);

}  // namespace visa

#endif  // VISA_CORE_RELATIVE_PATH_H_
