// The value types of visa._core (Grid, Options, Box, Frame: constructors, readable reprs and
// pickling, so that a DataLoader with workers and torch.multiprocessing.spawn can ship them)
// and the one mapping of a visa::Status onto the package's errors (visa/errors.py).
//
// Errors: Raise turns a Status that is not OK into the visa.Error subclass of its code
// (visa.errors.from_status: InvalidArgument, FailedPrecondition, NotFound, Unauthenticated,
// PermissionDenied, Unavailable; each also a builtin ValueError / KeyError / PermissionError /
// ConnectionError), with the status message. Thread safety: call with the GIL held.
#ifndef VISA_PYTHON_CORE_TYPES_H_
#define VISA_PYTHON_CORE_TYPES_H_

#include <pybind11/pybind11.h>

#include <string>

#include "core/status.h"

namespace visa::python {

// Sets a Python exception of `type` with `message` and throws to pybind11.
[[noreturn]] void RaiseAs(PyObject* type, const std::string& message);
[[noreturn]] void Raise(const Status& s);

template <typename T>
T Unwrap(StatusOr<T> s) {
  if (!s.ok()) Raise(s.status());
  return *std::move(s);
}

// Binds Grid, Options, Box and Frame into `m`.
void BindTypes(pybind11::module_& m);

}  // namespace visa::python

#endif  // VISA_PYTHON_CORE_TYPES_H_
