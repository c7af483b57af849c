# visa::extract: crop extraction (OpenCV) over the nuScenes reader, and the one manifest reader.
visa_library(NAME visa_extract ALIAS extract SOURCES crop_extractor.cc manifest.cc
  PUBLIC visa::nuscenes visa::fileio visa::core
  PRIVATE visa::imaging OpenCV::imgproc Threads::Threads)
set_target_properties(visa_extract PROPERTIES VISA_SANITIZED_OPT 2)  # Eigen projection per crop

visa_test(NAME extract_test SOURCES crop_extractor_test.cc manifest_test.cc real_sample_test.cc
  LIBS visa::extract visa::sim visa::testing ${OpenCV_LIBS})
