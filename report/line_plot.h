// Small line charts as PNG (OpenCV drawing): the rollout figure of `visa eval --rollout`, one
// panel per metric against the horizon, one line per method.
//
//   PlotPanel p{"mIoU", {{"OccWorld", {19.1, 17.2, 15.0}}}};
//   Status s = WriteLinePlots("rollout.png", "horizon (s)", {0.5, 1.0, 1.5}, {p});
//
// Errors: INVALID_ARGUMENT when a series has another length than the x values or there is
// nothing to draw; INTERNAL when the file cannot be written. NaN points are left out.
// Thread safety: pure function.
#ifndef VISA_REPORT_LINE_PLOT_H_
#define VISA_REPORT_LINE_PLOT_H_

#include <string>
#include <vector>

#include "core/status.h"

namespace visa::report {

struct PlotSeries {
  std::string name;
  std::vector<double> y;
};

struct PlotPanel {
  std::string title;  // the metric, e.g. "mIoU (%)"
  std::vector<PlotSeries> series;
};

Status WriteLinePlots(const std::string& path, const std::string& x_label,
                      const std::vector<double>& x, const std::vector<PlotPanel>& panels);

}  // namespace visa::report

#endif  // VISA_REPORT_LINE_PLOT_H_
