// TokenTable: the bearer tokens a server accepts, each with its role, read from a
// tokens file. Only SHA-256 digests of the tokens are kept; Lookup compares the
// digest of the presented token with every configured digest, without an early
// exit, so its time does not depend on how much of a token matches.
//
// Tokens file: one "ROLE TOKEN" per line, ROLE `read` or `write` (write implies
// read); blank lines and lines whose first non-blank character is '#' are skipped.
// A token is 16 to 4096 characters of printable ASCII without spaces (0x21-0x7e);
// a '#' inside a token is part of it. Errors name the file and the line, never the
// line's text (it may hold a token).
//
// Thread safety: immutable after Parse/Load; Lookup may be called from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "vtim/base/status.h"

namespace vtim {

// Bit 1: may read; bit 2: may change the terrain or the server's state.
enum class Role : uint8_t { kNone = 0, kRead = 1, kWrite = 3 };

// True when a caller holding `held` may make a call that needs `needed`.
inline bool Grants(Role held, Role needed) { return (uint8_t(held) & uint8_t(needed)) == uint8_t(needed); }
const char* RoleName(Role role);  // "none", "read", "write"

class TokenTable {
 public:
  static constexpr size_t kMinTokenLength = 16;
  static constexpr size_t kMaxTokenLength = 4096;

  // Parses the text of a tokens file; `file` is the name errors give
  // ("tokens.txt:3: ..."). InvalidArgument for a bad line or a file without tokens.
  static StatusOr<TokenTable> Parse(std::string_view text, const std::string& file);
  // Reads and parses `path`; NotFound when it cannot be read.
  static StatusOr<TokenTable> Load(const std::string& path);

  // The role of `token`, kNone when it is not configured. Constant time in the
  // token's content: every configured digest is compared. Where `line` is given,
  // the tokens file's line of the matching token (its identity, never the token).
  Role Lookup(std::string_view token, int* line = nullptr) const;
  size_t size() const { return entries_.size(); }

 private:
  using Digest = std::array<uint8_t, 32>;  // SHA-256
  struct Entry {
    Digest digest;
    Role role;
    int line;  // in the tokens file, for the duplicate error
  };
  static Digest Sha256(std::string_view text);

  std::vector<Entry> entries_;
};

}  // namespace vtim
