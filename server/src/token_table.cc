#include "vtim/server/token_table.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "open_error.h"

namespace vtim {

const char* RoleName(Role role) {
  switch (role) {
    case Role::kNone: return "none";
    case Role::kRead: return "read";
    case Role::kWrite: return "write";
  }
  return "none";
}

TokenTable::Digest TokenTable::Sha256(std::string_view text) {
  Digest d{};
  unsigned int size = 0;
  // EVP_Digest fails only when OpenSSL cannot allocate; a zero digest then matches
  // no configured token, since Parse refuses tokens whose digest it cannot compute.
  if (EVP_Digest(text.data(), text.size(), d.data(), &size, EVP_sha256(), nullptr) != 1 || size != d.size()) {
    d.fill(0);
  }
  return d;
}

StatusOr<TokenTable> TokenTable::Parse(std::string_view text, const std::string& file) {
  TokenTable table;
  int number = 0;
  size_t start = 0;
  while (start < text.size()) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++number;
    const std::string at = file + ":" + std::to_string(number) + ": ";

    // Split on blanks; the fields are views into the text, never copied into messages.
    std::vector<std::string_view> fields;
    size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      const size_t first = i;
      while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
      if (i > first) fields.push_back(line.substr(first, i - first));
    }
    if (fields.empty() || fields[0][0] == '#') continue;
    if (fields.size() != 2) {
      return Status::InvalidArgument(at + "expected 'read TOKEN' or 'write TOKEN' (2 fields), found " +
                                     std::to_string(fields.size()) + " fields");
    }
    Role role = Role::kNone;
    if (fields[0] == "read") role = Role::kRead;
    else if (fields[0] == "write") role = Role::kWrite;
    else return Status::InvalidArgument(at + "the first field must be the role, 'read' or 'write'");
    const std::string_view token = fields[1];
    if (token.size() < kMinTokenLength) {
      return Status::InvalidArgument(at + "the token has " + std::to_string(token.size()) +
                                     " characters; at least " + std::to_string(kMinTokenLength) + " are required");
    }
    if (token.size() > kMaxTokenLength) {
      return Status::InvalidArgument(at + "the token has more than " + std::to_string(kMaxTokenLength) +
                                     " characters");
    }
    for (char c : token) {
      if (c < 0x21 || c > 0x7e) {
        return Status::InvalidArgument(at + "the token has a character outside printable ASCII (0x21 to 0x7e)");
      }
    }
    Entry entry{Sha256(token), role, number};
    if (entry.digest == Digest{}) return Status::Internal(at + "SHA-256 of the token failed (OpenSSL)");
    for (const Entry& e : table.entries_) {
      if (e.digest == entry.digest) {
        return Status::InvalidArgument(at + "the same token is already on line " + std::to_string(e.line));
      }
    }
    table.entries_.push_back(entry);
  }
  if (table.entries_.empty()) {
    return Status::InvalidArgument(file + ": no tokens; expected lines 'read TOKEN' or 'write TOKEN'");
  }
  return table;
}

StatusOr<TokenTable> TokenTable::Load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound(path + ": " + WhyNotOpened(errno));
  std::stringstream text;
  text << in.rdbuf();
  if (in.bad()) return Status::IOError(path + ": read failed");
  return Parse(text.str(), path);
}

Role TokenTable::Lookup(std::string_view token, int* line) const {
  const Digest d = Sha256(token);
  uint8_t role = 0;
  uint32_t at = 0;
  for (const Entry& e : entries_) {
    // mask is all ones for the matching entry and 0 otherwise; no branch on the result.
    const uint8_t mask = uint8_t(0u - uint8_t(CRYPTO_memcmp(d.data(), e.digest.data(), d.size()) == 0));
    role |= mask & uint8_t(e.role);
    at |= (uint32_t(0) - uint32_t(mask & 1u)) & uint32_t(e.line);
  }
  if (line) *line = int(at);
  return Role(role);
}

}  // namespace vtim
