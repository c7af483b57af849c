// exp over an array of doubles, vectorized with AVX2 + FMA when the CPU has them (chosen at
// run time), else std::exp. The vector path uses range reduction by ln 2 and a degree-13
// polynomial: relative error below 4e-16; inputs are clamped to [-708, 709] (no overflow, no
// denormals).
// Used by the softmax of the VISA losses, where the exponentials are most of the work.
//
//   ExpInPlace(values.data(), values.size());   // values[i] = exp(values[i])
//
// Thread safety: pure function.
#ifndef VISA_TRAINER_FAST_EXP_H_
#define VISA_TRAINER_FAST_EXP_H_

#include <cstddef>

namespace visa::trainer {

// x[i] = exp(clamp(x[i], -708, 709)).
void ExpInPlace(double* x, size_t n);

}  // namespace visa::trainer

#endif  // VISA_TRAINER_FAST_EXP_H_
