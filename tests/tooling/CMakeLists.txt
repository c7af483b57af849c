# Test tooling: a process runner for end-to-end tests; later the synthetic dataset generator
# and the OpenAI-compatible VLM simulator.
add_library(visa_testing subprocess.cc html_check.cc nuscenes_tables.cc)
add_library(visa::testing ALIAS visa_testing)
target_include_directories(visa_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_testing PUBLIC visa::core visa::nuscenes)
visa_strict(visa_testing)

visa_test(NAME testing_test SOURCES subprocess_test.cc appearance_test.cc html_check_test.cc
  LIBS visa::testing)

# The OpenAI-compatible VLM simulator (visa_vlm_sim): pixels-only judge, fault injection, the
# cpp-httplib server; and painted test crops in the appearance colours. cpp-httplib is Debian's
# compiled build, so the same feature macros as its pkg-config file (ABI).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPP_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
add_library(visa_vlm_sim vlm_sim_judge.cc vlm_sim_faults.cc painted_crop.cc painted_manifest.cc vlm_sim_server.cc
            hostile_images.cc
            sim_process.cc)
add_library(visa::vlm_sim ALIAS visa_vlm_sim)
target_include_directories(visa_vlm_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_vlm_sim PUBLIC visa::core visa::vlm visa::testing ${OpenCV_LIBS}
                      PRIVATE PkgConfig::CPP_HTTPLIB)
visa_strict(visa_vlm_sim)

add_executable(visa_vlm_sim_bin vlm_sim_main.cc)
set_target_properties(visa_vlm_sim_bin PROPERTIES OUTPUT_NAME visa_vlm_sim)
target_link_libraries(visa_vlm_sim_bin PRIVATE visa::vlm_sim visa::cli)
visa_strict(visa_vlm_sim_bin)

visa_test(NAME vlm_sim_test SOURCES vlm_sim_judge_test.cc vlm_sim_faults_test.cc
          LIBS visa::vlm_sim)

# The synthetic nuScenes-format dataset (tables, painted camera images, occupancy labels) and
# its command line, visa_gen_dataset; the demo and the end-to-end tests use it.
add_library(visa_synthetic npy.cc synthetic_world.cc synthetic_paint.cc synthetic_labels.cc
  synthetic_dataset.cc)
add_library(visa::synthetic ALIAS visa_synthetic)
target_include_directories(visa_synthetic PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_synthetic PUBLIC visa::testing visa::nuscenes
  PRIVATE ${OpenCV_LIBS} PkgConfig::LIBZIP Threads::Threads)
visa_strict(visa_synthetic)
# Painting and labelling are per-pixel Eigen loops: -O2 under the sanitizers too.
set_target_properties(visa_synthetic PROPERTIES VISA_SANITIZED_OPT 2 VISA_FUZZ_COVERAGE OFF)

add_executable(visa_gen_dataset gen_dataset_main.cc)
target_link_libraries(visa_gen_dataset PRIVATE visa::synthetic visa::cli)
visa_strict(visa_gen_dataset)

visa_test(NAME synthetic_test SOURCES synthetic_dataset_test.cc
  LIBS visa::synthetic PkgConfig::LIBZIP ${OpenCV_LIBS})
