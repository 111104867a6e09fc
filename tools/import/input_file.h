// Why an input file cannot be read, in the user's words: "PATH: no such file", or
// the system's reason ("Permission denied", "Is a directory"); OK where the file can
// be opened for reading (then the trouble is its contents).
#pragma once

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "vtim/base/status.h"

namespace vtim::tools {

inline Status WhyCannotRead(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) return Status::NotFound(path + ": no such file");
    return Status::IOError(path + ": cannot be read: " + std::strerror(errno));
  }
  if (S_ISDIR(st.st_mode)) return Status::InvalidArgument(path + ": is a folder, not a file");
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::IOError(path + ": cannot be read: " + std::strerror(errno));
  ::close(fd);
  return Status::Ok();
}

}  // namespace vtim::tools
