// PgStore's terrains, tiles, soil, snapshots, sessions and stored rows: the SQL of
// store.cc in PostgreSQL's dialect, on the tables of pg_schema.cc.
#include <cmath>
#include <sstream>

#include "pg_store.h"
#include "pg_util.h"
#include "store_checks.h"
#include "vtim/base/quote.h"
#include "vtim/db/soil_columns.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {
namespace pg {
namespace {

// The soil columns' values (kSoilClassColumns, as far as schema_version has them), as
// statement parameters.
std::vector<std::string> SoilValues(const SoilParameters& p, int schema_version) {
  std::vector<std::string> v;
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version > schema_version) continue;
    v.push_back(c.integer ? std::to_string(int64_t(c.get(p))) : pqxx::to_string(c.get(p)));
  }
  return v;
}

SoilParameters ReadSoil(const pqxx::row& r, int first, int schema_version) {
  SoilParameters p;
  int i = first;
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version > schema_version) continue;
    c.set(&p, c.integer ? double(r[i++].as<int64_t>()) : r[i++].as<double>());
  }
  return p;
}

// "INSERT ... soil_class(terrain_id, uscs, code, <soil columns>) VALUES ($1, ...)
//  ON CONFLICT ... DO UPDATE" of the columns schema_version has.
std::string SoilClassInsert(int schema_version) {
  const std::string columns = SoilClassColumnNames(schema_version);
  std::string sql = "INSERT INTO soil_class(terrain_id, uscs, code, " + columns + ") VALUES ($1";
  const int n = 3 + SoilClassColumnCount(schema_version);
  for (int k = 2; k <= n; ++k) sql += ", $" + std::to_string(k);
  sql += ") ON CONFLICT (terrain_id, uscs) DO UPDATE SET (code, " + columns + ") = (EXCLUDED.code";
  for (const SoilClassColumn& c : kSoilClassColumns) {
    if (c.schema_version <= schema_version) sql += std::string(", EXCLUDED.") + c.name;
  }
  return sql + ")";
}

// The terrain.interpolation column's words (schema version 7).
const char* InterpolationName(BaseInterpolation i) {
  return i == BaseInterpolation::kBilinear ? "bilinear" : "bicubic";
}

// "terrain 'name' tile (tx, ty)"
std::string TileName(Tx& tx, const TileKey& key) {
  std::string name = "#" + std::to_string(key.terrain);
  const pqxx::result r = tx.exec_params("SELECT name FROM terrain WHERE id = $1", int64_t(key.terrain));
  if (!r.empty()) name = r[0][0].c_str();
  return "terrain " + QuoteUserText(name) + " tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) + ")";
}

Status ReadTerrain(Tx& tx, uint32_t id, int schema_version, TerrainInfo* info) {
  const pqxx::result r = tx.exec_params(
      "SELECT name, crs, description, origin_x, origin_y, z_reference, spacing, nodes_x, nodes_y, tile_cells, "
      "min_height, max_height, (SELECT count(*) FROM nurbs_patch p WHERE p.terrain_id = t.id) "
      "FROM terrain t WHERE id = $1",
      int64_t(id));
  if (r.empty()) return Status::NotFound("no terrain with id " + std::to_string(id));
  const pqxx::row s = r[0];
  TerrainInfo t;
  t.grid.terrain = id;
  t.name = s[0].c_str();
  t.crs = s[1].c_str();
  t.description = s[2].c_str();
  t.grid.origin_x = s[3].as<double>();
  t.grid.origin_y = s[4].as<double>();
  t.grid.z_reference = s[5].as<double>();
  t.grid.spacing = s[6].as<double>();
  t.grid.nodes_x = s[7].as<int32_t>();
  t.grid.nodes_y = s[8].as<int32_t>();
  t.grid.tile_cells = s[9].as<int32_t>();
  t.min_height = s[10].as<double>();
  t.max_height = s[11].as<double>();
  t.nurbs_patch_count = s[12].as<int64_t>();
  if (schema_version >= kGeometrySchema) {
    const pqxx::result g =
        tx.exec_params("SELECT interpolation, edge_margin, filled_nodes FROM terrain WHERE id = $1", int64_t(id));
    if (!g.empty()) {
      const std::string name = g[0][0].c_str();
      if (name == "bilinear") {
        t.grid.interpolation = BaseInterpolation::kBilinear;
      } else if (name != "bicubic") {
        return Status::Corruption("terrain " + std::to_string(id) + ": interpolation '" + name + "'");
      }
      t.grid.edge_margin = g[0][1].as<double>();
      t.filled_nodes = g[0][2].as<int64_t>();
    }
  }
  if (schema_version >= 2) {
    const pqxx::result g =
        tx.exec_params("SELECT spacing, columns_per_tile FROM soil_grid WHERE terrain_id = $1", int64_t(id));
    if (!g.empty()) {
      t.soil_grid_spacing = g[0][0].as<double>();
      t.soil_columns_per_tile = g[0][1].as<int32_t>();
    }
    for (const pqxx::row& l :
         tx.exec_params("SELECT thickness FROM soil_layer WHERE terrain_id = $1 ORDER BY layer", int64_t(id))) {
      t.layer_thickness.push_back(l[0].as<double>());
    }
  }
  *info = std::move(t);
  return Status::Ok();
}

}  // namespace

Status WriteDefaultSoil(Tx& tx, int64_t terrain, int schema_version) {
  tx.exec_params("INSERT INTO soil_grid(terrain_id, spacing, columns_per_tile) VALUES ($1, $2, $3)", terrain,
                 kDefaultSoilGridSpacing, kDefaultSoilColumnsPerTile);
  tx.exec_params("INSERT INTO soil_layer(terrain_id, layer, thickness) SELECT $1, g, $2 FROM generate_series(0, $3) g",
                 terrain, kDefaultLayerThickness, kDefaultLayerCount - 1);
  const std::string insert = SoilClassInsert(schema_version);
  for (int c = 0; c < kUscsCount; ++c) {
    std::vector<std::string> values = {std::to_string(terrain), std::to_string(c),
                                       c == 0 ? std::string("NONE") : std::string(UscsName(Uscs(c)))};
    for (std::string& v : SoilValues(DefaultSoilParameters(Uscs(c)), schema_version)) values.push_back(std::move(v));
    tx.exec_params(insert, pqxx::prepare::make_dynamic_params(values));
  }
  return Status::Ok();
}

}  // namespace pg

using pg::Bytes;
using pg::FieldBytes;
using pg::Tx;

StatusOr<uint32_t> PgStore::CreateTerrain(TerrainInfo* info) {
  const TerrainGrid& g = info->grid;
  VTIM_RETURN_IF_ERROR(CheckNewTerrain(*info));
  std::lock_guard<std::mutex> lock(mu_);
  int64_t id = 0;
  Status s = Atomically("creating terrain", [&](Tx& tx) -> Status {
    if (!tx.exec_params("SELECT 1 FROM terrain WHERE name = $1", info->name).empty()) {
      return Status::AlreadyExists("a terrain named '" + info->name + "' exists");
    }
    id = tx.exec_params1(
               "INSERT INTO terrain(name, crs, description, origin_x, origin_y, z_reference, spacing, nodes_x, "
               "nodes_y, tile_cells, min_height, max_height) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, "
               "$12) RETURNING id",
               info->name, info->crs, info->description, g.origin_x, g.origin_y, g.z_reference, g.spacing, g.nodes_x,
               g.nodes_y, g.tile_cells, info->min_height, info->max_height)[0]
             .as<int64_t>();
    // Under older schema versions (migration tests) the later columns do not exist yet.
    if (schema_version_ >= pg::kGeometrySchema) {
      tx.exec_params("UPDATE terrain SET interpolation = $1, edge_margin = $2, filled_nodes = $3 WHERE id = $4",
                     std::string(pg::InterpolationName(g.interpolation)), g.edge_margin,
                     int64_t(info->filled_nodes), id);
    } else if (g.interpolation != BaseInterpolation::kBicubic || g.edge_margin != 0 || info->filled_nodes != 0) {
      return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                        " keeps only bicubic terrains without edge margin or filled nodes; "
                                        "version 7 is needed");
    }
    if (schema_version_ >= 3) {
      tx.exec_params("INSERT INTO snapshot(terrain_id, name, version) VALUES ($1, $2, 0)", id,
                     std::string(kPristineSnapshot));
    }
    return schema_version_ >= 2 ? pg::WriteDefaultSoil(tx, id, schema_version_) : Status::Ok();
  });
  if (!s.ok()) return s;
  info->grid.terrain = uint32_t(id);
  info->soil_grid_spacing = kDefaultSoilGridSpacing;
  info->layer_thickness.assign(kDefaultLayerCount, kDefaultLayerThickness);
  return uint32_t(id);
}

StatusOr<TerrainInfo> PgStore::GetTerrain(uint32_t id) {
  std::lock_guard<std::mutex> lock(mu_);
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(
      Read("reading terrain", [&](Tx& tx) { return pg::ReadTerrain(tx, id, schema_version_, &info); }));
  return info;
}

StatusOr<TerrainInfo> PgStore::FindTerrain(const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  TerrainInfo info;
  VTIM_RETURN_IF_ERROR(Read("finding terrain", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params("SELECT id FROM terrain WHERE name = $1", name);
    if (r.empty()) return Status::NotFound("no terrain named " + QuoteUserText(name) + " in " + name_);
    return pg::ReadTerrain(tx, r[0][0].as<uint32_t>(), schema_version_, &info);
  }));
  return info;
}

Status PgStore::ListTerrains(std::vector<TerrainInfo>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  return Read("listing terrains", [&](Tx& tx) -> Status {
    for (const pqxx::row& r : tx.exec("SELECT id FROM terrain ORDER BY id")) {
      TerrainInfo info;
      VTIM_RETURN_IF_ERROR(pg::ReadTerrain(tx, r[0].as<uint32_t>(), schema_version_, &info));
      out->push_back(std::move(info));
    }
    return Status::Ok();
  });
}

Status PgStore::SetHeightRange(uint32_t terrain, double min_height, double max_height) {
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("setting height range", [&](Tx& tx) -> Status {
    tx.exec_params("UPDATE terrain SET min_height = $1, max_height = $2 WHERE id = $3", min_height, max_height,
                   int64_t(terrain));
    return Status::Ok();
  });
}

Status PgStore::PutSurfaceTile(const SurfaceTile& tile) {
  const std::string payload = EncodeSurfaceTile(tile);
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing surface tile", [&](Tx& tx) -> Status {
    tx.exec_params(
        "INSERT INTO surface_tile(terrain_id, tx, ty, payload) VALUES ($1, $2, $3, $4) "
        "ON CONFLICT (terrain_id, tx, ty) DO UPDATE SET payload = EXCLUDED.payload",
        int64_t(tile.key.terrain), tile.key.tx, tile.key.ty, Bytes(payload));
    return Status::Ok();
  });
}

Status PgStore::ReadSurfaceTile(const TileKey& key, SurfaceTile* out) {
  std::lock_guard<std::mutex> lock(mu_);
  return Read("reading surface tile", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params(
        "SELECT payload FROM surface_tile WHERE terrain_id = $1 AND tx = $2 AND ty = $3", int64_t(key.terrain), key.tx,
        key.ty);
    if (r.empty()) return Status::NotFound(pg::TileName(tx, key) + " is not stored");
    Status d = DecodeSurfaceTile(FieldBytes(r[0][0]), key, out);
    return d.ok() ? d : d.WithContext(pg::TileName(tx, key));
  });
}

Status PgStore::PutFilledNodes(const TileKey& key, const std::vector<uint8_t>& bits) {
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < pg::kGeometrySchema) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no filled nodes; version 7 is needed");
  }
  return Atomically("writing filled nodes", [&](Tx& tx) -> Status {
    tx.exec_params(
        "INSERT INTO filled_node(terrain_id, tx, ty, bits) VALUES ($1, $2, $3, $4) "
        "ON CONFLICT (terrain_id, tx, ty) DO UPDATE SET bits = EXCLUDED.bits",
        int64_t(key.terrain), key.tx, key.ty,
        Bytes(std::string(reinterpret_cast<const char*>(bits.data()), bits.size())));
    return Status::Ok();
  });
}

Status PgStore::ReadFilledNodes(const TileKey& key, std::vector<uint8_t>* bits) {
  bits->clear();
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < pg::kGeometrySchema) return Status::Ok();
  return Read("reading filled nodes", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params(
        "SELECT bits FROM filled_node WHERE terrain_id = $1 AND tx = $2 AND ty = $3", int64_t(key.terrain), key.tx,
        key.ty);
    if (!r.empty()) {
      const std::string b = FieldBytes(r[0][0]);
      bits->assign(b.begin(), b.end());
    }
    return Status::Ok();
  });
}

Status PgStore::PutRoadBlock(const TileKey& key, const std::vector<float>& block) {
  VTIM_RETURN_IF_ERROR(ValidateRoadBlock(block).WithContext("road block of tile (" + std::to_string(key.tx) + ", " +
                                                            std::to_string(key.ty) + ")"));
  if (block.empty()) return Status::InvalidArgument("an empty road block is not stored");
  const std::string payload = EncodeRoadBlock(key, block);
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < pg::kRoadSchema) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no road blocks; version 8 is needed");
  }
  return Atomically("writing road block", [&](Tx& tx) -> Status {
    tx.exec_params(
        "INSERT INTO road_block(terrain_id, tx, ty, payload) VALUES ($1, $2, $3, $4) "
        "ON CONFLICT (terrain_id, tx, ty) DO UPDATE SET payload = EXCLUDED.payload",
        int64_t(key.terrain), key.tx, key.ty, Bytes(payload));
    return Status::Ok();
  });
}

Status PgStore::ReadRoadBlock(const TileKey& key, std::vector<float>* block) {
  block->clear();
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < pg::kRoadSchema) return Status::Ok();
  return Read("reading road block", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params(
        "SELECT payload FROM road_block WHERE terrain_id = $1 AND tx = $2 AND ty = $3", int64_t(key.terrain), key.tx,
        key.ty);
    if (r.empty()) return Status::Ok();
    Status d = DecodeRoadBlock(FieldBytes(r[0][0]), key, block);
    return d.ok() ? d : d.WithContext(pg::TileName(tx, key));
  });
}

Status PgStore::AddNurbsPatch(uint32_t terrain, NurbsPatch* patch) {
  VTIM_RETURN_IF_ERROR(ValidateNurbsPatch(*patch));
  const std::string payload = EncodeNurbsPatch(*patch);
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("adding NURBS patch", [&](Tx& tx) -> Status {
    const NurbsPatchHeader& h = patch->header;
    patch->id = tx.exec_params1(
                      "INSERT INTO nurbs_patch(terrain_id, payload, min_x, max_x, min_y, max_y) "
                      "VALUES ($1, $2, $3, $4, $5, $6) RETURNING id",
                      int64_t(terrain), Bytes(payload), double(h.x_min), double(h.x_max), double(h.y_min),
                      double(h.y_max))[0]
                    .as<int64_t>();
    return Status::Ok();
  });
}

Status PgStore::FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  return Read("finding NURBS patches", [&](Tx& tx) -> Status {
    // The box overlap (&&, touching counts) as the GiST index nurbs_patch_by_box sees it.
    const pqxx::result r = tx.exec_params(
        "SELECT id, payload FROM nurbs_patch WHERE terrain_id = $1 AND "
        "box(point(min_x, min_y), point(max_x, max_y)) && box(point($2, $3), point($4, $5)) ORDER BY id",
        int64_t(terrain), box.min_x, box.min_y, box.max_x, box.max_y);
    for (const pqxx::row& row : r) {
      NurbsPatch p;
      const int64_t id = row[0].as<int64_t>();
      Status d = DecodeNurbsPatch(FieldBytes(row[1]), id, &p);
      if (!d.ok()) return d.WithContext("terrain #" + std::to_string(terrain) + " NURBS patch " + std::to_string(id));
      out->push_back(std::move(p));
    }
    return Status::Ok();
  });
}

Status PgStore::ReadSoilTile(const TileKey& key, SoilTile* out) {
  std::lock_guard<std::mutex> lock(mu_);
  return Read("reading soil tile", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params(
        "SELECT payload FROM soil_tile WHERE terrain_id = $1 AND tx = $2 AND ty = $3 AND version <= "
        "(SELECT soil_version FROM terrain WHERE id = $1) ORDER BY version DESC LIMIT 1",
        int64_t(key.terrain), key.tx, key.ty);
    if (r.empty() || r[0][0].is_null()) return Status::NotFound("no soil state at " + pg::TileName(tx, key));
    Status d = DecodeSoilTile(FieldBytes(r[0][0]), key, out);
    return d.ok() ? d : d.WithContext("soil state of " + pg::TileName(tx, key));
  });
}

Status PgStore::WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                               const std::vector<StepTag>& tags) {
  std::vector<std::string> payloads;
  payloads.reserve(tiles.size());
  for (const SoilTile* t : tiles) payloads.push_back(EncodeSoilTile(*t));
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing soil tiles", [&](Tx& tx) -> Status {
    for (size_t i = 0; i < tiles.size(); ++i) {
      const TileKey& k = tiles[i]->key;
      const pqxx::result r = tx.exec_params(
          "INSERT INTO soil_tile(terrain_id, tx, ty, version, payload) "
          "SELECT $1, $2, $3, soil_version, $4 FROM terrain WHERE id = $1 "
          "ON CONFLICT (terrain_id, tx, ty, version) DO UPDATE SET payload = EXCLUDED.payload",
          int64_t(k.terrain), k.tx, k.ty, Bytes(payloads[i]));
      if (r.affected_rows() != 1) return Status::NotFound("no terrain with id " + std::to_string(k.terrain));
    }
    // The sessions' numbered steps that state holds.
    if (!tags.empty() && schema_version_ < 5) {
      return Status::FailedPrecondition(name_ + ": schema version " + std::to_string(schema_version_) +
                                        " has no step_tag table");
    }
    for (const StepTag& t : tags) {
      tx.exec_params(
          "INSERT INTO step_tag(session, sequence, step) VALUES ($1, $2, $3) "
          "ON CONFLICT (session) DO UPDATE SET sequence = EXCLUDED.sequence, step = EXCLUDED.step",
          t.session, int64_t(t.sequence), int64_t(t.step));
    }
    // The step the tiles are the state after, committed with them. Shared writers
    // number their steps from disjoint blocks: the row keeps the largest any wrote.
    tx.exec_params(shared_writer_ ? "INSERT INTO meta(key, value) VALUES ('durable_step', $1) "
                                    "ON CONFLICT (key) DO UPDATE SET value = "
                                    "greatest(meta.value::numeric, EXCLUDED.value::numeric)::text"
                                  : "INSERT INTO meta(key, value) VALUES ('durable_step', $1) "
                                    "ON CONFLICT (key) DO UPDATE SET value = EXCLUDED.value",
                   std::to_string(durable_step));
    return Status::Ok();
  });
}

StatusOr<StepTag> PgStore::LastStepTag(const std::string& session) {
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < 5) {
    return Status::NotFound("no numbered steps in schema version " + std::to_string(schema_version_));
  }
  StepTag t;
  VTIM_RETURN_IF_ERROR(Read("reading step tag", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params("SELECT sequence, step FROM step_tag WHERE session = $1", session);
    if (r.empty()) return Status::NotFound("no numbered step of this session in " + name_);
    t.session = session;
    t.sequence = r[0][0].as<uint64_t>();
    t.step = r[0][1].as<uint64_t>();
    return Status::Ok();
  }));
  return t;
}

StatusOr<uint64_t> PgStore::DurableStep() {
  std::lock_guard<std::mutex> lock(mu_);
  std::string text;
  bool found = false;
  VTIM_RETURN_IF_ERROR(Read("reading durable_step", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec("SELECT value FROM meta WHERE key = 'durable_step'");
    found = !r.empty();
    if (found) text = r[0][0].c_str();
    return Status::Ok();
  }));
  if (!found) return uint64_t(0);
  char* end = nullptr;
  errno = 0;
  const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || text[0] == '-') {
    return Status::Corruption(name_ + ": meta row durable_step is '" + text.substr(0, 40) + "', not a step number");
  }
  return uint64_t(v);
}

Status PgStore::CreateSnapshot(uint32_t terrain, const std::string& name) {
  if (name.empty() || name.size() > 128) return Status::InvalidArgument("name: 1 to 128 characters");
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("creating snapshot", [&](Tx& tx) -> Status {
    if (!tx.exec_params("SELECT 1 FROM snapshot WHERE terrain_id = $1 AND name = $2", int64_t(terrain), name)
             .empty()) {
      return Status::AlreadyExists("a snapshot named " + QuoteUserText(name) + " exists");
    }
    const pqxx::result r = tx.exec_params(
        "INSERT INTO snapshot(terrain_id, name, version) SELECT id, $2, soil_version FROM terrain WHERE id = $1",
        int64_t(terrain), name);
    if (r.affected_rows() != 1) return Status::NotFound("no terrain with id " + std::to_string(terrain));
    tx.exec_params("UPDATE terrain SET soil_version = soil_version + 1 WHERE id = $1", int64_t(terrain));
    return Status::Ok();
  });
}

Status PgStore::ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  return Read("listing snapshots", [&](Tx& tx) -> Status {
    for (const pqxx::row& r : tx.exec_params(
             "SELECT name, version, created_utc FROM snapshot WHERE terrain_id = $1 "
             "ORDER BY version, name COLLATE \"C\"",
             int64_t(terrain))) {
      out->push_back(SnapshotInfo{r[0].c_str(), r[1].as<int64_t>(), r[2].c_str()});
    }
    return Status::Ok();
  });
}

Status PgStore::ResetToSnapshot(uint32_t terrain, const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("resetting to snapshot", [&](Tx& tx) -> Status {
    const pqxx::result f =
        tx.exec_params("SELECT version FROM snapshot WHERE terrain_id = $1 AND name = $2", int64_t(terrain), name);
    if (f.empty()) return Status::NotFound("no snapshot named " + QuoteUserText(name));
    const int64_t at = f[0][0].as<int64_t>();
    // A new version: every tile changed since the snapshot gets the snapshot's payload
    // (NULL where it had no state then); the other tiles are already the snapshot's.
    tx.exec_params("UPDATE terrain SET soil_version = soil_version + 1 WHERE id = $1", int64_t(terrain));
    tx.exec_params(
        "INSERT INTO soil_tile(terrain_id, tx, ty, version, payload) "
        "SELECT $1, t.tx, t.ty, (SELECT soil_version FROM terrain WHERE id = $1), "
        "  (SELECT o.payload FROM soil_tile o WHERE o.terrain_id = $1 AND o.tx = t.tx AND o.ty = t.ty "
        "   AND o.version <= $2 ORDER BY o.version DESC LIMIT 1) "
        "FROM (SELECT DISTINCT tx, ty FROM soil_tile WHERE terrain_id = $1 AND version > $2) t "
        "ON CONFLICT (terrain_id, tx, ty, version) DO UPDATE SET payload = EXCLUDED.payload",
        int64_t(terrain), at);
    return Status::Ok();
  });
}

Status PgStore::ReadSoilClasses(uint32_t terrain, std::vector<SoilParameters>* out) {
  out->clear();
  for (int c = 0; c < kUscsCount; ++c) out->push_back(DefaultSoilParameters(Uscs(c)));
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < 2) return Status::Ok();
  return Read("reading soil classes", [&](Tx& tx) -> Status {
    for (const pqxx::row& r : tx.exec_params(
             "SELECT uscs, " + SoilClassColumnNames(schema_version_) + " FROM soil_class WHERE terrain_id = $1",
             int64_t(terrain))) {
      const int64_t code = r[0].as<int64_t>();
      if (code >= 0 && code < kUscsCount) (*out)[size_t(code)] = pg::ReadSoil(r, 1, schema_version_);
    }
    return Status::Ok();
  });
}

Status PgStore::SetSoilGrid(uint32_t terrain, double spacing, const std::vector<double>& layers) {
  VTIM_RETURN_IF_ERROR(CheckSoilGrid(spacing, layers));
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("setting soil grid", [&](Tx& tx) -> Status {
    if (tx.exec_params1("SELECT count(*) FROM soil_tile WHERE terrain_id = $1", int64_t(terrain))[0].as<int64_t>() >
        0) {
      return Status::FailedPrecondition("the terrain already has soil state; its grid cannot change");
    }
    if (tx.exec_params("UPDATE soil_grid SET spacing = $1 WHERE terrain_id = $2", spacing, int64_t(terrain))
            .affected_rows() != 1) {
      return Status::NotFound("no terrain with id " + std::to_string(terrain));
    }
    tx.exec_params("DELETE FROM soil_layer WHERE terrain_id = $1", int64_t(terrain));
    for (size_t i = 0; i < layers.size(); ++i) {
      tx.exec_params("INSERT INTO soil_layer(terrain_id, layer, thickness) VALUES ($1, $2, $3)", int64_t(terrain),
                     int64_t(i), layers[i]);
    }
    return Status::Ok();
  });
}

Status PgStore::PutSoilClass(uint32_t terrain, Uscs code, const SoilParameters& params) {
  VTIM_RETURN_IF_ERROR(params.Validate().WithContext(std::string("soil class ") + std::string(UscsName(code))));
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing soil class", [&](Tx& tx) -> Status {
    if (const SoilClassColumn* c = UnstorableSoilField(params, schema_version_)) {
      return Status::FailedPrecondition("soil class " + std::string(UscsName(code)) + ": " + c->name +
                                        " needs schema version " + std::to_string(c->schema_version) +
                                        ", the database has " + std::to_string(schema_version_));
    }
    std::vector<std::string> values = {std::to_string(terrain), std::to_string(int(code)),
                                       code == Uscs::kNone ? std::string("NONE") : std::string(UscsName(code))};
    for (std::string& v : pg::SoilValues(params, schema_version_)) values.push_back(std::move(v));
    tx.exec_params(pg::SoilClassInsert(schema_version_), pqxx::prepare::make_dynamic_params(values));
    return Status::Ok();
  });
}

StatusOr<SoilParameters> PgStore::GetSoilClass(uint32_t terrain, Uscs code) {
  std::lock_guard<std::mutex> lock(mu_);
  SoilParameters p;
  VTIM_RETURN_IF_ERROR(Read("reading soil class", [&](Tx& tx) -> Status {
    const pqxx::result r =
        tx.exec_params("SELECT " + SoilClassColumnNames(schema_version_) +
                           " FROM soil_class WHERE terrain_id = $1 AND uscs = $2",
                       int64_t(terrain), int(code));
    if (r.empty()) {
      return Status::NotFound("no soil class " + std::string(UscsName(code)) + " for terrain #" +
                              std::to_string(terrain));
    }
    p = pg::ReadSoil(r[0], 0, schema_version_);
    return Status::Ok();
  }));
  return p;
}

StatusOr<int64_t> PgStore::SoilVersion(uint32_t terrain, const std::string& snapshot) {
  std::lock_guard<std::mutex> lock(mu_);
  int64_t version = 0;
  VTIM_RETURN_IF_ERROR(Read("reading soil version", [&](Tx& tx) -> Status {
    if (snapshot == kCurrentState) {
      const pqxx::result r = tx.exec_params("SELECT soil_version FROM terrain WHERE id = $1", int64_t(terrain));
      if (r.empty()) return Status::NotFound("no terrain with id " + std::to_string(terrain));
      version = r[0][0].as<int64_t>();
      return Status::Ok();
    }
    const pqxx::result r =
        tx.exec_params("SELECT version FROM snapshot WHERE terrain_id = $1 AND name = $2", int64_t(terrain), snapshot);
    if (r.empty()) return Status::NotFound("no snapshot named " + QuoteUserText(snapshot));
    version = r[0][0].as<int64_t>();
    return Status::Ok();
  }));
  return version;
}

Status PgStore::ListSoilTiles(uint32_t terrain, int64_t version, std::vector<TileKey>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  return Read("listing soil tiles", [&](Tx& tx) -> Status {
    for (const pqxx::row& r : tx.exec_params(
             "SELECT DISTINCT ON (ty, tx) tx, ty, payload IS NOT NULL FROM soil_tile "
             "WHERE terrain_id = $1 AND version <= $2 ORDER BY ty, tx, version DESC",
             int64_t(terrain), version)) {
      if (r[2].as<bool>()) out->push_back(TileKey{terrain, r[0].as<int32_t>(), r[1].as<int32_t>()});
    }
    return Status::Ok();
  });
}

Status PgStore::ReadSoilTileAt(const TileKey& key, int64_t version, SoilTile* out) {
  std::lock_guard<std::mutex> lock(mu_);
  return Read("reading soil tile", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params(
        "SELECT payload FROM soil_tile WHERE terrain_id = $1 AND tx = $2 AND ty = $3 AND version <= $4 "
        "ORDER BY version DESC LIMIT 1",
        int64_t(key.terrain), key.tx, key.ty, version);
    if (r.empty() || r[0][0].is_null()) {
      return Status::NotFound("no soil state at " + pg::TileName(tx, key) + " in soil version " +
                              std::to_string(version));
    }
    Status d = DecodeSoilTile(FieldBytes(r[0][0]), key, out);
    return d.ok() ? d : d.WithContext("soil state of " + pg::TileName(tx, key));
  });
}

Status PgStore::RecordSessions(const std::vector<SessionRecord>& records) {
  std::lock_guard<std::mutex> lock(mu_);
  if (schema_version_ < 4) {
    return Status::FailedPrecondition(name_ + ": schema version " + std::to_string(schema_version_) +
                                      " has no session table");
  }
  return Atomically("recording sessions", [&](Tx& tx) -> Status {
    for (const SessionRecord& r : records) {
      tx.exec_params(
          "INSERT INTO session(id, terrain_id, client_name, opened_utc, closed_utc, end_reason, steps, wheels, energy) "
          "VALUES ($1, $2, $3, $4, NULLIF($5, ''), NULLIF($6, ''), $7, $8, $9) ON CONFLICT (id) DO UPDATE SET "
          "(terrain_id, client_name, opened_utc, closed_utc, end_reason, steps, wheels, energy) = "
          "(EXCLUDED.terrain_id, EXCLUDED.client_name, EXCLUDED.opened_utc, EXCLUDED.closed_utc, "
          "EXCLUDED.end_reason, EXCLUDED.steps, EXCLUDED.wheels, EXCLUDED.energy)",
          r.id, int64_t(r.terrain), r.client_name, r.opened_utc, r.closed_utc, r.end_reason, r.steps, r.wheels,
          r.energy);
    }
    return Status::Ok();
  });
}

Status PgStore::ListSessions(uint32_t terrain, std::vector<SessionRecord>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  if (schema_version_ < 4) return Status::Ok();
  return Read("listing sessions", [&](Tx& tx) -> Status {
    for (const pqxx::row& s : tx.exec_params(
             "SELECT id, client_name, opened_utc, coalesce(closed_utc, ''), coalesce(end_reason, ''), steps, wheels, "
             "energy FROM session WHERE terrain_id = $1 ORDER BY opened_utc COLLATE \"C\", id COLLATE \"C\"",
             int64_t(terrain))) {
      SessionRecord r;
      r.id = s[0].c_str();
      r.terrain = terrain;
      r.client_name = s[1].c_str();
      r.opened_utc = s[2].c_str();
      r.closed_utc = s[3].c_str();
      r.end_reason = s[4].c_str();
      r.steps = s[5].as<int64_t>();
      r.wheels = s[6].as<int32_t>();
      r.energy = s[7].as<double>();
      out->push_back(std::move(r));
    }
    return Status::Ok();
  });
}

StatusOr<int64_t> PgStore::CountSoilStateTiles(uint32_t terrain) {
  std::lock_guard<std::mutex> lock(mu_);
  int64_t n = 0;
  VTIM_RETURN_IF_ERROR(Read("counting soil tiles", [&](Tx& tx) -> Status {
    n = tx.exec_params1(
              "SELECT count(*) FROM (SELECT DISTINCT ON (ty, tx) payload IS NOT NULL AS has FROM soil_tile "
              "WHERE terrain_id = $1 AND version <= (SELECT soil_version FROM terrain WHERE id = $1) "
              "ORDER BY ty, tx, version DESC) t WHERE has",
              int64_t(terrain))[0]
            .as<int64_t>();
    return Status::Ok();
  }));
  return n;
}

Status PgStore::ScanTiles(uint32_t terrain, TileTable table, const std::function<Status(const StoredTile&)>& visit) {
  std::lock_guard<std::mutex> lock(mu_);
  if (table == TileTable::kFilledNodes && schema_version_ < pg::kGeometrySchema) return Status::Ok();
  if (table == TileTable::kRoadBlocks && schema_version_ < pg::kRoadSchema) return Status::Ok();
  return Read("reading stored tiles", [&](Tx& tx) -> Status {
    const pqxx::result r = tx.exec_params(
        table == TileTable::kRoadBlocks
            ? "SELECT tx, ty, 0, true, payload FROM road_block WHERE terrain_id = $1 ORDER BY ty, tx"
        : table == TileTable::kSurface
            ? "SELECT tx, ty, 0, true, payload FROM surface_tile WHERE terrain_id = $1 ORDER BY ty, tx"
        : table == TileTable::kSoil
            ? "SELECT tx, ty, version, payload IS NOT NULL, payload FROM soil_tile WHERE terrain_id = $1 "
              "ORDER BY ty, tx, version"
            : "SELECT tx, ty, 0, true, bits FROM filled_node WHERE terrain_id = $1 ORDER BY ty, tx",
        int64_t(terrain));
    StoredTile t;
    for (const pqxx::row& row : r) {
      t.tx = row[0].as<int32_t>();
      t.ty = row[1].as<int32_t>();
      t.version = row[2].as<int64_t>();
      t.has_payload = row[3].as<bool>();
      t.payload = FieldBytes(row[4]);
      VTIM_RETURN_IF_ERROR(visit(t));
    }
    return Status::Ok();
  });
}

Status PgStore::PutStoredTiles(uint32_t terrain, TileTable table, const std::vector<StoredTile>& tiles) {
  std::lock_guard<std::mutex> lock(mu_);
  if (table == TileTable::kFilledNodes && schema_version_ < pg::kGeometrySchema && !tiles.empty()) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no filled nodes; version 7 is needed");
  }
  if (table == TileTable::kRoadBlocks && schema_version_ < pg::kRoadSchema && !tiles.empty()) {
    return Status::FailedPrecondition("schema version " + std::to_string(schema_version_) +
                                      " keeps no road blocks; version 8 is needed");
  }
  return Atomically("writing stored tiles", [&](Tx& tx) -> Status {
    for (const StoredTile& t : tiles) {
      if (table == TileTable::kRoadBlocks) {
        tx.exec_params(
            "INSERT INTO road_block(terrain_id, tx, ty, payload) VALUES ($1, $2, $3, $4) "
            "ON CONFLICT (terrain_id, tx, ty) DO UPDATE SET payload = EXCLUDED.payload",
            int64_t(terrain), t.tx, t.ty, Bytes(t.payload));
      } else if (table == TileTable::kFilledNodes) {
        tx.exec_params(
            "INSERT INTO filled_node(terrain_id, tx, ty, bits) VALUES ($1, $2, $3, $4) "
            "ON CONFLICT (terrain_id, tx, ty) DO UPDATE SET bits = EXCLUDED.bits",
            int64_t(terrain), t.tx, t.ty, Bytes(t.payload));
      } else if (table == TileTable::kSurface) {
        tx.exec_params(
            "INSERT INTO surface_tile(terrain_id, tx, ty, payload) VALUES ($1, $2, $3, $4) "
            "ON CONFLICT (terrain_id, tx, ty) DO UPDATE SET payload = EXCLUDED.payload",
            int64_t(terrain), t.tx, t.ty, Bytes(t.payload));
      } else {
        tx.exec_params(
            "INSERT INTO soil_tile(terrain_id, tx, ty, version, payload) "
            "VALUES ($1, $2, $3, $4, CASE WHEN $5::boolean THEN $6::bytea END) "
            "ON CONFLICT (terrain_id, tx, ty, version) DO UPDATE SET payload = EXCLUDED.payload",
            int64_t(terrain), t.tx, t.ty, t.version, t.has_payload, Bytes(t.payload));
      }
    }
    return Status::Ok();
  });
}

Status PgStore::PutSnapshotRecord(uint32_t terrain, const SnapshotInfo& snapshot) {
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("writing snapshot", [&](Tx& tx) -> Status {
    tx.exec_params(
        "INSERT INTO snapshot(terrain_id, name, version, created_utc) VALUES ($1, $2, $3, "
        "coalesce(NULLIF($4, ''), to_char(now() AT TIME ZONE 'UTC', 'YYYY-MM-DD\"T\"HH24:MI:SS\"Z\"'))) "
        "ON CONFLICT (terrain_id, name) DO UPDATE SET version = EXCLUDED.version, created_utc = EXCLUDED.created_utc",
        int64_t(terrain), snapshot.name, snapshot.version, snapshot.created_utc);
    return Status::Ok();
  });
}

Status PgStore::ListStepTags(std::vector<StepTag>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  if (schema_version_ < 5) return Status::Ok();
  return Read("listing step tags", [&](Tx& tx) -> Status {
    for (const pqxx::row& r : tx.exec("SELECT session, sequence, step FROM step_tag ORDER BY session COLLATE \"C\"")) {
      out->push_back(StepTag{r[0].c_str(), r[1].as<uint64_t>(), r[2].as<uint64_t>()});
    }
    return Status::Ok();
  });
}

Status PgStore::SetSoilVersion(uint32_t terrain, int64_t version) {
  if (version < 1) return Status::InvalidArgument("soil version must be >= 1");
  std::lock_guard<std::mutex> lock(mu_);
  return Atomically("setting soil version", [&](Tx& tx) -> Status {
    if (tx.exec_params("UPDATE terrain SET soil_version = $1 WHERE id = $2", version, int64_t(terrain))
            .affected_rows() != 1) {
      return Status::NotFound("no terrain with id " + std::to_string(terrain));
    }
    return Status::Ok();
  });
}

Status PgStore::CheckIntegrity() {
  std::lock_guard<std::mutex> lock(mu_);
  std::string report;
  int findings = 0;
  auto note = [&](const std::string& what) {
    if (++findings <= 5) report += what + "\n";
  };
  VTIM_RETURN_IF_ERROR(Read("checking integrity", [&](Tx& tx) -> Status {
    for (const pqxx::row& r : tx.exec("SELECT terrain_id, tx, ty, payload FROM surface_tile")) {
      const TileKey key{r[0].as<uint32_t>(), r[1].as<int32_t>(), r[2].as<int32_t>()};
      SurfaceTile t;
      if (Status d = DecodeSurfaceTile(FieldBytes(r[3]), key, &t); !d.ok()) {
        note(pg::TileName(tx, key) + ": " + d.message());
      }
    }
    if (schema_version_ >= 3) {
      for (const pqxx::row& r :
           tx.exec("SELECT terrain_id, tx, ty, version, payload FROM soil_tile WHERE payload IS NOT NULL")) {
        const TileKey key{r[0].as<uint32_t>(), r[1].as<int32_t>(), r[2].as<int32_t>()};
        SoilTile t;
        if (Status d = DecodeSoilTile(FieldBytes(r[4]), key, &t); !d.ok()) {
          note("soil state of " + pg::TileName(tx, key) + " version " + r[3].c_str() + ": " + d.message());
        }
      }
    }
    for (const pqxx::row& r : tx.exec("SELECT id, terrain_id, payload FROM nurbs_patch")) {
      NurbsPatch p;
      if (Status d = DecodeNurbsPatch(FieldBytes(r[2]), r[0].as<int64_t>(), &p); !d.ok()) {
        note(std::string("terrain #") + r[1].c_str() + " NURBS patch " + r[0].c_str() + ": " + d.message());
      }
    }
    return Status::Ok();
  }));
  if (findings > 0) {
    return Status::Corruption(name_ + ": integrity check: " + std::to_string(findings) + " finding(s): " + report);
  }
  return Status::Ok();
}

}  // namespace vtim
