// The Unified Soil Classification System (ASTM D2487) group symbols, as stored in
// USCS tiles (one byte per cell) and sent by the API. Code 0 means "no class".
#pragma once

#include <cstdint>
#include <optional>
#include <string_view>

namespace vtim {

enum class Uscs : uint8_t {
  kNone = 0,
  kGW = 1,   // well-graded gravel
  kGP = 2,   // poorly graded gravel
  kGM = 3,   // silty gravel
  kGC = 4,   // clayey gravel
  kSW = 5,   // well-graded sand
  kSP = 6,   // poorly graded sand
  kSM = 7,   // silty sand
  kSC = 8,   // clayey sand
  kML = 9,   // silt, low plasticity
  kCL = 10,  // lean clay
  kOL = 11,  // organic silt or clay, low plasticity
  kMH = 12,  // elastic silt
  kCH = 13,  // fat clay
  kOH = 14,  // organic clay, high plasticity
  kPT = 15,  // peat
  kCustom = 16,  // a soil with user-given parameters
};
constexpr int kUscsCount = 17;

// "CL" for Uscs::kCL; "" for an out-of-range code.
std::string_view UscsName(Uscs code);
// Uscs::kCL for "CL" or "cl"; nullopt for anything else.
std::optional<Uscs> ParseUscs(std::string_view name);

}  // namespace vtim
