#include "soil_view.h"

#include <cmath>
#include <sstream>

namespace vtim::inspect {

ColumnValues DeriveColumn(const SoilTile& tile, size_t c, const std::vector<double>& h0) {
  ColumnValues v;
  const SoilColumn& col = tile.column[c];
  const SoilNode* n = tile.nodes.data() + c * size_t(tile.layers);
  v.berm = col.berm;
  v.removed = col.removed;
  v.horizontal_energy = col.horizontal_energy;
  v.touched = col.berm != 0 || col.removed != 0 || col.horizontal_energy != 0;
  for (int32_t k = 0; k < tile.layers; ++k) {
    // H0 (1 - rho0 / rho): exactly 0 where the density is the initial one.
    v.sinkage += h0[size_t(k)] * (1.0 - double(n[k].initial_density) / double(n[k].density));
    v.vertical_energy += n[k].energy;
    v.touched = v.touched || n[k].density != n[k].initial_density || n[k].energy != 0;
  }
  v.change = v.berm - v.removed - v.sinkage;
  return v;
}

StatusOr<std::unique_ptr<Store>> OpenReadOnly(const std::string& path, int busy_timeout_ms) {
  StoreOptions o;
  o.read_only = true;
  o.busy_timeout_ms = busy_timeout_ms;
  StatusOr<std::unique_ptr<Store>> store = Store::Open(path, o);
  if (!store.ok()) {
    const std::string& m = store.status().message();
    if (m.find("database is locked") != std::string::npos || m.find("(sqlite 5)") != std::string::npos) {
      return Status::IOError("--db " + RedactUriPassword(path) +
                             ": the file is locked by another program (waited " +
                             std::to_string(busy_timeout_ms) + " ms): " + m);
    }
    return store.status().WithContext("--db");
  }
  // The first read of the schema does not touch every table: read the terrains once
  // so that a lock held on the file shows here, not halfway through a command.
  std::vector<TerrainInfo> terrains;
  Status s = (*store)->ListTerrains(&terrains);
  if (!s.ok()) {
    if (s.message().find("database is locked") != std::string::npos ||
        s.message().find("(sqlite 5)") != std::string::npos) {
      return Status::IOError("--db " + RedactUriPassword(path) +
                             ": the file is locked by another program (waited " +
                             std::to_string(busy_timeout_ms) + " ms): " + s.message());
    }
    return s.WithContext("--db " + RedactUriPassword(path));
  }
  return store;
}

StatusOr<SoilView> SoilView::Open(Store* store, const std::string& terrain, const std::string& snapshot,
                                  const std::string& snapshot_option) {
  SoilView v;
  v.store_ = store;
  StatusOr<TerrainInfo> info = store->FindTerrain(terrain);
  if (!info.ok()) {
    if (info.status().code() != Status::Code::kNotFound) return info.status();
    std::vector<TerrainInfo> all;
    VTIM_RETURN_IF_ERROR(store->ListTerrains(&all));
    std::string names;
    for (const TerrainInfo& t : all) names += std::string(names.empty() ? "" : ", ") + "'" + t.name + "'";
    return Status::NotFound("--terrain '" + terrain + "': no such terrain in " + store->path() + " (it has " +
                            (names.empty() ? std::string("none") : names) + ")");
  }
  v.terrain_ = std::move(info).value();
  if (!(v.terrain_.soil_grid_spacing > 0) || v.terrain_.soil_columns_per_tile <= 0 ||
      v.terrain_.layer_thickness.empty()) {
    return Status::Corruption("terrain '" + terrain + "' has no soil grid");
  }
  StatusOr<int64_t> version = store->SoilVersion(v.terrain_.grid.terrain, snapshot);
  if (!version.ok()) {
    if (version.status().code() != Status::Code::kNotFound) return version.status();
    std::vector<SnapshotInfo> list;
    VTIM_RETURN_IF_ERROR(store->ListSnapshots(v.terrain_.grid.terrain, &list));
    std::string names;
    for (const SnapshotInfo& s : list) names += ", '" + s.name + "'";
    return Status::NotFound("--" + snapshot_option + " '" + snapshot + "': terrain '" + terrain +
                            "' has no such snapshot (it has '" + kCurrentState + "' (the present state)" + names + ")");
  }
  v.state_ = snapshot;
  v.version_ = *version;
  v.columns_x_ = int32_t(std::ceil(v.terrain_.grid.width() / v.terrain_.soil_grid_spacing));
  v.columns_y_ = int32_t(std::ceil(v.terrain_.grid.height() / v.terrain_.soil_grid_spacing));
  VTIM_RETURN_IF_ERROR(store->ListSoilTiles(v.terrain_.grid.terrain, v.version_, &v.tiles_));
  for (const TileKey& k : v.tiles_) v.present_.insert({k.tx, k.ty});
  return v;
}

Status SoilView::ReadTile(const TileKey& key, SoilTile* out) const {
  VTIM_RETURN_IF_ERROR(store_->ReadSoilTileAt(key, version_, out));
  if (out->columns != columns_per_tile() || out->layers != layers()) {
    return Status::Corruption("soil tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) +
                              ") of terrain '" + terrain_.name + "' does not match its soil grid");
  }
  return Status::Ok();
}

Status SoilView::ForEachTile(const std::function<Status(const SoilTile&)>& visit) const {
  SoilTile tile;
  for (const TileKey& key : tiles_) {
    VTIM_RETURN_IF_ERROR(ReadTile(key, &tile));
    VTIM_RETURN_IF_ERROR(visit(tile));
  }
  return Status::Ok();
}

std::string SoilView::ExtentText() const {
  std::ostringstream m;
  m.precision(12);
  const TerrainGrid& g = terrain_.grid;
  m << "x in [" << g.served_min_x() << ", " << g.served_max_x() << "], y in [" << g.served_min_y() << ", "
    << g.served_max_y() << "]";
  return m.str();
}

}  // namespace vtim::inspect
