// Layers: the soil state read into rasters over a box of the terrain. A raster's
// pixel (i, j) has its centre at world (x0 + (i + 0.5) px, y0 + (j + 0.5) px), row 0
// the south row; a soil-column layer takes the value of the column whose square
// holds the pixel's centre (with px = the soil spacing and a box on column edges, one
// pixel is one column), columns of tiles without state count as undisturbed. The
// relief layer is the deformed surface's height: the undisturbed surface plus the
// change in height interpolated bilinearly between column centres, as the engine
// answers queries.
//
// Thread safety: none (the SoilView and SurfaceSampler are not).
#pragma once

#include <string>
#include <vector>

#include "args.h"
#include "soil_view.h"
#include "surface.h"

namespace vtim::inspect {

enum class Layer {
  kDz,       // change in height, m: berm - removed - sinkage (negative in a rut)
  kBerm,     // berm height, m: soil heaped on the column by bulldozing
  kDensity,  // density change at a depth, kg/m^3: density - initial density of that layer
  kEnergy,   // energy spent per area, J/m^2: the column's compaction, shear and bulldozing energy / s^2
  kRelief,   // deformed surface height, world z, m (maps shade it)
  kFilled,   // 1 where the ground was filled at import (a DEM's NODATA), 0 where measured
};

struct LayerSpec {
  Layer layer = Layer::kDz;
  double depth = 0;        // m below the undisturbed surface (kDensity)
  int32_t soil_layer = 0;  // the layer whose initial depth range holds `depth`
};

// --layer NAME (and --depth M for density); the error lists the names and the depth range.
StatusOr<LayerSpec> ParseLayer(const std::string& name, const std::string& depth, const TerrainInfo& terrain);
const char* LayerName(Layer layer);
const char* LayerUnit(Layer layer);

struct RasterGrid {
  double x0 = 0, y0 = 0;  // world m, south-west corner
  double px = 0;          // m per pixel
  int32_t nx = 0, ny = 0;
};

struct Raster {
  RasterGrid grid;
  std::vector<float> values;  // nx * ny, index j * nx + i, row 0 south
  float At(int32_t i, int32_t j) const { return values[size_t(j) * size_t(grid.nx) + size_t(i)]; }
};

// The columns whose state differs from their resting state, as a world box of their
// squares (valid = false when there are none).
struct TouchedBox {
  bool valid = false;
  int32_t i0 = 0, j0 = 0, i1 = 0, j1 = 0;  // terrain columns, inclusive
};
Status FindTouched(const SoilView& view, TouchedBox* out);

constexpr double kDefaultMargin = 1.0;         // m around the touched columns (default box)
constexpr int64_t kMaxRasterPixels = 1 << 24;  // 4096 x 4096
constexpr int32_t kMaxRasterSide = 16384;

// The raster grid of a command: --bbox (which must lie inside the extent) or the
// touched columns widened by kDefaultMargin and clamped to the extent; --px or the
// soil spacing. `--grid source` instead: the source's own grid, the served extent at
// the base-grid spacing, so that a DEM's pixels and its nodes coincide (not with
// --bbox or --px). FailedPrecondition when there is no box: nothing touched, no
// --bbox, no --grid.
StatusOr<RasterGrid> GridFor(const SoilView& view, const TouchedBox& touched, const Args& args);

// The layer's values on the grid.
Status ReadLayer(const SoilView& view, SurfaceSampler* surface, const LayerSpec& spec, const RasterGrid& grid,
                 Raster* out);

// Per-column change in height over the columns [i0, i0 + nx) x [j0, j0 + ny), clamped
// to the terrain's; and the bilinear change at a local point from it, as the engine.
struct ChangeWindow {
  int32_t i0 = 0, j0 = 0, nx = 0, ny = 0;
  double spacing = 0;
  int32_t columns_x = 0, columns_y = 0;  // the terrain's
  std::vector<double> change;
  double At(double lx, double ly) const;
};
Status ReadChangeWindow(const SoilView& view, double lx0, double ly0, double lx1, double ly1, ChangeWindow* out);

// The layered density of single columns, with the last few decoded tiles kept.
class ColumnReader {
 public:
  ColumnReader(const SoilView& view, SurfaceSampler* surface) : view_(view), surface_(surface) {}
  // Density and initial density (kg/m^3) of every layer of terrain column (I, J), top
  // first: the stored state, or the resting initial density where its tile has none.
  // REQUIRES: 0 <= I < columns_x, 0 <= J < columns_y.
  Status Density(int32_t I, int32_t J, std::vector<float>* density, std::vector<float>* initial);

 private:
  static constexpr size_t kMaxTiles = 8;
  const SoilView& view_;
  SurfaceSampler* surface_;
  std::vector<std::pair<std::pair<int32_t, int32_t>, SoilTile>> tiles_;  // most recent last
};

// The terrain column holding local coordinate x (clamped to the terrain's columns).
int32_t ColumnOf(double local, double spacing, int32_t columns);

}  // namespace vtim::inspect
