#include "vtim/cache/range_allocator.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace vtim {
namespace {

TEST(RangeAllocatorTest, FirstFitAndMergingOfFreedNeighbours) {
  RangeAllocator a(100);
  EXPECT_EQ(a.Allocate(30), 0u);
  EXPECT_EQ(a.Allocate(30), 30u);
  EXPECT_EQ(a.Allocate(30), 60u);
  EXPECT_EQ(a.Allocate(20), RangeAllocator::kNone);  // 10 left
  a.Free(0, 30);
  a.Free(60, 30);
  EXPECT_EQ(a.holes(), 2u);        // [0, 30) and [60, 100)
  EXPECT_EQ(a.Allocate(35), 60u);  // first hole big enough
  a.Free(30, 30);                  // merges with [0, 30)
  EXPECT_EQ(a.holes(), 2u);
  EXPECT_EQ(a.Allocate(60), 0u);
  EXPECT_EQ(a.free_units(), 5u);
  EXPECT_EQ(a.Allocate(0), 0u);    // nothing taken
  EXPECT_EQ(a.free_units(), 5u);
}

TEST(RangeAllocatorTest, GrowingAddsSpaceAtTheEndAndMergesIt) {
  RangeAllocator a(10);
  EXPECT_EQ(a.Allocate(8), 0u);
  EXPECT_EQ(a.Allocate(8), RangeAllocator::kNone);
  a.Grow(20);
  EXPECT_EQ(a.holes(), 1u);  // [8, 20)
  EXPECT_EQ(a.Allocate(12), 8u);
  EXPECT_EQ(a.free_units(), 0u);
}

// Random allocations and frees never overlap and give back every unit.
TEST(RangeAllocatorTest, RandomUseNeverOverlapsAndReturnsEverything) {
  RangeAllocator a(1000);
  std::vector<int> owner(1000, -1);
  std::vector<std::pair<uint64_t, uint64_t>> live;
  std::mt19937 rng(7);
  for (int step = 0; step < 5000; ++step) {
    if (live.empty() || rng() % 3 != 0) {
      const uint64_t size = 1 + rng() % 40;
      const uint64_t at = a.Allocate(size);
      if (at == RangeAllocator::kNone) continue;
      ASSERT_LE(at + size, 1000u);
      for (uint64_t u = at; u < at + size; ++u) {
        ASSERT_EQ(owner[u], -1) << "unit " << u << " handed out twice";
        owner[u] = step;
      }
      live.push_back({at, size});
    } else {
      const size_t k = rng() % live.size();
      for (uint64_t u = live[k].first; u < live[k].first + live[k].second; ++u) owner[u] = -1;
      a.Free(live[k].first, live[k].second);
      live.erase(live.begin() + long(k));
    }
  }
  for (const auto& [at, size] : live) a.Free(at, size);
  EXPECT_EQ(a.free_units(), 1000u);
  EXPECT_EQ(a.holes(), 1u);
}

}  // namespace
}  // namespace vtim
