// Sessions: the vehicles stepping on the server. Each has an id, a terrain, its
// wheels' tires and their per-element memory, and a deadline that moves with every
// call; the reaper closes sessions whose deadline passed (their effect on the soil
// stays). Each session also counts its steps and the energy they spent, and the table
// hands a record of it to a sink (the store's session table): when it closes or
// expires, and on Persist() (at checkpoints) while it is open and has changed.
//
// Thread-safe: mu_ guards the table, the counters and the records waiting to be
// written; write_mu_ orders the writes, so a newer record is never overwritten by an
// older one (taken before mu_). A session's own mutex orders its steps.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/cache/memory_budget.h"
#include "vtim/db/session_record.h"
#include "vtim/mechanics/tire.h"

namespace vtim {

struct Session {
  std::string id, name;
  // The token that opened it (TokenAuthProcessor::kTokenProperty; empty on a server
  // without tokens): only that token may step or close it.
  std::string owner;
  uint32_t terrain = 0;
  double origin_x = 0, origin_y = 0, z_reference = 0;  // the terrain's local frame
  std::vector<TireParameters> tires;
  std::mutex step_mu;  // one step of this session at a time
  std::vector<std::vector<TireElementState>> elements;  // GUARDED_BY(step_mu)
  // Numbered steps (StepWheels' and ApplyLoads' `sequence`): the last one applied,
  // which call it was, and its answer (serialized), sent again when it is retried.
  uint64_t last_sequence = 0;  // GUARDED_BY(step_mu)
  bool last_was_loads = false;  // GUARDED_BY(step_mu)
  std::string last_answer;      // GUARDED_BY(step_mu)
  size_t last_request = 0;      // a hash of its request's bytes; GUARDED_BY(step_mu)
  std::chrono::steady_clock::duration idle_timeout;
  std::chrono::steady_clock::time_point deadline;  // GUARDED_BY(SessionTable::mu_)
  SessionRecord record;                            // GUARDED_BY(SessionTable::mu_)
  bool unwritten = true;  // record changed since last written; GUARDED_BY(SessionTable::mu_)
  // Its share of the server's memory budget, given back when the session is gone.
  MemoryReservation memory;
};

// Writes records (all or none); the server passes the store's RecordSessions.
using SessionSink = std::function<Status(const std::vector<SessionRecord>&)>;

class SessionTable {
 public:
  static constexpr size_t kDefaultMaxSessions = 256;
  static constexpr size_t kMaxWheels = 64;
  // Tire elements of a session's wheels together (each wheel at most 200,000).
  static constexpr int64_t kMaxElements = 1000000;

  // `sink` may be empty: nothing is recorded.
  explicit SessionTable(SessionSink sink = nullptr);
  ~SessionTable();  // stops the reaper; call CloseAll() and Persist() before to keep the records

  // REQUIRES: before the first Open(); max >= 1.
  void SetMaxSessions(size_t max) { max_sessions_ = max; }
  // Opens a session; ResourceExhausted beyond the session limit.
  // origin_x, origin_y, z_reference: the terrain's local frame.
  // owner: the token that opens it (Session::owner), set before anyone can see it.
  StatusOr<std::shared_ptr<Session>> Open(std::string name, uint32_t terrain, double origin_x, double origin_y,
                                          double z_reference, std::vector<TireParameters> tires, double idle_timeout_s,
                                          std::string owner = "");
  // The session, its deadline moved on; NotFound for an unknown or expired id.
  StatusOr<std::shared_ptr<Session>> Touch(const std::string& id);
  // Counts one applied step of the session and the energy (J) it spent; a step that
  // ends after its session closed still counts in the closed record.
  void CountStep(const std::shared_ptr<Session>& session, double energy);
  // Closes the session and writes its record (a failed write is tried again at the
  // next Persist()). NotFound for an unknown id.
  Status Close(const std::string& id);
  // Closes every open session with `reason` (the server stopping).
  void CloseAll(const std::string& reason);
  // Writes every record not yet written: closed and expired sessions, and open
  // sessions whose counts changed. On failure they stay to be written next time.
  Status Persist();
  size_t size() const;

 private:
  void Reap();
  void CloseLocked(const std::shared_ptr<Session>& s, const std::string& reason);  // REQUIRES: mu_ held

  SessionSink sink_;
  std::mutex write_mu_;  // held across a whole Persist(), before mu_
  mutable std::mutex mu_;
  std::condition_variable stop_cv_;
  bool stopping_ = false;
  std::map<std::string, std::shared_ptr<Session>> sessions_;  // GUARDED_BY(mu_)
  std::vector<std::shared_ptr<Session>> closed_;  // closed, record not yet written; GUARDED_BY(mu_)
  uint64_t counter_ = 0;
  size_t max_sessions_ = kDefaultMaxSessions;
  std::thread reaper_;
};

// The present UTC time as "2026-12-12T13:22:02Z".
std::string UtcNow();

}  // namespace vtim
