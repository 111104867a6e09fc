#include "vtim/cache/tile_hash.h"

#include <gtest/gtest.h>

#include <map>
#include <random>

namespace vtim {
namespace {

TEST(TileHashTable, AgreesWithAStdMapUnderRandomInsertsAndErases) {
  TileHashTable table(8);
  std::map<TileKey, uint32_t> reference;
  std::mt19937 rng(5);
  for (int op = 0; op < 20000; ++op) {
    const TileKey k{uint32_t(rng() % 3), int32_t(rng() % 40) - 20, int32_t(rng() % 40) - 20};
    if (rng() % 3 == 0) {
      EXPECT_EQ(table.Erase(k), reference.erase(k) == 1);
    } else {
      const uint32_t v = uint32_t(rng());
      const uint32_t stored = table.Insert(k, v);
      auto [it, inserted] = reference.emplace(k, v);
      EXPECT_EQ(stored, it->second);
      (void)inserted;
    }
    if (op % 1000 == 0) {
      ASSERT_EQ(table.size(), reference.size());
      for (const auto& [key, value] : reference) ASSERT_EQ(table.Find(key), value);
    }
  }
  EXPECT_LE(2 * table.size(), table.capacity());
  EXPECT_EQ(table.Find(TileKey{9, 0, 0}), kTileHashMiss);
}

TEST(TileHashTable, NeighbouringTilesSpreadOverTheTable) {
  // The spatial hash must not put a row of tiles into one probe chain.
  TileHashTable table(1024);
  for (int y = 0; y < 32; ++y) {
    for (int x = 0; x < 32; ++x) table.Insert(TileKey{1, x, y}, uint32_t(y * 32 + x));
  }
  const TileHashView v = table.view();
  int longest = 0, run = 0;
  for (uint32_t i = 0; i < table.capacity(); ++i) {
    run = v.slots[i].key.terrain == TileHashSlot::kEmptyTerrain ? 0 : run + 1;
    longest = std::max(longest, run);
  }
  EXPECT_LT(longest, 40);
}

TEST(TileKey, PackingKeepsNegativeCoordinatesApart) {
  EXPECT_NE(PackTileKey(TileKey{1, -1, 0}), PackTileKey(TileKey{1, 1, 0}));
  EXPECT_NE(HashTileKey(TileKey{1, 0, -1}), HashTileKey(TileKey{1, 0, 1}));
}

}  // namespace
}  // namespace vtim
