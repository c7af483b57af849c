#include "report/line_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>  // the flags; the codecs through imaging/image_codec.h
#include <opencv2/imgproc.hpp>

#include "imaging/image_codec.h"

namespace visa::report {
namespace {

constexpr int kPanelW = 420, kPanelH = 300, kMarginL = 56, kMarginR = 16, kMarginT = 34,
              kMarginB = 44;

const cv::Scalar kColors[] = {{200, 90, 30},  {40, 40, 220},  {40, 160, 40},
                              {160, 40, 160}, {20, 140, 200}, {90, 90, 90}};

std::string Fmt(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

void DrawPanel(cv::Mat& img, int ox, int oy, const std::string& x_label,
               const std::vector<double>& x, const PlotPanel& panel) {
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  double lo = INFINITY, hi = -INFINITY;
  for (const PlotSeries& s : panel.series)
    for (double v : s.y)
      if (std::isfinite(v)) lo = std::min(lo, v), hi = std::max(hi, v);
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  if (hi - lo < 1e-9) lo -= 0.5, hi += 0.5;
  const double pad = 0.08 * (hi - lo);
  lo -= pad;
  hi += pad;
  const double x0 = x.front(), x1 = x.size() > 1 ? x.back() : x.front() + 1;
  const int pl = ox + kMarginL, pr = ox + kPanelW - kMarginR, pt = oy + kMarginT,
            pb = oy + kPanelH - kMarginB;
  auto px = [&](double v) { return pl + static_cast<int>((v - x0) / (x1 - x0) * (pr - pl)); };
  auto py = [&](double v) { return pb - static_cast<int>((v - lo) / (hi - lo) * (pb - pt)); };
  cv::putText(img, panel.title, {pl, oy + 22}, cv::FONT_HERSHEY_SIMPLEX, 0.55, black, 1,
              cv::LINE_AA);
  for (int t = 0; t <= 4; ++t) {
    const double v = lo + (hi - lo) * t / 4;
    cv::line(img, {pl, py(v)}, {pr, py(v)}, grey, 1);
    cv::putText(img, Fmt(v), {ox + 6, py(v) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.38, black, 1,
                cv::LINE_AA);
  }
  cv::rectangle(img, {pl, pt}, {pr, pb}, black, 1);
  for (double v : x) {
    cv::putText(img, Fmt(v), {px(v) - 10, pb + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.38, black, 1,
                cv::LINE_AA);
  }
  cv::putText(img, x_label, {pl + (pr - pl) / 2 - 40, pb + 34}, cv::FONT_HERSHEY_SIMPLEX, 0.42,
              black, 1, cv::LINE_AA);
  for (size_t si = 0; si < panel.series.size(); ++si) {
    const PlotSeries& s = panel.series[si];
    const cv::Scalar c = kColors[si % (sizeof kColors / sizeof kColors[0])];
    for (size_t i = 0; i < x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      const cv::Point p(px(x[i]), py(s.y[i]));
      cv::circle(img, p, 3, c, cv::FILLED, cv::LINE_AA);
      if (i > 0 && std::isfinite(s.y[i - 1])) {
        cv::line(img, {px(x[i - 1]), py(s.y[i - 1])}, p, c, 2, cv::LINE_AA);
      }
    }
    cv::putText(img, s.name, {pl + 8, pt + 16 + 16 * static_cast<int>(si)},
                cv::FONT_HERSHEY_SIMPLEX, 0.42, c, 1, cv::LINE_AA);
  }
}

}  // namespace

Status WriteLinePlots(const std::string& path, const std::string& x_label,
                      const std::vector<double>& x, const std::vector<PlotPanel>& panels) {
  if (x.empty() || panels.empty()) {
    return Status::InvalidArgument("plot " + path + ": nothing to draw");
  }
  for (const PlotPanel& p : panels) {
    for (const PlotSeries& s : p.series) {
      if (s.y.size() != x.size()) {
        return Status::InvalidArgument("plot " + path + ": series '" + s.name + "' of '" + p.title +
                                       "' has " + std::to_string(s.y.size()) + " points for " +
                                       std::to_string(x.size()) + " x values");
      }
    }
  }
  const int cols = std::min<int>(2, static_cast<int>(panels.size()));
  const int rows = (static_cast<int>(panels.size()) + cols - 1) / cols;
  cv::Mat img(rows * kPanelH, cols * kPanelW, CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < panels.size(); ++i) {
    DrawPanel(img, static_cast<int>(i % cols) * kPanelW, static_cast<int>(i / cols) * kPanelH,
              x_label, x, panels[i]);
  }
  bool ok = false;
  try {
    ok = imaging::Write(path, img);
  } catch (const cv::Exception& e) {
    return Status::Internal("plot " + path + ": " + e.what());
  }
  if (!ok) return Status::Internal("plot " + path + ": cannot write the PNG");
  return Status::Ok();
}

}  // namespace visa::report
