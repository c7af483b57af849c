#include "trainer/occupancy_labels.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "tests/tooling/test_data.h"

namespace visa::trainer {
namespace {

std::string TempPath(const std::string& name) {
  auto dir =
      std::filesystem::temp_directory_path() / ("visa_labels_test_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

TEST(OccupancyLabelsTest, RealOcc3dSampleHasTheDocumentedCounts) {
  StatusOr<Occ3dLabels> l = ReadOcc3dLabels(visa::testing::TestDataPath("occ3d_sample/labels.npz"));
  ASSERT_TRUE(l.ok()) << l.status().ToString();
  ASSERT_EQ(l->semantics.size(), 640000u);
  std::array<int, 18> counts{};
  for (uint8_t v : l->semantics) ++counts[v];
  const std::array<int, 18> expect = {169, 82, 0,    974, 1749, 0,    83,   0,     0,
                                      0,   0,  8433, 0,   2610, 1007, 5286, 18699, 600908};
  EXPECT_EQ(counts, expect);
  int lidar = 0, camera = 0;
  for (uint8_t v : l->mask_lidar) lidar += v;
  for (uint8_t v : l->mask_camera) camera += v;
  EXPECT_EQ(lidar, 56601);
  EXPECT_EQ(camera, 43355);
}

TEST(OccupancyLabelsTest, NpyRoundTripOfEveryIntegerDtype) {
  std::string u8 = EncodeNpy("|u1", {2, 3}, std::string("\x01\x02\x03\x04\x05\xff", 6));
  StatusOr<NpyArray> a = ParseNpy(u8);
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a->IntAt(5), 255);
  EXPECT_EQ(u8.size() % 64, 6u);  // header padded to 64 bytes, then the 6 data bytes
  int64_t vals[2] = {-3, 1LL << 40};
  StatusOr<NpyArray> b =
      ParseNpy(EncodeNpy("<i8", {2}, std::string(reinterpret_cast<char*>(vals), 16)));
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(b->IntAt(0), -3);
  EXPECT_EQ(b->IntAt(1), 1LL << 40);
  int16_t s16 = -2;
  EXPECT_EQ(
      ParseNpy(EncodeNpy("<i2", {1}, std::string(reinterpret_cast<char*>(&s16), 2)))->IntAt(0), -2);
}

TEST(OccupancyLabelsTest, NpyErrorsNameTheProblem) {
  EXPECT_NE(ParseNpy("garbage").status().message().find("magic"), std::string::npos);
  std::string f4 = EncodeNpy("<f4", {1}, std::string(4, '\0'));
  EXPECT_NE(ParseNpy(f4).status().message().find("dtype"), std::string::npos);
  std::string trunc = EncodeNpy("|u1", {10}, std::string(3, '\0'));
  EXPECT_NE(ParseNpy(trunc).status().message().find("truncated"), std::string::npos);
  EXPECT_EQ(ReadNpyFile("/nonexistent/x.npy").status().code(), StatusCode::kNotFound);
  // A header may claim any shape: an element count that overflows 64 bits (2^40 x 2^40 x 16)
  // or needs more bytes than the file holds is "truncated", never a wrapped-around size.
  for (std::vector<int64_t> shape :
       std::vector<std::vector<int64_t>>{{int64_t{1} << 40, int64_t{1} << 40, 16},
                                         {int64_t{1} << 40, 0},
                                         {0, int64_t{1} << 40, 3},
                                         // empty, but 2^40 x 2^40 overflowed size() first
                                         {int64_t{1} << 40, int64_t{1} << 40, 0}}) {
    StatusOr<NpyArray> a = ParseNpy(EncodeNpy("<i8", shape, std::string(64, '\1')));
    if (std::find(shape.begin(), shape.end(), 0) != shape.end()) {
      ASSERT_TRUE(a.ok()) << a.status().ToString();
      EXPECT_EQ(a->size(), 0);
    } else {
      EXPECT_NE(a.status().message().find("truncated"), std::string::npos) << a.status().ToString();
    }
  }
}

TEST(OccupancyLabelsTest, SurroundOccSparseRowsBecomeDense) {
  const GridSpec& g = SurroundOccGrid();
  std::vector<int64_t> rows = {0, 0, 0, 4, 199, 199, 15, 11, 10, 20, 3, 0};
  std::string path = TempPath("so.npy");
  ASSERT_TRUE(WriteNpyFile(path, "<i8", {3, 4},
                           std::string(reinterpret_cast<char*>(rows.data()), rows.size() * 8))
                  .ok());
  StatusOr<std::vector<uint8_t>> d = ReadSurroundOccLabels(path);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ((*d)[g.Flat(0, 0, 0)], 4);
  EXPECT_EQ((*d)[g.Flat(199, 199, 15)], 11);
  EXPECT_EQ((*d)[g.Flat(10, 20, 3)], 0);
  int empty = 0;
  for (uint8_t v : *d) empty += v == kOccupancyFree;
  EXPECT_EQ(empty, 640000 - 3);
  rows[4] = 200;  // x out of range
  ASSERT_TRUE(WriteNpyFile(path, "<i8", {3, 4},
                           std::string(reinterpret_cast<char*>(rows.data()), rows.size() * 8))
                  .ok());
  StatusOr<std::vector<uint8_t>> bad = ReadSurroundOccLabels(path);
  EXPECT_EQ(bad.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("row 1"), std::string::npos) << bad.status().message();
}

TEST(OccupancyLabelsTest, NpzRoundTripAndMissingMembers) {
  std::string sem(640000, '\x11');  // 17 free
  sem[5] = 4;
  std::string mask(640000, '\x01');
  std::string path = TempPath("labels.npz");
  ASSERT_TRUE(WriteNpz(path, {{"semantics", EncodeNpy("|u1", {200, 200, 16}, sem)},
                              {"mask_lidar", EncodeNpy("|u1", {200, 200, 16}, mask)},
                              {"mask_camera", EncodeNpy("|u1", {200, 200, 16}, mask)}})
                  .ok());
  StatusOr<Occ3dLabels> l = ReadOcc3dLabels(path);
  ASSERT_TRUE(l.ok()) << l.status().ToString();
  EXPECT_EQ(l->semantics[5], 4);
  EXPECT_EQ(l->mask_camera.size(), 640000u);
  ASSERT_TRUE(WriteNpz(path, {{"semantics", EncodeNpy("|u1", {200, 200, 16}, sem)}}).ok());
  EXPECT_EQ(ReadOcc3dLabels(path).status().code(), StatusCode::kInvalidArgument);
  EXPECT_TRUE(ReadOcc3dLabels(path, /*require_masks=*/false).ok());
  ASSERT_TRUE(WriteNpz(path, {{"semantics", EncodeNpy("|u1", {200, 200, 15}, sem)}}).ok());
  EXPECT_NE(ReadOcc3dLabels(path, false).status().message().find("shape"), std::string::npos);
  std::ofstream(path) << "not a zip";
  EXPECT_EQ(ReadOcc3dLabels(path).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadOcc3dLabels(path + ".absent").status().code(), StatusCode::kNotFound);
}

}  // namespace
}  // namespace visa::trainer
