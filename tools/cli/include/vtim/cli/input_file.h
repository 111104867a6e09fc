// Why a file named on a command line cannot be read, in the user's words, so that every
// tool says the same: "PATH: no such file", "PATH: is a folder, not a file" or
// "PATH: cannot be read: REASON" (the system's reason). The tools ask only after their
// own open failed, so a path a library reads its own way (GDAL's /vsimem/) still works.
// docs/TOOLS.md, "Command-line manners". Thread safety: none needed (no state).
#pragma once

#include <string>

namespace vtim::cli {

// "" when `path` is a file that can be opened for reading; else what is wrong with it,
// starting with the path.
std::string WhyCannotRead(const std::string& path);

}  // namespace vtim::cli
