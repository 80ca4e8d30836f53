// A mutex that clang's thread-safety analysis understands (-Wthread-safety), and the
// annotations to state which data a lock guards and which functions need it held. The
// annotations are empty under other compilers. std::mutex carries no annotations in
// libstdc++, so the analysis needs a type of our own, as cartographer's absl::Mutex is.
#pragma once

#include <mutex>

#if defined(__clang__)
#define AIR_HLOC_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define AIR_HLOC_THREAD_ANNOTATION(x)
#endif

#define CAPABILITY(x) AIR_HLOC_THREAD_ANNOTATION(capability(x))
#define SCOPED_CAPABILITY AIR_HLOC_THREAD_ANNOTATION(scoped_lockable)
#define GUARDED_BY(x) AIR_HLOC_THREAD_ANNOTATION(guarded_by(x))
#define PT_GUARDED_BY(x) AIR_HLOC_THREAD_ANNOTATION(pt_guarded_by(x))
#define REQUIRES(...) AIR_HLOC_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
#define EXCLUDES(...) AIR_HLOC_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
#define ACQUIRE(...) AIR_HLOC_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
#define RELEASE(...) AIR_HLOC_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
#define NO_THREAD_SAFETY_ANALYSIS AIR_HLOC_THREAD_ANNOTATION(no_thread_safety_analysis)

namespace air_hloc {

// BasicLockable, so std::condition_variable_any can wait on it.
class CAPABILITY("mutex") Mutex {
 public:
  void lock() ACQUIRE() { mutex_.lock(); }
  void unlock() RELEASE() { mutex_.unlock(); }

 private:
  std::mutex mutex_;
};

// Holds a Mutex for its scope.
class SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex* mutex) ACQUIRE(mutex) : mutex_(mutex) { mutex_->lock(); }
  ~MutexLock() RELEASE() { mutex_->unlock(); }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

 private:
  Mutex* const mutex_;
};

}  // namespace air_hloc
