#include "core/pixel_budget.h"

#include <algorithm>
#include <cmath>

namespace visa {

PixelSize FitPixelBudget(int width, int height, int64_t max_pixels) {
  const int64_t area = static_cast<int64_t>(width) * height;
  if (max_pixels <= 0 || width <= 0 || height <= 0 || area <= max_pixels) return {width, height};
  const double scale = std::sqrt(static_cast<double>(max_pixels) / static_cast<double>(area));
  int w = std::max(1, static_cast<int>(std::floor(width * scale)));
  int h = std::max(1, static_cast<int>(std::floor(height * scale)));
  // Rounding may leave the product a little over the budget: shrink the longer side.
  while (static_cast<int64_t>(w) * h > max_pixels && (w > 1 || h > 1)) {
    if (w >= h) {
      --w;
    } else {
      --h;
    }
  }
  return {w, h};
}

}  // namespace visa
