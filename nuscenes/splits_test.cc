#include "nuscenes/splits.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>

#include "tests/tooling/subprocess.h"

namespace visa::nuscenes {
namespace {

TEST(Splits, DevkitSizesAndDisjoint) {
  auto train = SplitScenes("train", "v1.0-trainval");
  auto val = SplitScenes("val", "v1.0-trainval");
  auto test = SplitScenes("test", "v1.0-test");
  ASSERT_TRUE(train.ok() && val.ok() && test.ok());
  EXPECT_EQ(train->size(), 700u);
  EXPECT_EQ(val->size(), 150u);
  EXPECT_EQ(test->size(), 150u);
  std::set<std::string> all(train->begin(), train->end());
  all.insert(val->begin(), val->end());
  all.insert(test->begin(), test->end());
  EXPECT_EQ(all.size(), 1000u);  // the devkit asserts the same
  EXPECT_EQ(train->front(), "scene-0001");
  EXPECT_EQ(train->back(), "scene-1110");
  EXPECT_EQ(val->front(), "scene-0003");
  EXPECT_TRUE(all.count("scene-0553"));
}

TEST(Splits, MiniAndMismatches) {
  auto mini = SplitScenes("train", "v1.0-mini");
  ASSERT_TRUE(mini.ok());
  EXPECT_EQ(*mini,
            (std::vector<std::string>{"scene-0061", "scene-0553", "scene-0655", "scene-0757",
                                      "scene-0796", "scene-1077", "scene-1094", "scene-1100"}));
  EXPECT_EQ(SplitScenes("mini_val", "v1.0-mini")->size(), 2u);
  EXPECT_EQ(SplitScenes("mini_train", "v1.0-trainval").status().code(),
            StatusCode::kInvalidArgument);
  EXPECT_EQ(SplitScenes("test", "v1.0-trainval").status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(SplitScenes("trian", "v1.0-trainval").status().code(), StatusCode::kInvalidArgument);
}

TEST(Splits, SceneListFile) {
  std::string dir = testing::MakeTempDir("splits");
  std::ofstream(dir + "/ok.txt") << "# my scenes\nscene-0061\n\n  scene-0103 \n";
  auto ok = ReadSceneList(dir + "/ok.txt");
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(*ok, (std::vector<std::string>{"scene-0061", "scene-0103"}));
  std::ofstream(dir + "/dup.txt") << "scene-0061\nscene-0061\n";
  Status dup = ReadSceneList(dir + "/dup.txt").status();
  EXPECT_NE(dup.message().find("dup.txt:2"), std::string::npos) << dup.ToString();
  EXPECT_EQ(ReadSceneList(dir + "/none.txt").status().code(), StatusCode::kNotFound);
  std::ofstream(dir + "/empty.txt") << "# nothing\n";
  EXPECT_EQ(ReadSceneList(dir + "/empty.txt").status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace visa::nuscenes
