// Sessions: the vehicles stepping on the server. Each has an id, a terrain, its
// wheels' tires and their per-element memory, and a deadline that moves with every
// call; the reaper closes sessions whose deadline passed (their effect on the soil
// stays). Thread-safe: mu_ guards the table; a session's own mutex orders its steps.
#pragma once

#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/tire.h"

namespace vtim {

struct Session {
  std::string id, name;
  uint32_t terrain = 0;
  double origin_x = 0, origin_y = 0, z_reference = 0;  // the terrain's local frame
  std::vector<TireParameters> tires;
  std::mutex step_mu;  // one step of this session at a time
  std::vector<std::vector<TireElementState>> elements;  // GUARDED_BY(step_mu)
  std::chrono::steady_clock::duration idle_timeout;
  std::chrono::steady_clock::time_point deadline;  // GUARDED_BY(SessionTable::mu_)
};

class SessionTable {
 public:
  static constexpr size_t kMaxSessions = 256;
  static constexpr size_t kMaxWheels = 64;

  SessionTable();
  ~SessionTable();  // stops the reaper

  // Opens a session; ResourceExhausted beyond kMaxSessions.
  // origin_x, origin_y, z_reference: the terrain's local frame.
  StatusOr<std::shared_ptr<Session>> Open(std::string name, uint32_t terrain, double origin_x, double origin_y,
                                          double z_reference, std::vector<TireParameters> tires, double idle_timeout_s);
  // The session, its deadline moved on; NotFound for an unknown or expired id.
  StatusOr<std::shared_ptr<Session>> Touch(const std::string& id);
  Status Close(const std::string& id);
  size_t size() const;

 private:
  void Reap();

  mutable std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::map<std::string, std::shared_ptr<Session>> sessions_;  // GUARDED_BY(mu_)
  uint64_t counter_ = 0;
  std::thread reaper_;
};

}  // namespace vtim
