// ThreadPool: a fixed set of worker threads that run the index loops of a step
// (the soil step's patches, the wheels of a StepWheels), so that a step starts no
// thread and allocates nothing to hand out its work.
//
// Thread safety: ParallelFor may be called from any thread; calls are serialised
// (one loop at a time). REQUIRES: body never calls ParallelFor of the same pool
// (it would wait for itself).
#pragma once

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

namespace vtim {

class ThreadPool {
 public:
  // threads: the loop's parallelism, the calling thread included (0: all hardware
  // threads); threads - 1 workers are started here and live until destruction.
  explicit ThreadPool(int threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return int(workers_.size()) + 1; }

  // Runs body(i, t) for every i in [0, n), handed out one at a time to the caller
  // (t = 0) and the workers (t in [1, size())); returns when all have run. Work of
  // uneven size balances itself. Only as many workers are woken as there are
  // indices beyond the caller's first, and the call returns when the indices have
  // run, not when every worker has woken (a loop of 8 wheels on a pool of 16 need
  // not wait for the wake-up of workers that have nothing to do).
  template <typename F>
  void ParallelFor(size_t n, F&& body) {
    Run(n, [](void* f, size_t i, int t) { (*static_cast<std::remove_reference_t<F>*>(f))(i, t); }, &body);
  }

 private:
  using Trampoline = void (*)(void*, size_t, int);
  void Run(size_t n, Trampoline call, void* body);
  void Work(int t);
  // Runs the indices of loop `loop` (a generation's low 32 bits) that are left.
  void Drain(uint32_t loop, Trampoline call, void* body, size_t n, int t);
  // The next index of loop `loop` into *i; false when it has none left or is over
  // (a worker that woke late for a loop never runs an index of the next one).
  bool Claim(uint32_t loop, size_t n, size_t* i);

  std::mutex call_mu_;  // one ParallelFor at a time
  std::mutex mu_;
  std::condition_variable wake_, done_cv_;
  // The loop under way (GUARDED_BY(mu_); a worker copies them when it wakes).
  Trampoline call_ = nullptr;
  void* body_ = nullptr;
  size_t n_ = 0;
  uint64_t generation_ = 0;                // GUARDED_BY(mu_): one per loop
  std::atomic<uint64_t> next_{0};          // (loop << 32) | the loop's next index
  std::atomic<size_t> done_{0};            // indices of the loop under way that have run
  bool stop_ = false;                      // GUARDED_BY(mu_)
  std::vector<std::thread> workers_;
};

// body(i, t) for i in [0, n): on the pool where one is given, else on
// `threads` threads started for this call (0: all hardware threads).
template <typename F>
void ParallelFor(ThreadPool* pool, int threads, size_t n, F&& body) {
  if (pool) {
    pool->ParallelFor(n, body);
    return;
  }
  if (threads <= 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
  threads = int(std::min<size_t>(size_t(threads), std::max<size_t>(1, n)));
  std::atomic<size_t> next{0};
  auto run = [&](int t) {
    for (size_t i = next++; i < n; i = next++) body(i, t);
  };
  if (threads <= 1) {
    run(0);
    return;
  }
  std::vector<std::thread> started;
  for (int t = 1; t < threads; ++t) started.emplace_back(run, t);
  run(0);
  for (std::thread& th : started) th.join();
}

}  // namespace vtim
