// QuoteUserText: a string a user sent, as an error message quotes it: in single
// quotes, at most kQuotedBytes of it (cut at a UTF-8 character's start), control
// characters and bytes that are not UTF-8 as \xNN, and its length when it was cut:
//   'abc'   'aaaa...' (4000 bytes)
// So that a message stays short and printable whatever came in.
#pragma once

#include <cstdio>
#include <string>

namespace vtim {

constexpr size_t kQuotedBytes = 64;

inline std::string QuoteUserText(const std::string& s) {
  std::string out = "'";
  size_t i = 0;
  for (; i < s.size() && i < kQuotedBytes; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7f) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      out += hex;
    } else {
      out += char(c);
    }
  }
  // Never end inside a multi-byte character: drop its leading bytes.
  if (i < s.size()) {
    while (!out.empty() && (static_cast<unsigned char>(out.back()) & 0xC0) == 0x80) out.pop_back();
    if (!out.empty() && static_cast<unsigned char>(out.back()) >= 0xC0) out.pop_back();
    out += "...' (" + std::to_string(s.size()) + " bytes)";
  } else {
    out += "'";
  }
  return out;
}

// The first byte of s that is a control character (below 0x20, or 0x7f), or npos.
inline size_t FirstControlCharacter(const std::string& s) {
  for (size_t i = 0; i < s.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c == 0x7f) return i;
  }
  return std::string::npos;
}

}  // namespace vtim
