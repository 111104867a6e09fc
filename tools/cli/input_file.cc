#include "vtim/cli/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace vtim::cli {

std::string WhyCannotRead(const std::string& path) {
  if (path.empty()) return "'': no such file (the name is empty)";
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR) return path + ": no such file";
    return path + ": cannot be read: " + std::strerror(errno);
  }
  if (S_ISDIR(st.st_mode)) return path + ": is a folder, not a file";
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return path + ": cannot be read: " + std::strerror(errno);
  ::close(fd);
  return "";
}

}  // namespace vtim::cli
