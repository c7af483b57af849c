#include "core/view_key.h"

#include <gtest/gtest.h>

#include "core/shard.h"

namespace visa {
namespace {

TEST(ViewKeyTest, ViewZeroIsTheInstanceKeyAndFurtherViewsCarryASuffix) {
  EXPECT_EQ(ViewKey("abc", 0), "abc");
  EXPECT_EQ(ViewKey("abc", 1), "abc#v1");
  EXPECT_EQ(ViewKey("s/3/4", 7), "s/3/4#v7");
}

TEST(ViewKeyTest, InstanceKeyOfKeyStripsOnlyAWellFormedSuffix) {
  EXPECT_EQ(InstanceKeyOfKey("abc#v1"), "abc");
  EXPECT_EQ(InstanceKeyOfKey("abc#v7"), "abc");
  EXPECT_EQ(ViewRankOfKey("abc#v7"), 7);
  for (const char* k : {"abc", "abc#v0", "abc#v8", "abc#v", "#v1", "abc#w1", "abc#v12", "v1"}) {
    EXPECT_EQ(InstanceKeyOfKey(k), k) << k;
    EXPECT_EQ(ViewRankOfKey(k), 0) << k;
  }
}

TEST(ViewKeyTest, EveryViewLivesInItsInstancesShard) {
  for (uint32_t n : {1u, 4u, 16u, 97u}) {
    for (const char* inst : {"e93e98b63d3b40209056d129dc53ceee", "s/0/1", "x"}) {
      for (int k = 0; k < kMaxViews; ++k) {
        EXPECT_EQ(ShardOfAuditKey(ViewKey(inst, k), n), ShardOf(inst, n)) << inst << " " << k;
      }
    }
  }
  // Keys without a suffix keep the pinned shard function.
  EXPECT_EQ(ShardOfAuditKey("abc#v0", 16), ShardOf("abc#v0", 16));
}

CropRecord View(std::string key, int rank, std::string instance) {
  CropRecord c;
  c.audit_key = std::move(key);
  c.view_rank = rank;
  c.instance_key = std::move(instance);
  return c;
}

TEST(ViewKeyTest, CheckViewFieldsAcceptsConsistentViews) {
  EXPECT_TRUE(CheckViewFields(View("abc", 0, "")).ok());
  EXPECT_TRUE(CheckViewFields(View("abc#v3", 3, "abc")).ok());
  CropRecord c = View("abc#v2", 2, "abc");
  EXPECT_EQ(InstanceKeyOf(c), "abc");
  EXPECT_EQ(InstanceKeyOf(View("abc", 0, "")), "abc");
}

TEST(ViewKeyTest, CheckViewFieldsNamesTheInconsistentField) {
  struct Case {
    CropRecord crop;
    const char* field;
  } cases[] = {
      {View("abc", -1, ""), "p.view_rank"},      {View("abc#v8", 8, "abc"), "p.view_rank"},
      {View("abc", 0, "abc"), "p.instance_key"}, {View("abc#v1", 0, ""), "p.audit_key"},
      {View("abc#v1", 1, ""), "p.instance_key"}, {View("abc#v1#v1", 1, "abc#v1"), "p.instance_key"},
      {View("abc#v2", 1, "abc"), "p.audit_key"}, {View("abd#v1", 1, "abc"), "p.audit_key"},
  };
  for (const Case& c : cases) {
    Status s = CheckViewFields(c.crop, "p.");
    ASSERT_FALSE(s.ok()) << c.crop.audit_key;
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
    EXPECT_EQ(s.message().rfind(c.field, 0), 0u) << s.message();
  }
}

}  // namespace
}  // namespace visa
