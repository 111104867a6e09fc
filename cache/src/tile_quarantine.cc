#include "vtim/cache/tile_quarantine.h"

#include <iostream>

namespace vtim {
namespace {

std::string Describe(TileQuarantine::Kind kind, const TileKey& key, const std::string& terrain) {
  return std::string(TileQuarantine::KindName(kind)) + " tile (" + std::to_string(key.tx) + ", " +
         std::to_string(key.ty) + ") of terrain '" + terrain + "'";
}

}  // namespace

Status TileQuarantine::Add(Kind kind, const TileKey& key, const std::string& terrain, const Status& cause) {
  bool fresh = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto [it, added] = entries_.emplace(IdOf(kind, key), Entry{kind, key, terrain, cause.message()});
    fresh = added;
    count_.store(entries_.size(), std::memory_order_release);
  }
  if (fresh) {
    std::cerr << "vtim: quarantined " << Describe(kind, key, terrain) << ": " << cause.message()
              << "; it is no longer read or written, requests that need it fail with DATA_LOSS" << std::endl;
  }
  return Status::Corruption(cause.message() + " (" + Describe(kind, key, terrain) + " is quarantined)");
}

Status TileQuarantine::Check(Kind kind, const TileKey& key) const {
  if (count_.load(std::memory_order_acquire) == 0) return Status::Ok();
  std::lock_guard<std::mutex> lock(mu_);
  auto it = entries_.find(IdOf(kind, key));
  if (it == entries_.end()) return Status::Ok();
  return Status::Corruption(Describe(kind, key, it->second.terrain) + " is quarantined: " + it->second.reason);
}

void TileQuarantine::ReleaseSoil(uint32_t terrain) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto it = entries_.begin(); it != entries_.end();) {
    const Entry& e = it->second;
    it = (e.kind == Kind::kSoil && e.key.terrain == terrain) ? entries_.erase(it) : std::next(it);
  }
  count_.store(entries_.size(), std::memory_order_release);
}

std::vector<TileQuarantine::Entry> TileQuarantine::List() const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<Entry> out;
  for (const auto& [id, e] : entries_) out.push_back(e);
  return out;
}

}  // namespace vtim
