// The summary command: what the soil state of a terrain holds, as totals over its
// soil tiles (one pass, a tile at a time), and the sessions the server recorded.
// Thread safety: none.
#pragma once

#include <ostream>

#include "layers.h"
#include "soil_view.h"

namespace vtim::inspect {

struct SoilSummary {
  int64_t tiles = 0;                    // soil tiles with state
  int64_t touched_columns = 0;          // columns that differ from their resting state
  double touched_area = 0;              // m^2: touched columns x column area
  double max_rut = 0;                   // m: the deepest rut, max over columns of max(0, -change)
  double max_rut_x = 0, max_rut_y = 0;  // world m: that column's centre
  double mean_rut = 0;                  // m: max(0, -change) averaged over the touched columns
  double displaced_volume = 0;          // m^3: sum over columns of compaction sinkage x column area
  double berm_volume = 0;               // m^3: sum of berm x column area
  double removed_volume = 0;            // m^3: sum of removed x column area (bulldozed out of ruts)
  int64_t compacted_nodes = 0;          // nodes denser than their initial density
  double compacted_volume = 0;          // m^3: their present volume, sum of H x column area
  double mean_density_change = 0;       // kg/m^3: their density change, weighted by present volume
  double mass_change = 0;               // kg: sum of (rho - rho0) H A: how much more mass that volume holds now
  double vertical_energy = 0;           // J spent compacting (the nodes' energy)
  double horizontal_energy = 0;         // J spent shearing and bulldozing (the columns' energy)
  TouchedBox touched;
};

Status Summarize(const SoilView& view, SoilSummary* out);

// Writes the summary of one terrain at the view's state, with its snapshots and
// recorded sessions.
Status PrintTerrainSummary(const SoilView& view, std::ostream& out);

}  // namespace vtim::inspect
