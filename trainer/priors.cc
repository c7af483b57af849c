#include "trainer/priors.h"

#include <algorithm>

#include "trainer/box_target.h"
#include "trainer/det_random.h"

namespace visa::trainer {
namespace {

using C = ObjectClass;

CanonicalAudit GtAudit(ObjectClass gt, const VisaOptions& o) {
  CanonicalAudit a;
  a.cls = gt;
  a.confidence = 1.0;
  a.confusions = std::vector<Confusion>{};
  a.attributes = o.matrix.Row(gt);
  a.reliability = 1.0;
  return a;
}

}  // namespace

const std::vector<ObjectClass>& HandCraftedNeighbours(ObjectClass c) {
  static const std::array<std::vector<ObjectClass>, kNumObjectClasses> kTable = {{
      {C::kTrafficCone},                                // barrier
      {C::kMotorcycle, C::kPedestrian},                 // bicycle
      {C::kTruck, C::kTrailer},                         // bus
      {C::kTruck},                                      // car
      {C::kTruck, C::kTrailer},                         // construction_vehicle
      {C::kBicycle},                                    // motorcycle
      {C::kBicycle},                                    // pedestrian
      {C::kBarrier},                                    // traffic_cone
      {C::kTruck, C::kBus},                             // trailer
      {C::kBus, C::kTrailer, C::kConstructionVehicle},  // truck
  }};
  return kTable[Index(c)];
}

DatasetConfusionPrior BuildDatasetConfusionPrior(std::span<const AuditRecord> records,
                                                 const VisaOptions& o) {
  DatasetConfusionPrior d;
  std::array<std::array<int, kNumAttributes>, kNumObjectClasses> yes{};
  for (const AuditRecord& r : records) {
    if (r.status != AuditStatus::kValid && r.status != AuditStatus::kRepaired) continue;
    if (!r.crop.annotation_class) continue;
    const int y = Index(*r.crop.annotation_class);
    BoxTarget t = TargetFromAudit(*r.crop.annotation_class, r.audit, o);
    if (t.tax) {
      for (int c = 0; c < kNumObjectClasses; ++c) d.dist[y][c] += t.s[c];
      ++d.audits[y];
    }
    if (t.attr) {
      for (int a = 0; a < kNumAttributes; ++a) yes[y][a] += t.u[a];
      ++d.attr_audits[y];
    }
  }
  for (int y = 0; y < kNumObjectClasses; ++y) {
    if (d.audits[y] > 0) {
      for (double& v : d.dist[y]) v /= d.audits[y];
    }
    for (int a = 0; a < kNumAttributes; ++a) d.attributes[y][a] = 2 * yes[y][a] > d.attr_audits[y];
  }
  return d;
}

CanonicalAudit PriorAudit(Prior prior, ObjectClass gt, const VisaOptions& o,
                          const DatasetConfusionPrior* dataset, uint64_t seed) {
  switch (prior) {
    case Prior::kVlmAudits:
      return {};
    case Prior::kGtClassAttributes:
      return GtAudit(gt, o);
    case Prior::kHandCraftedNeighbours: {
      CanonicalAudit a = GtAudit(gt, o);
      const auto& nb = HandCraftedNeighbours(gt);
      a.confidence = 1.0 - o.neighbour_mass;
      for (ObjectClass c : nb) {
        a.confusions->push_back({c, o.neighbour_mass / static_cast<double>(nb.size())});
      }
      return a;
    }
    case Prior::kDatasetConfusion: {
      const int y = Index(gt);
      if (dataset == nullptr || dataset->audits[y] == 0) return GtAudit(gt, o);
      const auto& dist = dataset->dist[y];
      int top = static_cast<int>(std::max_element(dist.begin(), dist.end()) - dist.begin());
      CanonicalAudit a = GtAudit(gt, o);
      a.cls = ObjectClassAt(top);
      a.confidence = dist[top];
      for (int c = 0; c < kNumObjectClasses; ++c) {
        if (c != top && dist[c] > 0) a.confusions->push_back({ObjectClassAt(c), dist[c]});
      }
      if (dataset->attr_audits[y] > 0) a.attributes = dataset->attributes[y];
      return a;
    }
    case Prior::kRandomConfusion: {
      DetRandom rng(seed);
      std::array<int, kNumObjectClasses> order;
      for (int c = 0; c < kNumObjectClasses; ++c) order[c] = c;
      for (int i = 0; i < 4; ++i) {
        int j = i + static_cast<int>(rng.Below(kNumObjectClasses - i));
        std::swap(order[i], order[j]);
      }
      CanonicalAudit a = GtAudit(ObjectClassAt(order[0]), o);
      double q = 0.2 + 0.8 * rng.Uniform();
      a.confidence = q;
      for (int i = 1; i < 4; ++i) {
        a.confusions->push_back({ObjectClassAt(order[i]), (1.0 - q) * rng.Uniform()});
      }
      return a;
    }
  }
  return {};
}

}  // namespace visa::trainer
