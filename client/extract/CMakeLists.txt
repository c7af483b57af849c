# visa::extract: crop extraction (OpenCV) over the nuScenes reader, and `visa extract`.
add_library(visa_extract crop_extractor.cc extract_command.cc)
add_library(visa::extract ALIAS visa_extract)
target_include_directories(visa_extract PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_extract PUBLIC visa::nuscenes visa::cli visa::core
  PRIVATE ${OpenCV_LIBS} Threads::Threads)
visa_strict(visa_extract)
set_target_properties(visa_extract PROPERTIES VISA_SANITIZED_OPT 2)  # Eigen projection per crop

visa_test(NAME extract_test SOURCES crop_extractor_test.cc real_sample_test.cc
  LIBS visa::extract visa::synthetic ${OpenCV_LIBS})
