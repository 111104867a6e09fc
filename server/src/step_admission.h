// StepAdmission: the bound on steps in flight (StepWheels calls, StreamWheels
// messages and ApplyLoads calls running or waiting for the engine's step lock).
// Steps are applied one at a time, so every step beyond the bound would only wait
// longer and make every simulator slower; instead it is refused at once
// (RESOURCE_EXHAUSTED) and the client may retry.
//
// Thread-safe: atomics only; Enter() never blocks.
#pragma once

#include <atomic>
#include <cstdint>

namespace vtim {

class StepAdmission {
 public:
  // REQUIRES: limit >= 1.
  explicit StepAdmission(uint32_t limit) : limit_(limit) {}

  // Held for the length of one step; admitted() is false when the bound was reached.
  class Ticket {
   public:
    Ticket(Ticket&& o) noexcept : owner_(o.owner_) { o.owner_ = nullptr; }
    Ticket(const Ticket&) = delete;
    Ticket& operator=(const Ticket&) = delete;
    ~Ticket() {
      if (owner_) owner_->in_flight_.fetch_sub(1, std::memory_order_acq_rel);
    }
    bool admitted() const { return owner_ != nullptr; }

   private:
    friend class StepAdmission;
    explicit Ticket(StepAdmission* owner) : owner_(owner) {}
    StepAdmission* owner_;
  };

  Ticket Enter() {
    if (in_flight_.fetch_add(1, std::memory_order_acq_rel) >= limit_) {
      in_flight_.fetch_sub(1, std::memory_order_acq_rel);
      refused_.fetch_add(1, std::memory_order_relaxed);
      return Ticket(nullptr);
    }
    return Ticket(this);
  }

  uint32_t limit() const { return limit_; }
  uint32_t in_flight() const { return in_flight_.load(std::memory_order_acquire); }
  uint64_t refused() const { return refused_.load(std::memory_order_relaxed); }

 private:
  const uint32_t limit_;
  std::atomic<uint32_t> in_flight_{0};
  std::atomic<uint64_t> refused_{0};
};

}  // namespace vtim
