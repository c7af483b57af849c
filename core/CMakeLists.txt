# visa::core: taxonomy, records, prompt, JSON extraction and canonicalization, shard function.
# No I/O here (design.md invariant): no files, sockets, or clocks beyond what callers pass in.
add_library(visa_core
  status.cc
  taxonomy.cc
  shard.cc
  records.cc
  record_json.cc
)
add_library(visa::core ALIAS visa_core)
target_include_directories(visa_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_core PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen)
visa_strict(visa_core)

visa_test(NAME core_test
  SOURCES taxonomy_test.cc shard_test.cc record_json_test.cc status_test.cc
  LIBS visa::core)
