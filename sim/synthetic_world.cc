#include "sim/synthetic_world.h"

#include <cmath>

namespace visa::sim {

double RoadCenter(double x) { return 6.0 * std::sin(x / 120.0); }
double RoadHeading(double x) { return std::atan(6.0 / 120.0 * std::cos(x / 120.0)); }

int StuffLabel(double x, double y, double z, double dz) {
  const double d = std::fabs(y - RoadCenter(x));
  const bool ground = z - dz / 2 <= 0 && z + dz / 2 > 0;
  if (d >= 27) {
    // Buildings in blocks of 30 m with 10 m gaps, 4..12 m tall.
    const double block = std::fmod(std::fabs(x), 40.0);
    const double height = 4 + 8 * (0.5 + 0.5 * std::sin(std::floor(x / 40.0) * 1.7));
    if (block < 30 && z - dz / 2 < height && z + dz / 2 > 0) return 15;
    return ground ? 14 : 17;
  }
  if (d >= 10) {
    // A tree every 15 m on the terrain, 1.5 m from its trunk, crowns to 6 m.
    const double along = std::fmod(std::fabs(x), 15.0);
    const double across = d - 17.0;
    if (std::hypot(along - 7.5, across) < 1.5 && z - dz / 2 < 6 && z + dz / 2 > 0) return 16;
    return ground ? 14 : 17;
  }
  if (!ground) return 17;
  return d < 7 ? 11 : 13;
}

}  // namespace visa::sim
