# visa::testing: tooling of the tests only: a process runner (run, start, SIGKILL, wait), the
# simulator as a child process, hostile images, an HTML checker and the real test data's path.
visa_library(NAME visa_testing ALIAS testing SOURCES
  subprocess.cc
  html_check.cc
  hostile_images.cc
  sim_process.cc
  PUBLIC visa::core nlohmann_json::nlohmann_json
  PRIVATE ${OpenCV_LIBS})

visa_test(NAME testing_test SOURCES subprocess_test.cc html_check_test.cc LIBS visa::testing)
