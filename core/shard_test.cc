#include "core/shard.h"

#include <gtest/gtest.h>

namespace visa {
namespace {

// Pinned forever: changing these would reroute every bank on disk.
TEST(ShardTest, Fnv1a64MatchesTheReferenceVectors) {
  EXPECT_EQ(Fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(Fnv1a64("a"), 0xaf63dc4c8601ec8cULL);
  EXPECT_EQ(Fnv1a64("foobar"), 0x85944171f73967e8ULL);
}

TEST(ShardTest, ShardOfIsPinned) {
  EXPECT_EQ(ShardOf("e93e98b63d3b40209056d129dc53ceee", 16),
            Fnv1a64("e93e98b63d3b40209056d129dc53ceee") % 16);
  EXPECT_EQ(ShardOf("a", 16), 0xaf63dc4c8601ec8cULL % 16);
  EXPECT_EQ(ShardOf("a", 16), 12u);
  EXPECT_EQ(ShardOf("foobar", 7), 0x85944171f73967e8ULL % 7);
  EXPECT_EQ(ShardOf("anything", 1), 0u);
}

}  // namespace
}  // namespace visa
