// The crop records the service benchmarks fill their banks with: n keys "<seed:8 hex><i:24 hex>"
// over 50 scenes and 900 samples, the classes in turn.
//
//   std::vector<CropRecord> crops = bench::BenchCrops(50000, /*seed=*/1);
//
// Thread safety: a pure function.
#ifndef VISA_BENCH_BENCH_CROPS_H_
#define VISA_BENCH_BENCH_CROPS_H_

#include <cstdio>
#include <string>
#include <vector>

#include "core/records.h"
#include "core/taxonomy.h"

namespace visa::bench {

inline std::vector<CropRecord> BenchCrops(int n, int seed) {
  std::vector<CropRecord> out;
  out.reserve(static_cast<size_t>(n > 0 ? n : 0));
  for (int i = 0; i < n; ++i) {
    CropRecord c;
    char key[40];
    std::snprintf(key, sizeof key, "%08x%024x", seed, i);
    c.audit_key = key;
    c.instance_token = key;
    c.scene_token = "scene" + std::to_string(i % 50);
    c.sample_token = "sample" + std::to_string(i % 900);
    c.annotation_class = ObjectClassAt(i % kNumObjectClasses);
    c.camera = "CAM_FRONT";
    out.push_back(std::move(c));
  }
  return out;
}

}  // namespace visa::bench

#endif  // VISA_BENCH_BENCH_CROPS_H_
