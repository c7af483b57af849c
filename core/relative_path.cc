#include "core/relative_path.h"

namespace visa {
namespace {

// At most 80 bytes of the offending path, control bytes shown as '?'.
std::string Shown(std::string_view p) {
  std::string s(p.substr(0, 80));
  for (char& c : s) {
    if (static_cast<unsigned char>(c) < 0x20) c = '?';
  }
  return "'" + s + (p.size() > 80 ? "...'" : "'");
}

}  // namespace

Status CheckRelativePath(std::string_view relative, std::string_view field) {
  const std::string f(field);
  if (relative.empty()) return Status::InvalidArgument(f + ": empty path");
  if (relative.find('\0') != std::string_view::npos) {
    return Status::InvalidArgument(f + ": " + Shown(relative) + " contains a NUL byte");
  }
  if (relative.find('\\') != std::string_view::npos) {
    return Status::InvalidArgument(f + ": " + Shown(relative) + " contains a backslash");
  }
  if (relative.front() == '/') {
    return Status::InvalidArgument(f + ": " + Shown(relative) +
                                   " is absolute; it must be relative to its root");
  }
  // Walk the components: ".." may only undo a component seen before it.
  int depth = 0;
  size_t begin = 0;
  while (begin <= relative.size()) {
    size_t end = relative.find('/', begin);
    if (end == std::string_view::npos) end = relative.size();
    std::string_view part = relative.substr(begin, end - begin);
    if (part == "..") {
      if (--depth < 0) {
        return Status::InvalidArgument(f + ": " + Shown(relative) + " leaves its root ('..')");
      }
    } else if (!part.empty() && part != ".") {
      ++depth;
    }
    begin = end + 1;
  }
  if (depth == 0) return Status::InvalidArgument(f + ": " + Shown(relative) + " names its root");
  return Status::Ok();
}

StatusOr<std::string> PathUnderRoot(std::string_view root, std::string_view relative,
                                    std::string_view field) {
  VISA_RETURN_IF_ERROR(CheckRelativePath(relative, field));
  std::string out(root);
  if (!out.empty() && out.back() != '/') out += '/';
  out += relative;
  return out;
}

Status CheckPathComponent(std::string_view name, std::string_view field) {
  const std::string f(field);
  if (name.empty()) return Status::InvalidArgument(f + ": empty");
  if (name == "." || name == ".." ||
      name.find_first_of(std::string_view("/\\\0", 3)) != std::string_view::npos) {
    return Status::InvalidArgument(f + ": " + Shown(name) + " is not a plain file name");
  }
  return Status::Ok();
}

}  // namespace visa
