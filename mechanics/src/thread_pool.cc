#include "vtim/mechanics/thread_pool.h"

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

void ThreadPool::Drain(int t) {
  for (size_t i = next_++; i < n_; i = next_++) call_(body_, i, t);
}

void ThreadPool::Run(size_t n, Trampoline call, void* body) {
  if (n == 0) return;
  std::lock_guard<std::mutex> one(call_mu_);
  if (workers_.empty() || n == 1) {
    for (size_t i = 0; i < n; ++i) call(body, i, 0);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    call_ = call;
    body_ = body;
    n_ = n;
    next_.store(0);
    running_ = int(workers_.size());
    ++generation_;
  }
  wake_.notify_all();
  Drain(0);
  std::unique_lock<std::mutex> lock(mu_);
  idle_.wait(lock, [this] { return running_ == 0; });
  call_ = nullptr;
  body_ = nullptr;
}

void ThreadPool::Work(int t) {
  uint64_t seen = 0;
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    lock.unlock();
    Drain(t);
    lock.lock();
    if (--running_ == 0) idle_.notify_one();
  }
}

}  // namespace vtim
