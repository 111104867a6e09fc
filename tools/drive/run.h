// One drive: checks the options against the vehicle and the terrain, places the
// vehicle, opens a session and steps it (client dynamics, server forces) until the
// route, --duration or --distance ends it; then closes the session.
// Errors: InvalidArgument or NotFound for the command line (the option and its bound
// are named), IOError for the server ("Call: GRPC_CODE: message") and for the log.
// Thread safety: one Run per thread; several processes drive one server each with its
// own session.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

#include "geometry.h"
#include "options.h"
#include "vtim/base/status.h"

namespace vtim::drive {

struct RunSummary {
  std::string vehicle, session, backend;
  // Several servers on one terrain: the server the session ended on, where steps
  // moved it to the owner of its ground (how often in `moves`), else empty.
  std::string moved_to;
  int moves = 0;
  size_t wheels = 0;
  double mass = 0;             // kg
  std::string ended_by;        // "the path's end", "--duration", "--distance", or the error
  int passes_done = 0, passes = 0;
  uint64_t steps = 0;
  uint64_t csv_rows = 0;
  double simulated_s = 0, wall_s = 0;
  double distance = 0;         // m, the CG's horizontal path
  double max_sinkage = 0;      // m
  int max_sinkage_wheel = 0;   // 1-based
  double soil_energy = 0;      // J, summed over steps and wheels
  double max_cross_track = 0;  // m, the CG's largest distance from the path
  Vec3 end_position;           // CG, world m
  double end_heading = 0;      // rad
};

// Drives once. Progress lines go to `progress` (null: none); the summary is filled
// also when the drive fails part way.
Status Run(const DriveOptions& options, std::FILE* progress, RunSummary* summary);

// Asks a Run in progress to end after its present step (it then closes its session
// and returns OK with ended_by "an interrupt"). Async-signal-safe: a signal handler may call it.
void RequestStop();

// The summary as printed at the end of a run.
void PrintSummary(const RunSummary& s, std::FILE* out);

}  // namespace vtim::drive
