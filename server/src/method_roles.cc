#include "vtim/server/method_roles.h"

namespace vtim {
namespace {

// read: answers from the terrain and the server's state without changing them.
// write: changes the soil, the sessions or the database (write implies read).
constexpr MethodRole kMethodRoles[] = {
    {"/vtim.v1.Terrain/ListTerrains", Role::kRead},
    {"/vtim.v1.Terrain/GetTerrainInfo", Role::kRead},
    {"/vtim.v1.Terrain/Query", Role::kRead},
    {"/vtim.v1.Terrain/GetStats", Role::kRead},
    {"/vtim.v1.Terrain/ListSnapshots", Role::kRead},
    {"/vtim.v1.Terrain/ReadRegion", Role::kRead},
    {"/vtim.v1.Terrain/OpenSession", Role::kWrite},
    {"/vtim.v1.Terrain/CloseSession", Role::kWrite},
    {"/vtim.v1.Terrain/StepWheels", Role::kWrite},
    {"/vtim.v1.Terrain/StreamWheels", Role::kWrite},
    {"/vtim.v1.Terrain/ApplyLoads", Role::kWrite},
    {"/vtim.v1.Terrain/Checkpoint", Role::kWrite},
    {"/vtim.v1.Terrain/CreateSnapshot", Role::kWrite},
    {"/vtim.v1.Terrain/ResetToSnapshot", Role::kWrite},
    {"/grpc.health.v1.Health/Check", Role::kRead},
    {"/grpc.health.v1.Health/Watch", Role::kRead},
    {"/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", Role::kRead},
};

}  // namespace

std::span<const MethodRole> MethodRoles() { return kMethodRoles; }

std::optional<Role> RequiredRole(std::string_view method) {
  for (const MethodRole& m : kMethodRoles) {
    if (m.method == method) return m.role;
  }
  return std::nullopt;
}

}  // namespace vtim
