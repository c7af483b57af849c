#include "sim/vlm_sim_judge.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <random>

#include <opencv2/core.hpp>

#include "sim/appearance.h"
#include "sim/vlm_sim_faults.h"  // Mix64

namespace visa::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
// Between background (< 0.25) and object (0.85) saturation.
constexpr double kSaturatedThreshold = 0.55;
// Below this value (brightness) saturation is JPEG noise.
constexpr double kMinValue = 0.08;

double Clamp01(double x) { return std::clamp(x, 0.0, 1.0); }
double Round2(double x) { return std::round(x * 100.0) / 100.0; }

std::string_view Subtype(ObjectClass c) {
  switch (c) {
    case ObjectClass::kBarrier:
      return "concrete barrier";
    case ObjectClass::kBicycle:
      return "bicycle";
    case ObjectClass::kBus:
      return "city bus";
    case ObjectClass::kCar:
      return "sedan";
    case ObjectClass::kConstructionVehicle:
      return "excavator";
    case ObjectClass::kMotorcycle:
      return "motorcycle";
    case ObjectClass::kPedestrian:
      return "adult pedestrian";
    case ObjectClass::kTrafficCone:
      return "traffic cone";
    case ObjectClass::kTrailer:
      return "semi-trailer";
    case ObjectClass::kTruck:
      return "box truck";
  }
  return "object";
}

double MotionPrior(ObjectClass c) {
  constexpr double kPrior[kNumObjectClasses] = {0.02, 0.55, 0.6,  0.65, 0.3,
                                                0.6,  0.6,  0.01, 0.35, 0.55};
  return kPrior[Index(c)];
}

std::string ColorWord(double hue) {
  if (hue < 12 || hue >= 330) return "red";
  if (hue < 45) return "orange";
  if (hue < 75) return "yellow";
  if (hue < 160) return "green";
  if (hue < 260) return "blue";
  return "magenta";
}

}  // namespace

namespace {

// cos and sin of a hue in degrees, from a table at 1/4 degree with linear interpolation
// (error below 3e-6): the simulator measures every pixel of every crop it is sent, and two
// libm calls per pixel were most of its cost.
struct HueCircle {
  static constexpr int kSteps = 4 * 360;
  double c[kSteps + 1], s[kSteps + 1];
  HueCircle() {
    for (int i = 0; i <= kSteps; ++i) {
      c[i] = std::cos(i * 2 * kPi / kSteps);
      s[i] = std::sin(i * 2 * kPi / kSteps);
    }
  }
  void At(double hue, double* cos_out, double* sin_out) const {
    double x = std::clamp(hue, 0.0, 360.0) * (kSteps / 360.0);
    int i = std::min(static_cast<int>(x), kSteps - 1);
    double t = x - i;
    *cos_out = c[i] + (c[i + 1] - c[i]) * t;
    *sin_out = s[i] + (s[i + 1] - s[i]) * t;
  }
};

}  // namespace

CropFeatures MeasureCrop(const cv::Mat& image) {
  CropFeatures f;
  f.width = image.cols;
  f.height = image.rows;
  if (image.empty()) return f;
  cv::Mat bgr = image;
  if (image.type() != CV_8UC3) image.convertTo(bgr, CV_8UC3);
  static const HueCircle circle;
  double sx = 0, sy = 0, sv = 0;
  int64_t count = 0, border = 0, border_hits = 0;
  for (int y = 0; y < bgr.rows; ++y) {
    const uchar* row = bgr.ptr<uchar>(y);
    const bool edge_row = y == 0 || y == bgr.rows - 1;
    for (int x = 0; x < bgr.cols; ++x) {
      // HSV as OpenCV's float conversion computes it (H in [0,360), S and V in [0,1]).
      const float b = row[3 * x] / 255.f, g = row[3 * x + 1] / 255.f, r = row[3 * x + 2] / 255.f;
      const float v = std::max({r, g, b});
      const float diff = v - std::min({r, g, b});
      const float sat = diff / (std::fabs(v) + FLT_EPSILON);
      const bool object = sat >= kSaturatedThreshold && v >= kMinValue;
      const bool on_border = edge_row || x == 0 || x == bgr.cols - 1;
      if (on_border) {
        ++border;
        border_hits += object;
      }
      if (!object) continue;
      const float k = 60.f / (diff + FLT_EPSILON);
      float h = v == r ? (g - b) * k : v == g ? (b - r) * k + 120.f : (r - g) * k + 240.f;
      if (h < 0) h += 360.f;
      double ch, sh;
      circle.At(h, &ch, &sh);
      ++count;
      sx += ch;
      sy += sh;
      sv += v;
    }
  }
  const double n = static_cast<double>(bgr.rows) * bgr.cols;
  f.object_fraction = static_cast<double>(count) / n;
  f.edge_fraction = border > 0 ? static_cast<double>(border_hits) / static_cast<double>(border) : 0;
  if (count > 0) {
    double h = std::atan2(sy, sx) * 180.0 / kPi;
    f.mean_hue = h < 0 ? h + 360 : h;
    f.brightness = sv / static_cast<double>(count);
  }
  return f;
}

SimAnswer JudgeCrop(const cv::Mat& bgr, uint64_t seed) {
  SimAnswer a;
  a.features = MeasureCrop(bgr);
  const CropFeatures& f = a.features;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);

  const int64_t object_pixels =
      static_cast<int64_t>(std::llround(f.object_fraction * f.width * f.height));
  if (object_pixels < 6) {
    // Nothing recognizable: a low-confidence guess, as a model would still give.
    a.cls = ObjectClassAt(static_cast<int>(rng() % kNumObjectClasses));
    a.confidence = 0.12;
    a.reliability = 0.05;
    a.visibility = Visibility::kPoor;
    a.subtype = "unclear object";
    a.motion_likelihood = 0.3;
    a.reason = "No distinct object is visible in the crop; the guess is unreliable.";
    return a;
  }

  // Quality factors in [0,1], each 1 when the crop is fine on that count.
  const double size = std::min(f.width, f.height);
  const double q_size = Clamp01((size - 16.0) / 48.0);
  const double q_dark = Clamp01((f.brightness - 0.15) / 0.3);
  const double q_cut = Clamp01(1.0 - 2.0 * f.edge_fraction);
  const double q_occ = Clamp01(f.object_fraction / 0.2);
  auto soft = [](double q) { return 0.3 + 0.7 * q; };
  a.reliability = Round2(0.97 * soft(q_size) * soft(q_dark) * soft(q_cut) * soft(q_occ));
  a.visibility = a.reliability >= 0.65   ? Visibility::kClear
                 : a.reliability >= 0.35 ? Visibility::kPartial
                                         : Visibility::kPoor;

  // What the model believes it sees: the hue, blurred by how bad the crop is.
  const double sigma = 1.5 + 20.0 * std::pow(1.0 - a.reliability, 1.5);
  const double seen = std::fmod(f.mean_hue + sigma * gauss(rng) + 360.0, 360.0);
  double margin = 0;
  a.cls = NearestClassByHue(seen, &margin);
  a.confidence = Round2(std::clamp(
      (0.35 + 0.6 * std::min(1.0, margin / 12.0)) * (0.4 + 0.6 * a.reliability), 0.05, 0.99));

  // Confusions: the next hue neighbours, sharing what confidence leaves.
  std::vector<std::pair<double, int>> others;
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (i == Index(a.cls)) continue;
    const double d = HueDistance(seen, kClassHue[i]);
    if (d <= 60) others.emplace_back(d, i);
  }
  std::sort(others.begin(), others.end());
  double share = 1.0 - a.confidence;
  for (size_t k = 0; k < others.size() && k < 2; ++k) {
    const double c = Round2(share * (k == 0 ? 0.6 : 0.5));
    if (c < 0.01) break;
    a.confusions.push_back({ObjectClassAt(others[k].second), c});
    share -= c;
  }

  a.subtype = std::string(Subtype(a.cls));
  a.motion_likelihood = Round2(MotionPrior(a.cls));
  char buf[160];
  std::snprintf(buf, sizeof buf, "A %s %s-like shape (hue %.0f) covers %.0f%% of the crop",
                ColorWord(f.mean_hue).c_str(), a.subtype.c_str(), f.mean_hue,
                100.0 * f.object_fraction);
  a.reason = buf;
  std::vector<std::string> notes;
  if (q_size < 0.7) notes.push_back("the crop is small");
  if (q_dark < 0.7) notes.push_back("it is dark");
  if (q_cut < 0.7) notes.push_back("the object is cut at the crop edge");
  if (q_occ < 0.7) notes.push_back("most of the object is hidden");
  for (size_t i = 0; i < notes.size(); ++i) a.reason += (i == 0 ? "; " : ", ") + notes[i];
  a.reason += ".";
  return a;
}

SimAnswer HashedAnswer(uint64_t seed) {
  SimAnswer a;
  const uint64_t h = Mix64(seed);
  a.cls = ObjectClassAt(static_cast<int>(h % kNumObjectClasses));
  a.reliability = Round2(0.5 + 0.49 * static_cast<double>((h >> 8) % 100) / 99.0);
  a.visibility = a.reliability >= 0.65 ? Visibility::kClear : Visibility::kPartial;
  a.confidence = Round2(0.4 + 0.55 * static_cast<double>((h >> 16) % 100) / 99.0);
  const ObjectClass other = ObjectClassAt(static_cast<int>(
      (Index(a.cls) + 1 + (h >> 24) % (kNumObjectClasses - 1)) % kNumObjectClasses));
  const double c = Round2((1.0 - a.confidence) * 0.6);
  if (c >= 0.01) a.confusions.push_back({other, c});
  a.subtype = std::string(Subtype(a.cls));
  a.motion_likelihood = Round2(MotionPrior(a.cls));
  a.reason = "Answered from the image's hash; no pixel was read.";
  return a;
}

nlohmann::json SimAnswerToJson(const SimAnswer& a, bool prompt_spelling) {
  nlohmann::json confusions = nlohmann::json::array();
  for (const Confusion& c : a.confusions) {
    confusions.push_back({{"class", ObjectClassName(c.cls)}, {"confidence", c.confidence}});
  }
  nlohmann::json attributes = nlohmann::json::object();
  const auto& row = DefaultAttributeMatrix().Row(a.cls);
  for (int i = 0; i < kNumAttributes; ++i) {
    const Attribute at = AttributeAt(i);
    attributes[std::string(prompt_spelling ? AttributePromptName(at) : AttributeKey(at))] =
        row[static_cast<size_t>(i)];
  }
  return nlohmann::json{{"nuScenes_class", ObjectClassName(a.cls)},
                        {"class_confidence", a.confidence},
                        {"possible_confusions", confusions},
                        {"subtype", a.subtype},
                        {"attributes", attributes},
                        {"motion_likelihood", a.motion_likelihood},
                        {"visibility", VisibilityName(a.visibility)},
                        {"visual_reliability", a.reliability},
                        {"reason", a.reason}};
}

}  // namespace visa::sim
