#include "report/gallery.h"

#include "report/gallery_html.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>  // the flags; the codecs through imaging/image_codec.h
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "imaging/image_codec.h"
#include "storage/bank_stats.h"

namespace visa::report {
namespace {

using gallery_html::ClassCell;
using gallery_html::Fixed;
using gallery_html::HtmlEscape;
using gallery_html::WriteCropThumbnail;

Status WritePng(const std::filesystem::path& path, const cv::Mat& img) {
  std::vector<uchar> buf;
  if (!imaging::Encode(".png", img, buf)) return Status::Internal("cannot encode " + path.string());
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  if (!f) return Status::Unavailable("cannot write " + path.string());
  return Status::Ok();
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale, cv::Scalar color,
          int thickness = 1) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, color, thickness, cv::LINE_AA);
}

// Rows: annotation class (10); columns: teacher class (10) + invalid.
constexpr int kConfusionCols = kNumObjectClasses + 1;
using ConfusionCounts = std::array<std::array<int, kConfusionCols>, kNumObjectClasses>;

void AddToConfusion(const AuditRecord& r, ConfusionCounts* m) {
  if (!r.crop.annotation_class) return;
  int col = r.audit.cls ? Index(*r.audit.cls) : kNumObjectClasses;
  ++(*m)[Index(*r.crop.annotation_class)][col];
}

cv::Mat DrawConfusion(const ConfusionCounts& m) {
  constexpr int kCols = kConfusionCols;
  int max_count = 1;
  for (const auto& row : m) {
    for (int v : row) max_count = std::max(max_count, v);
  }
  const int cell = 46, left = 150, top = 190;
  cv::Mat img(top + cell * kNumObjectClasses + 40, left + cell * kCols + 20, CV_8UC3,
              cv::Scalar(255, 255, 255));
  Text(img, "annotation class (rows) vs teacher class (columns)", {10, 22}, 0.5, {0, 0, 0});
  for (int c = 0; c < kCols; ++c) {
    std::string name =
        c < kNumObjectClasses ? std::string(ObjectClassName(ObjectClassAt(c))) : "invalid";
    cv::Mat label(cell, top - 40, CV_8UC3, cv::Scalar(255, 255, 255));
    Text(label, name, {2, cell / 2 + 5}, 0.42, {0, 0, 0});
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    rotated.copyTo(img(cv::Rect(left + c * cell, 35, rotated.cols, rotated.rows)));
  }
  for (int r = 0; r < kNumObjectClasses; ++r) {
    Text(img, std::string(ObjectClassName(ObjectClassAt(r))), {8, top + r * cell + cell / 2 + 5},
         0.42, {0, 0, 0});
    for (int c = 0; c < kCols; ++c) {
      double t = static_cast<double>(m[r][c]) / max_count;
      cv::Scalar fill(255 - 200 * t, 255 - 120 * t, 255 - 40 * t);  // BGR: white -> orange
      cv::Rect box(left + c * cell, top + r * cell, cell, cell);
      cv::rectangle(img, box, fill, cv::FILLED);
      cv::rectangle(img, box, r == c ? cv::Scalar(0, 0, 0) : cv::Scalar(210, 210, 210), 1);
      if (m[r][c] > 0) {
        Text(img, std::to_string(m[r][c]), {box.x + 4, box.y + cell / 2 + 5}, 0.4,
             t > 0.5 ? cv::Scalar(255, 255, 255) : cv::Scalar(0, 0, 0));
      }
    }
  }
  return img;
}

// Bars: agreement per reliability bin (the cells of `visa stats`); the count under each bar.
cv::Mat DrawReliability(const std::array<AgreementCell, kNumReliabilityBins>& bins) {
  const int w = 560, h = 360, left = 60, bottom = 300, plot_h = 240, bar = 80;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  Text(img, "top-1 agreement per reliability bin", {10, 22}, 0.5, {0, 0, 0});
  cv::line(img, {left, bottom}, {left + 5 * (bar + 10) + 10, bottom}, {0, 0, 0});
  cv::line(img, {left, bottom}, {left, bottom - plot_h}, {0, 0, 0});
  for (int t = 0; t <= 4; ++t) {
    int y = bottom - plot_h * t / 4;
    Text(img, Fixed(t * 0.25, 2), {10, y + 4}, 0.38, {0, 0, 0});
    cv::line(img, {left - 3, y}, {left, y}, {0, 0, 0});
  }
  // ReliabilityBinName's bins, shortened to fit under a bar.
  static const char* kBins[kNumReliabilityBins] = {"[0,.2)", "[.2,.4)", "[.4,.6)", "[.6,.8)",
                                                   "[.8,1]"};
  for (int b = 0; b < kNumReliabilityBins; ++b) {
    int x = left + 10 + b * (bar + 10);
    const int64_t n = bins[b].audits;
    double share = bins[b].top1_rate();
    int bh = static_cast<int>(share * plot_h);
    if (n > 0) {
      cv::rectangle(img, cv::Rect(x, bottom - bh, bar, bh), cv::Scalar(200, 130, 40), cv::FILLED);
      Text(img, Fixed(100 * share, 1) + "%", {x + 12, bottom - bh - 6}, 0.42, {0, 0, 0});
    }
    Text(img, kBins[b], {x + 10, bottom + 18}, 0.42, {0, 0, 0});
    Text(img, "n=" + std::to_string(n), {x + 10, bottom + 38}, 0.42, {90, 90, 90});
  }
  return img;
}

enum class Section { kDisagree, kInvalid, kAgree, kUnknown };

Section SectionOf(const AuditRecord& r) {
  if (r.status == AuditStatus::kInvalid || r.status == AuditStatus::kFailed) {
    return Section::kInvalid;
  }
  std::optional<bool> a = Agrees(r);
  if (!a) return Section::kUnknown;
  return *a ? Section::kAgree : Section::kDisagree;
}

struct SectionInfo {
  const char* id;
  const char* title;
  const char* what;
};

constexpr SectionInfo kSections[] = {
    {"disagree", "Disagreements",
     "the teacher's class differs from the annotation; the teacher's reason under each crop"},
    {"invalid", "Invalid audits", "no usable audit (invalid or failed); the error under each crop"},
    {"agree", "Agreements", "the teacher's class equals the annotation"},
    {"unknown", "Not comparable",
     "an audit without a class, or a crop without an annotation class"},
};

// One crop: the thumbnail (or "no image"), then in text, always visible: T and A lines, the
// key and the command that prints the audit; the reason (or error) when `why` is set.
void WriteCell(std::ostream& html, const AuditRecord& r, const std::string& thumb_src,
               const std::string& get_command, bool why) {
  const Section sec = SectionOf(r);
  html << "<figure class=\"cell " << kSections[static_cast<int>(sec)].id << "\">";
  if (thumb_src.empty()) {
    html << "<div class=\"noimg\">no image</div>";
  } else {
    html << "<img src=\"" << HtmlEscape(thumb_src) << "\" alt=\"crop " << HtmlEscape(r.key())
         << "\">";
  }
  html << "<figcaption><div class=\"t\">T " << ClassCell(r.audit.cls, "-") << " c "
       << (r.audit.confidence ? Fixed(*r.audit.confidence, 2) : "-") << " r "
       << (r.audit.reliability ? Fixed(*r.audit.reliability, 2) : "-") << "</div>"
       << "<div class=\"a\">A " << ClassCell(r.crop.annotation_class, "?") << " &middot; "
       << AuditStatusName(r.status) << "</div>";
  if (why) {
    const std::string text = r.audit.reason ? *r.audit.reason : r.error;
    if (!text.empty()) html << "<p class=\"why\">" << HtmlEscape(text) << "</p>";
  }
  html << "<code class=\"key\">" << HtmlEscape(r.key()) << "</code>"
       << "<code class=\"cmd\">visa get " << HtmlEscape(r.key());
  if (!get_command.empty()) html << " " << HtmlEscape(get_command);
  html << "</code></figcaption></figure>\n";
}

}  // namespace

std::optional<bool> Agrees(const AuditRecord& r) {
  if (!r.audit.cls || !r.crop.annotation_class) return std::nullopt;
  return *r.audit.cls == *r.crop.annotation_class;
}

bool Keeps(const AuditRecord& r, const GalleryOptions& o) {
  if (o.status && r.status != *o.status) return false;
  if (o.cls && r.audit.cls != o.cls && r.crop.annotation_class != o.cls) return false;
  if (o.disagree_only && Agrees(r) != std::optional<bool>(false)) return false;
  return true;
}

StatusOr<GallerySummary> WriteGallery(const std::vector<AuditRecord>& records,
                                      const CropLoader& loader, const std::string& out_dir,
                                      const GalleryOptions& o) {
  const RecordScan scan = [&records](const std::function<Status(const AuditRecord&)>& fn) {
    for (const AuditRecord& r : records) VISA_RETURN_IF_ERROR(fn(r));
    return Status::Ok();
  };
  return WriteGallery(scan, loader, out_dir, o);
}

StatusOr<GallerySummary> WriteGallery(const RecordScan& scan, const CropLoader& loader,
                                      const std::string& out_dir, const GalleryOptions& o) {
  if (o.thumb < 48 || o.thumb > 512) {
    return Status::InvalidArgument("thumbnail size must be in [48, 512], got " +
                                   std::to_string(o.thumb));
  }
  if (o.max_crops < 0) return Status::InvalidArgument("max_crops must be >= 0");
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status::Unavailable("cannot create " + out_dir + ": " + ec.message());

  // One pass: the plots' counts over every record, and per section the first max_crops kept
  // records (without their raw answers, which no cell shows), so memory does not grow with the
  // records. The budget below then takes disagreements and invalid audits first.
  GallerySummary sum;
  constexpr int kNumSections = 4;
  std::array<std::vector<AuditRecord>, kNumSections> by_section;
  std::array<int, kNumSections> section_total{};
  ConfusionCounts confusion{};
  BankStats as_stats;  // the figures of `visa stats` (its reliability bins), over every record
  int agree = 0, known = 0;
  Status scanned = scan([&](const AuditRecord& r) {
    ++sum.records;
    AddToConfusion(r, &confusion);
    storage::AccumulateAudit(r, &as_stats);
    if (std::optional<bool> a = Agrees(r)) {
      ++known;
      agree += *a;
    }
    if (!Keeps(r, o)) return Status::Ok();
    ++sum.kept;
    const int sec = static_cast<int>(SectionOf(r));
    ++section_total[sec];
    if (static_cast<int>(by_section[sec].size()) < o.max_crops) {
      by_section[sec].push_back(r);
      by_section[sec].back().raw_response.clear();
    }
    return Status::Ok();
  });
  VISA_RETURN_IF_ERROR(scanned);
  sum.by_reliability = as_stats.by_reliability;
  int budget = o.max_crops;
  for (auto& list : by_section) {
    if (static_cast<int>(list.size()) > budget) list.resize(static_cast<size_t>(budget));
    budget -= static_cast<int>(list.size());
  }

  VISA_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / "confusion.png", DrawConfusion(confusion)));
  VISA_RETURN_IF_ERROR(
      WritePng(fs::path(out_dir) / "reliability.png", DrawReliability(sum.by_reliability)));
  sum.files = {"confusion.png", "reliability.png"};
  if (sum.kept > 0) {
    fs::create_directories(fs::path(out_dir) / "crops", ec);
    if (ec) return Status::Unavailable("cannot create " + out_dir + "/crops: " + ec.message());
  }

  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
       << "<title>VISA audit gallery</title>\n<style>"
          "body{font-family:sans-serif;margin:12px}h1{font-size:20px;margin:0 0 4px}"
          "h2{font-size:17px;margin:14px 0 4px}p{margin:2px 0}"
          ".legend{font-size:13px;color:#333}"
          ".grid{display:flex;flex-wrap:wrap;gap:8px}"
          ".cell{margin:0;width:"
       << o.thumb + 8
       << "px;font-size:12px;border:3px solid #999;padding:1px}"
          ".cell.agree{border-color:#3a3}.cell.disagree{border-color:#d22}"
          ".cell.invalid{border-color:#e90}"
          ".cell img{display:block;width:"
       << o.thumb << "px;height:" << o.thumb << "px}.noimg{width:" << o.thumb
       << "px;height:" << o.thumb
       << "px;background:#eee;color:#777;text-align:center;line-height:" << o.thumb
       << "px}figcaption div{overflow-wrap:anywhere}"
          ".why{color:#900;font-size:11px}"
          "code{display:block;font-size:10px;overflow-wrap:anywhere;user-select:all;"
          "background:#f4f4f4;margin-top:1px}"
          "table{border-collapse:collapse}td{padding:1px 10px}img.plot{border:1px solid #ccc}"
          "</style>\n</head>\n<body>\n<h1>VISA audit gallery</h1>\n"
       << "<p>" << sum.records << " audits, " << sum.kept << " kept by the filters; top-1 "
       << "agreement " << (known > 0 ? Fixed(100.0 * agree / known, 1) + "%" : std::string("n/a"))
       << " of " << known << ". ";
  for (int i = 0; i < kNumSections; ++i) {
    html << (i ? ", " : "");
    if (section_total[i] == 0) {
      html << kSections[i].title << " 0";  // no section to link to
    } else {
      html << "<a href=\"#" << kSections[i].id << "\">" << kSections[i].title << " "
           << section_total[i] << "</a>";
    }
  }
  html << "; <a href=\"#plots\">plots</a>.</p>\n"
       << "<p class=\"legend\"><b>T</b> = the teacher (the VLM's blind audit): its class, "
          "confidence c and visual reliability r. <b>A</b> = the annotation: the nuScenes class "
          "and the audit's status. Frame: red = they disagree, orange = no usable audit, green "
          "= they agree, grey = not comparable. Under each crop: its audit key and the command "
          "that prints the whole audit.</p>\n";

  int thumbs = 0;
  for (int i = 0; i < kNumSections; ++i) {
    const std::vector<AuditRecord>& list = by_section[i];
    if (section_total[i] == 0) continue;
    html << "<h2 id=\"" << kSections[i].id << "\">" << kSections[i].title << " ("
         << section_total[i];
    if (static_cast<int>(list.size()) < section_total[i]) html << ", " << list.size() << " shown";
    html << ")</h2>\n<p class=\"legend\">" << kSections[i].what << "</p>\n";
    if (list.empty()) continue;
    html << "<div class=\"grid\">\n";
    for (const AuditRecord& r : list) {
      StatusOr<std::string> src =
          WriteCropThumbnail(loader, r, o.thumb, out_dir, &thumbs, &sum.missing_images);
      if (!src.ok()) return src.status();
      if (!src->empty()) sum.files.push_back(*src);
      WriteCell(
          html, r, *src, o.get_command,
          i == static_cast<int>(Section::kDisagree) || i == static_cast<int>(Section::kInvalid));
      ++sum.shown;
    }
    html << "</div>\n";
    ++sum.sheets;
  }
  if (sum.kept == 0) html << "<p>No audit matches the filters.</p>\n";
  html << "<h2 id=\"plots\">Confusion matrix</h2>\n"
       << "<img class=\"plot\" src=\"confusion.png\" alt=\"confusion matrix\">\n"
       << "<h2>Reliability vs agreement</h2>\n"
       << "<img class=\"plot\" src=\"reliability.png\" alt=\"reliability vs agreement\">\n"
       << "</body>\n</html>\n";
  VISA_RETURN_IF_ERROR(gallery_html::WriteIndexHtml(out_dir, html.str()));
  sum.files.emplace_back("index.html");
  return sum;
}

}  // namespace visa::report
