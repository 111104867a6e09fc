// SessionRecord: what the store keeps of one server session (table `session`, schema
// version 4): who stepped on which terrain, when, how much. The server writes a record
// when a session closes or expires, at checkpoints while it is open, and when the
// server stops; tools read them back (vtim-inspect summary). Plain data.
#pragma once

#include <cstdint>
#include <string>

namespace vtim {

struct SessionRecord {
  std::string id;           // the API's session id, e.g. "9c179dabe83a34bd-1"; the primary key
  uint32_t terrain = 0;     // terrain.id
  std::string client_name;  // OpenSessionRequest.name, at most 128 characters
  std::string opened_utc;   // "2026-12-12T13:22:02Z"
  std::string closed_utc;   // empty while the session is open
  std::string end_reason;   // "closed", "expired" or "server stopped"; empty while open
  int64_t steps = 0;        // steps applied for the session (StepWheels, stream messages, ApplyLoads)
  int32_t wheels = 0;       // wheels the session opened with
  double energy = 0;        // J the session's steps spent on the soil (vertical + horizontal)
};

}  // namespace vtim
