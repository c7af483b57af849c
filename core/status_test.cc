#include "core/status.h"

#include <gtest/gtest.h>

namespace visa {
namespace {

StatusOr<int> Half(int x) {
  if (x % 2 != 0) return Status::InvalidArgument("odd: " + std::to_string(x));
  return x / 2;
}

Status UsesMacro(int x, int* out) {
  StatusOr<int> h = Half(x);
  if (!h.ok()) return h.status();
  VISA_RETURN_IF_ERROR(Half(*h).status());
  *out = *h;
  return Status::Ok();
}

TEST(StatusTest, CarriesCodeAndMessage) {
  Status s = Status::NotFound("audit 'x'");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.ToString(), "NOT_FOUND: audit 'x'");
  EXPECT_EQ(s.WithContext("bank").message(), "bank: audit 'x'");
  EXPECT_EQ(Status::Ok().ToString(), "OK");
}

TEST(StatusTest, StatusOrHoldsValueOrError) {
  EXPECT_EQ(*Half(8), 4);
  EXPECT_EQ(Half(3).status().code(), StatusCode::kInvalidArgument);
  int out = 0;
  EXPECT_TRUE(UsesMacro(8, &out).ok());
  EXPECT_EQ(out, 4);
  EXPECT_EQ(UsesMacro(6, &out).message(), "odd: 3");
}

}  // namespace
}  // namespace visa
