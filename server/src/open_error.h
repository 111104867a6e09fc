// Why a file named by a server option could not be opened, in the words every vtim
// program uses (docs/TOOLS.md, "Command-line manners"): "no such file" where it is not
// there, else the system's reason. Header-only; no state.
#pragma once

#include <cerrno>
#include <cstring>
#include <string>

namespace vtim {

// `error`: the errno the open failed with.
inline std::string WhyNotOpened(int error) {
  if (error == ENOENT || error == ENOTDIR) return "no such file";
  return std::string("cannot read (") + std::strerror(error) + ")";
}

}  // namespace vtim
