#include "token_auth.h"

#include <iostream>
#include <iterator>
#include <string>

#include "vtim/server/method_roles.h"

namespace vtim {
namespace {

std::string_view View(const grpc::string_ref& s) { return std::string_view(s.data(), s.size()); }

grpc::Status Unauthenticated(const std::string& m) { return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, m); }

// "Bearer TOKEN" (the scheme in any case, RFC 6750) to TOKEN; empty when malformed.
std::string_view BearerToken(std::string_view value) {
  constexpr std::string_view kScheme = "bearer ";
  if (value.size() <= kScheme.size()) return {};
  for (size_t i = 0; i < kScheme.size(); ++i) {
    const char c = value[i];
    if ((c >= 'A' && c <= 'Z' ? char(c - 'A' + 'a') : c) != kScheme[i]) return {};
  }
  value.remove_prefix(kScheme.size());
  while (!value.empty() && value.front() == ' ') value.remove_prefix(1);
  while (!value.empty() && value.back() == ' ') value.remove_suffix(1);
  return value;
}

}  // namespace

grpc::Status TokenAuthProcessor::Check(std::string_view method, const InputMetadata& metadata, int* line) const {
  const auto [first, last] = metadata.equal_range("authorization");
  const size_t entries = size_t(std::distance(first, last));
  if (entries == 0) {
    return Unauthenticated("this server needs a token: send the metadata 'authorization: Bearer TOKEN'");
  }
  if (entries > 1) {
    return Unauthenticated("send one 'authorization' metadata entry, not " + std::to_string(entries));
  }
  const std::string_view token = BearerToken(View(first->second));
  if (token.empty()) return Unauthenticated("the 'authorization' metadata must be 'Bearer TOKEN'");
  const Role held = tokens_.Lookup(token, line);
  if (held == Role::kNone) return Unauthenticated("the token is not one this server accepts");

  const std::optional<Role> needed = RequiredRole(method);
  if (!needed) {
    // The path is the client's text; it is not echoed, so the log may print this message.
    return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                        "this method has no role in vtim-server's table; no token may call it");
  }
  if (!Grants(held, *needed)) {
    return grpc::Status(grpc::StatusCode::PERMISSION_DENIED, std::string(method) + " needs the " +
                                                                 RoleName(*needed) + " role; this token has the " +
                                                                 RoleName(held) + " role");
  }
  return grpc::Status::OK;
}

grpc::Status TokenAuthProcessor::Process(const InputMetadata& metadata, grpc::AuthContext* context,
                                         OutputMetadata* consumed, OutputMetadata*) {
  const auto path = metadata.find(":path");
  const std::string_view method = path == metadata.end() ? std::string_view() : View(path->second);
  int line = 0;
  grpc::Status status = Check(method, metadata, &line);
  (void)consumed;
  if (!status.ok()) {
    LogRefusal(method, status);
    return status;
  }
  // The entry is left for CallerOf (an AuthContext is the connection's, not the
  // call's: a property added here would outlive the call and pile up).
  (void)context;
  return grpc::Status::OK;
}

std::string TokenAuthProcessor::CallerOf(const InputMetadata& metadata) const {
  const auto [first, last] = metadata.equal_range("authorization");
  if (first == last) return "";
  const std::string_view token = BearerToken(View(first->second));
  int line = 0;
  if (token.empty() || tokens_.Lookup(token, &line) == Role::kNone) return "";
  return "token of line " + std::to_string(line);
}

void TokenAuthProcessor::LogRefusal(std::string_view method, const grpc::Status& status) {
  const auto now = std::chrono::steady_clock::now();
  uint64_t not_logged = 0;
  {
    std::lock_guard<std::mutex> lock(log_mu_);
    if (last_log_ != std::chrono::steady_clock::time_point{} && now - last_log_ < std::chrono::seconds(1)) {
      ++not_logged_;
      return;
    }
    last_log_ = now;
    not_logged = not_logged_;
    not_logged_ = 0;
  }
  // The method is the client's text; only names from the role table are printed.
  const std::string name = RequiredRole(method) ? std::string(method) : "a method without a role";
  const char* code = status.error_code() == grpc::StatusCode::UNAUTHENTICATED ? "UNAUTHENTICATED" : "PERMISSION_DENIED";
  std::cerr << "vtim-server: refused a call to " << name << ": " << code << ": " << status.error_message();
  if (not_logged > 0) std::cerr << " (" << not_logged << " more refused since the last such line)";
  std::cerr << std::endl;
}

}  // namespace vtim
