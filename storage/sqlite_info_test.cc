#include "storage/sqlite_info.h"

#include <gtest/gtest.h>

namespace visa::storage {
namespace {

// The bank relies on WAL, VACUUM INTO (3.27+) and UPSERT (3.24+).
TEST(SqliteInfoTest, LinkedSqliteIsRecentEnough) {
  std::string v = SqliteVersion();
  int major = 0, minor = 0;
  ASSERT_EQ(std::sscanf(v.c_str(), "%d.%d", &major, &minor), 2) << v;
  EXPECT_EQ(major, 3);
  EXPECT_GE(minor, 27);
}

}  // namespace
}  // namespace visa::storage
