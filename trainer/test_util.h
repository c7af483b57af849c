// Helpers shared by the trainer's tests: audits in one line, random logits.
#ifndef VISA_TRAINER_TEST_UTIL_H_
#define VISA_TRAINER_TEST_UTIL_H_

#include <initializer_list>
#include <random>
#include <vector>

#include "core/records.h"
#include "core/taxonomy.h"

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

}  // namespace visa::trainer::testing

#endif  // VISA_TRAINER_TEST_UTIL_H_
