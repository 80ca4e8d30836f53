#include "air_hloc/util/mapping_guard.h"

#include <fcntl.h>
#include <pthread.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>

namespace air_hloc {

// One thread per process receives the lease-break signals: it is their only target
// (F_OWNER_TID) and blocks the signal, so no other thread ever sees it and the process's
// handlers are untouched.
class MappingGuardWatcher {
 public:
  // The process's watcher, started on first use; null with *error when no thread can be
  // started (e.g. under a tight RLIMIT_AS). A child after fork() has none of its parent's
  // threads, so it starts its own.
  static MappingGuardWatcher* Get(std::string* error) {
    static std::mutex mutex;
    static MappingGuardWatcher* watcher = nullptr;  // lives to the exit
    std::lock_guard<std::mutex> lock(mutex);
    if (watcher == nullptr || watcher->pid_ != getpid()) {
      try {
        watcher = new MappingGuardWatcher();
      } catch (const std::exception& e) {
        if (error) *error = std::string("cannot start the lease watcher thread: ") + e.what();
        watcher = nullptr;
      }
    }
    return watcher;
  }

  int signal() const { return signal_; }
  pid_t tid() const { return tid_; }

  void Add(MappingGuard* guard) {
    std::lock_guard<std::mutex> lock(mutex_);
    guards_[guard->fd_] = guard;
  }
  void Remove(MappingGuard* guard) {
    std::lock_guard<std::mutex> lock(mutex_);
    guards_.erase(guard->fd_);
  }
  bool Detached(const MappingGuard* guard) {
    std::lock_guard<std::mutex> lock(mutex_);
    return guard->detached_;
  }
  // Under the lock, so that a detach cannot come between the test and the call.
  void Advise(const MappingGuard* guard, size_t offset, size_t length, int advice) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!guard->detached_) madvise(static_cast<char*>(guard->addr_) + offset, length, advice);
  }

 private:
  MappingGuardWatcher() : signal_(SIGRTMIN + 7), pid_(getpid()) {
    std::mutex started_mutex;
    std::condition_variable started;
    bool ready = false;
    std::thread([&, this] {
      sigset_t set;
      sigemptyset(&set);
      sigaddset(&set, signal_);
      pthread_sigmask(SIG_BLOCK, &set, nullptr);
      {
        std::lock_guard<std::mutex> lock(started_mutex);
        tid_ = static_cast<pid_t>(syscall(SYS_gettid));
        ready = true;
      }
      started.notify_all();
      Loop(set);
    }).detach();
    std::unique_lock<std::mutex> lock(started_mutex);
    started.wait(lock, [&] { return ready; });
  }

  void Loop(const sigset_t& set) {
    while (true) {
      siginfo_t info;
      if (sigwaitinfo(&set, &info) < 0) continue;  // EINTR
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = guards_.find(info.si_fd);
      if (it != guards_.end()) Detach(it->second);
    }
  }

  // With mutex_ held. The writer is held back until the lease goes, so the mapping still
  // shows the old file while it is copied.
  static void Detach(MappingGuard* guard) {
    if (guard->detached_) return;
    void* copy =
        mmap(nullptr, guard->size_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (copy != MAP_FAILED) {
      std::memcpy(copy, guard->addr_, guard->size_);
      mprotect(copy, guard->size_, PROT_READ);
      // Replaces the file's pages at the same address in one step: a reader sees either.
      if (mremap(copy, guard->size_, guard->size_, MREMAP_MAYMOVE | MREMAP_FIXED, guard->addr_) ==
          MAP_FAILED) {
        munmap(copy, guard->size_);
      } else {
        guard->detached_ = true;
      }
    }
    // Released even when the copy failed (out of memory): holding the writer back for the
    // lease-break time would not make the copy succeed.
    fcntl(guard->fd_, F_SETLEASE, F_UNLCK);
  }

  const int signal_;
  const pid_t pid_;
  pid_t tid_ = 0;
  std::mutex mutex_;
  std::map<int, MappingGuard*> guards_;  // by the guard's fd
};

std::unique_ptr<MappingGuard> MappingGuard::Create(int fd, void* addr, size_t size,
                                                   std::string* error) {
  auto fail = [&](const char* what) {
    if (error) *error = std::string(what) + ": " + std::strerror(errno);
    return nullptr;
  };
  MappingGuardWatcher* watcher = MappingGuardWatcher::Get(error);
  if (watcher == nullptr) return nullptr;
  std::unique_ptr<MappingGuard> guard(new MappingGuard());
  guard->watcher_ = watcher;
  guard->fd_ = fcntl(fd, F_DUPFD_CLOEXEC, 0);
  if (guard->fd_ < 0) return fail("cannot duplicate the file descriptor");
  guard->addr_ = addr;
  guard->size_ = size;
  f_owner_ex owner;
  owner.type = F_OWNER_TID;
  owner.pid = watcher->tid();
  if (fcntl(guard->fd_, F_SETSIG, watcher->signal()) != 0 ||
      fcntl(guard->fd_, F_SETOWN_EX, &owner) != 0) {
    auto result = fail("cannot direct lease signals to the watcher");
    close(guard->fd_);
    guard->fd_ = -1;
    return result;
  }
  watcher->Add(guard.get());
  if (fcntl(guard->fd_, F_SETLEASE, F_RDLCK) != 0) {
    auto result = fail("cannot take a read lease on the file");
    watcher->Remove(guard.get());
    close(guard->fd_);
    guard->fd_ = -1;
    return result;
  }
  return guard;
}

MappingGuard::~MappingGuard() {
  if (fd_ < 0) return;
  watcher_->Remove(this);  // after this the watcher cannot touch us
  fcntl(fd_, F_SETLEASE, F_UNLCK);
  close(fd_);
}

bool MappingGuard::detached() const { return watcher_->Detached(this); }

void MappingGuard::Advise(size_t offset, size_t length, int advice) const {
  watcher_->Advise(this, offset, length, advice);
}

}  // namespace air_hloc
