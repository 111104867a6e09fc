// SqliteStore: the Store in one SQLite file (WAL mode, foreign keys on, schema version
// in PRAGMA user_version, migrations in schema.cc). Private to db/; callers use
// Store::Open. Thread safety: as Store (one connection, serialised by mu_; a writable
// store reads tiles on a second, read-only connection, serialised by read_mu_).
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>

#include "vtim/db/store.h"

struct sqlite3;

namespace vtim {

class WriterLock;

class SqliteStore final : public Store {
 public:
  static StatusOr<std::unique_ptr<Store>> Open(const std::string& path, const StoreOptions& options);
  ~SqliteStore() override;

  const std::string& path() const override { return path_; }
  int schema_version() const override { return schema_version_; }
  const char* backend() const override { return "sqlite"; }
  // Ok when writes can be tried; FailedPrecondition (naming the file and why) while
  // the file opened for writing could only be opened for reading. Cheap; from any thread.
  Status CheckWritable() override;

  Status BeginWrite() override;
  Status Commit() override;
  void Rollback() override;

  StatusOr<uint32_t> CreateTerrain(TerrainInfo* info) override;
  StatusOr<TerrainInfo> FindTerrain(const std::string& name) override;
  StatusOr<TerrainInfo> GetTerrain(uint32_t id) override;
  Status SetHeightRange(uint32_t terrain, double min_height, double max_height) override;

  Status PutSurfaceTile(const SurfaceTile& tile) override;
  Status PutFilledNodes(const TileKey& key, const std::vector<uint8_t>& bits) override;
  Status PutRoadBlock(const TileKey& key, const std::vector<float>& block) override;
  Status AddNurbsPatch(uint32_t terrain, NurbsPatch* patch) override;

  Status SetSoilGrid(uint32_t terrain, double spacing, const std::vector<double>& layers) override;
  Status PutSoilClass(uint32_t terrain, Uscs code, const SoilParameters& params) override;
  StatusOr<SoilParameters> GetSoilClass(uint32_t terrain, Uscs code) override;
  StatusOr<int64_t> CountSoilStateTiles(uint32_t terrain) override;

  StatusOr<int64_t> SoilVersion(uint32_t terrain, const std::string& snapshot) override;
  Status ListSoilTiles(uint32_t terrain, int64_t version, std::vector<TileKey>* out) override;
  Status ReadSoilTileAt(const TileKey& key, int64_t version, SoilTile* out) override;

  Status RecordSessions(const std::vector<SessionRecord>& records) override;
  Status ListSessions(uint32_t terrain, std::vector<SessionRecord>* out) override;

  Status CreateSnapshot(uint32_t terrain, const std::string& name) override;
  Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) override;
  Status ResetToSnapshot(uint32_t terrain, const std::string& name) override;

  Status ListTerrains(std::vector<TerrainInfo>* out) override;
  Status ReadSurfaceTile(const TileKey& key, SurfaceTile* out) override;
  Status ReadFilledNodes(const TileKey& key, std::vector<uint8_t>* bits) override;
  Status ReadRoadBlock(const TileKey& key, std::vector<float>* block) override;
  Status FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) override;
  Status ReadSoilTile(const TileKey& key, SoilTile* out) override;
  using TileSource::WriteSoilTiles;
  Status WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                        const std::vector<StepTag>& tags) override;
  StatusOr<StepTag> LastStepTag(const std::string& session) override;
  StatusOr<uint64_t> DurableStep() override;
  Status ReadSoilClasses(uint32_t terrain, std::vector<SoilParameters>* out) override;

  Status ScanTiles(uint32_t terrain, TileTable table, const std::function<Status(const StoredTile&)>& visit) override;
  Status PutStoredTiles(uint32_t terrain, TileTable table, const std::vector<StoredTile>& tiles) override;
  Status PutSnapshotRecord(uint32_t terrain, const SnapshotInfo& snapshot) override;
  Status SetSoilVersion(uint32_t terrain, int64_t version) override;
  Status ListStepTags(std::vector<StepTag>* out) override;

  Status CheckIntegrity() override;
  // The file's one writer owns every tile.
  Status ClaimTile(const TileKey&, std::string* owner = nullptr) override {
    if (owner) owner->clear();
    return CheckWritable();
  }
  Status ReleaseTile(const TileKey&) override { return Status::Ok(); }

 private:
  SqliteStore(sqlite3* db, std::string path, bool read_only);
  // Connection settings of every open: busy timeout, extended codes, foreign keys
  // and, for writing, WAL and synchronous = FULL.
  static Status Configure(sqlite3* db, bool write, int busy_timeout_ms);
  Status Migrate(int target);                           // REQUIRES: mu_ held
  Status ReadTerrainLocked(uint32_t id, TerrainInfo* info);  // REQUIRES: mu_ held
  // The default soil rows of a terrain, in the columns of `schema_version`.
  Status WriteDefaultSoil(uint32_t terrain, int schema_version);  // REQUIRES: mu_ held
  std::string TileName(const TileKey& key);             // REQUIRES: mu_ held
  static std::string TileName(sqlite3* db, const TileKey& key);
  // The connection a tile read uses, locked: the reader while no explicit write
  // transaction (BeginWrite) is open, so that a read never waits behind a long write
  // (WAL lets it read the last commit meanwhile); else the writer, whose open
  // transaction the read must see.
  struct Reading {
    std::unique_lock<std::mutex> lock;
    sqlite3* db;
  };
  Reading ForReading();
  Status CheckWritableLocked();                         // REQUIRES: mu_ held
  // Runs `body` inside a savepoint: released on success, rolled back on failure.
  template <typename F>
  Status Atomically(const char* name, F&& body);

  std::mutex mu_;
  sqlite3* db_;  // GUARDED_BY(mu_)
  // A read-only second connection for the tile reads of a writable store (a server's
  // steps page tiles in while a checkpoint writes); null where the store only reads.
  std::mutex read_mu_;
  sqlite3* reader_ = nullptr;  // GUARDED_BY(read_mu_)
  std::atomic<int> explicit_writes_{0};  // BeginWrite transactions open (0 or 1)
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
