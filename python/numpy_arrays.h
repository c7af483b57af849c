// NumPy arrays at the extension's boundary (python/core_module.cc): result vectors handed to
// NumPy without a copy and taken back for reuse when their array dies, and logits read where
// they are. Everything here runs with the GIL held.
#ifndef VISA_PYTHON_NUMPY_ARRAYS_H_
#define VISA_PYTHON_NUMPY_ARRAYS_H_

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "trainer/grid.h"
#include "trainer/visa_frame.h"

namespace visa::python {

namespace py = pybind11;

// Result vectors handed to NumPy come back here when their array dies, for a later frame to
// reuse: fresh megabytes cost page faults (glibc gives freed ones back to the system), which
// cost more than the losses. At most kPooled per type are kept. Touched with the GIL held only
// (taken before a call releases it; given back by the array's capsule, which runs under it).
inline constexpr size_t kPooled = 8;

template <typename T>
inline std::vector<std::vector<T>>& Pool() {
  static auto* pool = new std::vector<std::vector<T>>();  // never destroyed: capsules may
  return *pool;                                           // outlive static destruction
}

template <typename T>
std::vector<T> TakePooled() {
  std::vector<std::vector<T>>& pool = Pool<T>();
  if (pool.empty()) return {};
  std::vector<T> v = std::move(pool.back());
  pool.pop_back();
  v.clear();
  return v;
}

// A NumPy array owning `v` (moved, not copied), of this shape (C order).
template <typename T>
py::array_t<T> VectorToArray(std::vector<T>&& v, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule free_when_done(owned, [](void* p) {
    std::unique_ptr<std::vector<T>> v(static_cast<std::vector<T>*>(p));
    if (Pool<T>().size() < kPooled && v->capacity() > 0) Pool<T>().push_back(std::move(*v));
  });
  return py::array_t<T>(std::move(shape), owned->data(), free_when_done);
}

// A view of a (voxels, classes) float32 or float64 array through its strides (the caller keeps
// the array alive while the view is used).
inline trainer::LogitsView InPlaceView(const py::array& a, const trainer::GridSpec& g) {
  const bool f32 = py::isinstance<py::array_t<float>>(a);
  if (!f32 && !py::isinstance<py::array_t<double>>(a)) {
    throw py::value_error("logits: expected float32 or float64 values");
  }
  if (a.ndim() != 2 || a.shape(0) != g.VoxelCount() || a.shape(1) < 1) {
    throw py::value_error("logits: expected shape (" + std::to_string(g.VoxelCount()) +
                          ", num_classes)");
  }
  const py::ssize_t item = a.itemsize();
  if (a.strides(0) < 0 || a.strides(1) < 0 || a.strides(0) % item || a.strides(1) % item) {
    throw py::value_error("logits: strides must be non-negative multiples of the value size");
  }
  const int64_t vs = a.strides(0) / item, cs = a.strides(1) / item;
  const int nc = static_cast<int>(a.shape(1));
  if (f32) return {static_cast<const float*>(a.data()), g.VoxelCount(), nc, vs, cs};
  return {static_cast<const double*>(a.data()), g.VoxelCount(), nc, vs, cs};
}

}  // namespace visa::python

#endif  // VISA_PYTHON_NUMPY_ARRAYS_H_
