// ThreadPool: every index of every loop runs once, on a thread index in range, with
// loops back to back (a worker that wakes late for one loop must not run an index of
// the next), loops shorter than the pool, and uneven work.
#include "vtim/mechanics/thread_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <vector>

namespace vtim {
namespace {

TEST(ThreadPool, EveryIndexOfEveryLoopRunsOnceOnAThreadOfThePool) {
  for (int threads : {1, 2, 3, 8, 17}) {
    ThreadPool pool(threads);
    ASSERT_EQ(pool.size(), threads);
    for (size_t n = 0; n < 70; ++n) {
      std::vector<std::atomic<int>> runs(n);
      std::atomic<int> bad_thread{0};
      pool.ParallelFor(n, [&](size_t i, int t) {
        runs[i].fetch_add(1);
        if (t < 0 || t >= threads) bad_thread.fetch_add(1);
      });
      for (size_t i = 0; i < n; ++i) ASSERT_EQ(runs[i].load(), 1) << threads << " threads, loop of " << n << ", index " << i;
      ASSERT_EQ(bad_thread.load(), 0);
    }
  }
}

TEST(ThreadPool, LoopsBackToBackNeverMixTheirIndices) {
  // Many short loops, each on its own stack frame's data: a worker still waking up
  // for loop k that ran an index of loop k + 1 with loop k's body would count into a
  // dead frame's counters, and loop k + 1 would miss that index.
  ThreadPool pool(8);
  for (int loop = 0; loop < 20000; ++loop) {
    const size_t n = 1 + size_t(loop % 5);
    std::atomic<int> sum{0};
    std::atomic<int> tag{loop};
    std::atomic<int> foreign{0};
    pool.ParallelFor(n, [&](size_t i, int) {
      if (tag.load() != loop) foreign.fetch_add(1);
      sum.fetch_add(int(i) + 1);
    });
    ASSERT_EQ(sum.load(), int(n * (n + 1) / 2)) << "loop " << loop;
    ASSERT_EQ(foreign.load(), 0);
    tag.store(-1);  // the frame is about to go: a late run would see this
  }
}

TEST(ThreadPool, AnUnevenLoopEndsWhenItsLastIndexHasRun) {
  ThreadPool pool(4);
  std::atomic<int> finished{0};
  pool.ParallelFor(16, [&](size_t i, int) {
    if (i == 0) std::this_thread::sleep_for(std::chrono::milliseconds(30));
    finished.fetch_add(1);
  });
  EXPECT_EQ(finished.load(), 16);
  // A pool much larger than its loops keeps answering them.
  ThreadPool wide(32);
  for (int k = 0; k < 2000; ++k) {
    std::atomic<int> ran{0};
    wide.ParallelFor(2, [&](size_t, int) { ran.fetch_add(1); });
    ASSERT_EQ(ran.load(), 2);
  }
}

}  // namespace
}  // namespace vtim
