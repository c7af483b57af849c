# Test tooling: a process runner for end-to-end tests; later the synthetic dataset generator
# and the OpenAI-compatible VLM simulator.
add_library(visa_testing subprocess.cc html_check.cc nuscenes_tables.cc)
add_library(visa::testing ALIAS visa_testing)
target_include_directories(visa_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_testing PUBLIC visa::core visa::nuscenes)
visa_strict(visa_testing)

visa_test(NAME testing_test SOURCES subprocess_test.cc appearance_test.cc html_check_test.cc
  LIBS visa::testing)
