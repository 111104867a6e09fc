// Conversions between the library's plain structs (vtim/client/types.h) and the
// generated protobuf messages. Pure functions; the `To*` forms overwrite their output
// and reuse its storage.
#pragma once

#include "vtim/client/types.h"
#include "vtim/v1/terrain.pb.h"

namespace vtim::client {

TerrainInfo FromProto(const v1::TerrainInfo& p);
RegionTile FromProto(const v1::RegionTile& p);
void FromProto(const v1::QueryResponse& p, QueryResult* out);
void FromProto(const v1::StepWheelsResponse& p, StepResult* out);
void FromProto(const v1::ApplyLoadsResponse& p, LoadsResult* out);

v1::OpenSessionRequest ToProto(const SessionOptions& o);
void ToProto(const WheelState& w, v1::WheelState* out);
void ToProto(const SurfaceLoad& l, v1::SurfaceLoad* out);

}  // namespace vtim::client
