#include "report/line_plot.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

namespace visa::trainer {
namespace {

TEST(LinePlotTest, WritesOnePanelPerMetric) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("visa_plot_" + std::to_string(getpid()) + ".png"))
          .string();
  std::vector<report::PlotPanel> panels = {
      {"IoU", {{"a", {30, 28, 25}}, {"b", {31, 29, std::nan("")}}}},
      {"mIoU", {{"a", {20, 18, 15}}}},
      {"object mIoU", {{"a", {10, 9, 8}}}}};
  ASSERT_TRUE(report::WriteLinePlots(path, "horizon (s)", {0.5, 1.0, 1.5}, panels).ok());
  cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 2 * 420);  // two panels a row
  EXPECT_EQ(img.rows, 2 * 300);  // three panels: two rows
  // The first series' colour (BGR 200, 90, 30) is drawn in the first panel.
  int coloured = 0;
  for (int y = 0; y < 300; ++y)
    for (int x = 0; x < 420; ++x) {
      cv::Vec3b p = img.at<cv::Vec3b>(y, x);
      coloured += p[0] > 150 && p[1] < 130 && p[2] < 80;
    }
  EXPECT_GT(coloured, 100);
  std::filesystem::remove(path);
}

TEST(LinePlotTest, RefusesSeriesOfAnotherLength) {
  Status s = report::WriteLinePlots("/tmp/never.png", "x", {1, 2}, {{"m", {{"a", {1}}}}});
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("'a'"), std::string::npos);
  EXPECT_EQ(report::WriteLinePlots("/tmp/never.png", "x", {}, {}).code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(
      report::WriteLinePlots("/nonexistent-dir/p.png", "x", {1}, {{"m", {{"a", {1}}}}}).code(),
      StatusCode::kInternal);
}

}  // namespace
}  // namespace visa::trainer
