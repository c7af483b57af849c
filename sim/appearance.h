// The appearance code shared by the synthetic dataset generator (which paints objects) and the
// VLM simulator (which sees only the crop's pixels and must recognize the class from them).
// This is the one definition both sides use; the simulator never receives a label.
//
// Each object class has a hue (degrees, HSV). Confusable groups of the paper have nearby
// hues, so noise in a small, dark or cut crop moves the answer inside its group:
//   large vehicles  bus 200, truck 214, trailer 228, construction_vehicle 242   (blues)
//   two-wheelers    bicycle 100, motorcycle 116                                 (greens)
//   road furniture  traffic_cone 18, barrier 34                                 (oranges)
//   car 300 (magenta), pedestrian 58 (yellow)
// Objects are painted with saturation kObjectSaturation and a value (brightness) per face
// between kMinShade and kMaxShade; backgrounds use saturation below kBackgroundMaxSaturation,
// so a saturated pixel is an object pixel.
//
// Thread safety: pure functions.
#ifndef VISA_SIM_APPEARANCE_H_
#define VISA_SIM_APPEARANCE_H_

#include <array>
#include <cmath>
#include <cstdint>

#include "core/taxonomy.h"

namespace visa::sim {

inline constexpr double kObjectSaturation = 0.85;
inline constexpr double kMinShade = 0.35;
inline constexpr double kMaxShade = 0.95;
inline constexpr double kBackgroundMaxSaturation = 0.25;

// Hue in degrees [0, 360) of each class, in ObjectClass order.
inline constexpr std::array<double, kNumObjectClasses> kClassHue = {
    34,   // barrier
    100,  // bicycle
    200,  // bus
    300,  // car
    242,  // construction_vehicle
    116,  // motorcycle
    58,   // pedestrian
    18,   // traffic_cone
    228,  // trailer
    214,  // truck
};

inline double ClassHue(ObjectClass c) { return kClassHue[Index(c)]; }

// Smallest angle between two hues, degrees in [0, 180].
inline double HueDistance(double a, double b) {
  double d = std::fmod(std::fabs(a - b), 360.0);
  return d > 180 ? 360 - d : d;
}

// HSV (h in degrees, s and v in [0,1]) to 8-bit RGB.
inline std::array<uint8_t, 3> HsvToRgb(double h, double s, double v) {
  h = std::fmod(std::fmod(h, 360.0) + 360.0, 360.0);
  double c = v * s, x = c * (1 - std::fabs(std::fmod(h / 60.0, 2) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  if (h < 60)
    r = c, g = x;
  else if (h < 120)
    r = x, g = c;
  else if (h < 180)
    g = c, b = x;
  else if (h < 240)
    g = x, b = c;
  else if (h < 300)
    r = x, b = c;
  else
    r = c, b = x;
  auto q = [m](double t) { return static_cast<uint8_t>(std::lround((t + m) * 255.0)); };
  return {q(r), q(g), q(b)};
}

// The paint of class c at face brightness `shade` in [kMinShade, kMaxShade], as RGB.
inline std::array<uint8_t, 3> ClassColor(ObjectClass c, double shade) {
  return HsvToRgb(ClassHue(c), kObjectSaturation, shade);
}

// The class whose hue is nearest to `hue`; *margin (if given) is the hue distance to the
// second-nearest class minus the distance to the nearest (small = ambiguous).
inline ObjectClass NearestClassByHue(double hue, double* margin = nullptr) {
  int best = 0, second = -1;
  for (int i = 1; i < kNumObjectClasses; ++i) {
    double d = HueDistance(hue, kClassHue[i]);
    if (d < HueDistance(hue, kClassHue[best])) {
      second = best;
      best = i;
    } else if (second < 0 || d < HueDistance(hue, kClassHue[second])) {
      second = i;
    }
  }
  if (margin != nullptr) {
    *margin = HueDistance(hue, kClassHue[second]) - HueDistance(hue, kClassHue[best]);
  }
  return ObjectClassAt(best);
}

}  // namespace visa::sim

#endif  // VISA_SIM_APPEARANCE_H_
