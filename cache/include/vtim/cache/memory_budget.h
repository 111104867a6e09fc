// MemoryBudget: the bytes a server may use for what its callers ask of it (the tile
// caches, open sessions, a step's soil regions), counted up front so that a request
// that would pass the budget is refused before any work, naming the budget, instead
// of growing the process until the machine swaps or kills it.
//
// What is counted is an estimate of the memory each thing holds (the constants
// below, measured on the CPU backend), not an allocator's count.
// Thread safety: all methods may be called from any thread (atomic counts).
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "vtim/base/status.h"

namespace vtim {

// Bytes a soil node of a step's region costs while the step runs: its gathered copy,
// the stepped copy, the stress and scratch of the stages (the CPU backend).
constexpr uint64_t kRegionBytesPerNode = 128;
// Bytes a tire element of an open session holds (its state and activity), and a
// session's own bookkeeping.
constexpr uint64_t kSessionBytesPerElement = 20;
constexpr uint64_t kSessionBytes = 4096;

class MemoryBudget {
 public:
  // total: bytes; 0 = DefaultBytes().
  explicit MemoryBudget(uint64_t total = 0);
  MemoryBudget(const MemoryBudget&) = delete;
  MemoryBudget& operator=(const MemoryBudget&) = delete;

  // Half the machine's physical memory (at least 256 MiB).
  static uint64_t DefaultBytes();

  // Counts `bytes` for `what` ("ApplyLoads' soil regions (1.8e7 nodes)"), or
  // ResourceExhausted "WHAT needs N MiB, more than the M MiB left of the server's
  // memory budget of B MiB (--memory-budget-mb)" and counts nothing.
  Status Reserve(uint64_t bytes, const std::string& what);
  void Release(uint64_t bytes);

  uint64_t total() const { return total_; }
  uint64_t used() const { return used_.load(std::memory_order_relaxed); }

 private:
  const uint64_t total_;
  std::atomic<uint64_t> used_{0};
};

// Bytes reserved in a budget for as long as this object lives (move-only).
class MemoryReservation {
 public:
  MemoryReservation() = default;
  MemoryReservation(MemoryBudget* budget, uint64_t bytes) : budget_(budget), bytes_(bytes) {}
  MemoryReservation(MemoryReservation&& o) noexcept : budget_(o.budget_), bytes_(o.bytes_) { o.budget_ = nullptr; }
  MemoryReservation& operator=(MemoryReservation&& o) noexcept {
    if (this != &o) {
      Reset();
      budget_ = o.budget_;
      bytes_ = o.bytes_;
      o.budget_ = nullptr;
    }
    return *this;
  }
  ~MemoryReservation() { Reset(); }
  void Reset() {
    if (budget_) budget_->Release(bytes_);
    budget_ = nullptr;
  }

 private:
  MemoryBudget* budget_ = nullptr;
  uint64_t bytes_ = 0;
};

// "12.3 MiB" style text of a byte count.
std::string MebibyteText(uint64_t bytes);

}  // namespace vtim
