#include "sessions.h"

#include "vtim/base/quote.h"

#include <algorithm>
#include <ctime>
#include <iostream>
#include <random>
#include <sstream>

namespace vtim {

std::string UtcNow() {
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof(text), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

SessionTable::SessionTable(SessionSink sink) : sink_(std::move(sink)), reaper_([this] { Reap(); }) {}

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
                                                       std::vector<TireParameters> tires, double idle_timeout_s,
                                                       std::string owner) {
  auto s = std::make_shared<Session>();
  s->name = std::move(name);
  s->owner = std::move(owner);
  s->terrain = terrain;
  s->origin_x = origin_x;
  s->origin_y = origin_y;
  s->z_reference = z_reference;
  for (const TireParameters& t : tires) s->elements.emplace_back(size_t(t.element_count()));
  s->tires = std::move(tires);
  s->idle_timeout = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(idle_timeout_s));
  std::lock_guard<std::mutex> lock(mu_);
  if (sessions_.size() >= max_sessions_) {
    return Status::ResourceExhausted("the server holds " + std::to_string(max_sessions_) +
                                     " sessions, its limit (--max-sessions); close one first");
  }
  static std::mt19937_64 rng{std::random_device{}()};
  std::ostringstream id;
  id << std::hex << rng() << "-" << ++counter_;
  s->id = id.str();
  s->deadline = std::chrono::steady_clock::now() + s->idle_timeout;
  s->record.id = s->id;
  s->record.terrain = terrain;
  s->record.client_name = s->name;
  s->record.opened_utc = UtcNow();
  s->record.wheels = int32_t(s->tires.size());
  sessions_[s->id] = s;
  return s;
}

StatusOr<std::shared_ptr<Session>> SessionTable::Touch(const std::string& id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = sessions_.find(id);
  if (it == sessions_.end()) return Status::NotFound("session: no open session " + QuoteUserText(id) + " (closed or expired)");
  it->second->deadline = std::chrono::steady_clock::now() + it->second->idle_timeout;
  return it->second;
}

void SessionTable::CountStep(const std::shared_ptr<Session>& session, double energy) {
  std::lock_guard<std::mutex> lock(mu_);
  ++session->record.steps;
  session->record.energy += energy;
  // Closed and its record written (or being written) already: write it again.
  if (!session->record.closed_utc.empty() && !session->unwritten) closed_.push_back(session);
  session->unwritten = true;
}

void SessionTable::CloseLocked(const std::shared_ptr<Session>& s, const std::string& reason) {
  s->record.closed_utc = UtcNow();
  s->record.end_reason = reason;
  s->unwritten = true;
  closed_.push_back(s);
}

Status SessionTable::Close(const std::string& id) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = sessions_.find(id);
    if (it == sessions_.end()) return Status::NotFound("session: no open session " + QuoteUserText(id));
    CloseLocked(it->second, "closed");
    sessions_.erase(it);
  }
  Status s = Persist();
  if (!s.ok()) std::cerr << "vtim-server: recording session " << id << " failed: " << s.ToString() << std::endl;
  return Status::Ok();
}

void SessionTable::CloseAll(const std::string& reason) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [id, s] : sessions_) CloseLocked(s, reason);
  sessions_.clear();
}

Status SessionTable::Persist() {
  if (!sink_) return Status::Ok();
  std::lock_guard<std::mutex> write(write_mu_);
  std::vector<std::shared_ptr<Session>> taken;
  std::vector<SessionRecord> records;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& [id, s] : sessions_) {
      if (s->unwritten) taken.push_back(s);
    }
    taken.insert(taken.end(), closed_.begin(), closed_.end());
    closed_.clear();
    for (const auto& s : taken) {
      records.push_back(s->record);
      s->unwritten = false;
    }
  }
  if (records.empty()) return Status::Ok();
  Status written = sink_(records);
  if (!written.ok()) {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& s : taken) {
      s->unwritten = true;
      const bool queued = std::find(closed_.begin(), closed_.end(), s) != closed_.end();
      if (!s->record.closed_utc.empty() && !queued) closed_.push_back(s);
    }
  }
  return written;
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
    bool expired = false;
    for (auto it = sessions_.begin(); it != sessions_.end();) {
      if (it->second->deadline < now) {
        CloseLocked(it->second, "expired");
        it = sessions_.erase(it);
        expired = true;
      } else {
        ++it;
      }
    }
    if (expired) {
      lock.unlock();  // Persist takes write_mu_ before mu_
      Status s = Persist();
      if (!s.ok()) std::cerr << "vtim-server: recording expired sessions failed: " << s.ToString() << std::endl;
      lock.lock();
    }
  }
}

}  // namespace vtim
