// `visa audit`'s way into the queue: the crops of a manifest (read by the caller, record by
// record) whose key falls in shard i of N are queued in the bank in batches, each image read
// from the manifest's directory (a regular file of at most limits.max_image_bytes,
// fileio/regular_file.h) and checked as `visa serve` checks a submitted one (audit/limits.h)
// before it can reach the VLM. The crops are file-backed (storage::CropToEnqueue::store_image
// false): the bank keeps their records and hashes, not their bytes; the worker reads each file
// again when it sends the crop (ReadQueuedCropFile, through WorkerOptions::read_image).
//
//   ManifestEnqueuer q(bank, manifest_path, {.shard_index = 3, .shard_count = 16}, &progress,
//   warn); for each record r at line n: VISA_RETURN_IF_ERROR(q.Add(std::move(r), n));
//   StatusOr<int64_t> ours = q.Finish();  // crops of the shard
//
// The files of a batch are read and checked on EnqueueOptions::check_threads threads (the
// check, a full entropy decode, is most of the intake's CPU); the outcomes are reported and
// queued in manifest order, so the output does not depend on the thread count.
//
// A crop whose image fails the check, or that the bank rejects (a key queued with another
// image), is reported through `warn` ("crop <key> rejected: <why>") and counted; Finish then
// fails with INVALID_ARGUMENT saying how many. An image that cannot be read is an error naming
// manifest:line (the first such line of its batch; nothing of that batch is queued); bank
// errors pass through.
//
// The job (core/job_control.h; nullptr: none) is told the crops queued after each batch, and
// its stop request is polled after every record Add takes (ours or not): a stop makes Add
// return CANCELLED "interrupted while enqueueing" (the batches queued so far stay; the record
// just added waits in the next batch, which Finish would queue).
//
// Ownership: borrows the bank and the job (may be null) for its lifetime. Thread safety: one thread
// calls Add and Finish (the check threads are internal, joined before each batch is queued).
#ifndef VISA_AUDIT_MANIFEST_ENQUEUER_H_
#define VISA_AUDIT_MANIFEST_ENQUEUER_H_

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "audit/limits.h"
#include "core/job_control.h"
#include "core/records.h"
#include "core/status.h"
#include "storage/bank.h"

namespace visa::audit {

// The bytes of a file-backed crop, read again from `dir`/crop.image_path when it is sent:
// a regular file of at most max_bytes whose hash is still the crop's image_hash (the bytes
// the intake checked). FAILED_PRECONDITION naming the key and the file when it is missing,
// unreadable or changed since it was queued, saying what to do. A function of its arguments.
StatusOr<std::string> ReadQueuedCropFile(const std::string& dir, const CropRecord& crop,
                                         int64_t max_bytes);
// The reader of the crops a ManifestEnqueuer of `manifest_path` queued, for
// WorkerOptions::read_image: ReadQueuedCropFile under the manifest's directory.
std::function<StatusOr<std::string>(const CropRecord&)> QueuedCropReader(
    const std::string& manifest_path, const Limits& limits = {});

struct EnqueueOptions {
  uint32_t shard_index = 0, shard_count = 1;  // only the crops whose key falls in this shard
  Limits limits;
  size_t batch = 256;  // crops per bank transaction
  // Threads that read and check a batch's files; 0 = the machine's cores (at most 8).
  int check_threads = 0;
};

class ManifestEnqueuer {
 public:
  ManifestEnqueuer(storage::Bank* bank, std::string manifest_path, EnqueueOptions options,
                   JobControl* job, std::function<void(std::string_view)> warn);
  ManifestEnqueuer(const ManifestEnqueuer&) = delete;
  ManifestEnqueuer& operator=(const ManifestEnqueuer&) = delete;

  // One record of the manifest, `line` its line number (for messages). CANCELLED once the
  // job asks to stop.
  Status Add(CropRecord crop, int64_t line);
  // Queues what is left; returns how many crops of the manifest fall in the shard.
  StatusOr<int64_t> Finish();

 private:
  struct Pending {
    CropRecord crop;
    int64_t line;
  };
  Status Flush();

  storage::Bank* const bank_;
  const std::string manifest_;
  const std::string dir_;  // the manifest's directory: image paths are relative to it
  const EnqueueOptions options_;
  JobControl* const job_;
  const std::function<void(std::string_view)> warn_;
  std::vector<Pending> pending_;  // read and checked at the next Flush
  int64_t ours_ = 0, rejected_ = 0;
};

}  // namespace visa::audit

#endif  // VISA_AUDIT_MANIFEST_ENQUEUER_H_
