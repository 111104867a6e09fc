// WriterLock: one process writes a database file at a time. An exclusive flock(2)
// on a sidecar file, PATH.lock, held from Store::Open to the store's destruction (or
// the process's end: the kernel drops it, so a killed server never leaves it held).
// The file holds the holder's pid and name, so that a refused process can say who
// holds it. A sidecar, not the database itself: closing another descriptor of the
// database would drop SQLite's own POSIX locks.
// Thread safety: none needed (one per Store, made and dropped by one thread).
#pragma once

#include <memory>
#include <string>

#include "vtim/base/status.h"

namespace vtim {

class WriterLock {
 public:
  // The lock of db_path, or FailedPrecondition naming the file and the process that
  // holds it. Where the folder cannot hold the sidecar (read-only), nullptr: such a
  // database cannot be written by anyone, so there is nothing to arbitrate.
  static StatusOr<std::unique_ptr<WriterLock>> Acquire(const std::string& db_path);
  ~WriterLock();
  WriterLock(const WriterLock&) = delete;
  WriterLock& operator=(const WriterLock&) = delete;

  static std::string LockPath(const std::string& db_path) { return db_path + ".lock"; }

 private:
  explicit WriterLock(int fd) : fd_(fd) {}
  int fd_;
};

}  // namespace vtim
