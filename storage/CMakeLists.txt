# visa::storage: the SQLite audit bank. The only target that includes sqlite3.h.
add_library(visa_storage
  sqlite_info.cc
  sqlite_db.cc
  schema.cc
  shard_files.cc
  packed.cc
  row_codec.cc
  bank.cc
  bank_open.cc
  bank_reads.cc
  bank_stats.cc
  bank_jsonl.cc
  bank_merge.cc
)
add_library(visa::storage ALIAS visa_storage)
target_include_directories(visa_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_storage PUBLIC visa::core PRIVATE SQLite::SQLite3 Threads::Threads)
visa_strict(visa_storage)

# Realistic sample records for tests, benchmarks and crash-test children.
add_library(visa_storage_testing sample_records.cc power_cut_vfs.cc)
add_library(visa::storage_testing ALIAS visa_storage_testing)
target_include_directories(visa_storage_testing PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_storage_testing PUBLIC visa::core PRIVATE SQLite::SQLite3)
visa_strict(visa_storage_testing)

# What SQLite alone does with the bank's batched insert (sqlite_floor.h): benchmarks only.
add_library(visa_storage_floor sqlite_floor.cc)
add_library(visa::storage_floor ALIAS visa_storage_floor)
target_include_directories(visa_storage_floor PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_storage_floor PUBLIC visa::core PRIVATE visa::storage SQLite::SQLite3
                      Threads::Threads)
visa_strict(visa_storage_floor)

# The `visa export`, `visa import` and `visa merge` subcommands.
add_library(visa_storage_cli bank_commands.cc)
add_library(visa::storage_cli ALIAS visa_storage_cli)
target_include_directories(visa_storage_cli PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_storage_cli PUBLIC visa::storage visa::cli)
visa_strict(visa_storage_cli)

visa_test(NAME storage_test
  SOURCES sqlite_info_test.cc bank_test.cc bank_queue_test.cc bank_stats_test.cc
          shard_files_test.cc schema_test.cc bank_jsonl_test.cc packed_test.cc sql_text_test.cc
          bank_power_cut_test.cc sqlite_floor_test.cc bank_open_test.cc
  LIBS visa::storage visa::storage_testing visa::storage_floor visa::testing SQLite::SQLite3
  LABELS unit threads)
# sql_text_test scans the sources (only the first variable of visa_test's ENVIRONMENT reaches
# the tests, see core/CMakeLists.txt).
if(TARGET storage_test)
  target_compile_definitions(storage_test PRIVATE VISA_STORAGE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
