// Helpers shared by the trainer's tests: audits in one line, random logits, a small frame world.
#ifndef VISA_TRAINER_TEST_UTIL_H_
#define VISA_TRAINER_TEST_UTIL_H_

#include <initializer_list>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/taxonomy.h"
#include "trainer/visa_frame.h"

namespace visa::trainer::testing {

inline std::array<bool, kNumAttributes> Attrs(std::initializer_list<Attribute> on) {
  std::array<bool, kNumAttributes> u{};
  for (Attribute a : on) u[Index(a)] = true;
  return u;
}

inline CanonicalAudit MakeAudit(ObjectClass cls, double q, double r,
                                std::vector<Confusion> confusions,
                                std::array<bool, kNumAttributes> u) {
  CanonicalAudit a;
  a.cls = cls;
  a.confidence = q;
  a.reliability = r;
  a.confusions = std::move(confusions);
  a.attributes = u;
  return a;
}

inline std::vector<double> RandomLogits(int rows, int classes, uint32_t seed, double scale = 2) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> n(0, scale);
  std::vector<double> z(static_cast<size_t>(rows) * classes);
  for (double& x : z) x = n(gen);
  return z;
}

// A small grid (20 x 20 x 8 voxels of 0.5 m) keeps finite-difference sweeps cheap.
inline const GridSpec& SmallGrid() {
  static const GridSpec g{
      "small", {20, 20, 8}, {-5, -5, -2}, {0.5, 0.5, 0.5}, OccupancyFrame::kEgo};
  return g;
}

// A frame on SmallGrid(): its occupancy labels, 18-channel logits (channels last) and the
// audits its boxes look up by key.
struct SmallWorld {
  Frame frame;
  std::vector<uint8_t> labels;
  std::vector<double> logits;
  std::map<std::string, AuditRecord> bank;

  AuditLookup Lookup() const {
    return [this](const std::string& k) -> const AuditRecord* {
      auto it = bank.find(k);
      return it == bank.end() ? nullptr : &it->second;
    };
  }
  StatusOr<FrameResult> Run(const VisaOptions& o) const {
    return ComputeVisaFrame(frame, SmallGrid(), labels,
                            LogitsView::ChannelsLast(logits.data(), SmallGrid().VoxelCount(), 18),
                            Lookup(), o);
  }
  // Makes `key` a valid audit of a box of `sample` with tuple `a`; returns the stored tuple.
  CanonicalAudit& AddAudit(const std::string& key, CanonicalAudit a, const std::string& sample) {
    AuditRecord& r = bank[key];
    r.crop.audit_key = key;
    r.crop.sample_token = sample;
    r.status = AuditStatus::kValid;
    r.audit = std::move(a);
    return r.audit;
  }
};

}  // namespace visa::trainer::testing

#endif  // VISA_TRAINER_TEST_UTIL_H_
