// The one place where a vtim::Status becomes a grpc::Status.
#pragma once

#include <grpcpp/support/status.h>

#include "vtim/base/status.h"

namespace vtim {

grpc::Status ToGrpcStatus(const Status& status);

// The trailing metadata key of a step refused because another server owns a tile
// it writes (ABORTED): the owner's advertised HOST:PORT (docs/API.md).
constexpr const char* kTileOwnerMetadata = "vtim-tile-owner";
// The advertised address in such a refusal's message ("... is owned by
// vtim-server HOST:PORT pid N ..."), or empty where it names none.
std::string TileOwnerAddress(const grpc::Status& status);

}  // namespace vtim
