// Checkpoints off the step's path, on a real SQLite file: the state is copied under
// the step and soil locks and written without them, so steps, queries and ReadRegion
// go on while the file is slow to take the write (here another connection holds its
// write lock, as an open sqlite3 shell would); a tile a step changes meanwhile stays
// dirty for the next write, and a session's newer step tag is kept for it. Evictions
// drop tiles the file already holds without writing.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "support/raw_store.h"
#include "support/synthetic.h"
#include "support/temp_dir.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/db/store.h"
#include "vtim/tile/terrain_rasters.h"

namespace vtim {
namespace {

using Clock = std::chrono::steady_clock;

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = dir_.File("flat.sqlite");
    MakeFlatTerrain(path_, &store_, &info_);
    terrain_ = info_.grid.terrain;
  }
  // A 40 m x 40 m flat terrain of clay at RCI 40 in a new SQLite file, with a soil
  // grid of 5 cm columns, 160 to an 8 m tile, and 12 layers of 5 cm.
  static void MakeFlatTerrain(const std::string& path, std::unique_ptr<Store>* store, TerrainInfo* out) {
    StoreOptions so;
    so.create_if_missing = true;
    StatusOr<std::unique_ptr<Store>> opened = Store::Open(path, so);
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    *store = std::move(*opened);
    TerrainInfo info = testing::MakeInfo("flat", 81, 81, 0.5, 16);
    TerrainRasters rasters = testing::MakeRasters(info.grid, [](double, double) { return 0.0; });
    for (auto& c : rasters.uscs) c = uint8_t(Uscs::kCL);
    for (auto& v : rasters.rci) v = 40.0f;
    ASSERT_TRUE((*store)->BeginWrite().ok());
    StatusOr<uint32_t> id = (*store)->CreateTerrain(&info);
    ASSERT_TRUE(id.ok()) << id.status().ToString();
    for (int ty = 0; ty < info.grid.tiles_y(); ++ty) {
      for (int tx = 0; tx < info.grid.tiles_x(); ++tx) {
        ASSERT_TRUE((*store)->PutSurfaceTile(CutSurfaceTile(info.grid, rasters, tx, ty)).ok());
      }
    }
    ASSERT_TRUE((*store)->SetSoilGrid(*id, 0.05, std::vector<double>(12, 0.05)).ok());
    ASSERT_TRUE((*store)->Commit().ok());
    StatusOr<TerrainInfo> stored = (*store)->GetTerrain(*id);
    ASSERT_TRUE(stored.ok());
    *out = *stored;
  }

  // A 20 cm x 20 cm patch of 16 loads of 300 kPa centred at local (x, y).
  static std::vector<SurfaceLoad> Patch(float x, float y) {
    std::vector<SurfaceLoad> loads;
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        SurfaceLoad L;
        L.x = x - 0.075f + 0.05f * i;
        L.y = y - 0.075f + 0.05f * j;
        L.area = 0.0025f;
        L.fz = 300e3f * L.area;
        loads.push_back(L);
      }
    }
    return loads;
  }
  float Change(Engine* e, double x, double y) {
    const double gx = x + info_.grid.origin_x, gy = y + info_.grid.origin_y;
    QueryResult r;
    Status s = e->Query(QueryBatch{terrain_, &gx, &gy, 1, kQueryHeightChange}, &r);
    EXPECT_TRUE(s.ok()) << s.ToString();
    return s.ok() ? r.height_change[0] : 0.0f;
  }
  // The change in height at (x, y) as the file holds it: a fresh engine on a
  // read-only store of the file.
  float ChangeInFile(double x, double y) {
    StoreOptions ro;
    ro.read_only = true;
    StatusOr<std::unique_ptr<Store>> reader = Store::Open(path_, ro);
    EXPECT_TRUE(reader.ok()) << reader.status().ToString();
    if (!reader.ok()) return 0.0f;
    TerrainEngine fresh(reader->get(), EngineOptions());
    return Change(&fresh, x, y);
  }

  testing::TempDir dir_;
  std::string path_;
  std::unique_ptr<Store> store_;
  TerrainInfo info_;
  uint32_t terrain_ = 0;
};

TEST_F(CheckpointTest, StepsQueriesAndReadsGoOnWhileACheckpointWaitsForTheFile) {
  TerrainEngine engine(store_.get(), EngineOptions());
  ApplyResult r;
  for (uint64_t k = 1; k <= 3; ++k) {
    const StepTag tag{"driver", k, 0};
    ASSERT_TRUE(engine.ApplyLoads(terrain_, Patch(5, 5), 0.05f, &r, &tag).ok());
  }
  const float at_copy = Change(&engine, 5, 5);
  ASSERT_LT(at_copy, 0.0f);

  // Another connection holds the file's write lock: the checkpoint's transaction
  // waits for it (up to the store's busy timeout of 5 s).
  testing::RawStore raw(path_);
  ASSERT_TRUE(raw.Exec("BEGIN IMMEDIATE")) << raw.error();
  std::atomic<bool> done{false};
  Status checkpointed;
  CheckpointResult result;
  std::thread checkpoint([&] {
    checkpointed = engine.Checkpoint(&result);
    done = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the state is copied; the write waits
  ASSERT_FALSE(done) << checkpointed.ToString();

  // Meanwhile: a numbered step on the tiles being written, a step on ground no load
  // has been on (its tiles are looked up in the file), a query and ReadRegion over
  // ground the engine has not seen.
  const Clock::time_point t0 = Clock::now();
  const StepTag fourth{"driver", 4, 0};
  ASSERT_TRUE(engine.ApplyLoads(terrain_, Patch(5, 5), 0.05f, &r, &fourth).ok());
  const uint64_t step4 = r.step;
  ASSERT_TRUE(engine.ApplyLoads(terrain_, Patch(30, 30), 0.05f, &r).ok());
  const float later = Change(&engine, 5, 5);
  std::vector<RegionTile> region;
  ASSERT_TRUE(engine.ReadRegion(terrain_, LocalBox{20, 20, 24, 24}, &region).ok());
  EXPECT_TRUE(region.empty());
  const double meanwhile = std::chrono::duration<double>(Clock::now() - t0).count();
  EXPECT_FALSE(done) << "the steps, the query and the read were done while the checkpoint waited for the file";
  std::cout << "  two steps, a query and a read in " << meanwhile * 1e3 << " ms during the checkpoint's write"
            << std::endl;
  EXPECT_LT(later, at_copy) << "the fourth step deepened the rut";
  EXPECT_EQ(engine.LastStepTag("driver")->sequence, 4u);

  ASSERT_TRUE(raw.Exec("COMMIT")) << raw.error();
  checkpoint.join();
  ASSERT_TRUE(checkpointed.ok()) << checkpointed.ToString();
  // The checkpoint holds the state it copied: after step 3, with step 3's tag.
  EXPECT_EQ(result.durable_step, 3u);
  EXPECT_EQ(raw.DurableStep(), 3u);
  EXPECT_FLOAT_EQ(ChangeInFile(5, 5), at_copy);
  EXPECT_EQ(store_->LastStepTag("driver")->sequence, 3u);
  // What the steps changed during the write is still to be written, and the
  // session's fourth step is still its last (not forgotten with the third's tag).
  const CacheStats s = engine.stats();
  EXPECT_GT(s.dirty_soil_tiles, 0u);
  EXPECT_EQ(s.durable_step, 3u);
  StatusOr<StepTag> last = engine.LastStepTag("driver");
  ASSERT_TRUE(last.ok());
  EXPECT_EQ(last->sequence, 4u);
  EXPECT_EQ(last->step, step4);

  // The next checkpoint writes them: nothing the steps did during the write is lost.
  ASSERT_TRUE(engine.Checkpoint(&result).ok());
  EXPECT_EQ(result.durable_step, r.step);
  EXPECT_EQ(engine.stats().dirty_soil_tiles, 0u);
  EXPECT_EQ(raw.DurableStep(), r.step);
  EXPECT_EQ(store_->LastStepTag("driver")->sequence, 4u);
  EXPECT_FLOAT_EQ(ChangeInFile(5, 5), later);
  EXPECT_LT(ChangeInFile(30, 30), 0.0f);
  EXPECT_EQ(raw.IntegrityCheck(), "ok");
}

TEST_F(CheckpointTest, AnEvictionDropsTilesTheFileHoldsWithoutWritingAgain) {
  EngineOptions o;
  o.soil_cache_tiles = 4;
  TerrainEngine engine(store_.get(), o);
  // Eight places, each in the middle of a soil tile of its own (8 m: 160 columns).
  auto place = [](int k) { return std::pair<float, float>(4.0f + 8.0f * float(k % 5), 4.0f + 8.0f * float(k / 5)); };
  ApplyResult r;
  std::vector<float> change;
  for (int k = 0; k < 8; ++k) {
    const auto [x, y] = place(k);
    const CacheStats before = engine.stats();
    // The first step here makes a new tile; over the cache, the least recently used
    // tiles, all checkpointed, go without a write.
    for (int n = 0; n < 2; ++n) ASSERT_TRUE(engine.ApplyLoads(terrain_, Patch(x, y), 0.05f, &r).ok());
    const CacheStats s = engine.stats();
    EXPECT_EQ(s.durable_step, before.durable_step) << "place " << k << ": no write inside the steps";
    EXPECT_EQ(s.soil_tiles_written, before.soil_tiles_written) << "place " << k;
    // Five tiles at the fifth place: down to two; again at the eighth.
    EXPECT_EQ(s.evictions_soil - before.evictions_soil, k == 4 || k == 7 ? 3u : 0u) << "place " << k;
    change.push_back(Change(&engine, x, y));
    EXPECT_LT(change.back(), 0.0f);
    ASSERT_TRUE(engine.Checkpoint().ok());
  }
  // Every place as it was, from the file alone and from the engine (read back).
  for (int k = 0; k < 8; ++k) {
    const auto [x, y] = place(k);
    EXPECT_FLOAT_EQ(ChangeInFile(x, y), change[size_t(k)]) << k;
    EXPECT_FLOAT_EQ(Change(&engine, x, y), change[size_t(k)]) << k;
  }
}

// A checkpoint keeps its copies' buffers (and as many again as tiles were first
// touched since the last one) for the next first touches, which then fault in no
// fresh pages. A tile made in a buffer that held a rut starts at rest all the same:
// a step there answers, bit for bit, as on an engine that never reused a buffer.
TEST_F(CheckpointTest, AFirstTouchInAKeptBufferStartsAtRestAsAFreshTileDoes) {
  TerrainEngine reused(store_.get(), EngineOptions());
  ApplyResult r;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(reused.ApplyLoads(terrain_, Patch(4, 4), 0.05f, &r).ok());
  const uint64_t before = reused.memory_budget().used();
  ASSERT_TRUE(reused.Checkpoint().ok());
  const uint64_t kept = reused.memory_budget().used();
  EXPECT_GT(kept, before) << "the copy's buffer is kept, counted in the budget";
  ApplyResult a;
  ASSERT_TRUE(reused.ApplyLoads(terrain_, Patch(20, 20), 0.05f, &a).ok());
  EXPECT_LT(reused.memory_budget().used(), kept) << "the first touch took a kept buffer";

  std::unique_ptr<Store> other;
  TerrainInfo other_info;
  MakeFlatTerrain(dir_.File("other.sqlite"), &other, &other_info);
  TerrainEngine fresh(other.get(), EngineOptions());
  ApplyResult b;
  ASSERT_TRUE(fresh.ApplyLoads(other_info.grid.terrain, Patch(20, 20), 0.05f, &b).ok());
  ASSERT_EQ(a.loads.size(), b.loads.size());
  for (size_t i = 0; i < a.loads.size(); ++i) {
    EXPECT_EQ(a.loads[i].sinkage, b.loads[i].sinkage) << i;
    EXPECT_EQ(a.loads[i].vertical_energy, b.loads[i].vertical_energy) << i;
  }
  EXPECT_EQ(a.totals.max_stress, b.totals.max_stress);
  EXPECT_EQ(a.totals.compacted_volume, b.totals.compacted_volume);
  EXPECT_EQ(Change(&reused, 20, 20), Change(&fresh, 20, 20));
  EXPECT_EQ(Change(&reused, 19.9, 20.1), Change(&fresh, 19.9, 20.1));
}

}  // namespace
}  // namespace vtim
