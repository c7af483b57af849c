# visa::report: what people read: `visa stats` tables, the HTML gallery of audited crops, the
# run report (Markdown, LaTeX, CSV) and the rollout's line plot (OpenCV drawing).
visa_library(NAME visa_report ALIAS report SOURCES
  stats_report.cc
  gallery.cc
  gallery_html.cc
  crop_files.cc
  compare.cc
  compare_format.cc
  compare_gallery.cc
  run_report.cc
  line_plot.cc
  PUBLIC visa::core visa::storage
  PRIVATE visa::fileio visa::imaging OpenCV::imgproc)

visa_test(NAME report_test SOURCES gallery_test.cc run_report_test.cc line_plot_test.cc
  compare_test.cc
  LIBS visa::report visa::testing visa::storage_testing ${OpenCV_LIBS})
