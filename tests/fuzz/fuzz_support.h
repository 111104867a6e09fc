// Helpers shared by the fuzz targets: failing loudly (libFuzzer records the input
// that made a target abort), and the checks every decoder's answer must pass.
// Plain functions; a fuzz target runs one input at a time.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "vtim/base/status.h"

namespace vtim::fuzz {

// Prints what broke and aborts: the input becomes a crash of libFuzzer's.
[[noreturn]] inline void Fail(const std::string& what) {
  std::fprintf(stderr, "vtim fuzz: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

inline std::string_view Bytes(const uint8_t* data, size_t size) {
  return std::string_view(reinterpret_cast<const char*>(data), size);
}

// A refusal must carry one of the codes a decoder of outside data may give, and say why.
inline void ExpectRefusal(const Status& s, std::initializer_list<Status::Code> allowed, const char* decoder) {
  for (Status::Code c : allowed) {
    if (s.code() == c) {
      if (s.message().empty()) Fail(std::string(decoder) + " refused without a message");
      return;
    }
  }
  Fail(std::string(decoder) + " refused with an unexpected code: " + s.ToString());
}

}  // namespace vtim::fuzz
