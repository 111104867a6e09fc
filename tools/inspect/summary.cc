#include "summary.h"

#include <algorithm>
#include <cstdio>
#include <iomanip>

namespace vtim::inspect {
namespace {

std::string G(double v, int digits = 6) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*g", digits, v);
  return text;
}

}  // namespace

Status Summarize(const SoilView& view, SoilSummary* out) {
  *out = SoilSummary();
  const int32_t C = view.columns_per_tile();
  const double s = view.spacing(), area = s * s;
  const std::vector<double>& h0 = view.terrain().layer_thickness;
  double rut_sum = 0, weighted_density = 0;
  Status status = view.ForEachTile([&](const SoilTile& tile) -> Status {
    ++out->tiles;
    for (int32_t j = 0; j < C; ++j) {
      for (int32_t i = 0; i < C; ++i) {
        const int32_t I = tile.key.tx * C + i, J = tile.key.ty * C + j;
        if (I >= view.columns_x() || J >= view.columns_y()) continue;  // stored, never stepped
        const size_t c = size_t(j) * size_t(C) + size_t(i);
        const ColumnValues v = DeriveColumn(tile, c, h0);
        out->vertical_energy += v.vertical_energy;
        out->horizontal_energy += v.horizontal_energy;
        out->displaced_volume += v.sinkage * area;
        out->berm_volume += v.berm * area;
        out->removed_volume += v.removed * area;
        const SoilNode* n = tile.nodes.data() + c * size_t(tile.layers);
        for (int32_t k = 0; k < tile.layers; ++k) {
          if (!(n[k].density > n[k].initial_density)) continue;
          const double h = h0[size_t(k)] * (double(n[k].initial_density) / double(n[k].density));
          const double rise = double(n[k].density) - double(n[k].initial_density);
          ++out->compacted_nodes;
          out->compacted_volume += h * area;
          weighted_density += rise * h * area;
          out->mass_change += rise * h * area;
        }
        if (!v.touched) continue;
        ++out->touched_columns;
        const double rut = std::max(0.0, -v.change);
        rut_sum += rut;
        if (rut > out->max_rut) {
          out->max_rut = rut;
          out->max_rut_x = view.WorldX((I + 0.5) * s);
          out->max_rut_y = view.WorldY((J + 0.5) * s);
        }
        TouchedBox& b = out->touched;
        if (!b.valid) {
          b = TouchedBox{true, I, J, I, J};
        } else {
          b.i0 = std::min(b.i0, I);
          b.j0 = std::min(b.j0, J);
          b.i1 = std::max(b.i1, I);
          b.j1 = std::max(b.j1, J);
        }
      }
    }
    return Status::Ok();
  });
  VTIM_RETURN_IF_ERROR(status);
  out->touched_area = double(out->touched_columns) * area;
  if (out->touched_columns > 0) out->mean_rut = rut_sum / double(out->touched_columns);
  if (out->compacted_volume > 0) out->mean_density_change = weighted_density / out->compacted_volume;
  return Status::Ok();
}

Status PrintTerrainSummary(const SoilView& view, std::ostream& out) {
  const TerrainInfo& t = view.terrain();
  std::vector<SnapshotInfo> snapshots;
  VTIM_RETURN_IF_ERROR(view.store()->ListSnapshots(t.grid.terrain, &snapshots));
  std::vector<SessionRecord> sessions;
  VTIM_RETURN_IF_ERROR(view.store()->ListSessions(t.grid.terrain, &sessions));
  SoilSummary s;
  VTIM_RETURN_IF_ERROR(Summarize(view, &s));
  const double sp = view.spacing();
  out << "terrain '" << t.name << "' (" << t.crs << "): " << G(t.grid.width()) << " m x " << G(t.grid.height())
      << " m, " << view.ExtentText() << "; soil columns " << G(sp) << " m, " << view.layers() << " layers to "
      << G(t.soil_depth()) << " m\n";
  out << "  snapshots:";
  for (size_t k = 0; k < snapshots.size(); ++k) {
    out << (k ? ", " : " ") << snapshots[k].name << " (version " << snapshots[k].version << ", "
        << snapshots[k].created_utc << ")";
  }
  out << "\n";
  out << "  state: " << view.state_name() << " (soil version " << view.version() << "), " << s.tiles
      << " soil tiles with state\n";
  out << "  touched area: " << G(s.touched_area) << " m^2 (" << s.touched_columns << " columns)";
  if (s.touched.valid) {
    out << ", x in [" << G(view.WorldX(s.touched.i0 * sp), 10) << ", " << G(view.WorldX((s.touched.i1 + 1) * sp), 10)
        << "], y in [" << G(view.WorldY(s.touched.j0 * sp), 10) << ", " << G(view.WorldY((s.touched.j1 + 1) * sp), 10)
        << "]";
  }
  out << "\n";
  out << "  rut depth: max " << G(s.max_rut) << " m";
  if (s.max_rut > 0) out << " at (" << G(s.max_rut_x, 10) << ", " << G(s.max_rut_y, 10) << ")";
  out << ", mean " << G(s.mean_rut) << " m over the touched columns\n";
  out << "  displaced volume: " << G(s.displaced_volume) << " m^3 (compaction sinkage x column area)\n";
  out << "  berm volume: " << G(s.berm_volume) << " m^3; bulldozed out of ruts: " << G(s.removed_volume) << " m^3\n";
  out << "  compacted soil: " << G(s.compacted_volume) << " m^3 in " << s.compacted_nodes << " nodes, density change "
      << G(s.mean_density_change) << " kg/m^3 (volume-weighted mean), mass change " << G(s.mass_change) << " kg\n";
  out << "  energy spent: " << G(s.vertical_energy + s.horizontal_energy) << " J (compaction " << G(s.vertical_energy)
      << " J, shear and bulldozing " << G(s.horizontal_energy) << " J)\n";
  if (view.store()->schema_version() < 4) {
    out << "  sessions: none recorded (schema version " << view.store()->schema_version() << ")\n";
    return Status::Ok();
  }
  double energy = 0;
  int64_t steps = 0;
  for (const SessionRecord& r : sessions) {
    energy += r.energy;
    steps += r.steps;
  }
  out << "  sessions: " << sessions.size() << " recorded, " << steps << " steps, " << G(energy) << " J\n";
  for (const SessionRecord& r : sessions) {
    out << "    session " << r.id << " '" << r.client_name << "': opened " << r.opened_utc << ", "
        << (r.closed_utc.empty() ? std::string("open") : r.end_reason + " " + r.closed_utc) << ", " << r.wheels
        << " wheels, " << r.steps << " steps, " << G(r.energy) << " J\n";
  }
  return Status::Ok();
}

}  // namespace vtim::inspect
