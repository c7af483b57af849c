// The teacher signal of one grounded box: what its audit (or a non-VLM prior) contributes to
// each loss after the paper's filters ("Voxel grounding and filtering").
//
//   BoxTarget t = TargetFromAudit(ObjectClass::kBus, record.audit, options);
//   if (t.tax) ...   // passes q >= 0.20 and r >= 0.20; t.s is the normalized VLM distribution
//
// A field the audit does not give usably (nullopt) is unknown: a loss that needs it skips the
// box. L_tax needs class, confidence and reliability; L_attr needs attributes and reliability;
// a graph node also needs at least one positive attribute ("non-empty attribute vector").
//
// Thread safety: pure functions over plain values.
#ifndef VISA_TRAINER_BOX_TARGET_H_
#define VISA_TRAINER_BOX_TARGET_H_

#include <array>
#include <optional>
#include <vector>

#include "core/records.h"
#include "core/taxonomy.h"
#include "trainer/skip_reason.h"
#include "trainer/visa_options.h"

namespace visa::trainer {

struct BoxTarget {
  ObjectClass gt = ObjectClass::kBarrier;  // y_i^obj: the annotated class of the box

  // Taxonomy: s_c ∝ q 1[c = c_vlm] + sum_(c', gamma) gamma 1[c = c'] (onehot(c_vlm) when that
  // sum is 0), weight w = r max(q, 0.25) (1 without reliability weighting).
  bool tax = false;
  std::array<double, kNumObjectClasses> s{};
  double w_tax = 0;

  // Attributes u and the weight r (1 without reliability weighting).
  bool attr = false;
  std::array<bool, kNumAttributes> u{};
  double w_attr = 0;

  // Graph node: r for w_ij = min(r_i, r_j) (1 without reliability weighting), the class
  // hypothesis and confusion classes for compat(i, j); u as above.
  bool graph = false;
  double r_graph = 0;
  std::optional<ObjectClass> vlm_class;
  std::vector<ObjectClass> confusion_classes;

  // Per loss: kUsed when the audit passes that loss's switch and filters, else why not
  // (loss_off, no_class, no_reliability, q_below_tau_q, r_below_tau_r, no_attributes,
  // empty_attributes). Grounding and the caps may still drop the box later.
  LossReasons why{};
};

// The reasons of a box without a usable audit: `r` for each loss, loss_off for a loss that is
// switched off.
LossReasons ReasonsForAll(SkipReason r, const VisaOptions& o);

BoxTarget TargetFromAudit(ObjectClass gt, const CanonicalAudit& audit, const VisaOptions& o);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_BOX_TARGET_H_
