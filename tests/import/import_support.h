// Helpers of the importer tests: running the real vtim-import binary as a user
// runs it, writing small input files, and reading a stored terrain back.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <memory>
#include <string>

#include "support/commands.h"
#include "terrain_import.h"
#include "vtim/db/store.h"

namespace vtim::testing {

struct CommandResult {
  int code = -1;
  std::string output;  // stdout and stderr together
};

// Runs a shell command, returning its exit code and its output.
inline CommandResult Shell(const std::string& command) {
  auto [code, output] = RunCommand(command);
  return CommandResult{code, std::move(output)};
}

inline CommandResult Import(const std::string& args) { return Shell(std::string(VTIM_IMPORT_BIN) + " " + args); }

// An ESRI ASCII grid of f at pixel centres x0 + (c + 0.5) s, rows from the north.
inline void WriteAsc(const std::string& path, int cols, int rows, double x0, double y0, double s, double nodata,
                     const std::function<double(double, double)>& f) {
  std::ofstream out(path);
  out.precision(10);
  out << "ncols " << cols << "\nnrows " << rows << "\nxllcorner " << x0 << "\nyllcorner " << y0 << "\ncellsize " << s
      << "\nNODATA_value " << nodata << "\n";
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double x = x0 + (c + 0.5) * s, y = y0 + (rows - 0.5 - r) * s;
      out << f(x, y) << (c + 1 < cols ? " " : "\n");
    }
  }
}

// Read-only, as an inspector: the tests read what vtim-import wrote, and may run it
// again meanwhile (a writable store would hold the database's writer lock).
inline std::unique_ptr<Store> Open(const std::string& path) {
  StoreOptions o;
  o.read_only = true;
  StatusOr<std::unique_ptr<Store>> s = Store::Open(path, o);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

// A stored terrain's description and its layers, read back tile by tile.
struct StoredTerrain {
  TerrainInfo info;
  TerrainRasters rasters;
  bool ok = false;

  // World height of node (i, j).
  double NodeZ(int i, int j) const { return info.grid.z_reference + rasters.HeightAt(i, j); }
  // The node at world (x, y), which must lie on the grid (to 1e-6 spacings).
  bool NodeAt(double x, double y, int* i, int* j) const {
    const double fi = (x - info.grid.origin_x) / info.grid.spacing, fj = (y - info.grid.origin_y) / info.grid.spacing;
    *i = int(std::lround(fi));
    *j = int(std::lround(fj));
    return std::fabs(fi - *i) < 1e-6 && std::fabs(fj - *j) < 1e-6 && *i >= 0 && *j >= 0 &&
           *i < info.grid.nodes_x && *j < info.grid.nodes_y;
  }
  size_t Cell(int i, int j) const { return size_t(j) * info.grid.cells_x() + i; }
};

inline StoredTerrain LoadTerrain(const std::string& db, const std::string& name) {
  StoredTerrain t;
  std::unique_ptr<Store> store = Open(db);
  if (!store) return t;
  StatusOr<TerrainInfo> info = store->FindTerrain(name);
  EXPECT_TRUE(info.ok()) << info.status().ToString();
  if (!info.ok()) return t;
  t.info = *info;
  const Status s = tools::LoadRasters(store.get(), t.info, &t.rasters);
  EXPECT_TRUE(s.ok()) << s.ToString();
  t.ok = s.ok();
  return t;
}

}  // namespace vtim::testing
