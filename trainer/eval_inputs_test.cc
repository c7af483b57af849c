#include "trainer/eval_inputs.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "trainer/npy.h"

namespace visa::trainer {
namespace {

namespace fs = std::filesystem;

TEST(EvalInputsTest, FlagsBecomeASpecAndBadFlagsAreNamed) {
  StatusOr<EvalSpec> s = SpecFromFlags("gaussianworld", "", "", "");
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(s->ignore_label0);
  s = SpecFromFlags("occ3d", "1-16", "lidar", "full");
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s->miou_classes.size(), 16u);
  EXPECT_EQ(s->mask, EvalMask::kLidar);
  EXPECT_EQ(s->absent, AbsentClass::kFull);
  for (auto [p, c, m, a, flag] : {std::tuple{"surround", "", "", "", "--protocol"},
                                  std::tuple{"occ3d", "1-17", "", "", "--classes"},
                                  std::tuple{"occ3d", "", "some", "", "--mask"},
                                  std::tuple{"occ3d", "", "", "half", "--absent"},
                                  std::tuple{"surroundocc", "", "camera", "", "--mask camera"}}) {
    StatusOr<EvalSpec> bad = SpecFromFlags(p, c, m, a);
    ASSERT_EQ(bad.status().code(), StatusCode::kInvalidArgument) << p;
    EXPECT_EQ(bad.status().message().rfind(flag, 0), 0u) << bad.status().message();
  }
  EXPECT_EQ(*ParseHorizons("6,1,2,2", "--forecast"), (std::vector<int>{1, 2, 6}));
  for (const char* bad : {"", "0", "1,,2", "41", "a", "1.5"}) {
    StatusOr<std::vector<int>> h = ParseHorizons(bad, "--forecast");
    ASSERT_FALSE(h.ok()) << bad;
    EXPECT_EQ(h.status().message().rfind("--forecast: '", 0), 0u) << h.status().message();
  }
}

TEST(EvalInputsTest, SparsePredictionsTakeTheProtocolsEmptyLabel) {
  const fs::path dir = fs::temp_directory_path() / ("visa_eval_inputs_" + std::to_string(getpid()));
  fs::create_directories(dir);
  // One car row at (0, 0, 0): a SurroundOcc file, whose absent voxels are empty.
  const int64_t row[4] = {0, 0, 0, 4};
  const std::string path = (dir / "p.npy").string();
  ASSERT_TRUE(WriteNpyFile(path, "<i8", {1, 4},
                           std::string_view(reinterpret_cast<const char*>(row), sizeof row))
                  .ok());
  StatusOr<std::vector<uint8_t>> so =
      ReadPrediction(path, SurroundOccGrid(), SpecFor(Protocol::kSurroundOcc));
  ASSERT_TRUE(so.ok()) << so.status().ToString();
  EXPECT_EQ((*so)[0], 4);
  EXPECT_EQ((*so)[1], 0);  // empty is 0 under surroundocc
  StatusOr<std::vector<uint8_t>> gw =
      ReadPrediction(path, SurroundOccGrid(), SpecFor(Protocol::kGaussianWorld));
  ASSERT_TRUE(gw.ok());
  EXPECT_EQ((*gw)[1], kOccupancyFree);
  // A dense 0-empty grid under gaussianworld is refused, naming the file and the protocol.
  std::string zeros(640000, '\0');
  const std::string dense = (dir / "d.npy").string();
  ASSERT_TRUE(WriteNpyFile(dense, "|u1", {200, 200, 16}, zeros).ok());
  StatusOr<std::vector<uint8_t>> refused =
      ReadPrediction(dense, SurroundOccGrid(), SpecFor(Protocol::kGaussianWorld));
  ASSERT_EQ(refused.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find(dense), std::string::npos);
  EXPECT_NE(refused.status().message().find("--protocol surroundocc"), std::string::npos);
  EXPECT_EQ(FindPrediction(dir, "p.npz"), dir / "p.npy");  // the other extension
  EXPECT_FALSE(FindPrediction(dir, "q.npy").has_value());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace visa::trainer
