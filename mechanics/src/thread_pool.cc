#include "vtim/mechanics/thread_pool.h"

#include <limits>

namespace vtim {

ThreadPool::ThreadPool(int threads) {
  if (threads <= 0) threads = int(std::max(1u, std::thread::hardware_concurrency()));
  for (int t = 1; t < threads; ++t) workers_.emplace_back([this, t] { Work(t); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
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
  uint64_t seen = 0;
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    const Trampoline call = call_;
    void* const body = body_;
    const size_t n = n_;
    lock.unlock();
    Drain(uint32_t(seen), call, body, n, t);
    lock.lock();
  }
}

}  // namespace vtim
