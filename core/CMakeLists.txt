# visa::core: taxonomy, records, prompt, JSON extraction and canonicalization, shard function.
# No I/O here (a module rule, docs/audit_model.md): no files, sockets, or clocks beyond what callers pass in.
visa_library(NAME visa_core ALIAS core SOURCES
  status.cc
  bank_stats.cc
  taxonomy.cc
  shard.cc
  view_key.cc
  records.cc
  record_limits.cc
  audit_ranges.cc
  record_json.cc
  attribute_matrix_json.cc
  utf8.cc
  answer_vocabulary.cc
  prompt.cc
  extract_json.cc
  canonical_values.cc
  canonicalize.cc
  relative_path.cc
  image_header.cc
  pixel_budget.cc
  suggest.cc
  checked_number.cc
  PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen)

visa_test(NAME core_test
  SOURCES taxonomy_test.cc shard_test.cc record_json_test.cc status_test.cc relative_path_test.cc
          image_header_test.cc suggest_test.cc mutex_test.cc pixel_budget_test.cc
          view_key_test.cc checked_number_test.cc
  LIBS visa::core Threads::Threads)

visa_test(NAME canonicalize_test
  SOURCES canonicalize_test.cc canonicalize_cases_test.cc extract_json_test.cc utf8_test.cc
          prompt_test.cc attribute_matrix_json_test.cc answer_vocabulary_test.cc
  LIBS visa::core visa::testing Threads::Threads)
# The docs test reads docs/canonicalization.md. (Only the first variable of visa_test's
# ENVIRONMENT reaches the tests: gtest_discover_tests flattens the list; so pass the path here.)
if(TARGET canonicalize_test)
  target_compile_definitions(canonicalize_test PRIVATE
    VISA_CANONICALIZATION_DOC="${PROJECT_SOURCE_DIR}/docs/canonicalization.md")
endif()
