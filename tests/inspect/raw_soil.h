// An independent reader of a terrain database's soil state for the tests: raw SQLite
// and the byte layout of docs/STORE.md ("Soil-tile body"), no vtim code, so what
// vtim-inspect reports can be checked against it.
#pragma once

#include <sqlite3.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

namespace vtim::testing {

struct RawColumn {
  int I = 0, J = 0;                // terrain column
  double x = 0, y = 0;             // world centre, m
  double sinkage = 0, change = 0;  // m
  float removed = 0, berm = 0, horizontal_energy = 0;
  double vertical_energy = 0;  // J, sum over the nodes
  bool touched = false;
  std::vector<float> density, initial;  // per layer, top first
};

struct RawState {
  double spacing = 0, origin_x = 0, origin_y = 0;
  int columns_per_tile = 0;
  std::vector<double> h0;
  std::vector<RawColumn> columns;  // every terrain column of the tiles with state
  int tiles = 0;

  // The column of the lowest change in height (a copy; empty when there is none).
  RawColumn Deepest() const {
    const RawColumn* best = nullptr;
    for (const RawColumn& c : columns) {
      if (!best || c.change < best->change) best = &c;
    }
    return best ? *best : RawColumn();
  }
  const RawColumn* At(int I, int J) const {
    for (const RawColumn& c : columns) {
      if (c.I == I && c.J == J) return &c;
    }
    return nullptr;
  }
};

inline std::string Scalar(sqlite3* db, const std::string& sql) {
  sqlite3_stmt* st = nullptr;
  std::string out;
  if (sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr) == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW) {
    const unsigned char* t = sqlite3_column_text(st, 0);
    out = t ? reinterpret_cast<const char*>(t) : "";
  }
  sqlite3_finalize(st);
  return out;
}

// The soil state of terrain `name` at the snapshot `snapshot` ("" = the present state).
inline RawState ReadRawState(const std::string& path, const std::string& name, const std::string& snapshot = "") {
  RawState r;
  sqlite3* db = nullptr;
  sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr);
  const std::string id = Scalar(db, "SELECT id FROM terrain WHERE name = '" + name + "'");
  const std::string version =
      snapshot.empty()
          ? Scalar(db, "SELECT soil_version FROM terrain WHERE id = " + id)
          : Scalar(db, "SELECT version FROM snapshot WHERE terrain_id = " + id + " AND name = '" + snapshot + "'");
  r.spacing = std::stod(Scalar(db, "SELECT spacing FROM soil_grid WHERE terrain_id = " + id));
  r.columns_per_tile = std::stoi(Scalar(db, "SELECT columns_per_tile FROM soil_grid WHERE terrain_id = " + id));
  r.origin_x = std::stod(Scalar(db, "SELECT origin_x FROM terrain WHERE id = " + id));
  r.origin_y = std::stod(Scalar(db, "SELECT origin_y FROM terrain WHERE id = " + id));
  const double width = std::stod(Scalar(db, "SELECT (nodes_x - 1) * spacing FROM terrain WHERE id = " + id));
  const double height = std::stod(Scalar(db, "SELECT (nodes_y - 1) * spacing FROM terrain WHERE id = " + id));
  const int columns_x = int(std::ceil(width / r.spacing)), columns_y = int(std::ceil(height / r.spacing));
  {
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db, ("SELECT thickness FROM soil_layer WHERE terrain_id = " + id + " ORDER BY layer").c_str(),
                       -1, &st, nullptr);
    while (sqlite3_step(st) == SQLITE_ROW) r.h0.push_back(sqlite3_column_double(st, 0));
    sqlite3_finalize(st);
  }
  const std::string sql =
      "SELECT tx, ty, payload FROM soil_tile o WHERE terrain_id = " + id +
      " AND payload IS NOT NULL AND version = (SELECT max(version) FROM soil_tile i WHERE i.terrain_id = " + id +
      " AND i.tx = o.tx AND i.ty = o.ty AND i.version <= " + version + ")";
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, sql.c_str(), -1, &st, nullptr);
  const int C = r.columns_per_tile, L = int(r.h0.size()), n = C * C;
  const size_t columns = 32 + ((size_t(n) + 3) & ~size_t(3)), nodes = columns + 20 * size_t(n);  // format 2: 20-byte columns
  while (sqlite3_step(st) == SQLITE_ROW) {
    ++r.tiles;
    const int tx = sqlite3_column_int(st, 0), ty = sqlite3_column_int(st, 1);
    const char* blob = static_cast<const char*>(sqlite3_column_blob(st, 2));
    auto f32 = [&](size_t offset) {
      float v;
      std::memcpy(&v, blob + offset, 4);
      return v;
    };
    for (int j = 0; j < C; ++j) {
      for (int i = 0; i < C; ++i) {
        RawColumn c;
        c.I = tx * C + i;
        c.J = ty * C + j;
        if (c.I >= columns_x || c.J >= columns_y) continue;
        c.x = r.origin_x + (c.I + 0.5) * r.spacing;
        c.y = r.origin_y + (c.J + 0.5) * r.spacing;
        const size_t k = size_t(j) * size_t(C) + size_t(i);
        c.removed = f32(columns + 20 * k);
        c.berm = f32(columns + 20 * k + 4);
        c.horizontal_energy = f32(columns + 20 * k + 12);
        c.touched = c.removed != 0 || c.berm != 0 || c.horizontal_energy != 0;
        for (int l = 0; l < L; ++l) {
          const size_t node = nodes + 32 * (k * size_t(L) + size_t(l));
          const float density = f32(node), initial = f32(node + 4), energy = f32(node + 20);
          c.density.push_back(density);
          c.initial.push_back(initial);
          c.sinkage += r.h0[size_t(l)] * (1.0 - double(initial) / double(density));
          c.vertical_energy += energy;
          c.touched = c.touched || density != initial || energy != 0;
        }
        c.change = c.berm - c.removed - c.sinkage;
        r.columns.push_back(std::move(c));
      }
    }
  }
  sqlite3_finalize(st);
  sqlite3_close(db);
  return r;
}

}  // namespace vtim::testing
