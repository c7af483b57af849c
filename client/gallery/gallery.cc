#include "client/gallery/gallery.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace visa::gallery {
namespace {

constexpr int kLabelHeight = 34;           // two text lines under each thumbnail
const cv::Scalar kAgree(60, 170, 60);      // BGR green
const cv::Scalar kDisagree(40, 40, 210);   // BGR red
const cv::Scalar kUnknown(140, 140, 140);  // grey

std::string HtmlEscape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string Fixed(double v, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string ClassOr(const std::optional<ObjectClass>& c, const char* unknown) {
  return c ? std::string(ObjectClassName(*c)) : unknown;
}

Status WritePng(const std::filesystem::path& path, const cv::Mat& img) {
  std::vector<uchar> buf;
  if (!cv::imencode(".png", img, buf)) return Status::Internal("cannot encode " + path.string());
  std::ofstream f(path, std::ios::binary);
  f.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  if (!f) return Status::Unavailable("cannot write " + path.string());
  return Status::Ok();
}

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale, cv::Scalar color,
          int thickness = 1) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, color, thickness, cv::LINE_AA);
}

// One cell: the crop letterboxed into a square, a coloured frame, two label lines.
void DrawCell(cv::Mat& sheet, cv::Rect cell, const AuditRecord& r, const cv::Mat& crop) {
  const int side = cell.width;
  cv::Mat area = sheet(cell);
  area.setTo(cv::Scalar(250, 250, 250));
  cv::Rect img_rect(0, 0, side, side);
  if (crop.empty()) {
    Text(area, "no image", {side / 2 - 30, side / 2}, 0.4, kUnknown);
  } else {
    double s = std::min(static_cast<double>(side - 4) / crop.cols,
                        static_cast<double>(side - 4) / crop.rows);
    cv::Size sz(std::max(1, static_cast<int>(crop.cols * s)),
                std::max(1, static_cast<int>(crop.rows * s)));
    cv::Mat resized;
    cv::resize(crop, resized, sz, 0, 0, cv::INTER_AREA);
    resized.copyTo(
        area(cv::Rect((side - sz.width) / 2, (side - sz.height) / 2, sz.width, sz.height)));
  }
  std::optional<bool> agree = Agrees(r);
  cv::Scalar frame = !agree ? kUnknown : (*agree ? kAgree : kDisagree);
  cv::rectangle(area, img_rect, frame, 2);
  std::string l1 = "T " + ClassOr(r.audit.cls, "?") + " " +
                   (r.audit.confidence ? Fixed(*r.audit.confidence, 2) : "-") + " r" +
                   (r.audit.reliability ? Fixed(*r.audit.reliability, 2) : "-");
  std::string l2 = "A " + ClassOr(r.crop.annotation_class, "?") + " " +
                   (!agree ? "?" : (*agree ? "agree" : "DISAGREE"));
  Text(area, l1, {3, side + 13}, 0.36, cv::Scalar(20, 20, 20));
  Text(area, l2, {3, side + 28}, 0.36, frame);
}

cv::Mat DecodeCrop(const CropLoader& loader, const AuditRecord& r, int* missing) {
  StatusOr<std::string> bytes = loader(r);
  if (!bytes.ok() || bytes->empty()) {
    ++*missing;
    return {};
  }
  cv::Mat raw(1, static_cast<int>(bytes->size()), CV_8U, bytes->data());
  cv::Mat img = cv::imdecode(raw, cv::IMREAD_COLOR);
  if (img.empty()) ++*missing;
  return img;
}

// Rows: annotation class (10); columns: teacher class (10) + invalid.
cv::Mat DrawConfusion(const std::vector<AuditRecord>& records) {
  constexpr int kCols = kNumObjectClasses + 1;
  std::array<std::array<int, kCols>, kNumObjectClasses> m{};
  int max_count = 1;
  for (const AuditRecord& r : records) {
    if (!r.crop.annotation_class) continue;
    int col = r.audit.cls ? Index(*r.audit.cls) : kNumObjectClasses;
    int& v = m[Index(*r.crop.annotation_class)][col];
    max_count = std::max(max_count, ++v);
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

// Bars: agreement per reliability bin; the count under each bar.
cv::Mat DrawReliability(const std::vector<AuditRecord>& records) {
  std::array<int, 5> n{}, agree{};
  for (const AuditRecord& r : records) {
    std::optional<bool> a = Agrees(r);
    if (!a || !r.audit.reliability) continue;
    int bin = std::min(4, static_cast<int>(*r.audit.reliability * 5));
    ++n[bin];
    agree[bin] += *a;
  }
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
  static const char* kBins[5] = {"[0,.2)", "[.2,.4)", "[.4,.6)", "[.6,.8)", "[.8,1]"};
  for (int b = 0; b < 5; ++b) {
    int x = left + 10 + b * (bar + 10);
    double share = n[b] > 0 ? static_cast<double>(agree[b]) / n[b] : 0;
    int bh = static_cast<int>(share * plot_h);
    if (n[b] > 0) {
      cv::rectangle(img, cv::Rect(x, bottom - bh, bar, bh), cv::Scalar(200, 130, 40), cv::FILLED);
      Text(img, Fixed(100 * share, 1) + "%", {x + 12, bottom - bh - 6}, 0.42, {0, 0, 0});
    }
    Text(img, kBins[b], {x + 10, bottom + 18}, 0.42, {0, 0, 0});
    Text(img, "n=" + std::to_string(n[b]), {x + 10, bottom + 38}, 0.42, {90, 90, 90});
  }
  return img;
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
  if (o.thumb < 48 || o.thumb > 512) {
    return Status::InvalidArgument("thumbnail size must be in [48, 512], got " +
                                   std::to_string(o.thumb));
  }
  if (o.columns < 1 || o.columns > 32 || o.rows_per_sheet < 1 || o.rows_per_sheet > 64) {
    return Status::InvalidArgument("sheet shape must be 1..32 columns and 1..64 rows");
  }
  if (o.max_crops < 0) return Status::InvalidArgument("max_crops must be >= 0");
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) return Status::Unavailable("cannot create " + out_dir + ": " + ec.message());

  GallerySummary sum;
  sum.records = static_cast<int>(records.size());
  std::vector<const AuditRecord*> kept;
  for (const AuditRecord& r : records) {
    if (!Keeps(r, o)) continue;
    ++sum.kept;
    if (static_cast<int>(kept.size()) < o.max_crops) kept.push_back(&r);
  }

  VISA_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / "confusion.png", DrawConfusion(records)));
  VISA_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / "reliability.png", DrawReliability(records)));
  sum.files = {"confusion.png", "reliability.png"};

  int agree = 0, known = 0;
  for (const AuditRecord& r : records) {
    if (std::optional<bool> a = Agrees(r)) {
      ++known;
      agree += *a;
    }
  }

  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
       << "<title>VISA audit gallery</title>\n<style>body{font-family:sans-serif;margin:20px}"
          "img{border:1px solid #ccc;margin:6px 0}table{border-collapse:collapse}"
          "td{padding:2px 10px}</style>\n</head>\n<body>\n<h1>VISA audit gallery</h1>\n"
       << "<table>\n<tr><td>audits</td><td>" << sum.records << "</td></tr>\n"
       << "<tr><td>kept by the filters</td><td>" << sum.kept << "</td></tr>\n"
       << "<tr><td>top-1 agreement</td><td>"
       << (known > 0 ? Fixed(100.0 * agree / known, 1) + "%" : std::string("n/a")) << " of "
       << known << "</td></tr>\n</table>\n"
       << "<p>Frame colour: green = teacher agrees with the annotation, red = disagrees, grey = "
          "unknown. Hover a crop for the teacher's reason.</p>\n"
       << "<h2>Confusion matrix</h2>\n<img src=\"confusion.png\" alt=\"confusion matrix\">\n"
       << "<h2>Reliability vs agreement</h2>\n"
       << "<img src=\"reliability.png\" alt=\"reliability vs agreement\">\n"
       << "<h2>Crops</h2>\n";

  const int cell_w = o.thumb, cell_h = o.thumb + kLabelHeight;
  const int per_sheet = o.columns * o.rows_per_sheet;
  for (size_t start = 0; start < kept.size(); start += per_sheet) {
    size_t n = std::min<size_t>(per_sheet, kept.size() - start);
    int rows = static_cast<int>((n + o.columns - 1) / o.columns);
    cv::Mat sheet(rows * cell_h, o.columns * cell_w, CV_8UC3, cv::Scalar(255, 255, 255));
    char name[32];
    std::snprintf(name, sizeof name, "sheet_%03d.png", sum.sheets);
    html << "<map name=\"" << name << "\">\n";
    for (size_t i = 0; i < n; ++i) {
      const AuditRecord& r = *kept[start + i];
      int col = static_cast<int>(i) % o.columns, row = static_cast<int>(i) / o.columns;
      cv::Rect cell(col * cell_w, row * cell_h, cell_w, cell_h);
      DrawCell(sheet, cell, r, DecodeCrop(loader, r, &sum.missing_images));
      std::string title = r.key() + " | teacher " + ClassOr(r.audit.cls, "invalid") +
                          " | annotation " + ClassOr(r.crop.annotation_class, "unknown") + " | " +
                          std::string(AuditStatusName(r.status)) + " | " +
                          r.audit.reason.value_or(r.error);
      html << "<area shape=\"rect\" coords=\"" << cell.x << "," << cell.y << ","
           << cell.x + cell.width << "," << cell.y + cell.height << "\" title=\""
           << HtmlEscape(title) << "\" alt=\"" << HtmlEscape(r.key()) << "\">\n";
      ++sum.shown;
    }
    html << "</map>\n<img src=\"" << name << "\" usemap=\"#" << name << "\" alt=\"contact sheet "
         << sum.sheets << "\">\n";
    VISA_RETURN_IF_ERROR(WritePng(fs::path(out_dir) / name, sheet));
    sum.files.emplace_back(name);
    ++sum.sheets;
  }
  if (kept.empty()) html << "<p>No audit matches the filters.</p>\n";
  html << "</body>\n</html>\n";
  std::ofstream f(fs::path(out_dir) / "index.html");
  f << html.str();
  if (!f) return Status::Unavailable("cannot write " + out_dir + "/index.html");
  sum.files.emplace_back("index.html");
  return sum;
}

}  // namespace visa::gallery
