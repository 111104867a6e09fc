#include "writer_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace vtim {
namespace {

std::string ProcessName() {
  std::ifstream comm("/proc/self/comm");
  std::string name;
  std::getline(comm, name);
  return name.empty() ? "a process" : name;
}

}  // namespace

StatusOr<std::unique_ptr<WriterLock>> WriterLock::Acquire(const std::string& db_path) {
  const std::string path = LockPath(db_path);
  int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  // Another user's lock file: flock works on a descriptor opened for reading too.
  if (fd < 0 && (errno == EACCES || errno == EPERM || errno == EROFS)) fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == EACCES || errno == EROFS || errno == EPERM || errno == ENOENT) return std::unique_ptr<WriterLock>();
    return Status::IOError(path + ": cannot open the database's writer lock: " + std::strerror(errno));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int why = errno;
    char text[256] = {};
    const ssize_t n = ::pread(fd, text, sizeof text - 1, 0);
    ::close(fd);
    if (why != EWOULDBLOCK) return Status::IOError(path + ": cannot take the database's writer lock: " + std::strerror(why));
    std::string holder = n > 0 ? std::string(text, size_t(n)) : "";
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
    return Status::FailedPrecondition(db_path + " is in use by " + (holder.empty() ? "another process" : holder) +
                                      ", which holds its writer lock (" + path +
                                      "): one process writes a database at a time. Stop it first; "
                                      "vtim-inspect can read a database that is being served");
  }
  std::ostringstream who;
  who << ProcessName() << " (pid " << ::getpid() << ")\n";
  const std::string text = who.str();
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, text.data(), text.size(), 0) != ssize_t(text.size())) {
    // The lock is held all the same; only the name of its holder is missing.
  }
  return std::unique_ptr<WriterLock>(new WriterLock(fd));
}

WriterLock::~WriterLock() { ::close(fd_); }

}  // namespace vtim
