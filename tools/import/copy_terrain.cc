#include "copy_terrain.h"

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include "vtim/base/quote.h"
#include "vtim/db/soil_columns.h"
#include "vtim/tile/tile_codec.h"

namespace vtim::tools {
namespace {

constexpr size_t kBatchRows = 256;  // stored tiles written per PutStoredTiles call

// FNV-1a over length-prefixed fields, so that ("ab", "c") and ("a", "bc") differ.
class Digest {
 public:
  void Bytes(const void* data, size_t n) {
    Raw(&n, sizeof n);
    Raw(data, n);
  }
  void Text(const std::string& s) { Bytes(s.data(), s.size()); }
  void Int(int64_t v) { Bytes(&v, sizeof v); }
  void Real(double v) { Bytes(&v, sizeof v); }  // bit for bit
  uint64_t value() const { return h_; }

 private:
  void Raw(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h_ = (h_ ^ p[i]) * 0x100000001b3ull;
  }
  uint64_t h_ = 0xcbf29ce484222325ull;
};

std::string Hex(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, v);
  return buf;
}

// The stored fields of a soil class (the soil_class columns, kSoilClassColumns), in
// their order; not the struct's bytes, whose padding is indeterminate.
std::vector<double> SoilFields(const SoilParameters& p) {
  std::vector<double> v;
  for (const SoilClassColumn& c : kSoilClassColumns) v.push_back(c.get(p));
  return v;
}

// The tables of a terrain's stored rows, in the order they are copied and digested.
constexpr TileTable kTables[] = {TileTable::kSurface, TileTable::kSoil, TileTable::kFilledNodes,
                                 TileTable::kRoadBlocks};

// Every NURBS patch of a terrain, by id.
Status AllPatches(Store* store, uint32_t terrain, std::vector<NurbsPatch>* out) {
  const double big = std::numeric_limits<float>::max();
  return store->FindPatches(terrain, LocalBox{-big, -big, big, big}, out);
}

// Decodes every payload `to` holds for the terrain: a payload damaged on the way
// fails its checksum here.
Status CheckPayloads(Store* to, uint32_t terrain) {
  auto where = [](const StoredTile& t) { return "tile (" + std::to_string(t.tx) + ", " + std::to_string(t.ty) + ")"; };
  Status s = to->ScanTiles(terrain, TileTable::kSurface, [&](const StoredTile& t) {
    SurfaceTile tile;
    return DecodeSurfaceTile(t.payload, TileKey{terrain, t.tx, t.ty}, &tile).WithContext("surface " + where(t));
  });
  VTIM_RETURN_IF_ERROR(s);
  s = to->ScanTiles(terrain, TileTable::kRoadBlocks, [&](const StoredTile& t) {
    std::vector<float> block;
    return DecodeRoadBlock(t.payload, TileKey{terrain, t.tx, t.ty}, &block).WithContext("road block of " + where(t));
  });
  VTIM_RETURN_IF_ERROR(s);
  return to->ScanTiles(terrain, TileTable::kSoil, [&](const StoredTile& t) {
    if (!t.has_payload) return Status::Ok();
    SoilTile tile;
    return DecodeSoilTile(t.payload, TileKey{terrain, t.tx, t.ty}, &tile)
        .WithContext("soil state of " + where(t) + " in soil version " + std::to_string(t.version));
  });
}

// A tile payload names its terrain (header bytes 24..27) under its CRC (12..15): a
// copy whose terrain has another id in the destination is decoded, given the new id
// and encoded again. The encoder writes back exactly the block it decoded, so only
// those 8 bytes change.
Status Rekey(TileTable table, uint32_t from, uint32_t to, StoredTile* t) {
  // A filled-node mask is bits only: no terrain field, no checksum.
  if (from == to || !t->has_payload || table == TileTable::kFilledNodes) return Status::Ok();
  const TileKey key{from, t->tx, t->ty};
  if (table == TileTable::kSurface) {
    SurfaceTile tile;
    VTIM_RETURN_IF_ERROR(DecodeSurfaceTile(t->payload, key, &tile));
    tile.key.terrain = to;
    t->payload = EncodeSurfaceTile(tile);
  } else if (table == TileTable::kRoadBlocks) {
    std::vector<float> block;
    VTIM_RETURN_IF_ERROR(DecodeRoadBlock(t->payload, key, &block)
                             .WithContext("road block of tile (" + std::to_string(t->tx) + ", " +
                                          std::to_string(t->ty) + ")"));
    t->payload = EncodeRoadBlock(TileKey{to, t->tx, t->ty}, block);
  } else {
    SoilTile tile;
    VTIM_RETURN_IF_ERROR(DecodeSoilTile(t->payload, key, &tile)
                             .WithContext("soil state of tile (" + std::to_string(t->tx) + ", " +
                                          std::to_string(t->ty) + ") in soil version " + std::to_string(t->version)));
    tile.key.terrain = to;
    t->payload = EncodeSoilTile(tile);
  }
  return Status::Ok();
}

Status CopyOne(Store* from, Store* to, const TerrainInfo& source, TerrainCopy* copy) {
  copy->name = source.name;
  copy->from_id = source.grid.terrain;
  if (to->FindTerrain(source.name).ok()) {
    return Status::AlreadyExists(to->path() + " already has a terrain named " + QuoteUserText(source.name));
  }
  if (source.soil_columns_per_tile != kDefaultSoilColumnsPerTile) {
    return Status::Unimplemented("terrain " + QuoteUserText(source.name) + " has " +
                                 std::to_string(source.soil_columns_per_tile) +
                                 " soil columns per tile; the store makes terrains with " +
                                 std::to_string(kDefaultSoilColumnsPerTile) + " only");
  }
  TerrainInfo made = source;
  StatusOr<uint32_t> id = to->CreateTerrain(&made);
  if (!id.ok()) return id.status();
  const uint32_t dst = *id, src = source.grid.terrain;
  copy->to_id = dst;
  VTIM_RETURN_IF_ERROR(to->SetSoilGrid(dst, source.soil_grid_spacing, source.layer_thickness));
  std::vector<SoilParameters> classes, defaults;
  VTIM_RETURN_IF_ERROR(from->ReadSoilClasses(src, &classes));
  VTIM_RETURN_IF_ERROR(to->ReadSoilClasses(dst, &defaults));
  for (int c = 0; c < kUscsCount; ++c) {
    if (SoilFields(classes[size_t(c)]) != SoilFields(defaults[size_t(c)])) {
      VTIM_RETURN_IF_ERROR(to->PutSoilClass(dst, Uscs(c), classes[size_t(c)]));
    }
  }
  for (TileTable table : kTables) {
    std::vector<StoredTile> batch;
    Status written;
    Status s = from->ScanTiles(src, table, [&](const StoredTile& t) {
      batch.push_back(t);
      VTIM_RETURN_IF_ERROR(Rekey(table, src, dst, &batch.back()));
      if (batch.size() < kBatchRows) return Status::Ok();
      written = to->PutStoredTiles(dst, table, batch);
      batch.clear();
      return written;
    });
    VTIM_RETURN_IF_ERROR(s);
    if (!batch.empty()) VTIM_RETURN_IF_ERROR(to->PutStoredTiles(dst, table, batch));
  }
  std::vector<NurbsPatch> patches;
  VTIM_RETURN_IF_ERROR(AllPatches(from, src, &patches));
  for (NurbsPatch& p : patches) VTIM_RETURN_IF_ERROR(to->AddNurbsPatch(dst, &p));
  std::vector<SnapshotInfo> snapshots;
  VTIM_RETURN_IF_ERROR(from->ListSnapshots(src, &snapshots));
  for (const SnapshotInfo& s : snapshots) VTIM_RETURN_IF_ERROR(to->PutSnapshotRecord(dst, s));
  StatusOr<int64_t> version = from->SoilVersion(src, kCurrentState);
  if (!version.ok()) return version.status();
  VTIM_RETURN_IF_ERROR(to->SetSoilVersion(dst, *version));
  std::vector<SessionRecord> sessions;
  VTIM_RETURN_IF_ERROR(from->ListSessions(src, &sessions));
  for (SessionRecord& r : sessions) r.terrain = dst;
  if (!sessions.empty()) VTIM_RETURN_IF_ERROR(to->RecordSessions(sessions));
  return Status::Ok();
}

}  // namespace

StatusOr<uint64_t> TerrainDigest(Store* store, uint32_t terrain, TerrainCopy* counts) {
  StatusOr<TerrainInfo> got = store->GetTerrain(terrain);
  if (!got.ok()) return got.status();
  const TerrainInfo& t = *got;
  Digest d;
  d.Text(t.name);
  d.Text(t.crs);
  d.Text(t.description);
  d.Int(int64_t(t.grid.interpolation));
  d.Real(t.grid.edge_margin);
  d.Int(t.filled_nodes);
  for (double v : {t.grid.origin_x, t.grid.origin_y, t.grid.z_reference, t.grid.spacing, t.min_height, t.max_height,
                   t.soil_grid_spacing}) {
    d.Real(v);
  }
  for (int64_t v : {int64_t(t.grid.nodes_x), int64_t(t.grid.nodes_y), int64_t(t.grid.tile_cells),
                    int64_t(t.soil_columns_per_tile), int64_t(t.layer_thickness.size())}) {
    d.Int(v);
  }
  for (double v : t.layer_thickness) d.Real(v);
  std::vector<SoilParameters> classes;
  VTIM_RETURN_IF_ERROR(store->ReadSoilClasses(terrain, &classes));
  for (const SoilParameters& p : classes) {
    for (double v : SoilFields(p)) d.Real(v);
  }
  TerrainCopy n;
  for (TileTable table : kTables) {
    d.Int(int64_t(table));
    Status s = store->ScanTiles(terrain, table, [&](const StoredTile& row) {
      d.Int(row.tx);
      d.Int(row.ty);
      d.Int(row.version);
      d.Int(row.has_payload);
      // Without the terrain id and the CRC over it (a copy may have a new id); the
      // CRC itself is checked where the copy decodes every payload.
      std::string payload = row.payload;
      if (table != TileTable::kFilledNodes && payload.size() >= 32) {
        std::memset(&payload[12], 0, 4);
        std::memset(&payload[24], 0, 4);
      }
      d.Text(payload);
      ++(table == TileTable::kSurface  ? n.surface_tiles
         : table == TileTable::kSoil   ? n.soil_rows
         : table == TileTable::kFilledNodes ? n.filled_tiles
                                            : n.road_blocks);
      return Status::Ok();
    });
    VTIM_RETURN_IF_ERROR(s);
  }
  std::vector<NurbsPatch> patches;
  VTIM_RETURN_IF_ERROR(AllPatches(store, terrain, &patches));
  for (const NurbsPatch& p : patches) d.Text(EncodeNurbsPatch(p));  // ids differ between stores
  n.patches = int64_t(patches.size());
  std::vector<SnapshotInfo> snapshots;
  VTIM_RETURN_IF_ERROR(store->ListSnapshots(terrain, &snapshots));
  for (const SnapshotInfo& s : snapshots) {
    d.Text(s.name);
    d.Int(s.version);
    d.Text(s.created_utc);
  }
  n.snapshots = int64_t(snapshots.size());
  StatusOr<int64_t> version = store->SoilVersion(terrain, kCurrentState);
  if (!version.ok()) return version.status();
  d.Int(*version);
  std::vector<SessionRecord> sessions;
  VTIM_RETURN_IF_ERROR(store->ListSessions(terrain, &sessions));
  for (const SessionRecord& r : sessions) {
    for (const std::string* s : {&r.id, &r.client_name, &r.opened_utc, &r.closed_utc, &r.end_reason}) d.Text(*s);
    d.Int(r.steps);
    d.Int(r.wheels);
    d.Real(r.energy);
  }
  n.sessions = int64_t(sessions.size());
  if (counts) {
    counts->surface_tiles = n.surface_tiles;
    counts->soil_rows = n.soil_rows;
    counts->filled_tiles = n.filled_tiles;
    counts->road_blocks = n.road_blocks;
    counts->patches = n.patches;
    counts->snapshots = n.snapshots;
    counts->sessions = n.sessions;
  }
  return d.value();
}

// The step tags a copy carries: every one when every terrain is copied, else those
// of the sessions recorded on the terrains copied (a tag names a session, not a
// terrain).
Status TagsToCarry(Store* from, const std::vector<TerrainInfo>& terrains, bool every_terrain,
                   std::vector<StepTag>* out) {
  VTIM_RETURN_IF_ERROR(from->ListStepTags(out));
  if (every_terrain) return Status::Ok();
  std::set<std::string> sessions;
  for (const TerrainInfo& t : terrains) {
    std::vector<SessionRecord> records;
    VTIM_RETURN_IF_ERROR(from->ListSessions(t.grid.terrain, &records));
    for (const SessionRecord& r : records) sessions.insert(r.id);
  }
  out->erase(std::remove_if(out->begin(), out->end(), [&](const StepTag& t) { return !sessions.count(t.session); }),
             out->end());
  return Status::Ok();
}

// Every tag of `want` is in `to` as it is in `want`.
Status CheckTags(Store* to, const std::vector<StepTag>& want) {
  std::vector<StepTag> got;
  VTIM_RETURN_IF_ERROR(to->ListStepTags(&got));
  std::map<std::string, StepTag> by_session;
  for (const StepTag& t : got) by_session[t.session] = t;
  for (const StepTag& t : want) {
    auto it = by_session.find(t.session);
    if (it == by_session.end() || it->second.sequence != t.sequence || it->second.step != t.step) {
      return Status::Corruption("the step tag of session " + QuoteUserText(t.session) + " did not arrive as sent");
    }
  }
  return Status::Ok();
}

Status CopyTerrains(Store* from, Store* to, const std::vector<std::string>& names, std::vector<TerrainCopy>* out,
                    std::vector<StepTag>* tags_copied) {
  out->clear();
  std::vector<TerrainInfo> terrains;
  if (names.empty()) {
    VTIM_RETURN_IF_ERROR(from->ListTerrains(&terrains));
    if (terrains.empty()) return Status::NotFound(from->path() + " holds no terrain to copy");
  } else {
    for (const std::string& name : names) {
      StatusOr<TerrainInfo> t = from->FindTerrain(name);
      if (!t.ok()) return t.status();
      terrains.push_back(*t);
    }
  }
  StatusOr<uint64_t> from_step = from->DurableStep();
  if (!from_step.ok()) return from_step.status();
  StatusOr<uint64_t> to_step = to->DurableStep();
  if (!to_step.ok()) return to_step.status();
  std::vector<StepTag> tags;
  VTIM_RETURN_IF_ERROR(TagsToCarry(from, terrains, names.empty(), &tags));
  VTIM_RETURN_IF_ERROR(to->BeginWrite());
  Status s = [&]() -> Status {
    for (const TerrainInfo& t : terrains) {
      TerrainCopy copy;
      VTIM_RETURN_IF_ERROR(CopyOne(from, to, t, &copy).WithContext("copying terrain " + QuoteUserText(t.name)));
      out->push_back(copy);
    }
    // Steps are numbered on from durable_step: the destination's must not go back. The
    // sessions' last numbered steps go with the soil state that holds them, so that a
    // step retried against the copy is answered as the source would have answered it
    // (docs/API.md, "Steps applied exactly once"), not applied a second time.
    if (*from_step > *to_step || !tags.empty()) {
      VTIM_RETURN_IF_ERROR(to->WriteSoilTiles({}, std::max(*from_step, *to_step), tags));
    }
    VTIM_RETURN_IF_ERROR(CheckTags(to, tags).WithContext("verifying the step tags in " + to->path()));
    // Verified before the commit, on the destination's own transaction.
    for (TerrainCopy& copy : *out) {
      const std::string what = "verifying terrain " + QuoteUserText(copy.name);
      VTIM_RETURN_IF_ERROR(CheckPayloads(to, copy.to_id).WithContext(what + " in " + to->path()));
      StatusOr<uint64_t> want = TerrainDigest(from, copy.from_id, &copy);
      if (!want.ok()) return want.status().WithContext(what);
      StatusOr<uint64_t> got = TerrainDigest(to, copy.to_id);
      if (!got.ok()) return got.status().WithContext(what);
      if (*want != *got) {
        return Status::Corruption(what + ": the copy's digest " + Hex(*got) + " is not the source's " + Hex(*want) +
                                  " (was " + from->path() + " written meanwhile?)");
      }
      copy.digest = *got;
    }
    return Status::Ok();
  }();
  if (!s.ok()) {
    to->Rollback();
    return s.WithContext("nothing was copied");
  }
  VTIM_RETURN_IF_ERROR(to->Commit());
  if (tags_copied) *tags_copied = std::move(tags);
  return Status::Ok();
}

Status RunCopy(const std::string& from, const std::string& to, const std::vector<std::string>& names,
               std::string* report) {
  if (from == to) return Status::InvalidArgument("--from and --to name the same database: " + RedactUriPassword(to));
  StoreOptions read;
  read.read_only = true;
  StatusOr<std::unique_ptr<Store>> source = Store::Open(from, read);
  if (!source.ok()) return source.status().WithContext("--from");
  const bool new_file = !IsPostgresUri(to) && !std::filesystem::exists(to);
  StoreOptions write;
  write.create_if_missing = true;
  StatusOr<std::unique_ptr<Store>> dest = Store::Open(to, write);
  if (!dest.ok()) return dest.status().WithContext("--to");
  std::vector<TerrainCopy> copies;
  std::vector<StepTag> tags;
  Status s = CopyTerrains(source->get(), dest->get(), names, &copies, &tags);
  if (!s.ok()) {
    if (new_file) {  // a file made for the copy goes with it
      dest->reset();
      std::error_code ec;
      for (const char* suffix : {"", "-wal", "-shm", ".lock"}) std::filesystem::remove(to + suffix, ec);
    }
    return s;
  }
  for (const TerrainCopy& c : copies) {
    *report += "copied terrain " + QuoteUserText(c.name) + " (id " + std::to_string(c.from_id) + " -> " +
               std::to_string(c.to_id) + "): " + std::to_string(c.surface_tiles) + " surface tiles, " +
               std::to_string(c.soil_rows) + " soil tile rows, " + std::to_string(c.filled_tiles) +
               " filled-node masks, " + std::to_string(c.road_blocks) + " road blocks, " +
               std::to_string(c.patches) + " NURBS patches, " +
               std::to_string(c.snapshots) + " snapshots, " + std::to_string(c.sessions) +
               " sessions; every payload's checksum verified, digest " + Hex(c.digest) + " equals the source's\n";
  }
  *report += std::to_string(tags.size()) + " step tags (the sessions' last numbered steps) carried\n";
  *report += "from " + (*source)->path() + " to " + (*dest)->path() + "\n";
  return Status::Ok();
}

}  // namespace vtim::tools
