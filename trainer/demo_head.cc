#include "trainer/demo_head.h"

#include <algorithm>
#include <cmath>

#include "core/taxonomy.h"
#include "trainer/det_random.h"

namespace visa::trainer {
namespace {

constexpr int kDemoClasses = kNumOccupancyValues;

// Label embeddings: confusable classes share most of their direction.
std::vector<float> DemoEmbeddings(int d, uint64_t seed) {
  DetRandom rng(MixSeed(seed, 0xe11b));
  std::vector<float> own(kDemoClasses * d), group(5 * d);
  for (float& x : own) x = static_cast<float>(rng.Normal());
  for (float& x : group) x = static_cast<float>(rng.Normal());
  auto group_of = [](int label) {
    switch (label) {
      case 3:
      case 5:
      case 9:
      case 10:
        return 0;  // bus, construction vehicle, trailer, truck
      case 2:
      case 6:
        return 1;  // bicycle, motorcycle
      case 1:
      case 8:
        return 2;  // barrier, traffic cone
      case 4:
        return 3;  // car
      default:
        return -1;
    }
  };
  std::vector<float> e(kDemoClasses * d);
  for (int l = 0; l < kDemoClasses; ++l) {
    int g = group_of(l);
    for (int k = 0; k < d; ++k) {
      e[l * d + k] = g < 0 ? own[l * d + k] : 0.45f * own[l * d + k] + 0.9f * group[g * d + k];
    }
  }
  return e;
}

}  // namespace

DemoHead::DemoHead(int64_t voxel_count, DemoHeadOptions o)
    : o_(o),
      d_(o.feature_dim),
      emb_(DemoEmbeddings(o.feature_dim, o.seed)),
      w_(kDemoClasses * o.feature_dim, 0.0),
      b_(kDemoClasses, 0.0),
      slot_(voxel_count, -1) {}

uint64_t DemoHead::VoxelSeed(size_t frame, int64_t v) const {
  return MixSeed(o_.seed, frame * 1000003ULL + static_cast<uint64_t>(v));
}

// The feature of a voxel: embedding + uniform noise of standard deviation sigma.
void DemoHead::Feature(int label, uint64_t seed, float* out) const {
  DetRandom rng(seed);
  const double a = o_.feature_noise * std::sqrt(3.0);
  for (int k = 0; k < d_; ++k) {
    out[k] = emb_[label * d_ + k] + static_cast<float>(a * (2 * rng.Uniform() - 1));
  }
}

void DemoHead::Logits(const float* f, double* z) const {
  for (int c = 0; c < kDemoClasses; ++c) {
    double s = b_[c];
    for (int k = 0; k < d_; ++k) s += w_[c * d_ + k] * f[k];
    z[c] = s;
  }
}

DemoStep DemoHead::Forward(size_t frame, const std::vector<uint8_t>& y, int free_voxels,
                           int epoch) {
  const int64_t voxel_count = static_cast<int64_t>(slot_.size());
  DemoStep st;
  std::vector<int64_t>& vox = st.voxels;
  // The voxels of the occupancy loss: every non-free voxel and a sample of free ones.
  for (int64_t v = 0; v < voxel_count; ++v) {
    if (y[v] != kOccupancyFree) vox.push_back(v);
  }
  DetRandom pick(MixSeed(o_.seed, frame * 131 + epoch));
  for (int k = 0; k < free_voxels; ++k) {
    int64_t v = static_cast<int64_t>(pick.Below(voxel_count));
    if (y[v] == kOccupancyFree && slot_[v] < 0) {
      slot_[v] = 0;
      vox.push_back(v);
    }
  }
  const size_t n = vox.size();
  const int d = d_;
  constexpr int kC = kDemoClasses;
  st.features.resize(n * d);
  st.logits.resize(n * kC);
  st.grad.resize(n * kC);
  std::vector<float>& feat = st.features;
  std::vector<double>& z = st.logits;
  std::vector<double>& dz = st.grad;
  double occ = 0;
  for (size_t i = 0; i < n; ++i) {
    slot_[vox[i]] = static_cast<int32_t>(i);
    Feature(y[vox[i]], VoxelSeed(frame, vox[i]), &feat[i * d]);
    Logits(&feat[i * d], &z[i * kC]);
    double m = *std::max_element(&z[i * kC], &z[i * kC] + kC), sum = 0;
    for (int c = 0; c < kC; ++c) sum += std::exp(z[i * kC + c] - m);
    occ += (m + std::log(sum)) - z[i * kC + y[vox[i]]];
    for (int c = 0; c < kC; ++c) {
      double p = std::exp(z[i * kC + c] - m) / sum;
      dz[i * kC + c] = (p - (c == y[vox[i]] ? 1.0 : 0.0)) / static_cast<double>(n);
    }
  }
  st.occ_loss = occ / static_cast<double>(n);
  return st;
}

void DemoHead::Apply(const DemoStep& st, double learning_rate) {
  const int d = d_;
  constexpr int kC = kDemoClasses;
  for (size_t i = 0; i < st.voxels.size(); ++i) {
    for (int c = 0; c < kC; ++c) {
      const double g = learning_rate * st.grad[i * kC + c];
      if (g == 0) continue;
      b_[c] -= g;
      for (int k = 0; k < d; ++k) w_[c * d + k] -= g * st.features[i * d + k];
    }
  }
  for (int64_t v : st.voxels) slot_[v] = -1;
}

std::vector<uint8_t> DemoHead::Predict(size_t frame, const std::vector<uint8_t>& y) const {
  const int64_t voxel_count = static_cast<int64_t>(slot_.size());
  std::vector<uint8_t> pred(voxel_count);
  std::vector<float> f(d_);
  double zz[kDemoClasses];
  for (int64_t v = 0; v < voxel_count; ++v) {
    Feature(y[v], VoxelSeed(frame, v), f.data());
    Logits(f.data(), zz);
    pred[v] = static_cast<uint8_t>(std::max_element(zz, zz + kDemoClasses) - zz);
  }
  return pred;
}

}  // namespace visa::trainer
