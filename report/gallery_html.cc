#include "report/gallery_html.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>  // the flags; the codecs through imaging/image_codec.h
#include <opencv2/imgproc.hpp>
#include <vector>

#include "imaging/image_codec.h"

namespace visa::report::gallery_html {
namespace {

// The class name a crop's caption shows: the short names of the metrics table ("const.veh",
// "pedestr.", "tr.cone"), so that a caption line fits under a thumbnail; the full name on hover.
std::string AbbreviatedClassName(ObjectClass c) {
  return std::string(OccupancyShortName(OccupancyLabel(c)));
}

cv::Mat DecodeCrop(const CropLoader& loader, const AuditRecord& r, int* missing) {
  StatusOr<std::string> bytes = loader(r);
  if (!bytes.ok() || bytes->empty()) {
    ++*missing;
    return {};
  }
  cv::Mat raw(1, static_cast<int>(bytes->size()), CV_8U, bytes->data());
  cv::Mat img = imaging::Decode(raw, cv::IMREAD_COLOR);
  if (img.empty()) ++*missing;
  return img;
}

// The crop letterboxed into a square thumbnail.
cv::Mat Thumbnail(const cv::Mat& crop, int side) {
  cv::Mat out(side, side, CV_8UC3, cv::Scalar(250, 250, 250));
  double s = std::min(static_cast<double>(side) / crop.cols, static_cast<double>(side) / crop.rows);
  cv::Size sz(std::max(1, static_cast<int>(crop.cols * s)),
              std::max(1, static_cast<int>(crop.rows * s)));
  cv::Mat resized;
  cv::resize(crop, resized, sz, 0, 0, cv::INTER_AREA);
  resized.copyTo(out(cv::Rect((side - sz.width) / 2, (side - sz.height) / 2, sz.width, sz.height)));
  return out;
}

}  // namespace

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

std::string ClassCell(const std::optional<ObjectClass>& c, const char* unknown) {
  if (!c) return unknown;
  const std::string full(ObjectClassName(*c));
  const std::string shown = AbbreviatedClassName(*c);
  if (shown == full) return HtmlEscape(full);
  return "<abbr title=\"" + full + "\">" + HtmlEscape(shown) + "</abbr>";
}

Status WriteIndexHtml(const std::string& out_dir, const std::string& html) {
  const std::string path = (std::filesystem::path(out_dir) / "index.html").string();
  std::ofstream f(path);
  f << html;
  if (!f) return Status::Unavailable("cannot write " + path);
  return Status::Ok();
}

StatusOr<std::string> WriteCropThumbnail(const CropLoader& loader, const AuditRecord& r, int side,
                                         const std::string& out_dir, int* next_index,
                                         int* missing) {
  cv::Mat crop = DecodeCrop(loader, r, missing);
  if (crop.empty()) return std::string();
  char name[32];
  std::snprintf(name, sizeof name, "crops/%05d.jpg", (*next_index)++);
  std::vector<uchar> jpg;
  if (!imaging::Encode(".jpg", Thumbnail(crop, side), jpg)) {
    return Status::Internal("cannot encode a thumbnail");
  }
  std::ofstream f(std::filesystem::path(out_dir) / name, std::ios::binary);
  f.write(reinterpret_cast<const char*>(jpg.data()), static_cast<std::streamsize>(jpg.size()));
  if (!f) return Status::Unavailable("cannot write " + out_dir + "/" + name);
  return std::string(name);
}

}  // namespace visa::report::gallery_html
