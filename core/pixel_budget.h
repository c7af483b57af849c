// The size a crop is resized to when it has more pixels than a budget (`--max-crop-pixels` of
// `visa extract`, `--vlm-max-crop-pixels` of `visa audit` and `visa serve`): the largest size with
// the same aspect ratio (within a pixel's rounding) whose width * height is at most the budget. A
// vision-language model's cost grows with the pixels it is sent (Qwen3-VL: one token per 32x32
// patch), so a budget bounds the cost of the few huge crops (a bus next to the camera).
//
//   PixelSize s = FitPixelBudget(1600, 900, 640 * 640);   // {853, 480}
//   if (s.width != w || s.height != h) ... resize ...
//
// A budget of 0 means none (the size is returned as it is); so does a size already within it.
// Never below 1x1. Thread safety: pure function.
#ifndef VISA_CORE_PIXEL_BUDGET_H_
#define VISA_CORE_PIXEL_BUDGET_H_

#include <cstdint>

namespace visa {

struct PixelSize {
  int width = 0, height = 0;
};

PixelSize FitPixelBudget(int width, int height, int64_t max_pixels);

}  // namespace visa

#endif  // VISA_CORE_PIXEL_BUDGET_H_
