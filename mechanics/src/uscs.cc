#include "vtim/tile/uscs.h"

#include <array>
#include <cctype>
#include <string>

namespace vtim {
namespace {
constexpr std::array<std::string_view, kUscsCount> kNames = {
    "", "GW", "GP", "GM", "GC", "SW", "SP", "SM", "SC", "ML", "CL", "OL", "MH", "CH", "OH", "PT", "CUSTOM"};
}  // namespace

std::string_view UscsName(Uscs code) {
  const size_t i = size_t(code);
  return i < kNames.size() ? kNames[i] : std::string_view();
}

std::optional<Uscs> ParseUscs(std::string_view name) {
  std::string upper(name);
  for (char& c : upper) c = char(std::toupper(static_cast<unsigned char>(c)));
  for (size_t i = 1; i < kNames.size(); ++i) {
    if (kNames[i] == upper) return Uscs(i);
  }
  return std::nullopt;
}

}  // namespace vtim
