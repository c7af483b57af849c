# visa::sim: the tools the demo, the benchmarks and the tests run in place of the outside world.
# The OpenAI-compatible VLM simulator (visa_vlm_sim: a pixels-only judge, fault injection, the
# cpp-httplib server; crops painted in its appearance colours) and the synthetic nuScenes-format
# dataset (visa_gen_dataset: tables, painted camera images, occupancy labels). Installed beside
# `visa`. cpp-httplib is Debian's compiled build, so the same feature macros as its pkg-config
# file (ABI).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
visa_library(NAME visa_sim ALIAS sim SOURCES
  vlm_sim_judge.cc
  vlm_sim_faults.cc
  vlm_sim_server.cc
  painted_crop.cc
  painted_manifest.cc
  nuscenes_tables.cc
  npy_writer.cc
  synthetic_world.cc
  synthetic_paint.cc
  synthetic_labels.cc
  synthetic_dataset.cc
  noisy_detections.cc
  PUBLIC visa::core visa::vlm visa::nuscenes visa::tracks ${OpenCV_LIBS}
  PRIVATE PkgConfig::CPP_HTTPLIB PkgConfig::LIBZIP Threads::Threads)
# Painting and labelling are per-pixel Eigen loops: -O2 under the sanitizers too.
set_target_properties(visa_sim PROPERTIES VISA_SANITIZED_OPT 2 VISA_FUZZ_COVERAGE OFF)

visa_tool(NAME visa_vlm_sim_bin OUTPUT_NAME visa_vlm_sim SOURCES vlm_sim_main.cc
          LIBS visa::sim visa::cli)
visa_tool(NAME visa_gen_dataset SOURCES gen_dataset_main.cc LIBS visa::sim visa::cli)
visa_tool(NAME visa_noisy_detections SOURCES noisy_detections_main.cc LIBS visa::sim visa::cli)

visa_test(NAME sim_test
  SOURCES vlm_sim_judge_test.cc vlm_sim_faults_test.cc appearance_test.cc
  LIBS visa::sim)
visa_test(NAME synthetic_test SOURCES synthetic_dataset_test.cc noisy_detections_test.cc
  LIBS visa::sim visa::testing PkgConfig::LIBZIP ${OpenCV_LIBS})
