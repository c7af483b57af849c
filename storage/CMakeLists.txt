# visa::storage: the SQLite audit bank. The only target that includes sqlite3.h.
add_library(visa_storage
  sqlite_info.cc
)
add_library(visa::storage ALIAS visa_storage)
target_include_directories(visa_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(visa_storage PUBLIC visa::core PRIVATE SQLite::SQLite3)
visa_strict(visa_storage)

visa_test(NAME storage_test SOURCES sqlite_info_test.cc LIBS visa::storage)
