// Deterministic, platform-independent pseudo-random numbers for the trainer's sampling (voxel
// and box caps, edge sampling, jitter, the random prior). std::uniform_int_distribution and
// std::normal_distribution differ between standard libraries, so they are not used: the same
// seed gives the same samples on every machine.
//
//   DetRandom rng(MixSeed(options.seed, Fnv1a64(key)));
//   uint64_t i = rng.Below(n);     // uniform in [0, n)
//   double g = rng.Normal();       // standard normal (Box-Muller)
//
// Thread safety: a DetRandom is a plain value; use one per thread.
#ifndef VISA_TRAINER_DET_RANDOM_H_
#define VISA_TRAINER_DET_RANDOM_H_

#include <cmath>
#include <cstdint>

namespace visa::trainer {

// SplitMix64's finalizer: a bijective 64-bit mix.
inline uint64_t Mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Combines a seed with a value (a key hash, an index) into a new seed.
inline uint64_t MixSeed(uint64_t seed, uint64_t value) { return Mix64(seed ^ Mix64(value)); }

class DetRandom {
 public:
  explicit DetRandom(uint64_t seed) : state_(seed) {}

  uint64_t Next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n), n >= 1 (multiply-shift; the bias is below 2^-32 for n < 2^32).
  uint64_t Below(uint64_t n) {
    return static_cast<uint64_t>((static_cast<unsigned __int128>(Next()) * n) >> 64);
  }
  // Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  // Standard normal.
  double Normal() {
    double u1 = 1.0 - Uniform();  // (0, 1]
    double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  uint64_t state_;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_DET_RANDOM_H_
