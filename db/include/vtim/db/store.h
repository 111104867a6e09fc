// Store: one terrain database, which may hold several terrains: the cache's
// TileSource and the importers' writer. Two implementations share its meaning (the
// same tables, tile payloads, checksums, schema versions and versioned soil tiles):
//  - a single SQLite file (WAL mode, foreign keys on), the embedded default
//    (db/src/store.cc);
//  - a PostgreSQL database, named by a URI "postgresql://..." or "postgres://..."
//    (db/src/pg_store.cc; built where libpqxx is found).
// Open() picks one by the name it is given. docs/STORE.md documents both schemas and
// the tile payloads so that another program can read them.
//
// Thread safety: all methods may be called from any thread; a Store serialises them
// on its one connection. Writes made between BeginWrite() and Commit() form one
// transaction; a write method called outside such a pair is its own transaction.
// Every failed write leaves the database as it was before the call (or, inside a
// transaction, the transaction may be rolled back to leave it as before BeginWrite).
// A writer (not read_only) is the database's only one: a second is refused, naming
// the holder (a lock file beside an SQLite file; an advisory lock in PostgreSQL).
//
// An SQLite file that cannot be written (permissions, a read-only file system) opens
// for reading: every write then fails with FailedPrecondition naming the file and the
// cause, and the Store opens the file again for writing, at most every
// kWritableRetryMs, until it can (CheckWritable).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/db/session_record.h"
#include "vtim/mechanics/soil_parameters.h"
#include "vtim/tile/tile_source.h"

namespace vtim {

constexpr int kSchemaVersion = 9;

// Readers' name for a terrain's present soil state, beside its snapshots' names.
constexpr const char* kCurrentState = "current";

struct StoreOptions {
  // Create the file (and its schema) when it does not exist; for PostgreSQL, create
  // the schema in an empty database, and the database itself where it is missing.
  bool create_if_missing = false;
  // Open read-only: no migration, no writes (an inspector beside a running server).
  // Otherwise the store takes the database's writer lock (PATH.lock; PostgreSQL: an
  // advisory lock of its connection) for its life: a second writer (server or
  // importer) is refused, naming the holder.
  bool read_only = false;
  // How long a call waits for another connection's lock before it fails, ms (SQLite's
  // busy timeout; PostgreSQL's lock_timeout).
  int busy_timeout_ms = 5000;
  // PostgreSQL only: one of several servers writing the database at once (docs/
  // ARCHITECTURE.md, "Several servers, one terrain"): the writer lock is taken in
  // shared mode, so shared writers coexist while an exclusive writer (an import, a
  // lone server) is refused, and each soil tile is written by the store that claimed
  // it (ClaimTile). SQLite refuses it: a file has one writer.
  bool shared_writer = false;
  // Migrate no further than this version (tests of migration); 0 = kSchemaVersion.
  int target_schema_version = 0;
};

// Default soil grid of a new terrain: the seed paper's resolution (0.2 in columns,
// 24 layers of 1 in, 0.61 m deep) is too fine for the CPU demo, so columns are 5 cm.
constexpr double kDefaultSoilGridSpacing = 0.05;  // m
constexpr int kDefaultLayerCount = 24;
constexpr double kDefaultLayerThickness = 0.0254; // m
constexpr int kDefaultSoilColumnsPerTile = 64;
constexpr double kMinSoilDepth = 0.6;             // m, the shallowest profile allowed

// A stored tile row as its bytes, for moving a terrain between stores byte for byte
// (vtim-import copy): the payload is the encoded tile of docs/STORE.md, its checksum
// included, and is neither decoded nor re-encoded on the way.
// kFilledNodes: the filled_node rows (schema 7), their payload the mask's bits (no
// header, no checksum), version 0. kRoadBlocks: the road_block rows (schema 8), their
// payload the encoded road block (header and checksum as a tile's), version 0.
enum class TileTable { kSurface, kSoil, kFilledNodes, kRoadBlocks };
struct StoredTile {
  int32_t tx = 0, ty = 0;
  int64_t version = 0;       // soil tiles: the soil version of the row; surface tiles: 0
  bool has_payload = true;   // soil tiles: false for a row that clears the tile's state
  std::string payload;       // empty where !has_payload
};

// True for a PostgreSQL connection URI ("postgresql://..." or "postgres://...").
bool IsPostgresUri(const std::string& name);
// The URI without its password ("postgresql://u:secret@h/db" -> "postgresql://u@h/db",
// a password=... query parameter dropped); any other name as it is. For messages.
std::string RedactUriPassword(const std::string& name);

class Store : public TileSource {
 public:
  // Opens the SQLite file at `path`, or the PostgreSQL database a URI names.
  // Unimplemented for a URI where this build has no PostgreSQL support.
  static StatusOr<std::unique_ptr<Store>> Open(const std::string& path, const StoreOptions& options = {});
  ~Store() override = default;
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  // The file's path, or the URI without its password: for messages.
  virtual const std::string& path() const = 0;
  virtual int schema_version() const = 0;
  // "sqlite" or "postgresql".
  virtual const char* backend() const = 0;
  static constexpr int kWritableRetryMs = 250;

  // --- Transactions --------------------------------------------------------------
  virtual Status BeginWrite() = 0;
  virtual Status Commit() = 0;
  virtual void Rollback() = 0;

  // --- Terrains ------------------------------------------------------------------
  // Creates a terrain with the default soil grid, layer profile and soil classes;
  // returns its id (also stored in info->grid.terrain). AlreadyExists for a taken name.
  virtual StatusOr<uint32_t> CreateTerrain(TerrainInfo* info) = 0;
  virtual StatusOr<TerrainInfo> FindTerrain(const std::string& name) = 0;
  virtual StatusOr<TerrainInfo> GetTerrain(uint32_t id) = 0;
  virtual Status SetHeightRange(uint32_t terrain, double min_height, double max_height) = 0;

  // --- Surface tiles and detail patches ------------------------------------------
  virtual Status PutSurfaceTile(const SurfaceTile& tile) = 0;
  // Stores the filled-node mask of a surface tile (TileSource::ReadFilledNodes gives
  // the layout); the importer writes one only for tiles with filled nodes. Schema 7.
  virtual Status PutFilledNodes(const TileKey& key, const std::vector<uint8_t>& bits) = 0;
  // TileSource's, which every store implements (empty for a tile without a mask).
  Status ReadFilledNodes(const TileKey& key, std::vector<uint8_t>* bits) override = 0;
  // Stores the road block of a surface tile (road_block.h; ValidateRoadBlock first);
  // the importer writes one only for tiles under an OpenCRG road. Schema 8.
  virtual Status PutRoadBlock(const TileKey& key, const std::vector<float>& block) = 0;
  // TileSource's, which every store implements (empty for a tile without a road).
  Status ReadRoadBlock(const TileKey& key, std::vector<float>* block) override = 0;
  // Stores a validated patch and indexes its rectangle; sets patch->id.
  virtual Status AddNurbsPatch(uint32_t terrain, NurbsPatch* patch) = 0;

  // --- Soil ----------------------------------------------------------------------
  // Sets the soil column spacing (m) and layer thicknesses (m, top first; total at
  // least kMinSoilDepth). FailedPrecondition once soil state exists for the terrain.
  virtual Status SetSoilGrid(uint32_t terrain, double spacing, const std::vector<double>& layers) = 0;
  virtual Status PutSoilClass(uint32_t terrain, Uscs code, const SoilParameters& params) = 0;
  virtual StatusOr<SoilParameters> GetSoilClass(uint32_t terrain, Uscs code) = 0;
  virtual StatusOr<int64_t> CountSoilStateTiles(uint32_t terrain) = 0;  // tiles with soil state now

  // --- Soil state at a version (readers of snapshots) -----------------------------
  // The soil version a name stands for: "current" is the terrain's present
  // soil_version, any other name a snapshot's version. NotFound for an unknown name.
  virtual StatusOr<int64_t> SoilVersion(uint32_t terrain, const std::string& snapshot) = 0;
  // The soil tiles that have state at `version` (their row of largest version <=
  // `version` has a payload), ordered by ty, then tx.
  virtual Status ListSoilTiles(uint32_t terrain, int64_t version, std::vector<TileKey>* out) = 0;
  // The tile's state at `version`; NotFound where it has none then.
  virtual Status ReadSoilTileAt(const TileKey& key, int64_t version, SoilTile* out) = 0;

  // --- Sessions (schema version 4) -------------------------------------------------
  // Inserts or replaces the records (keyed by id) in one transaction.
  virtual Status RecordSessions(const std::vector<SessionRecord>& records) = 0;
  // The sessions recorded on a terrain, by opening time.
  virtual Status ListSessions(uint32_t terrain, std::vector<SessionRecord>* out) = 0;

  // --- Snapshots (TileSource) -----------------------------------------------------
  // CreateSnapshot names the terrain's present soil state (as stored: checkpoint
  // first); later writes make new tile versions; untouched tiles are shared.
  // AlreadyExists for a taken name. ResetToSnapshot makes the snapshot's soil state
  // the present one (copying only the tiles changed since it); NotFound for an
  // unknown name.

  // --- Rows as stored (vtim-import copy) -------------------------------------------
  // Calls `visit` with every row of the terrain's surface or soil tiles (soil: every
  // version), ordered by ty, tx, version; stops at the first error `visit` returns.
  // `visit` runs with the store locked: it must not call this store.
  virtual Status ScanTiles(uint32_t terrain, TileTable table,
                           const std::function<Status(const StoredTile&)>& visit) = 0;
  // Inserts or replaces the rows, payloads as given (not checked here).
  virtual Status PutStoredTiles(uint32_t terrain, TileTable table, const std::vector<StoredTile>& tiles) = 0;
  // Inserts or replaces a snapshot row (name, version, created_utc as given).
  virtual Status PutSnapshotRecord(uint32_t terrain, const SnapshotInfo& snapshot) = 0;
  // Sets the terrain's present soil version (rows above it are not read as current).
  virtual Status SetSoilVersion(uint32_t terrain, int64_t version) = 0;
  // Every row of table step_tag (they name sessions, not terrains), by session; none
  // under schema versions before 5. Written back with WriteSoilTiles({}, step, tags).
  virtual Status ListStepTags(std::vector<StepTag>* out) = 0;

  // --- Tile ownership among several servers (docs/ARCHITECTURE.md) ----------------
  // TileSource's ClaimTile: makes the soil tile this store's until ReleaseTile or
  // the end of its connection: Ok where it is this store's (already, or now);
  // FailedPrecondition naming the holder's application_name (also into *owner)
  // where another connection owns it. A writer that is not shared owns every tile
  // (SQLite: always Ok). REQUIRES: a writable store; 0 <= tx, ty <= 65535.
  Status ClaimTile(const TileKey& key, std::string* owner = nullptr) override = 0;
  // Gives a claimed tile back (checkpoint it first); Ok for a tile not claimed.
  Status ReleaseTile(const TileKey& key) override = 0;
  // The name other connections see this store's by (PostgreSQL's application_name,
  // which a refused claim names: a server sets "vtim-server HOST:PORT pid N" once it
  // knows its address). SQLite: nothing to do.
  virtual Status SetClientName(const std::string& name) {
    (void)name;
    return Status::Ok();
  }
  // Ok while the store's connection lives (PostgreSQL: a round trip); once it has
  // ended, FailedPrecondition, as every write then is. SQLite: always Ok.
  virtual Status CheckConnection() { return Status::Ok(); }

  // SQLite: PRAGMA integrity_check. PostgreSQL: every stored payload decodes (magic,
  // version, checksum) and every soil version row belongs to a terrain. Corruption
  // with the first findings otherwise.
  virtual Status CheckIntegrity() = 0;

 protected:
  Store() = default;
};

}  // namespace vtim
