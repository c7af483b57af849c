#include "server/stream_slots.h"

#include <gtest/gtest.h>

namespace visa::server {
namespace {

StreamSlots SubmitSlots() {
  return StreamSlots({"SubmitCrops", "streams", 3, "limits.max_submit_streams", 2,
                      "limits.max_submit_streams_per_token", "finish one of them first",
                      "retry when one has finished"});
}

// A token gets its share and no more; the writers together get the total and no more; an admin
// is refused for its share only; a slot given back is free again.
TEST(StreamSlotsTest, ShareTotalAndAdmins) {
  StreamSlots slots = SubmitSlots();
  EXPECT_TRUE(slots.Take(0, false).ok());
  EXPECT_TRUE(slots.Take(0, false).ok());
  Status share = slots.Take(0, false);
  EXPECT_EQ(share.code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(share.message(),
            "SubmitCrops: this token already holds its share of open streams (2, "
            "limits.max_submit_streams_per_token); finish one of them first");
  EXPECT_TRUE(slots.Take(1, false).ok());  // the third of three
  Status total = slots.Take(2, false);
  EXPECT_EQ(total.code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(total.message(),
            "SubmitCrops: 3 streams are open already (limits.max_submit_streams); retry when one "
            "has finished");
  // An admin is not counted in the total, only in its share.
  EXPECT_TRUE(slots.Take(9, true).ok());
  EXPECT_TRUE(slots.Take(9, true).ok());
  EXPECT_EQ(slots.Take(9, true).code(), StatusCode::kResourceExhausted);
  EXPECT_EQ(slots.open(), 5);
  slots.Give(0, false);
  EXPECT_TRUE(slots.Take(2, false).ok());
  EXPECT_EQ(slots.Take(2, false).code(), StatusCode::kResourceExhausted);  // the total again
  slots.Give(9, true);
  slots.Give(9, true);
  EXPECT_EQ(slots.open(), 3);
}

}  // namespace
}  // namespace visa::server
