#include "core/suggest.h"

#include <gtest/gtest.h>

namespace visa {
namespace {

TEST(SuggestTest, EditDistanceCountsEditsAndSwaps) {
  EXPECT_EQ(EditDistance("", ""), 0);
  EXPECT_EQ(EditDistance("bus", ""), 3);
  EXPECT_EQ(EditDistance("bus", "buss"), 1);
  EXPECT_EQ(EditDistance("threads", "trheads"), 1);  // a swap of neighbours
  EXPECT_EQ(EditDistance("Car", "car"), 0);
  EXPECT_EQ(EditDistance("kitten", "sitting"), 3);
}

TEST(SuggestTest, ClosestIsTheNearestLikelyTypo) {
  const std::vector<std::string> classes = {"car",     "truck",      "bus",
                                            "trailer", "pedestrian", "traffic_cone"};
  EXPECT_EQ(Closest("buss", classes), "bus");
  EXPECT_EQ(Closest("pedestrain", classes), "pedestrian");
  EXPECT_EQ(Closest("trafic_cone", classes), "traffic_cone");
  EXPECT_EQ(Closest("airplane", classes), "");  // nothing near: no guess
  EXPECT_EQ(DidYouMean("trcuk", classes), " (did you mean 'truck'?)");
  EXPECT_EQ(DidYouMean("zzz", classes), "");
}

TEST(SuggestTest, UnknownClassNamesTheClosestAndAll) {
  const std::string m = UnknownClassMessage("pedestrain");
  EXPECT_NE(m.find("'pedestrain' is not an object class (did you mean 'pedestrian'?)"),
            std::string::npos)
      << m;
  for (const char* c : {"barrier", "bicycle", "bus", "car", "construction_vehicle", "motorcycle",
                        "pedestrian", "traffic_cone", "trailer", "truck"}) {
    EXPECT_NE(m.find(c), std::string::npos) << c;
  }
}

}  // namespace
}  // namespace visa
