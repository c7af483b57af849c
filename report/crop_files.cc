#include "report/crop_files.h"

#include "fileio/regular_file.h"

namespace visa::report {

namespace {

// The path made absolute and normal; the path as given when the file system cannot say.
std::filesystem::path Canonical(const std::filesystem::path& p) {
  std::error_code ec;
  std::filesystem::path c = std::filesystem::weakly_canonical(p, ec);
  return ec ? p.lexically_normal() : c;
}

}  // namespace

CropFiles::CropFiles(const std::string& dir) : root_(Canonical(dir)) {}

CropLoader CropFiles::Loader() {
  return [this](const AuditRecord& r) -> StatusOr<std::string> {
    const std::filesystem::path p = Canonical(root_ / r.crop.image_path);
    auto rel = p.lexically_relative(root_);
    if (r.crop.image_path.empty() || rel.empty() || *rel.begin() == "..") {
      return Status::InvalidArgument("image path leaves the crops directory: " + r.crop.image_path);
    }
    StatusOr<std::string> bytes = fileio::ReadRegularFile(p.string(), kMaxCropFileBytes);
    if (!bytes.ok() && first_missing_.empty()) first_missing_ = p.string();
    return bytes;
  };
}

}  // namespace visa::report
