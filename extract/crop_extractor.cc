#include "extract/crop_extractor.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>  // the flags; the codecs through imaging/image_codec.h
#include <opencv2/imgproc.hpp>
#include <set>
#include <thread>

#include "core/image_header.h"
#include "core/mutex.h"
#include "core/pixel_budget.h"
#include "core/record_json.h"
#include "core/shard.h"
#include "fileio/regular_file.h"
#include "imaging/image_codec.h"

namespace visa::extract {
namespace {

namespace fs = std::filesystem;

// A camera image of nuScenes is 1600x900, a few hundred KB.
constexpr int64_t kMaxSourceImageBytes = 64 << 20;

// The source image, decoded only once its header says the size its sample_data says (a
// header claiming 30000x30000 is refused before a pixel is allocated). INVALID_ARGUMENT /
// NOT_FOUND naming the file.
StatusOr<cv::Mat> ReadSourceImage(const std::string& src, int width, int height) {
  StatusOr<std::string> bytes = fileio::ReadRegularFile(src, kMaxSourceImageBytes);
  if (!bytes.ok()) return bytes.status();
  StatusOr<ImageHeader> h = ReadImageHeader(*bytes);
  if (!h.ok()) return Status::InvalidArgument(src + ": " + h.status().message());
  if (h->width != width || h->height != height) {
    return Status::InvalidArgument(src + " is " + std::to_string(h->width) + "x" +
                                   std::to_string(h->height) +
                                   " by its header, its sample_data "
                                   "says " +
                                   std::to_string(width) + "x" + std::to_string(height));
  }
  const cv::Mat raw(1, static_cast<int>(bytes->size()), CV_8U, bytes->data());
  cv::Mat img = imaging::Decode(raw, cv::IMREAD_COLOR);
  if (img.empty()) return Status::InvalidArgument("cannot decode image " + src);
  if (img.cols != width || img.rows != height) {
    return Status::InvalidArgument(src + " decodes to " + std::to_string(img.cols) + "x" +
                                   std::to_string(img.rows) + ", its sample_data says " +
                                   std::to_string(width) + "x" + std::to_string(height));
  }
  return img;
}

Status WriteAtomically(const std::string& path, const std::vector<uchar>& bytes) {
  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return Status::Internal("cannot write " + tmp);
  bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  ok = std::fclose(f) == 0 && ok;
  std::error_code ec;
  if (ok) fs::rename(tmp, path, ec);
  if (!ok || ec) return Status::Internal("cannot write " + path);
  return Status::Ok();
}

}  // namespace

std::string CropPath(const std::string& audit_key) {
  std::string name = audit_key;
  for (char& c : name) {
    if (c == '/' || c == '\\' || c == '#') c = '_';
  }
  return "crops/" + name + ".jpg";
}

StatusOr<ExtractStats> ExtractCrops(const nuscenes::Dataset& ds,
                                    const std::vector<nuscenes::PlannedCrop>& plan,
                                    const ExtractOptions& o, JobControl* job) {
  if (o.threads < 1) return Status::InvalidArgument("--threads must be at least 1");
  if (o.jpeg_quality < 1 || o.jpeg_quality > 100) {
    return Status::InvalidArgument("--jpeg-quality must be in 1..100");
  }
  if (o.max_crop_pixels < 0) return Status::InvalidArgument("--max-crop-pixels must be >= 0");
  std::error_code ec;
  fs::create_directories(fs::path(o.out) / "crops", ec);
  if (ec) return Status::Internal("cannot create " + o.out + "/crops: " + ec.message());
  const std::string manifest = o.out + "/manifest.jsonl";
  size_t good = 0;
  StatusOr<std::vector<CropRecord>> done = ReadManifest(manifest, &good);
  if (!done.ok()) return done.status();
  if (fs::exists(manifest) && fs::file_size(manifest) != good) fs::resize_file(manifest, good);
  // A last record written without its newline (by hand, or cut short right after its '}') is
  // kept: it gets its newline before anything is appended.
  bool needs_newline = false;
  if (good > 0) {
    std::ifstream last(manifest, std::ios::binary);
    last.seekg(static_cast<std::streamoff>(good) - 1);
    needs_newline = last.get() != '\n';
  }
  std::set<std::string> have;
  for (const CropRecord& r : *done) {
    if (fs::exists(fs::path(o.out) / r.image_path)) have.insert(r.audit_key);
  }
  ExtractStats stats;
  stats.planned = static_cast<int64_t>(plan.size());
  // Group what is left by source image.
  std::map<int, std::vector<const nuscenes::PlannedCrop*>> groups;
  for (const nuscenes::PlannedCrop& p : plan) {
    if (have.count(p.record.audit_key)) {
      ++stats.skipped;
    } else {
      groups[p.sample_data].push_back(&p);
    }
  }
  if (job) job->SetTotal(stats.planned);
  if (job) job->Set(stats.skipped);
  std::vector<std::pair<int, std::vector<const nuscenes::PlannedCrop*>>> work(groups.begin(),
                                                                              groups.end());
  FILE* mf = std::fopen(manifest.c_str(), "ab");
  if (mf == nullptr) return Status::Internal("cannot write " + manifest);
  if (needs_newline && std::fputc('\n', mf) == EOF) {
    std::fclose(mf);
    return Status::Internal("cannot write " + manifest);
  }
  // What the workers share (beside the atomics): the manifest file's appends and these.
  struct Shared {
    Mutex mu;
    Status first_error VISA_GUARDED_BY(mu);
    int64_t skipped_views VISA_GUARDED_BY(mu) = 0;
    int64_t skipped_view_crops VISA_GUARDED_BY(mu) = 0;
    std::vector<std::string> warnings VISA_GUARDED_BY(mu);
  } shared;
  std::atomic<size_t> next{0};
  std::atomic<bool> stop{false}, interrupted{false};
  std::atomic<int64_t> written{0}, images{0};
  auto worker = [&]() {
    std::vector<uchar> jpeg;
    cv::Mat resized;
    for (size_t i; !stop && (i = next++) < work.size();) {
      if (StopRequested(job)) {
        interrupted = true;
        stop = true;
        break;
      }
      const nuscenes::SampleData& sd = ds.data(work[i].first);
      const std::string src = ds.dataroot() + "/" + sd.filename;
      Status err;
      StatusOr<cv::Mat> source = ReadSourceImage(src, sd.width, sd.height);
      if (!source.ok()) {
        // One bad or missing camera image costs its own view, never the run.
        const int64_t n = static_cast<int64_t>(work[i].second.size());
        MutexLock lock(&shared.mu);
        ++shared.skipped_views;
        shared.skipped_view_crops += n;
        shared.warnings.push_back("skipped the view " + sd.filename + " (" + std::to_string(n) +
                                  " crops): " + source.status().message());
        if (job) job->Add(n);
        continue;
      }
      const cv::Mat& img = *source;
      ++images;
      std::string lines;
      for (const nuscenes::PlannedCrop* p : work[i].second) {
        if (!err.ok()) break;
        CropRecord r = p->record;
        const Box2D& b = r.padded_box;
        cv::Rect roi(static_cast<int>(b.x0), static_cast<int>(b.y0), r.crop_width, r.crop_height);
        roi &= cv::Rect(0, 0, img.cols, img.rows);
        if (roi.width <= 0 || roi.height <= 0) {
          err = Status::Internal("cannot encode the crop of " + r.audit_key);
          break;
        }
        cv::Mat crop = img(roi);
        const PixelSize fit = FitPixelBudget(roi.width, roi.height, o.max_crop_pixels);
        if (fit.width != roi.width || fit.height != roi.height) {
          cv::resize(img(roi), resized, cv::Size(fit.width, fit.height), 0, 0, cv::INTER_AREA);
          crop = resized;
        }
        if (!imaging::Encode(".jpg", crop, jpeg, {cv::IMWRITE_JPEG_QUALITY, o.jpeg_quality})) {
          err = Status::Internal("cannot encode the crop of " + r.audit_key);
          break;
        }
        r.crop_width = crop.cols;
        r.crop_height = crop.rows;
        r.image_path = CropPath(r.audit_key);
        r.image_hash = Hex64(
            Fnv1a64(std::string_view(reinterpret_cast<const char*>(jpeg.data()), jpeg.size())));
        err = WriteAtomically(o.out + "/" + r.image_path, jpeg);
        if (!err.ok()) break;
        lines += CropRecordToJsonLine(r);
        lines += '\n';
      }
      MutexLock lock(&shared.mu);
      if (!lines.empty()) {
        const size_t n = std::count(lines.begin(), lines.end(), '\n');
        if (std::fwrite(lines.data(), 1, lines.size(), mf) != lines.size() ||
            std::fflush(mf) != 0) {
          err = Status::Internal("cannot append to " + manifest);
        } else {
          written += static_cast<int64_t>(n);
          if (job) job->Add(static_cast<int64_t>(n));
        }
      }
      if (!err.ok()) {
        if (shared.first_error.ok()) shared.first_error = err;
        stop = true;
      }
    }
  };
  std::vector<std::thread> pool;
  const int n = std::min<int>(o.threads, std::max<size_t>(1, work.size()));
  for (int t = 0; t < n; ++t) pool.emplace_back(worker);
  for (std::thread& t : pool) t.join();
  const bool closed = std::fclose(mf) == 0;
  stats.written = written;
  stats.images = images;
  stats.interrupted = interrupted;
  MutexLock lock(&shared.mu);  // the workers have ended: for the analysis, not for them
  stats.skipped_views = shared.skipped_views;
  stats.skipped_view_crops = shared.skipped_view_crops;
  std::sort(shared.warnings.begin(), shared.warnings.end());
  stats.warnings = std::move(shared.warnings);
  if (!shared.first_error.ok()) return shared.first_error;
  if (!closed) return Status::Internal("cannot write " + manifest);
  return stats;
}

}  // namespace visa::extract
