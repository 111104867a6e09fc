// RangeAllocator: hands out ranges [offset, offset + size) of an arena whose memory
// lives elsewhere (the device cache's NURBS patch arena). First fit; a freed range is
// merged with free neighbours, so the free list stays as short as the holes.
//
// Thread safety: none; the owner's lock guards it.
#pragma once

#include <cstdint>
#include <iterator>
#include <map>

namespace vtim {

class RangeAllocator {
 public:
  static constexpr uint64_t kNone = ~uint64_t(0);

  explicit RangeAllocator(uint64_t capacity = 0) { Reset(capacity); }

  void Reset(uint64_t capacity) {
    free_.clear();
    capacity_ = capacity;
    free_size_ = capacity;
    if (capacity > 0) free_[0] = capacity;
  }

  // The offset of a free range of `size` units, now taken; kNone if no hole is big
  // enough. A size of 0 takes nothing and returns 0.
  uint64_t Allocate(uint64_t size) {
    if (size == 0) return 0;
    for (auto it = free_.begin(); it != free_.end(); ++it) {
      if (it->second < size) continue;
      const uint64_t offset = it->first, left = it->second - size;
      free_.erase(it);
      if (left > 0) free_[offset + size] = left;
      free_size_ -= size;
      return offset;
    }
    return kNone;
  }

  // Gives back a range taken by Allocate (REQUIRES: exactly such a range).
  void Free(uint64_t offset, uint64_t size) {
    if (size == 0) return;
    free_size_ += size;
    auto next = free_.lower_bound(offset);
    if (next != free_.begin()) {
      auto prev = std::prev(next);
      if (prev->first + prev->second == offset) {  // merge with the hole before
        offset = prev->first;
        size += prev->second;
        free_.erase(prev);
      }
    }
    if (next != free_.end() && offset + size == next->first) {  // and the one after
      size += next->second;
      free_.erase(next);
    }
    free_[offset] = size;
  }

  // Adds [capacity, new_capacity) to the free space (the arena was enlarged).
  void Grow(uint64_t new_capacity) {
    if (new_capacity <= capacity_) return;
    const uint64_t old = capacity_;
    capacity_ = new_capacity;
    Free(old, new_capacity - old);
  }

  uint64_t capacity() const { return capacity_; }
  uint64_t free_units() const { return free_size_; }
  size_t holes() const { return free_.size(); }

 private:
  std::map<uint64_t, uint64_t> free_;  // offset -> size of each hole
  uint64_t capacity_ = 0;
  uint64_t free_size_ = 0;
};

}  // namespace vtim
