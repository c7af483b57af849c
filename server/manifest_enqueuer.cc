#include "server/manifest_enqueuer.h"

#include <filesystem>

#include "core/record_json.h"
#include "core/shard.h"
#include "fileio/regular_file.h"

namespace visa::server {

StatusOr<std::string> ReadQueuedCropFile(const std::string& dir, const CropRecord& crop,
                                         int64_t max_bytes) {
  const std::string path = (std::filesystem::path(dir) / crop.image_path).string();
  const std::string what = "crop " + crop.audit_key + ": image file " + path;
  StatusOr<std::string> bytes = fileio::ReadRegularFile(path, max_bytes);
  if (!bytes.ok()) {
    if (bytes.status().code() == StatusCode::kNotFound) {
      return Status::FailedPrecondition(what +
                                        " is missing (it was queued from it): restore it and rerun "
                                        "with --retry-failed");
    }
    return Status::FailedPrecondition(what + " cannot be read (" + bytes.status().message() +
                                      "): restore it and rerun with --retry-failed");
  }
  if (const std::string hash = Hex64(Fnv1a64(*bytes)); hash != crop.image_hash) {
    return Status::FailedPrecondition(
        what + " changed since it was queued (its hash is now " + hash + ", queued " +
        crop.image_hash +
        "): restore it and rerun with --retry-failed, or re-extract and "
        "audit into a new bank");
  }
  return bytes;
}

std::function<StatusOr<std::string>(const CropRecord&)> QueuedCropReader(
    const std::string& manifest_path, const Limits& limits) {
  return [dir = std::filesystem::path(manifest_path).parent_path().string(),
          max_bytes = limits.max_image_bytes](const CropRecord& crop) {
    return ReadQueuedCropFile(dir, crop, max_bytes);
  };
}

ManifestEnqueuer::ManifestEnqueuer(storage::Bank* bank, std::string manifest_path,
                                   EnqueueOptions options, ProgressSink* progress,
                                   std::function<void(std::string_view)> warn)
    : bank_(bank),
      manifest_(std::move(manifest_path)),
      dir_(std::filesystem::path(manifest_).parent_path().string()),
      options_(std::move(options)),
      progress_(progress),
      warn_(std::move(warn)) {}

Status ManifestEnqueuer::Add(CropRecord crop, int64_t line) {
  if (ShardOfAuditKey(crop.audit_key, options_.shard_count) != options_.shard_index)
    return Status::Ok();
  ++ours_;
  const std::string at = manifest_ + ":" + std::to_string(line);
  // Only a regular file within the image limit is read (image_path is relative: the manifest
  // reader checked it), and it is checked before it can reach the VLM.
  StatusOr<std::string> jpeg = fileio::ReadRegularFile(
      (std::filesystem::path(dir_) / crop.image_path).string(), options_.limits.max_image_bytes);
  if (!jpeg.ok()) return jpeg.status().WithContext(at);
  if (Status img = ValidateCropImage(*jpeg, options_.limits, "image"); !img.ok()) {
    ++rejected_;
    warn_(at + ": crop " + crop.audit_key + " rejected: " + img.message());
    return Status::Ok();
  }
  batch_.push_back({std::move(crop), std::move(jpeg).value(), /*store_image=*/false});
  if (batch_.size() >= options_.batch) return Flush();
  return Status::Ok();
}

Status ManifestEnqueuer::Flush() {
  if (batch_.empty()) return Status::Ok();
  StatusOr<std::vector<storage::EnqueueResult>> r = bank_->Enqueue(batch_, /*replace=*/false);
  if (!r.ok()) return r.status();
  for (size_t i = 0; i < r->size(); ++i) {
    if ((*r)[i].outcome == storage::EnqueueOutcome::kRejected) {
      ++rejected_;
      warn_("crop " + batch_[i].crop.audit_key + " rejected: " + (*r)[i].status.message());
    }
  }
  if (progress_) progress_->Add(static_cast<int64_t>(batch_.size()));
  batch_.clear();
  return Status::Ok();
}

StatusOr<int64_t> ManifestEnqueuer::Finish() {
  VISA_RETURN_IF_ERROR(Flush());
  if (rejected_ > 0) {
    return Status::InvalidArgument(std::to_string(rejected_) +
                                   " crops rejected (see above); nothing else was changed");
  }
  return ours_;
}

}  // namespace visa::server
