#include "report/compare_gallery.h"

#include <filesystem>
#include <sstream>

#include "report/gallery_html.h"

namespace visa::report {
namespace {

using gallery_html::ClassCell;
using gallery_html::Fixed;
using gallery_html::HtmlEscape;

std::string Opt(const std::optional<double>& v) { return v ? Fixed(*v, 2) : "-"; }

std::string RateText(const PairCell& p) {
  if (p.compared == 0) return "-";
  return Fixed(100 * p.rate(), 1) + "% (" + std::to_string(p.agree) + " / " +
         std::to_string(p.compared) + ")";
}

std::string TeacherText(const CompareSide& s) {
  std::string o;
  for (const TeacherTag& t : s.audit_tags) {
    if (!o.empty()) o += "; ";
    o += (t.model.empty() ? "(no model)" : t.model) + ", prompt " +
         (t.prompt_version.empty() ? "(none)" : t.prompt_version);
  }
  return o.empty() ? "no audits" : o;
}

// One teacher's verdict on a crop, as a table cell.
void WriteVerdict(std::ostream& html, const AuditRecord& r, const std::string& bank_dir) {
  html << "<td class=\"v\"><div class=\"cls\">" << ClassCell(r.audit.cls, "-") << "</div>"
       << "<div>c " << Opt(r.audit.confidence) << " &middot; r " << Opt(r.audit.reliability)
       << " &middot; " << AuditStatusName(r.status) << "</div>";
  if (r.audit.reason) html << "<p class=\"why\">" << HtmlEscape(*r.audit.reason) << "</p>";
  html << "<code>visa get " << HtmlEscape(r.key()) << " --bank " << HtmlEscape(bank_dir)
       << "</code></td>";
}

}  // namespace

StatusOr<CompareGallerySummary> WriteCompareGallery(const TeacherComparison& c,
                                                    const CropLoader* loader,
                                                    const std::string& out_dir,
                                                    const CompareGalleryOptions& o) {
  if (o.thumb < 48 || o.thumb > 512) {
    return Status::InvalidArgument("thumbnail size must be in [48, 512], got " +
                                   std::to_string(o.thumb));
  }
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(fs::path(out_dir) / "crops", ec);
  if (ec) return Status::Unavailable("cannot create " + out_dir + "/crops: " + ec.message());

  CompareGallerySummary sum;
  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
       << "<title>VISA teacher comparison</title>\n<style>"
          "body{font-family:sans-serif;margin:12px}h1{font-size:20px;margin:0 0 4px}"
          "h2{font-size:17px;margin:14px 0 4px}p{margin:2px 0}table{border-collapse:collapse}"
          "td,th{padding:3px 8px;border:1px solid #ddd;vertical-align:top;text-align:left}"
          "td.v{width:280px;font-size:13px}.cls{font-weight:bold}.why{color:#900;font-size:11px}"
          "code{display:block;font-size:10px;overflow-wrap:anywhere;user-select:all;"
          "background:#f4f4f4;margin-top:2px}.noimg{width:"
       << o.thumb << "px;height:" << o.thumb
       << "px;background:#eee;color:#777;text-align:center;line-height:" << o.thumb
       << "px}img.crop{display:block;width:" << o.thumb << "px;height:" << o.thumb
       << "px}.legend{font-size:13px;color:#333}</style>\n</head>\n<body>\n"
       << "<h1>VISA teacher comparison</h1>\n"
       << "<p><b>A</b> " << HtmlEscape(c.a.dir) << ": " << HtmlEscape(TeacherText(c.a))
       << "</p>\n<p><b>B</b> " << HtmlEscape(c.b.dir) << ": " << HtmlEscape(TeacherText(c.b))
       << "</p>\n<p>" << c.keys_in_both << " keys in both (" << c.same_crop << " the same crop), "
       << c.both_classified << " classified by both; class agreement "
       << HtmlEscape(RateText(c.overall)) << "; " << c.disagreements << " disagreements";
  if (c.disagreements > static_cast<int64_t>(c.listed.size())) {
    html << " (the first " << c.listed.size() << " shown)";
  }
  html << ".</p>\n";
  if (loader == nullptr) {
    html << "<p class=\"legend\">No crop images: a bank drops a crop's image when its audit is "
            "committed. Pass <code style=\"display:inline\">--crops DIR</code> (the directory "
            "of the crop manifest) to see the crops.</p>\n";
  }

  html << "<h2>Class agreement by annotation class</h2>\n<table>\n"
       << "<tr><th>annotation class</th><th>A = B</th></tr>\n";
  for (int i = 0; i < kNumObjectClasses; ++i) {
    html << "<tr><td>" << ObjectClassName(ObjectClassAt(i)) << "</td><td>"
         << HtmlEscape(RateText(c.by_annotation_class[i])) << "</td></tr>\n";
  }
  html << "</table>\n";

  html << "<h2 id=\"disagree\">Disagreements (" << c.disagreements << ")</h2>\n"
       << "<p class=\"legend\">Each row: the crop, its annotation class (A.), then what each "
          "teacher said: class, confidence c, visual reliability r, audit status, reason; and "
          "the command that prints the whole audit.</p>\n";
  if (c.listed.empty()) {
    html << "<p>The teachers agree on every crop both classified.</p>\n";
  } else {
    html << "<table>\n<tr><th>crop</th><th>key</th><th>A.</th><th>teacher A</th>"
            "<th>teacher B</th></tr>\n";
  }
  int next = 0;
  for (const Disagreement& d : c.listed) {
    std::string src;
    if (loader != nullptr) {
      StatusOr<std::string> s = gallery_html::WriteCropThumbnail(*loader, d.a, o.thumb, out_dir,
                                                                 &next, &sum.missing_images);
      if (!s.ok()) return s.status();
      src = *s;
      if (!src.empty()) sum.files.push_back(src);
    } else {
      ++sum.missing_images;
    }
    html << "<tr><td>";
    if (src.empty()) {
      html << "<div class=\"noimg\">no image</div>";
    } else {
      html << "<img class=\"crop\" src=\"" << HtmlEscape(src) << "\" alt=\"crop "
           << HtmlEscape(d.a.key()) << "\">";
    }
    html << "</td><td><code>" << HtmlEscape(d.a.key()) << "</code></td><td>"
         << ClassCell(d.a.crop.annotation_class, "?") << "</td>";
    WriteVerdict(html, d.a, c.a.dir);
    WriteVerdict(html, d.b, c.b.dir);
    html << "</tr>\n";
    ++sum.shown;
  }
  if (!c.listed.empty()) html << "</table>\n";
  html << "</body>\n</html>\n";
  VISA_RETURN_IF_ERROR(gallery_html::WriteIndexHtml(out_dir, html.str()));
  sum.files.emplace_back("index.html");
  return sum;
}

}  // namespace visa::report
