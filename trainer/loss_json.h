// One frame's VISA losses from JSON and back: the engine of `visa loss` (format in
// docs/loss_input.md). The input holds the gathered logits of each box's matched voxels, the
// audits and the options; the output holds the losses, the counts, per-box diagnostics, the
// graph edges, and d(total)/d(logit) for every row used. Boxes are matched to audits, sampled
// and capped exactly as the dense path (trainer/visa_frame.h) does for the same frame, seed
// and voxels.
//
//   StatusOr<nlohmann::json> out = ComputeLossJson(nlohmann::json::parse(text));
//
// Errors: INVALID_ARGUMENT naming the field ("boxes[2].logits[5]: expected 18 numbers").
// Thread safety: pure function.
#ifndef VISA_TRAINER_LOSS_JSON_H_
#define VISA_TRAINER_LOSS_JSON_H_

#include <nlohmann/json.hpp>

#include "core/status.h"

namespace visa::trainer {

StatusOr<nlohmann::json> ComputeLossJson(const nlohmann::json& input);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_LOSS_JSON_H_
