// How many of the boxes given the VISA losses used, and the warnings that keep a loss of 0 from
// passing unnoticed: no box used in a call, a persistently low share of used boxes, boxes
// mostly outside the grid. The C++ trainer logs these lines on stderr; Python raises them as
// visa.VisaZeroLossWarning (the same text).
//
//   BoxUsage call;
//   for (const FrameResult& r : batch) call.Merge(r.usage);
//   for (const std::string& w : monitor.Observe(call)) std::cerr << "visa: warning: " << w << "\n";
//
// Thread safety: BoxUsage is a plain value; a UsageMonitor is used from one thread at a time.
#ifndef VISA_TRAINER_BOX_USAGE_H_
#define VISA_TRAINER_BOX_USAGE_H_

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "trainer/grid.h"
#include "trainer/skip_reason.h"

namespace visa::trainer {

struct BoxUsage {
  int64_t boxes = 0;         // boxes given
  int64_t used = 0;          // used by at least one loss
  int64_t outside_grid = 0;  // whose enlarged box holds no voxel centre of the grid
  // Boxes no loss used, by their PrimaryReason.
  std::array<int64_t, kNumSkipReasons> unused{};

  void AddBox(const LossReasons& why, bool outside_grid);
  void Merge(const BoxUsage& other);
  // The most frequent reason among the unused boxes (kUsed when there is none).
  SkipReason MostCommon() const;

  // "no VISA loss used any of the 3 boxes given (the losses are 0); most common reason:
  // few_voxels (fewer matched voxels than min_voxels) for 3 of 3 boxes", or "" when some box
  // was used or none was given. `grid_name` ("" without a grid) is named in the hint of the
  // grounding reasons.
  std::string ZeroLossWarning(std::string_view grid_name) const;
  // "" unless more than `max_share` of the boxes lie outside the grid.
  std::string OutsideGridWarning(const GridSpec& grid, double max_share = 0.5) const;
};

class UsageMonitor {
 public:
  // Every `every_calls` calls, warns when the share of used boxes over those calls was below
  // `low_share`.
  explicit UsageMonitor(const GridSpec& grid, int every_calls = 100, double low_share = 0.1);

  // The warnings of one call (a batch of frames); empty when nothing is wrong.
  std::vector<std::string> Observe(const BoxUsage& call);

 private:
  const GridSpec& grid_;
  int every_;
  double low_share_;
  int calls_ = 0;
  BoxUsage window_;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_BOX_USAGE_H_
