#include "storage/shard_files.h"

#include <gtest/gtest.h>

namespace visa::storage::internal {
namespace {

TEST(ShardFilesTest, NamesParseBack) {
  EXPECT_EQ(ShardFileName(3, 16), "shard-00003-of-00016.sqlite");
  auto p = ParseShardFileName("shard-00003-of-00016.sqlite");
  ASSERT_TRUE(p.has_value());
  EXPECT_EQ(p->index, 3u);
  EXPECT_EQ(p->count, 16u);
  for (const char* bad :
       {"shard-00016-of-00016.sqlite", "shard-3-of-16.sqlite", "shard-00003-of-00016.sqlite-wal",
        "shard-00000-of-00000.sqlite", "notes.txt", "shard-0000a-of-00016.sqlite"}) {
    EXPECT_FALSE(ParseShardFileName(bad).has_value()) << bad;
  }
}

TEST(ShardFilesTest, SetChecks) {
  EXPECT_EQ(*CheckShardSet("d", {{0, 2}, {1, 2}}), 2u);
  EXPECT_EQ(CheckShardSet("d", {}).status().code(), StatusCode::kNotFound);
  EXPECT_EQ(CheckShardSet("d", {{0, 2}}).status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(CheckShardSet("d", {{0, 2}, {1, 2}, {0, 3}}).status().code(),
            StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace visa::storage::internal
