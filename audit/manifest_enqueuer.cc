#include "audit/manifest_enqueuer.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <thread>

#include "core/record_json.h"
#include "core/shard.h"
#include "fileio/regular_file.h"

namespace visa::audit {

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
                                   EnqueueOptions options, JobControl* job,
                                   std::function<void(std::string_view)> warn)
    : bank_(bank),
      manifest_(std::move(manifest_path)),
      dir_(std::filesystem::path(manifest_).parent_path().string()),
      options_(std::move(options)),
      job_(job),
      warn_(std::move(warn)) {}

Status ManifestEnqueuer::Add(CropRecord crop, int64_t line) {
  if (ShardOfAuditKey(crop.audit_key, options_.shard_count) == options_.shard_index) {
    ++ours_;
    pending_.push_back({std::move(crop), line});
    if (pending_.size() >= options_.batch) VISA_RETURN_IF_ERROR(Flush());
  }
  if (StopRequested(job_)) return Status::Cancelled("interrupted while enqueueing");
  return Status::Ok();
}

namespace {

// What reading and checking one crop's file gave: its bytes, or why it cannot be read (an
// error of the run), or why its image is refused (a rejected crop).
struct CheckedCrop {
  StatusOr<std::string> jpeg = std::string();
  Status image;
};

int CheckThreads(int asked, size_t n) {
  int t = asked > 0 ? asked : static_cast<int>(std::min(8u, std::thread::hardware_concurrency()));
  // A thread is worth starting for a few dozen checks, not for one.
  return std::clamp(static_cast<int>(n / 32), 1, std::max(t, 1));
}

}  // namespace

Status ManifestEnqueuer::Flush() {
  if (pending_.empty()) return Status::Ok();
  std::vector<CheckedCrop> checked(pending_.size());
  // Only a regular file within the image limit is read (image_path is relative: the manifest
  // reader checked it), and it is checked before it can reach the VLM.
  auto check = [&](size_t i) {
    const CropRecord& crop = pending_[i].crop;
    checked[i].jpeg = fileio::ReadRegularFile(
        (std::filesystem::path(dir_) / crop.image_path).string(), options_.limits.max_image_bytes);
    if (checked[i].jpeg.ok()) {
      checked[i].image = ValidateCropImage(*checked[i].jpeg, options_.limits, "image");
    }
  };
  const int threads = CheckThreads(options_.check_threads, pending_.size());
  std::atomic<size_t> next{0};
  auto work = [&] {
    for (size_t i; (i = next.fetch_add(1)) < pending_.size();) check(i);
  };
  std::vector<std::thread> helpers;
  for (int t = 1; t < threads; ++t) helpers.emplace_back(work);
  work();
  for (std::thread& t : helpers) t.join();

  std::vector<storage::CropToEnqueue> batch;
  for (size_t i = 0; i < pending_.size(); ++i) {
    Pending& p = pending_[i];
    if (!checked[i].jpeg.ok()) {
      Status s = checked[i].jpeg.status().WithContext(manifest_ + ":" + std::to_string(p.line));
      pending_.clear();
      return s;
    }
    if (!checked[i].image.ok()) {
      ++rejected_;
      warn_(manifest_ + ":" + std::to_string(p.line) + ": crop " + p.crop.audit_key +
            " rejected: " + checked[i].image.message());
      continue;
    }
    batch.push_back({std::move(p.crop), std::move(checked[i].jpeg).value(),
                     /*store_image=*/false});
  }
  const auto queued = static_cast<int64_t>(pending_.size());
  pending_.clear();
  if (!batch.empty()) {
    StatusOr<std::vector<storage::EnqueueResult>> r = bank_->Enqueue(batch, /*replace=*/false);
    if (!r.ok()) return r.status();
    for (size_t i = 0; i < r->size(); ++i) {
      if ((*r)[i].outcome == storage::EnqueueOutcome::kRejected) {
        ++rejected_;
        warn_("crop " + batch[i].crop.audit_key + " rejected: " + (*r)[i].status.message());
      }
    }
  }
  if (job_) job_->Add(queued);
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

}  // namespace visa::audit
