#include "tests/tooling/html_check.h"

#include <gtest/gtest.h>

namespace visa::testing {
namespace {

TEST(HtmlCheckTest, AcceptsNestedElementsAndListsImages) {
  HtmlCheck c = CheckHtml(
      "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>a>b{}</style></head>"
      "<body><p>x<br></p><img src=\"a.png\" alt=\"a\"><map name=\"m\"><area coords=\"1\">"
      "</map></body></html>");
  EXPECT_TRUE(c.well_formed) << c.error;
  EXPECT_EQ(c.img_srcs, std::vector<std::string>{"a.png"});
}

TEST(HtmlCheckTest, RejectsMisnestedUnclosedAndUnquoted) {
  EXPECT_FALSE(CheckHtml("<html><body><p></body></html>").well_formed);
  EXPECT_FALSE(CheckHtml("<html><body>").well_formed);
  EXPECT_FALSE(CheckHtml("<p title=\"x>y</p>").well_formed);
  EXPECT_FALSE(CheckHtml("<img alt=\"no src\">").well_formed);
  EXPECT_EQ(CheckHtml("<div></span>").error, "at byte 5: </span> closes div");
}

}  // namespace
}  // namespace visa::testing
