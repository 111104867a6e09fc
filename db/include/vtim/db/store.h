// Store: one terrain database, a single SQLite file (WAL mode, foreign keys on,
// versioned schema with forward migrations). It may hold several terrains. The Store
// is the cache's TileSource and the importers' writer; docs/STORE.md documents the
// schema and the tile payloads so that another program can read the file.
//
// Thread safety: all methods may be called from any thread; the Store serialises
// them on its one connection. Writes made between BeginWrite() and Commit() form one
// transaction; a write method called outside such a pair is its own transaction.
// Every failed write leaves the file as it was before the call (or, inside a
// transaction, the transaction may be rolled back to leave it as before BeginWrite).
//
// A file that cannot be written (permissions, a read-only file system) opens for
// reading: every write then fails with FailedPrecondition naming the file and the
// cause, and the Store opens the file again for writing, at most every
// kWritableRetryMs, until it can (CheckWritable).
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/db/session_record.h"
#include "vtim/mechanics/soil_parameters.h"
#include "vtim/tile/tile_source.h"

struct sqlite3;

namespace vtim {

constexpr int kSchemaVersion = 7;

// Readers' name for a terrain's present soil state, beside its snapshots' names.
constexpr const char* kCurrentState = "current";

struct StoreOptions {
  // Create the file (and its schema) when it does not exist.
  bool create_if_missing = false;
  // Open read-only: no migration, no writes (an inspector beside a running server).
  // Otherwise the store takes the database's writer lock (PATH.lock) for its life:
  // a second writer (server or importer) is refused, naming the holder.
  bool read_only = false;
  // How long a call waits for another connection's lock before it fails, ms.
  int busy_timeout_ms = 5000;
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

class WriterLock;

class Store : public TileSource {
 public:
  static StatusOr<std::unique_ptr<Store>> Open(const std::string& path, const StoreOptions& options = {});
  ~Store() override;
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  const std::string& path() const { return path_; }
  int schema_version() const { return schema_version_; }
  // Ok when writes can be tried; FailedPrecondition (naming the file and why) while
  // the file opened for writing could only be opened for reading. Cheap; from any thread.
  Status CheckWritable() override;
  static constexpr int kWritableRetryMs = 250;

  // --- Transactions --------------------------------------------------------------
  Status BeginWrite();
  Status Commit();
  void Rollback();

  // --- Terrains ------------------------------------------------------------------
  // Creates a terrain with the default soil grid, layer profile and soil classes;
  // returns its id (also stored in info->grid.terrain). AlreadyExists for a taken name.
  StatusOr<uint32_t> CreateTerrain(TerrainInfo* info);
  StatusOr<TerrainInfo> FindTerrain(const std::string& name);
  StatusOr<TerrainInfo> GetTerrain(uint32_t id);
  Status SetHeightRange(uint32_t terrain, double min_height, double max_height);

  // --- Surface tiles and detail patches ------------------------------------------
  Status PutSurfaceTile(const SurfaceTile& tile);
  // Stores the filled-node mask of a surface tile (TileSource::ReadFilledNodes gives
  // the layout); the importer writes one only for tiles with filled nodes. Schema 6.
  Status PutFilledNodes(const TileKey& key, const std::vector<uint8_t>& bits);
  // Stores a validated patch and indexes its rectangle; sets patch->id.
  Status AddNurbsPatch(uint32_t terrain, NurbsPatch* patch);

  // --- Soil ----------------------------------------------------------------------
  // Sets the soil column spacing (m) and layer thicknesses (m, top first; total at
  // least kMinSoilDepth). FailedPrecondition once soil state exists for the terrain.
  Status SetSoilGrid(uint32_t terrain, double spacing, const std::vector<double>& layers);
  Status PutSoilClass(uint32_t terrain, Uscs code, const SoilParameters& params);
  StatusOr<SoilParameters> GetSoilClass(uint32_t terrain, Uscs code);
  StatusOr<int64_t> CountSoilStateTiles(uint32_t terrain);  // tiles with soil state now

  // --- Soil state at a version (readers of snapshots) -----------------------------
  // The soil version a name stands for: "current" is the terrain's present
  // soil_version, any other name a snapshot's version. NotFound for an unknown name.
  StatusOr<int64_t> SoilVersion(uint32_t terrain, const std::string& snapshot);
  // The soil tiles that have state at `version` (their row of largest version <=
  // `version` has a payload), ordered by ty, then tx.
  Status ListSoilTiles(uint32_t terrain, int64_t version, std::vector<TileKey>* out);
  // The tile's state at `version`; NotFound where it has none then.
  Status ReadSoilTileAt(const TileKey& key, int64_t version, SoilTile* out);

  // --- Sessions (schema version 4) -------------------------------------------------
  // Inserts or replaces the records (keyed by id) in one transaction.
  Status RecordSessions(const std::vector<SessionRecord>& records);
  // The sessions recorded on a terrain, by opening time.
  Status ListSessions(uint32_t terrain, std::vector<SessionRecord>* out);

  // --- Snapshots ----------------------------------------------------------------
  // Names the terrain's present soil state (as stored: checkpoint first). Later
  // writes make new tile versions; untouched tiles are shared. AlreadyExists for a
  // taken name.
  Status CreateSnapshot(uint32_t terrain, const std::string& name) override;
  Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) override;
  // Makes the snapshot's soil state the present one (copying only the tiles changed
  // since it). NotFound for an unknown name.
  Status ResetToSnapshot(uint32_t terrain, const std::string& name) override;

  // --- TileSource ----------------------------------------------------------------
  Status ListTerrains(std::vector<TerrainInfo>* out) override;
  Status ReadSurfaceTile(const TileKey& key, SurfaceTile* out) override;
  Status ReadFilledNodes(const TileKey& key, std::vector<uint8_t>* bits) override;
  Status FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) override;
  Status ReadSoilTile(const TileKey& key, SoilTile* out) override;
  // The tiles, the meta row `durable_step` and the sessions' step tags (table
  // step_tag) in one transaction.
  using TileSource::WriteSoilTiles;
  Status WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                        const std::vector<StepTag>& tags) override;
  // The row of table step_tag for `session`; NotFound when there is none.
  StatusOr<StepTag> LastStepTag(const std::string& session) override;
  // The meta row `durable_step` (0 when there is none).
  StatusOr<uint64_t> DurableStep() override;
  Status ReadSoilClasses(uint32_t terrain, std::vector<SoilParameters>* out) override;

  // Runs PRAGMA integrity_check; Corruption with its first lines when not "ok".
  Status CheckIntegrity();

 private:
  Store(sqlite3* db, std::string path, bool read_only);
  // Connection settings of every open: busy timeout, extended codes, foreign keys
  // and, for writing, WAL and synchronous = FULL.
  static Status Configure(sqlite3* db, bool write, int busy_timeout_ms);
  Status Migrate(int target);                           // REQUIRES: mu_ held
  Status ReadTerrainLocked(uint32_t id, TerrainInfo* info);  // REQUIRES: mu_ held
  Status WriteDefaultSoil(uint32_t terrain);            // REQUIRES: mu_ held
  std::string TileName(const TileKey& key);             // REQUIRES: mu_ held
  Status CheckWritableLocked();                         // REQUIRES: mu_ held
  // Runs `body` inside a savepoint: released on success, rolled back on failure.
  template <typename F>
  Status Atomically(const char* name, F&& body);

  std::mutex mu_;
  sqlite3* db_;  // GUARDED_BY(mu_)
  std::string path_;
  bool read_only_;
  int busy_timeout_ms_ = 5000;
  // Opened for writing but the file could only be read; why, and when last retried.
  std::atomic<bool> not_writable_{false};
  std::string not_writable_reason_;                      // GUARDED_BY(mu_)
  std::chrono::steady_clock::time_point writable_tried_; // GUARDED_BY(mu_)
  int schema_version_ = 0;
  std::unique_ptr<WriterLock> writer_lock_;  // released after the connection closes
};

}  // namespace vtim
