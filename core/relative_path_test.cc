#include "core/relative_path.h"

#include <gtest/gtest.h>

#include <vector>

namespace visa {
namespace {

TEST(RelativePath, AcceptsPathsThatStayUnderTheRoot) {
  for (const char* p : {"crops/a.jpg", "samples/CAM_FRONT/n015.jpg", "./crops/a.jpg",
                        "crops/../crops/a.jpg", "a", "a//b", "crops/...jpg"}) {
    EXPECT_TRUE(CheckRelativePath(p, "image_path").ok()) << p;
  }
  StatusOr<std::string> p = PathUnderRoot("/data/nuscenes", "samples/a.jpg", "filename");
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(*p, "/data/nuscenes/samples/a.jpg");
  EXPECT_EQ(*PathUnderRoot("/data/", "a", "f"), "/data/a");
}

TEST(RelativePath, RefusesPathsThatLeaveTheRootNamingTheField) {
  struct Case {
    std::string path;
    const char* why;
  };
  const Case cases[] = {
      {"", "empty"},
      {"/etc/passwd", "absolute"},
      {"../secret.jpg", "leaves its root"},
      {"crops/../../secret.jpg", "leaves its root"},
      {"crops/../..", "leaves its root"},
      {"./..", "leaves its root"},
      {"crops/..", "names its root"},
      {".", "names its root"},
      {"..\\windows", "backslash"},
      {std::string("a\0/../../b", 10), "NUL"},
  };
  for (const Case& c : cases) {
    Status s = CheckRelativePath(c.path, "record.image_path");
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.path;
    EXPECT_EQ(s.message().rfind("record.image_path: ", 0), 0u) << s.message();
    EXPECT_NE(s.message().find(c.why), std::string::npos) << s.message();
    EXPECT_FALSE(PathUnderRoot("/root", c.path, "record.image_path").ok()) << c.path;
  }
}

TEST(RelativePath, PathComponents) {
  EXPECT_TRUE(CheckPathComponent("scene-0061", "scene.name").ok());
  for (const std::string& bad :
       std::vector<std::string>{"", ".", "..", "a/b", "..\\x", std::string("a\0b", 3)}) {
    Status s = CheckPathComponent(bad, "scene.name");
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(s.message().rfind("scene.name: ", 0), 0u) << s.message();
  }
}

}  // namespace
}  // namespace visa
