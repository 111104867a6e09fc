// SoilView: one terrain's soil state at one soil version (its present state,
// "current", or a snapshot), read through a read-only Store, never written. It lists
// the soil tiles with state at that version and decodes them on demand; the derived
// values of a column follow docs/STORE.md ("Derived values"), computed in float64.
//
// Thread safety: none; one user at a time. REQUIRES: the Store outlives the view.
#pragma once

#include <cstdint>
#include <functional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "vtim/db/store.h"

namespace vtim::inspect {

// The derived values of one soil column.
struct ColumnValues {
  double change = 0;             // m: berm - removed - sinkage (negative in a rut)
  double sinkage = 0;            // m: compaction, sum over layers of H0 - H
  double berm = 0;               // m of soil heaped here by bulldozing
  double removed = 0;            // m of soil pushed out of here by bulldozing
  double vertical_energy = 0;    // J spent compressing the column's nodes
  double horizontal_energy = 0;  // J spent shearing and bulldozing here
  // The column differs from the resting state it was created in: a layer's density is
  // not its initial density, or a node or the column has spent energy, or soil was
  // removed or heaped here.
  bool touched = false;
};

// Column c (= j * C + i) of a decoded tile; h0: the terrain's layer thicknesses.
ColumnValues DeriveColumn(const SoilTile& tile, size_t c, const std::vector<double>& h0);

class SoilView {
 public:
  // NotFound naming --terrain or the snapshot's option (and what there is) for
  // unknown names.
  static StatusOr<SoilView> Open(Store* store, const std::string& terrain, const std::string& snapshot,
                                 const std::string& snapshot_option = "snapshot");

  Store* store() const { return store_; }
  const TerrainInfo& terrain() const { return terrain_; }
  const std::string& state_name() const { return state_; }       // "current" or the snapshot's name
  int64_t version() const { return version_; }                   // the soil version read
  double spacing() const { return terrain_.soil_grid_spacing; }  // m between columns
  int32_t columns_per_tile() const { return terrain_.soil_columns_per_tile; }
  int32_t layers() const { return int32_t(terrain_.layer_thickness.size()); }
  int32_t columns_x() const { return columns_x_; }  // the terrain's soil columns
  int32_t columns_y() const { return columns_y_; }
  const std::vector<TileKey>& tiles() const { return tiles_; }  // with state, by ty then tx
  bool HasState(int32_t tx, int32_t ty) const { return present_.count({tx, ty}) > 0; }

  // The tile's state at this version, checked against the terrain's soil grid.
  // REQUIRES: HasState(key.tx, key.ty).
  Status ReadTile(const TileKey& key, SoilTile* out) const;
  // Calls visit for every tile with state, decoded, in tiles() order.
  Status ForEachTile(const std::function<Status(const SoilTile&)>& visit) const;

  // World coordinates of the terrain's local frame.
  double WorldX(double local_x) const { return terrain_.grid.origin_x + local_x; }
  double WorldY(double local_y) const { return terrain_.grid.origin_y + local_y; }
  // "x in [0, 400], y in [0, 300]": the extent in world m, for messages.
  std::string ExtentText() const;

 private:
  SoilView() = default;
  Store* store_ = nullptr;
  TerrainInfo terrain_;
  std::string state_;
  int64_t version_ = 0;
  int32_t columns_x_ = 0, columns_y_ = 0;
  std::vector<TileKey> tiles_;
  std::set<std::pair<int32_t, int32_t>> present_;
};

// Opens the database read-only (never migrated or written; WAL lets it be read while
// a server writes). A file locked by another program fails after `busy_timeout_ms`.
StatusOr<std::unique_ptr<Store>> OpenReadOnly(const std::string& path, int busy_timeout_ms = 1000);

}  // namespace vtim::inspect
