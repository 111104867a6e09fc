#include "vtim/mechanics/thread_pool.h"

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <limits>

namespace vtim {

ThreadPool::ThreadPool(int threads) {
  const int cores = int(std::max(1u, std::thread::hardware_concurrency()));
  if (threads <= 0) threads = cores;
  // VTIM_POOL_SPIN_US=N (to measure; default 0): a worker that ran a loop watches
  // for the next one for N microseconds before it sleeps. A step's loops follow each
  // other within microseconds, and a wake-up from sleep costs tens of them on a
  // virtual machine; but spinning threads slow the ones with work where they share
  // a core's hyperthreads (measured on the GPU machine: docs/PERFORMANCE.md).
  static const int spin = [] {
    const char* e = std::getenv("VTIM_POOL_SPIN_US");
    return e ? std::clamp(std::atoi(e), 0, 10000) : 0;
  }();
  spin_us_ = cores > 1 ? spin : 0;
  for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { Work(t); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
    published_.store(~uint64_t(0), std::memory_order_release);
  }
  wake_.notify_all();
  for (std::thread& th : workers_) th.join();
}

bool ThreadPool::Claim(uint32_t loop, size_t n, size_t* i) {
  uint64_t v = next_.load(std::memory_order_relaxed);
  while (true) {
    if (uint32_t(v >> 32) != loop || (v & 0xffffffffu) >= n) return false;
    if (next_.compare_exchange_weak(v, v + 1, std::memory_order_acq_rel, std::memory_order_relaxed)) {
      *i = size_t(v & 0xffffffffu);
      return true;
    }
  }
}

void ThreadPool::Drain(uint32_t loop, Trampoline call, void* body, size_t n, int t) {
  size_t i;
  while (Claim(loop, n, &i)) {
    call(body, i, t);
    if (done_.fetch_add(1, std::memory_order_acq_rel) + 1 == n) {
      std::lock_guard<std::mutex> lock(mu_);  // the caller tests done_ under mu_
      done_cv_.notify_one();
    }
  }
}

void ThreadPool::Run(size_t n, Trampoline call, void* body) {
  if (n == 0) return;
  std::lock_guard<std::mutex> one(call_mu_);
  if (workers_.empty() || n == 1 || n > std::numeric_limits<uint32_t>::max()) {
    for (size_t i = 0; i < n; ++i) call(body, i, 0);
    return;
  }
  uint32_t loop;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++generation_;
    loop = uint32_t(generation_);
    call_ = call;
    body_ = body;
    n_ = n;
    done_.store(0, std::memory_order_relaxed);
    next_.store(uint64_t(loop) << 32, std::memory_order_relaxed);
    published_.store(generation_, std::memory_order_release);
  }
  const size_t helpers = std::min(n - 1, workers_.size());
  if (helpers == workers_.size()) {
    wake_.notify_all();
  } else {
    for (size_t k = 0; k < helpers; ++k) wake_.notify_one();
  }
  Drain(loop, call, body, n, 0);
  if (done_.load(std::memory_order_acquire) == n) return;
  std::unique_lock<std::mutex> lock(mu_);
  done_cv_.wait(lock, [&] { return done_.load(std::memory_order_acquire) == n; });
}

void ThreadPool::Work(int t) {
  using Clock = std::chrono::steady_clock;
  uint64_t seen = 0;
  while (true) {
    if (spin_us_ > 0) {
      const Clock::time_point until = Clock::now() + std::chrono::microseconds(spin_us_);
      for (int k = 0; published_.load(std::memory_order_acquire) == seen; ++k) {
        if ((k & 63) == 63 && Clock::now() >= until) break;
#if defined(__x86_64__) || defined(__i386__)
        __builtin_ia32_pause();
#else
        std::this_thread::yield();
#endif
      }
    }
    std::unique_lock<std::mutex> lock(mu_);
    wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    const Trampoline call = call_;
    void* const body = body_;
    const size_t n = n_;
    lock.unlock();
    Drain(uint32_t(seen), call, body, n, t);
  }
}

}  // namespace vtim
