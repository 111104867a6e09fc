// PgStore: the Store in a PostgreSQL database (libpqxx), named by a URI such as
// postgresql://user@host:5432/site or postgresql:///site?host=/run/postgresql.
// The tables and payloads are SqliteStore's (pg_schema.cc); the schema version is the
// meta row 'schema_version'. A writer holds the session advisory lock kWriterLockKey
// on its connection for its life, so a second writer is refused and a dead writer's
// lock ends with its connection. Private to db/; callers use Store::Open.
//
// Thread safety: as Store (one connection, serialised by mu_). pqxx exceptions are
// caught in this file and become Status values; none leave it.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <pqxx/connection>
#include <pqxx/dbtransaction>
#include <set>
#include <string>
#include <tuple>
#include <utility>

#include "vtim/db/store.h"

namespace vtim {

class PgStore final : public Store {
 public:
  // The advisory lock a writer holds: pg_try_advisory_lock(kWriterLockKey), scoped
  // to the database. 0x7674696d is "vtim".
  static constexpr int64_t kWriterLockKey = 0x7674696d;

  static StatusOr<std::unique_ptr<Store>> Open(const std::string& uri, const StoreOptions& options);
  ~PgStore() override;

  const std::string& path() const override { return name_; }
  int schema_version() const override { return schema_version_; }
  const char* backend() const override { return "postgresql"; }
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

  // The advisory lock a tile's owner holds: pg_try_advisory_lock(key1, key2) with key1
  // the terrain id and key2 (ty << 16 | tx) as a 32-bit integer; InvalidArgument
  // outside 0..65535.
  static StatusOr<std::pair<int32_t, int32_t>> TileLockKey(const TileKey& key);
  Status ClaimTile(const TileKey& key, std::string* owner = nullptr) override;
  Status ReleaseTile(const TileKey& key) override;
  bool SharesSoilTiles() const override { return shared_writer_; }
  // Step numbers of shared writers come in blocks of kStepBlock from the sequence
  // step_block (block b: b * kStepBlock + 1 to (b + 1) * kStepBlock), which the
  // first shared writer creates and moves above the durable step (pg_step_blocks.cc).
  static constexpr int64_t kStepBlock = 4096;
  Status ReserveStepNumbers(uint64_t* first, uint64_t* last) override;
  Status SetClientName(const std::string& name) override;
  Status CheckConnection() override;

 private:
  PgStore(std::unique_ptr<pqxx::connection> conn, std::string name, bool read_only);
  Status Migrate(int target);  // REQUIRES: mu_ held
  // Runs body(tx) on the open write transaction, or else on a transaction of its
  // own that commits when body returns Ok (a subtransaction inside BeginWrite's).
  // Reads run on the open transaction or a non-transaction. Both catch pqxx's
  // exceptions; `what` prefixes the message of a failure.
  template <typename F>
  Status Atomically(const char* what, F&& body);  // REQUIRES: mu_ held
  template <typename F>
  Status Read(const char* what, F&& body);        // REQUIRES: mu_ held
  Status CheckWritableLocked();                   // REQUIRES: mu_ held
  // A shared writer's start: the sequence step_block made where missing and moved
  // above meta.durable_step where an exclusive writer took that further.
  Status PrepareStepBlocks();                     // REQUIRES: mu_ held

  std::mutex mu_;
  // The concrete type: pqxx 6's connection_base has no virtual destructor, and a
  // connection deleted through it is never closed (nor its advisory lock released).
  std::unique_ptr<pqxx::connection> conn_;        // GUARDED_BY(mu_)
  std::unique_ptr<pqxx::dbtransaction> tx_;       // GUARDED_BY(mu_): open from BeginWrite to Commit
  std::string name_;                              // the URI without its password
  bool read_only_;
  bool shared_writer_ = false;
  // The tiles this store has claimed (each locked once on the connection).
  std::set<std::tuple<uint32_t, int32_t, int32_t>> claimed_;  // GUARDED_BY(mu_)
  // The connection ended (and with it a writer's lock): set once, never cleared.
  std::atomic<bool> connection_lost_{false};
  int schema_version_ = 0;
};

}  // namespace vtim
