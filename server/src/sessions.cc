#include "sessions.h"

#include <random>
#include <sstream>

namespace vtim {

SessionTable::SessionTable() : reaper_([this] { Reap(); }) {}

SessionTable::~SessionTable() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  stop_cv_.notify_all();
  reaper_.join();
}

StatusOr<std::shared_ptr<Session>> SessionTable::Open(std::string name, uint32_t terrain, double origin_x,
                                                       double origin_y, double z_reference,
                                                       std::vector<TireParameters> tires, double idle_timeout_s) {
  auto s = std::make_shared<Session>();
  s->name = std::move(name);
  s->terrain = terrain;
  s->origin_x = origin_x;
  s->origin_y = origin_y;
  s->z_reference = z_reference;
  for (const TireParameters& t : tires) s->elements.emplace_back(size_t(t.element_count()));
  s->tires = std::move(tires);
  s->idle_timeout = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(idle_timeout_s));
  std::lock_guard<std::mutex> lock(mu_);
  if (sessions_.size() >= kMaxSessions) {
    return Status::ResourceExhausted("the server holds " + std::to_string(kMaxSessions) +
                                     " sessions, its limit; close one first");
  }
  static std::mt19937_64 rng{std::random_device{}()};
  std::ostringstream id;
  id << std::hex << rng() << "-" << ++counter_;
  s->id = id.str();
  s->deadline = std::chrono::steady_clock::now() + s->idle_timeout;
  sessions_[s->id] = s;
  return s;
}

StatusOr<std::shared_ptr<Session>> SessionTable::Touch(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return Status::NotFound("session: no open session '" + id + "' (closed or expired)");
  it->second->deadline = std::chrono::steady_clock::now() + it->second->idle_timeout;
  return it->second;
}

Status SessionTable::Close(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (sessions_.erase(id) == 0) return Status::NotFound("session: no open session '" + id + "'");
  return Status::Ok();
}

size_t SessionTable::size() const {
  std::lock_guard<std::mutex> lock(mu_);
  return sessions_.size();
}

void SessionTable::Reap() {
  std::unique_lock<std::mutex> lock(mu_);
  while (!stopping_) {
    stop_cv_.wait_for(lock, std::chrono::milliseconds(200));
    const auto now = std::chrono::steady_clock::now();
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      it = it->second->deadline < now ? sessions_.erase(it) : std::next(it);
    }
  }
}

}  // namespace vtim
