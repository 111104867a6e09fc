#include "schema.h"

namespace vtim::schema {
namespace {

// Version 1: terrains, base-surface tiles, NURBS detail patches and their R*Tree.
constexpr const char* kV1 = R"sql(
CREATE TABLE meta (
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL
);
CREATE TABLE terrain (
  id          INTEGER PRIMARY KEY,
  name        TEXT NOT NULL UNIQUE CHECK (length(name) BETWEEN 1 AND 128),
  crs         TEXT NOT NULL,
  description TEXT NOT NULL DEFAULT '',
  origin_x    REAL NOT NULL,
  origin_y    REAL NOT NULL,
  z_reference REAL NOT NULL,
  spacing     REAL NOT NULL CHECK (spacing > 0),
  nodes_x     INTEGER NOT NULL CHECK (nodes_x >= 2),
  nodes_y     INTEGER NOT NULL CHECK (nodes_y >= 2),
  tile_cells  INTEGER NOT NULL CHECK (tile_cells BETWEEN 4 AND 1024),
  min_height  REAL NOT NULL DEFAULT 0,
  max_height  REAL NOT NULL DEFAULT 0,
  created_utc TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now'))
);
CREATE TABLE surface_tile (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  tx         INTEGER NOT NULL,
  ty         INTEGER NOT NULL,
  payload    BLOB NOT NULL,
  PRIMARY KEY (terrain_id, tx, ty)
) WITHOUT ROWID;
CREATE TABLE nurbs_patch (
  id         INTEGER PRIMARY KEY,
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  payload    BLOB NOT NULL
);
CREATE INDEX nurbs_patch_by_terrain ON nurbs_patch(terrain_id);
CREATE VIRTUAL TABLE nurbs_patch_rtree USING rtree(id, min_x, max_x, min_y, max_y);
CREATE TRIGGER nurbs_patch_unindex AFTER DELETE ON nurbs_patch BEGIN
  DELETE FROM nurbs_patch_rtree WHERE id = old.id;
END;
)sql";

// Version 2: the soil model's tables. Rows for terrains made under version 1 are
// filled with the defaults by the migration code (Store::Migrate).
constexpr const char* kV2 = R"sql(
CREATE TABLE soil_grid (
  terrain_id       INTEGER PRIMARY KEY REFERENCES terrain(id) ON DELETE CASCADE,
  spacing          REAL NOT NULL CHECK (spacing > 0),
  columns_per_tile INTEGER NOT NULL CHECK (columns_per_tile BETWEEN 4 AND 1024)
);
CREATE TABLE soil_layer (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  layer      INTEGER NOT NULL CHECK (layer >= 0),
  thickness  REAL NOT NULL CHECK (thickness > 0),
  PRIMARY KEY (terrain_id, layer)
) WITHOUT ROWID;
CREATE TABLE soil_class (
  terrain_id           INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  uscs                 INTEGER NOT NULL CHECK (uscs BETWEEN 0 AND 255),
  code                 TEXT NOT NULL,
  min_dry_density      REAL NOT NULL,
  max_dry_density      REAL NOT NULL,
  vcc_density          REAL NOT NULL,
  vcc_stress           REAL NOT NULL,
  compression_index    REAL NOT NULL,
  saturation_slope     REAL NOT NULL,
  reference_saturation REAL NOT NULL,
  saturation           REAL NOT NULL,
  recompression_index  REAL NOT NULL,
  rebound_constant     REAL NOT NULL,
  compression_time     REAL NOT NULL,
  rebound_time         REAL NOT NULL,
  concentration_mode   INTEGER NOT NULL,
  concentration_factor REAL NOT NULL,
  cohesion             REAL NOT NULL,
  friction_angle       REAL NOT NULL,
  shear_modulus        REAL NOT NULL,
  bulldozing_modulus   REAL NOT NULL,
  unit_weight          REAL NOT NULL,
  PRIMARY KEY (terrain_id, uscs)
) WITHOUT ROWID;
CREATE TABLE soil_state_tile (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  tx         INTEGER NOT NULL,
  ty         INTEGER NOT NULL,
  payload    BLOB NOT NULL,
  PRIMARY KEY (terrain_id, tx, ty)
) WITHOUT ROWID;
)sql";

// Version 3: versioned soil tiles and snapshots. A terrain's soil state is, per tile,
// the row of largest version <= the terrain's soil_version (NULL payload: no state).
// A snapshot names a version; creating one moves soil_version on, so later writes
// make new rows and untouched tiles are shared, not copied.
constexpr const char* kV3 = R"sql(
CREATE TABLE soil_tile (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  tx         INTEGER NOT NULL,
  ty         INTEGER NOT NULL,
  version    INTEGER NOT NULL CHECK (version >= 1),
  payload    BLOB,
  PRIMARY KEY (terrain_id, tx, ty, version)
) WITHOUT ROWID;
INSERT INTO soil_tile(terrain_id, tx, ty, version, payload) SELECT terrain_id, tx, ty, 1, payload FROM soil_state_tile;
DROP TABLE soil_state_tile;
ALTER TABLE terrain ADD COLUMN soil_version INTEGER NOT NULL DEFAULT 1;
CREATE TABLE snapshot (
  terrain_id  INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  name        TEXT NOT NULL CHECK (length(name) BETWEEN 1 AND 128),
  version     INTEGER NOT NULL,
  created_utc TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
  PRIMARY KEY (terrain_id, name)
) WITHOUT ROWID;
INSERT INTO snapshot(terrain_id, name, version) SELECT id, 'pristine', 0 FROM terrain;
)sql";

// Version 4: the server's sessions, one row each (id is the API's session id), written
// when a session closes or expires, at checkpoints, and when the server stops.
constexpr const char* kV4 = R"sql(
CREATE TABLE session (
  id          TEXT PRIMARY KEY,
  terrain_id  INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  client_name TEXT NOT NULL DEFAULT '',
  opened_utc  TEXT NOT NULL,
  closed_utc  TEXT,
  end_reason  TEXT,
  steps       INTEGER NOT NULL DEFAULT 0 CHECK (steps >= 0),
  wheels      INTEGER NOT NULL DEFAULT 0 CHECK (wheels >= 0),
  energy      REAL NOT NULL DEFAULT 0,
  CHECK ((closed_utc IS NULL) = (end_reason IS NULL))
) WITHOUT ROWID;
CREATE INDEX session_by_terrain ON session(terrain_id, opened_utc);
)sql";

// Version 5: each session's last numbered step (StepWheels / ApplyLoads `sequence`),
// written in the transaction of the soil tiles whose state holds it, so that a
// retried step is answered from what the file holds after any stop or crash.
constexpr const char* kV5 = R"sql(
CREATE TABLE step_tag (
  session  TEXT PRIMARY KEY,
  sequence INTEGER NOT NULL CHECK (sequence >= 1),
  step     INTEGER NOT NULL CHECK (step >= 1)
) WITHOUT ROWID;
)sql";

// Version 6: a soil class's form of the tangential load's stress (SoilParameters::
// cerruti_form: 0 the project's moment-keeping form for the node's v, 1 the paper's
// Eq. 12, v = 3). Existing classes keep the form they were stepped with, 0.
constexpr const char* kV6 = R"sql(
ALTER TABLE soil_class ADD COLUMN cerruti_form INTEGER NOT NULL DEFAULT 0 CHECK (cerruti_form IN (0, 1));
)sql";

// Version 7: imports that keep the source's geometry (issue 14). How the base grid is
// interpolated between its nodes (OpenCRG roads are bilinear, as OpenCRG evaluates
// them); how far the served extent reaches beyond the outer nodes (half a pixel for a
// DEM, whose pixels are areas); which nodes were filled rather than measured (a DEM's
// NODATA), one bit per node of a tile, a row only for tiles with filled nodes.
// Terrains made before keep what they were served as: bicubic, no margin, no mask.
constexpr const char* kV7 = R"sql(
ALTER TABLE terrain ADD COLUMN interpolation TEXT NOT NULL DEFAULT 'bicubic'
  CHECK (interpolation IN ('bicubic', 'bilinear'));
ALTER TABLE terrain ADD COLUMN edge_margin REAL NOT NULL DEFAULT 0 CHECK (edge_margin >= 0);
ALTER TABLE terrain ADD COLUMN filled_nodes INTEGER NOT NULL DEFAULT 0 CHECK (filled_nodes >= 0);
CREATE TABLE filled_node (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  tx INTEGER NOT NULL,
  ty INTEGER NOT NULL,
  bits BLOB NOT NULL,
  PRIMARY KEY (terrain_id, tx, ty)
) WITHOUT ROWID;
)sql";

// Version 8: OpenCRG roads evaluated in their own (u, v) frame (issue 14): per surface
// tile the pieces of the road's reference line and node heights that reach into it
// (mechanics' road_block.h), a row only for tiles under a road. Roads imported
// before keep the grid they were resampled onto (no rows).
constexpr const char* kV8 = R"sql(
CREATE TABLE road_block (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  tx INTEGER NOT NULL,
  ty INTEGER NOT NULL,
  payload BLOB NOT NULL,
  PRIMARY KEY (terrain_id, tx, ty)
) WITHOUT ROWID;
)sql";

// Version 9: soil_tile as a rowid table. WITHOUT ROWID kept each 0.4 to 10 MB payload
// in the primary key's b-tree, so every seek compared (read) whole payloads of
// neighbouring rows: looking up a tile with no row took about 7 ms and a checkpoint
// wrote about 50 ms a tile on the 2-core development machine; with the key in an
// index of its own the lookup takes 0.02 ms (docs/PERFORMANCE.md).
constexpr const char* kV9 = R"sql(
CREATE TABLE soil_tile_v9 (
  terrain_id INTEGER NOT NULL REFERENCES terrain(id) ON DELETE CASCADE,
  tx         INTEGER NOT NULL,
  ty         INTEGER NOT NULL,
  version    INTEGER NOT NULL CHECK (version >= 1),
  payload    BLOB,
  PRIMARY KEY (terrain_id, tx, ty, version)
);
INSERT INTO soil_tile_v9(terrain_id, tx, ty, version, payload)
  SELECT terrain_id, tx, ty, version, payload FROM soil_tile;
DROP TABLE soil_tile;
ALTER TABLE soil_tile_v9 RENAME TO soil_tile;
)sql";

constexpr const char* kMigrations[] = {kV1, kV2, kV3, kV4, kV5, kV6, kV7, kV8, kV9};

}  // namespace

const char* MigrationSql(int version) {
  if (version < 1 || version > int(sizeof(kMigrations) / sizeof(kMigrations[0]))) return nullptr;
  return kMigrations[version - 1];
}

}  // namespace vtim::schema
