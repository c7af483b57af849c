// The non-VLM priors of the paper's Table 2b, which replace the instance audits with
// class-level knowledge. Each produces a synthetic canonical audit for a box from its annotated
// class, which then goes through the same targets and losses as a VLM audit (reliability 1):
//   kHandCraftedNeighbours  class = y, confidence 1 - neighbour_mass, confusions = the
//                           hand-crafted neighbours of y sharing neighbour_mass equally,
//                           attributes = M row of y
//   kGtClassAttributes      class = y, confidence 1, no confusions, attributes = M row of y
//   kDatasetConfusion       the class distribution that the bank's audits of class-y objects
//                           give on average (mean of their s vectors; class = its argmax, the
//                           rest as confusions), attributes = the majority vote of those audits;
//                           a class without audits falls back to kGtClassAttributes
//   kRandomConfusion        the soft-label format with random content: a uniformly random class
//                           with confidence U[0.2, 1], three other random classes with
//                           confidence U[0, 1 - q], attributes = M row of the random class
//
//   DatasetConfusionPrior d = BuildDatasetConfusionPrior(all_records, options);
//   CanonicalAudit a = PriorAudit(Prior::kDatasetConfusion, ObjectClass::kBus, options, &d, seed);
//
// Thread safety: pure functions over plain values.
#ifndef VISA_TRAINER_PRIORS_H_
#define VISA_TRAINER_PRIORS_H_

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/records.h"
#include "trainer/visa_options.h"

namespace visa::trainer {

// The hand-crafted visual neighbours of each class (e.g. bus: truck, trailer).
const std::vector<ObjectClass>& HandCraftedNeighbours(ObjectClass c);

struct DatasetConfusionPrior {
  // dist[y][c]: mean normalized VLM distribution s of the audits of annotated class y.
  std::array<std::array<double, kNumObjectClasses>, kNumObjectClasses> dist{};
  // attributes[y][a]: true when more than half of the class-y audits with attributes say so.
  std::array<std::array<bool, kNumAttributes>, kNumObjectClasses> attributes{};
  std::array<int, kNumObjectClasses> audits{};       // audits counted in dist[y]
  std::array<int, kNumObjectClasses> attr_audits{};  // audits counted in attributes[y]
};

// From every usable (valid or repaired) record with an annotation class. The reliability and
// confidence filters of `options` apply as for the losses.
DatasetConfusionPrior BuildDatasetConfusionPrior(std::span<const AuditRecord> records,
                                                 const VisaOptions& options);

// The synthetic audit of a box of class `gt`. `dataset` is needed for kDatasetConfusion
// (nullptr: fallback to GT class attributes); `seed` drives kRandomConfusion.
// Not for Prior::kVlmAudits (returns an empty audit).
CanonicalAudit PriorAudit(Prior prior, ObjectClass gt, const VisaOptions& options,
                          const DatasetConfusionPrior* dataset, uint64_t seed);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_PRIORS_H_
