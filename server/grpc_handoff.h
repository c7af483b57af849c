// Tells ThreadSanitizer about the ordering gRPC guarantees between a reactor's callbacks.
//
// gRPC runs each callback of a reactor (OnReadDone, OnWriteDone, OnCancel, OnDone) after the
// StartRead/StartWrite/Finish that asked for it, and never two of one reactor at once, but it
// may run them on different threads. Debian's libgrpc is not built with ThreadSanitizer, so the
// locks and atomics that give that order are invisible to TSan, and every hand-over of a
// reactor's state from one of gRPC's threads to the next looks like a data race. Call
// HandOffToGrpc(this) before each StartRead/StartWrite/Finish and TakeBackFromGrpc(this) at the
// start of each callback: TSan then sees a release/acquire pair where gRPC has its own. State
// that a reactor shares with other threads still needs its own lock, and TSan still checks it.
//
// Both compile to nothing without ThreadSanitizer. Thread safety: callable from any thread.
#ifndef VISA_SERVER_GRPC_HANDOFF_H_
#define VISA_SERVER_GRPC_HANDOFF_H_

#if defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define VISA_TSAN_ANNOTATE 1
#endif
#endif
#if defined(__SANITIZE_THREAD__)
#define VISA_TSAN_ANNOTATE 1
#endif

#ifdef VISA_TSAN_ANNOTATE
#include <sanitizer/tsan_interface.h>
#endif

namespace visa::server {

// Before handing `reactor` to gRPC: everything this thread wrote so far happens-before the
// callback gRPC runs next for it.
inline void HandOffToGrpc(const void* reactor) {
#ifdef VISA_TSAN_ANNOTATE
  __tsan_release(const_cast<void*>(reactor));
#else
  (void)reactor;
#endif
}

// At the start of a callback of `reactor`: see what was written before the last hand-off.
inline void TakeBackFromGrpc(const void* reactor) {
#ifdef VISA_TSAN_ANNOTATE
  __tsan_acquire(const_cast<void*>(reactor));
#else
  (void)reactor;
#endif
}

}  // namespace visa::server

#endif  // VISA_SERVER_GRPC_HANDOFF_H_
