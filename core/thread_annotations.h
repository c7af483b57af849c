// Clang's thread-safety annotations (clang.llvm.org/docs/ThreadSafetyAnalysis.html), checked by
// -Wthread-safety in the clang builds (the ci and tsan presets) and empty elsewhere. Use them
// with visa::Mutex (core/mutex.h); std::mutex carries no annotations in libstdc++.
//
//   class Queue {
//     void Push(int v) VISA_EXCLUDES(mu_);
//     void PushLocked(int v) VISA_REQUIRES(mu_);
//     Mutex mu_;
//     std::deque<int> items_ VISA_GUARDED_BY(mu_);
//   };
#ifndef VISA_CORE_THREAD_ANNOTATIONS_H_
#define VISA_CORE_THREAD_ANNOTATIONS_H_

#if defined(__clang__)
#define VISA_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define VISA_THREAD_ANNOTATION(x)
#endif

#define VISA_CAPABILITY(x) VISA_THREAD_ANNOTATION(capability(x))
#define VISA_SCOPED_CAPABILITY VISA_THREAD_ANNOTATION(scoped_lockable)
#define VISA_GUARDED_BY(x) VISA_THREAD_ANNOTATION(guarded_by(x))
#define VISA_PT_GUARDED_BY(x) VISA_THREAD_ANNOTATION(pt_guarded_by(x))
#define VISA_ACQUIRED_BEFORE(...) VISA_THREAD_ANNOTATION(acquired_before(__VA_ARGS__))
#define VISA_ACQUIRED_AFTER(...) VISA_THREAD_ANNOTATION(acquired_after(__VA_ARGS__))
#define VISA_REQUIRES(...) VISA_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
#define VISA_EXCLUDES(...) VISA_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
#define VISA_ACQUIRE(...) VISA_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
#define VISA_RELEASE(...) VISA_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
#define VISA_TRY_ACQUIRE(...) VISA_THREAD_ANNOTATION(try_acquire_capability(__VA_ARGS__))
#define VISA_RETURN_CAPABILITY(x) VISA_THREAD_ANNOTATION(lock_returned(x))
#define VISA_NO_THREAD_SAFETY_ANALYSIS VISA_THREAD_ANNOTATION(no_thread_safety_analysis)

#endif  // VISA_CORE_THREAD_ANNOTATIONS_H_
