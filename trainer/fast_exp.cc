#include "trainer/fast_exp.h"

#include <cmath>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace visa::trainer {
namespace {

#if defined(__x86_64__)
__attribute__((target("avx2,fma"))) void ExpAvx2(double* x, size_t n) {
  const __m256d lo = _mm256_set1_pd(-708.0);
  const __m256d hi = _mm256_set1_pd(709.0);
  const __m256d log2e = _mm256_set1_pd(1.4426950408889634);
  const __m256d shift = _mm256_set1_pd(0x1.8p52);
  const __m256d ln2_hi = _mm256_set1_pd(0.693147180559890330187);
  const __m256d ln2_lo = _mm256_set1_pd(5.4979230187083711552e-14);
  const __m256i bias = _mm256_set1_epi64x(1023);
  const __m256i shift_bits = _mm256_castpd_si256(shift);
  static constexpr double kC[] = {1.0 / 6227020800.0,
                                  1.0 / 479001600.0,
                                  1.0 / 39916800.0,
                                  1.0 / 3628800.0,
                                  1.0 / 362880.0,
                                  1.0 / 40320.0,
                                  1.0 / 5040.0,
                                  1.0 / 720.0,
                                  1.0 / 120.0,
                                  1.0 / 24.0,
                                  1.0 / 6.0,
                                  0.5,
                                  1.0,
                                  1.0};
  size_t i = 0;
  for (; i + 4 <= n; i += 4) {
    __m256d v = _mm256_min_pd(_mm256_max_pd(_mm256_loadu_pd(x + i), lo), hi);
    __m256d t = _mm256_fmadd_pd(v, log2e, shift);  // round(v / ln2) in the low mantissa bits
    __m256d k = _mm256_sub_pd(t, shift);
    __m256i ki = _mm256_sub_epi64(_mm256_castpd_si256(t), shift_bits);
    __m256d r = _mm256_fnmadd_pd(k, ln2_hi, v);
    r = _mm256_fnmadd_pd(k, ln2_lo, r);
    __m256d p = _mm256_set1_pd(kC[0]);
    for (int c = 1; c < 14; ++c) p = _mm256_fmadd_pd(p, r, _mm256_set1_pd(kC[c]));
    __m256d scale = _mm256_castsi256_pd(_mm256_slli_epi64(_mm256_add_epi64(ki, bias), 52));
    _mm256_storeu_pd(x + i, _mm256_mul_pd(p, scale));
  }
  for (; i < n; ++i) x[i] = std::exp(std::fmin(std::fmax(x[i], -708.0), 709.0));
}

bool HasAvx2() {
  static const bool kHas = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return kHas;
}
#endif

}  // namespace

void ExpInPlace(double* x, size_t n) {
#if defined(__x86_64__)
  if (HasAvx2()) return ExpAvx2(x, n);
#endif
  for (size_t i = 0; i < n; ++i) x[i] = std::exp(std::fmin(std::fmax(x[i], -708.0), 709.0));
}

}  // namespace visa::trainer
