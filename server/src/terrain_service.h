// TerrainService: the vtim.v1.Terrain gRPC service. Thin: validate and convert the
// request, call the engine, convert the result; no physics and no SQL here.
// Thread-safe (the engine is); gRPC calls it from its own threads.
#pragma once

#include "vtim/cache/engine.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {

class TerrainService final : public v1::Terrain::Service {
 public:
  explicit TerrainService(Engine* engine, uint32_t max_query_points)
      : engine_(engine), max_query_points_(max_query_points) {}

  grpc::Status ListTerrains(grpc::ServerContext*, const v1::ListTerrainsRequest*, v1::ListTerrainsResponse*) override;
  grpc::Status GetTerrainInfo(grpc::ServerContext*, const v1::GetTerrainInfoRequest*, v1::TerrainInfo*) override;
  grpc::Status Query(grpc::ServerContext*, const v1::QueryRequest*, v1::QueryResponse*) override;
  grpc::Status GetStats(grpc::ServerContext*, const v1::GetStatsRequest*, v1::Stats*) override;

 private:
  Engine* engine_;
  uint32_t max_query_points_;
};

}  // namespace vtim
