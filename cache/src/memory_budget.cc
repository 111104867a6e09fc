#include "vtim/cache/memory_budget.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace vtim {

MemoryBudget::MemoryBudget(uint64_t total) : total_(total ? total : DefaultBytes()) {}

uint64_t MemoryBudget::DefaultBytes() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  const uint64_t physical = pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : (uint64_t(4) << 30);
  return std::max<uint64_t>(physical / 2, uint64_t(256) << 20);
}

Status MemoryBudget::Reserve(uint64_t bytes, const std::string& what) {
  uint64_t used = used_.load(std::memory_order_relaxed);
  do {
    if (bytes > total_ - std::min(used, total_)) {
      return Status::ResourceExhausted(what + " needs " + MebibyteText(bytes) + ", more than the " +
                                       MebibyteText(total_ - std::min(used, total_)) +
                                       " left of the server's memory budget of " + MebibyteText(total_) +
                                       " (--memory-budget-mb)");
    }
  } while (!used_.compare_exchange_weak(used, used + bytes, std::memory_order_relaxed));
  return Status::Ok();
}

void MemoryBudget::Release(uint64_t bytes) { used_.fetch_sub(bytes, std::memory_order_relaxed); }

std::string MebibyteText(uint64_t bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f MiB", double(bytes) / double(1 << 20));
  return buf;
}

}  // namespace vtim
