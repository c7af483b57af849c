# visa::storage: the SQLite audit bank. The only component that includes sqlite3.h.
visa_library(NAME visa_storage ALIAS storage SOURCES
  sqlite_info.cc
  sqlite_db.cc
  filesystem_kind.cc
  schema.cc
  shard_files.cc
  packed.cc
  row_codec.cc
  bank.cc
  bank_queue.cc
  bank_writes.cc
  bank_runs.cc
  bank_open.cc
  bank_manifest.cc
  bank_reads.cc
  bank_salvage.cc
  bank_check.cc
  bank_stats.cc
  bank_jsonl.cc
  bank_merge.cc
  bank_views.cc
  reaudit.cc
  audit_path.cc
  PUBLIC visa::core
  PRIVATE SQLite::SQLite3 Threads::Threads)

# Test and benchmark support, not part of the product: realistic sample records and a
# power-cut VFS and a spoiled record (visa::storage_testing); what SQLite alone does with the bank's batched insert
# (visa::storage_floor, sqlite_floor.h).
visa_library(NAME visa_storage_testing ALIAS storage_testing
  SOURCES sample_records.cc power_cut_vfs.cc spoiled_record.cc
  PUBLIC visa::core PRIVATE visa::storage visa::fileio SQLite::SQLite3)
visa_library(NAME visa_storage_floor ALIAS storage_floor SOURCES sqlite_floor.cc
  PUBLIC visa::core PRIVATE visa::storage SQLite::SQLite3 Threads::Threads)

visa_test(NAME storage_test
  SOURCES sqlite_info_test.cc bank_test.cc bank_queue_test.cc bank_stats_test.cc
          shard_files_test.cc schema_test.cc bank_jsonl_test.cc packed_test.cc sql_text_test.cc
          row_codec_test.cc bank_views_test.cc
          bank_power_cut_test.cc sqlite_floor_test.cc bank_open_test.cc bank_checkpoint_test.cc
          filesystem_kind_test.cc bank_salvage_test.cc bank_check_test.cc audit_path_test.cc
  LIBS visa::storage visa::storage_testing visa::storage_floor visa::testing SQLite::SQLite3
  LABELS unit threads)
# sql_text_test scans the sources (only the first variable of visa_test's ENVIRONMENT reaches
# the tests, see core/CMakeLists.txt).
if(TARGET storage_test)
  target_compile_definitions(storage_test PRIVATE VISA_STORAGE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
