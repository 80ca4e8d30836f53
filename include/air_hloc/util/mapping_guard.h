// Keeps a read-only mapping of a whole file intact when the file is overwritten in place
// (cp or scp onto it, truncate) while it is mapped. A shared file mapping shows a writer's
// bytes as they land, and pages past a truncation raise SIGBUS, so a map file replaced that
// way would hand the localiser garbage or kill the process.
//
// How: a read lease (fcntl F_SETLEASE, F_RDLCK) on the file. When another process (or
// thread) opens it for writing or truncates it, the kernel holds that open back and signals
// the lease holder; a watcher thread then copies the still-intact mapping into anonymous
// memory, swaps the copy in at the same address (mremap, atomic for readers) and releases
// the lease, which lets the writer go on. From then on the mapping costs its size in
// private memory (no longer shared through the page cache) and never changes again.
//
// Limits: leases exist for local file systems only (not NFS or FUSE), need the file's owner
// or CAP_LEASE, and cannot be taken while the file is open for writing anywhere; Create
// then fails with the reason and the mapping is unguarded. The kernel waits for the copy
// at most /proc/sys/fs/lease-break-time (45 s by default). A replacement by rename (what
// the tools do) never touches the mapped file and needs none of this.
#pragma once

#include <cstddef>
#include <memory>
#include <string>

namespace air_hloc {

class MappingGuardWatcher;

class MappingGuard {
 public:
  // Guards the mapping [addr, addr + size) of the file open (read-only) as fd; the guard
  // keeps its own duplicate of fd. Null with *error when no lease can be had.
  static std::unique_ptr<MappingGuard> Create(int fd, void* addr, size_t size, std::string* error);
  ~MappingGuard();  // releases the lease; the mapping stays the caller's to unmap

  MappingGuard(const MappingGuard&) = delete;
  MappingGuard& operator=(const MappingGuard&) = delete;

  // True once a writer made the guard copy the mapping into memory.
  bool detached() const;
  // madvise on part of the mapping while it is still the file's; nothing once detached
  // (MADV_DONTNEED would zero the private copy).
  void Advise(size_t offset, size_t length, int advice) const;

 private:
  MappingGuard() = default;
  friend class MappingGuardWatcher;

  MappingGuardWatcher* watcher_ = nullptr;  // the process's, never freed
  int fd_ = -1;
  void* addr_ = nullptr;
  size_t size_ = 0;
  bool detached_ = false;  // guarded by the watcher's mutex
};

}  // namespace air_hloc
