# visa::nuscenes: nuScenes v1.0 tables (streamed with simdjson), splits, devkit geometry,
# occlusion and view selection. Deliberately free of OpenCV and gRPC so that the trainer can
# link it; crop extraction (OpenCV) is in extract/.
visa_library(NAME visa_nuscenes ALIAS nuscenes SOURCES
  token.cc
  json_array_stream.cc
  dataset.cc
  reader.cc
  splits.cc
  geometry.cc
  occlusion.cc
  selection.cc
  PUBLIC visa::core Eigen3::Eigen
  PRIVATE simdjson::simdjson)
set_target_properties(visa_nuscenes PROPERTIES VISA_SANITIZED_OPT 2)  # Eigen geometry per box

visa_test(NAME nuscenes_test
  SOURCES geometry_test.cc occlusion_test.cc splits_test.cc json_array_stream_test.cc
          reader_test.cc selection_test.cc
  LIBS visa::nuscenes visa::testing visa::sim)
# reader_test replays the reader fuzzer's regression inputs from the source tree.
if(TARGET nuscenes_test)
  target_compile_definitions(nuscenes_test PRIVATE
    VISA_READER_CORPUS_DIR="${PROJECT_SOURCE_DIR}/tests/fuzz/corpus/nuscenes_reader")
endif()
