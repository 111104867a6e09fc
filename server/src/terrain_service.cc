#include "terrain_service.h"

#include "status_map.h"

namespace vtim {
namespace {

void ToProto(const TerrainInfo& t, v1::TerrainInfo* out) {
  out->set_name(t.name);
  out->set_crs(t.crs);
  out->set_description(t.description);
  v1::Extent* e = out->mutable_extent();
  e->set_min_x(t.grid.origin_x);
  e->set_min_y(t.grid.origin_y);
  e->set_max_x(t.grid.origin_x + t.grid.width());
  e->set_max_y(t.grid.origin_y + t.grid.height());
  out->set_base_spacing(t.grid.spacing);
  out->set_nodes_x(uint32_t(t.grid.nodes_x));
  out->set_nodes_y(uint32_t(t.grid.nodes_y));
  out->set_tile_cells(uint32_t(t.grid.tile_cells));
  out->set_min_height(t.min_height);
  out->set_max_height(t.max_height);
  out->set_nurbs_patch_count(uint64_t(t.nurbs_patch_count));
  out->set_soil_grid_spacing(t.soil_grid_spacing);
  for (double l : t.layer_thickness) out->add_layer_thickness(l);
}

grpc::Status Invalid(const std::string& m) { return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, m); }

}  // namespace

grpc::Status TerrainService::ListTerrains(grpc::ServerContext*, const v1::ListTerrainsRequest*,
                                          v1::ListTerrainsResponse* response) {
  std::vector<TerrainInfo> list;
  Status s = engine_->ListTerrains(&list);
  if (!s.ok()) return ToGrpcStatus(s);
  for (const TerrainInfo& t : list) ToProto(t, response->add_terrains());
  return grpc::Status::OK;
}

grpc::Status TerrainService::GetTerrainInfo(grpc::ServerContext*, const v1::GetTerrainInfoRequest* request,
                                            v1::TerrainInfo* response) {
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status());
  ToProto(*t, response);
  return grpc::Status::OK;
}

grpc::Status TerrainService::Query(grpc::ServerContext*, const v1::QueryRequest* request,
                                   v1::QueryResponse* response) {
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  if (request->x_size() != request->y_size()) {
    return Invalid("x has " + std::to_string(request->x_size()) + " values and y has " +
                   std::to_string(request->y_size()) + ": they must have the same length");
  }
  if (uint32_t(request->x_size()) > max_query_points_) {
    return Invalid("x, y: " + std::to_string(request->x_size()) + " points exceed the limit of " +
                   std::to_string(max_query_points_) + " points per Query");
  }
  if (request->fields() & ~uint32_t(kQueryAll)) {
    return Invalid("fields: bit mask " + std::to_string(request->fields()) + " has bits above " +
                   std::to_string(kQueryAll) + " (QueryField)");
  }
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  QueryBatch batch;
  batch.terrain = t->grid.terrain;
  batch.x = request->x().data();
  batch.y = request->y().data();
  batch.count = size_t(request->x_size());
  batch.fields = request->fields() == 0 ? kQueryAll : request->fields();
  QueryResult r;
  Status s = engine_->Query(batch, &r);
  if (!s.ok()) return ToGrpcStatus(s);
  response->mutable_height()->Assign(r.height.begin(), r.height.end());
  response->mutable_undisturbed_height()->Assign(r.undisturbed_height.begin(), r.undisturbed_height.end());
  response->mutable_height_change()->Assign(r.height_change.begin(), r.height_change.end());
  response->mutable_normal_x()->Assign(r.normal_x.begin(), r.normal_x.end());
  response->mutable_normal_y()->Assign(r.normal_y.begin(), r.normal_y.end());
  response->mutable_normal_z()->Assign(r.normal_z.begin(), r.normal_z.end());
  response->mutable_rci()->Assign(r.rci.begin(), r.rci.end());
  response->mutable_uscs()->Reserve(int(r.uscs.size()));
  for (uint8_t c : r.uscs) response->add_uscs(v1::UscsClass(c));
  return grpc::Status::OK;
}

grpc::Status TerrainService::GetStats(grpc::ServerContext*, const v1::GetStatsRequest*, v1::Stats* response) {
  const CacheStats s = engine_->stats();
  response->set_backend(engine_->backend_name());
  response->set_queries(s.queries);
  response->set_points(s.points);
  response->set_tile_hits(s.hits);
  response->set_tile_misses(s.misses);
  response->set_tile_evictions(s.evictions);
  response->set_bytes_paged_in(s.bytes_paged_in);
  response->set_resident_tiles(s.resident_tiles);
  response->set_capacity_tiles(s.capacity_tiles);
  return grpc::Status::OK;
}

}  // namespace vtim
