#include "surface.h"

#include <algorithm>
#include <cmath>

#include "vtim/mechanics/soil_state.h"

namespace vtim::inspect {

StatusOr<SurfaceSampler::Tile*> SurfaceSampler::TileAt(double lx, double ly) {
  const TerrainGrid& g = terrain_.grid;
  const TileKey key = g.TileOfLocal(std::clamp(lx, 0.0, g.width()), std::clamp(ly, 0.0, g.height()));
  auto it = tiles_.find({key.tx, key.ty});
  if (it != tiles_.end()) return &it->second;
  if (tiles_.size() >= kMaxCachedTiles) tiles_.clear();
  Tile t;
  Status read = store_->ReadSurfaceTile(key, &t.surface);
  if (read.code() == Status::Code::kNotFound) return Status::Corruption(read.message());
  VTIM_RETURN_IF_ERROR(read);
  if (t.surface.cells != g.tile_cells) {
    return Status::Corruption("terrain '" + terrain_.name + "' tile (" + std::to_string(key.tx) + ", " +
                              std::to_string(key.ty) + ") has " + std::to_string(t.surface.cells) + " cells");
  }
  VTIM_RETURN_IF_ERROR(store_->ReadRoadBlock(key, &t.surface.road));
  const double size = g.tile_size();
  VTIM_RETURN_IF_ERROR(store_->FindPatches(
      g.terrain, LocalBox{key.tx * size, key.ty * size, (key.tx + 1) * size, (key.ty + 1) * size}, &t.patches));
  Tile& stored = tiles_.emplace(std::make_pair(key.tx, key.ty), std::move(t)).first->second;
  for (const NurbsPatch& p : stored.patches) {
    stored.headers.push_back(&p.header);
    stored.data.push_back(p.data.data());
  }
  return &stored;
}

StatusOr<double> SurfaceSampler::Undisturbed(double lx, double ly) {
  const TerrainGrid& g = terrain_.grid;
  lx = std::clamp(lx, 0.0, g.width());
  ly = std::clamp(ly, 0.0, g.height());
  StatusOr<Tile*> t = TileAt(lx, ly);
  if (!t.ok()) return t.status();
  const SurfaceTile& s = (*t)->surface;
  SurfaceTileView view;
  view.base = HaloGridView{s.height.data(), HeightStride(s.cells), kHaloLow, s.cells, float(g.spacing), g.interpolation};
  view.origin_x = float(s.key.tx * g.tile_size());
  view.origin_y = float(s.key.ty * g.tile_size());
  view.patch_count = int((*t)->headers.size());
  view.patch_headers = (*t)->headers.data();
  view.patch_data = (*t)->data.data();
  view.road = s.road.empty() ? nullptr : s.road.data();
  return g.z_reference + double(EvaluateUndisturbed(view, float(lx), float(ly)).height);
}

StatusOr<float> SurfaceSampler::InitialDensity(double lx, double ly) {
  if (classes_.empty()) VTIM_RETURN_IF_ERROR(store_->ReadSoilClasses(terrain_.grid.terrain, &classes_));
  const TerrainGrid& g = terrain_.grid;
  lx = std::clamp(lx, 0.0, g.width());
  ly = std::clamp(ly, 0.0, g.height());
  StatusOr<Tile*> t = TileAt(lx, ly);
  if (!t.ok()) return t.status();
  const SurfaceTile& s = (*t)->surface;
  const int ci = std::clamp(int(std::floor((lx - float(s.key.tx * g.tile_size())) / g.spacing)), 0, s.cells - 1);
  const int cj = std::clamp(int(std::floor((ly - float(s.key.ty * g.tile_size())) / g.spacing)), 0, s.cells - 1);
  const size_t c = size_t(cj) * size_t(s.cells) + size_t(ci);
  const uint8_t code = s.uscs[c] < kUscsCount ? s.uscs[c] : uint8_t(Uscs::kNone);
  return vtim::InitialDensity(classes_[code], s.rci[c]);
}

}  // namespace vtim::inspect
