// The role each gRPC method of the server needs: every method of vtim.v1.Terrain,
// the health service and server reflection. A method not in the table is refused
// for every token (fail closed), so a new RPC is unusable on an authenticated server
// until it is given a role here; tests/server/security_test.cc checks that every
// method of the service's descriptor has one.
//
// Thread safety: a constant table.
#pragma once

#include <optional>
#include <span>
#include <string_view>

#include "vtim/server/token_table.h"

namespace vtim {

struct MethodRole {
  std::string_view method;  // full gRPC method name, "/vtim.v1.Terrain/Query"
  Role role;                // kRead or kWrite
};

// Every method with its role.
std::span<const MethodRole> MethodRoles();

// The role `method` ("/package.Service/Method") needs; nullopt when it is not in
// the table.
std::optional<Role> RequiredRole(std::string_view method);

}  // namespace vtim
