#include "terrain_import.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "progress.h"

namespace vtim::tools {
namespace {

// Fills NODATA nodes from their valid 8-neighbours, one ring at a time, so that a
// hole is closed from its edges inwards. Returns how many nodes were filled.
size_t FillNodata(int nx, int ny, std::vector<double>* v, std::vector<uint8_t>* valid) {
  size_t filled = 0;
  std::vector<std::pair<size_t, double>> ring;
  while (true) {
    ring.clear();
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const size_t k = size_t(j) * nx + i;
        if ((*valid)[k]) continue;
        double sum = 0;
        int n = 0;
        for (int dj = -1; dj <= 1; ++dj) {
          for (int di = -1; di <= 1; ++di) {
            const int a = i + di, b = j + dj;
            if (a < 0 || b < 0 || a >= nx || b >= ny) continue;
            const size_t q = size_t(b) * nx + a;
            if ((*valid)[q]) {
              sum += (*v)[q];
              ++n;
            }
          }
        }
        if (n > 0) ring.emplace_back(k, sum / n);
      }
    }
    if (ring.empty()) return filled;
    for (const auto& [k, value] : ring) {
      (*v)[k] = value;
      (*valid)[k] = 1;
    }
    filled += ring.size();
  }
}

std::string Pixel(const Raster& r, int col, int row) {
  return r.path + ": pixel (column " + std::to_string(col) + ", row " + std::to_string(row) + ")";
}

}  // namespace

StatusOr<TerrainRasters> RastersFromDem(const Raster& dem, TerrainInfo* info, std::string* report,
                                        NodataPolicy nodata) {
  for (double t : dem.transform) {
    if (!std::isfinite(t)) {
      return Status::InvalidArgument(dem.path + ": the raster's origin or pixel size is not finite (" +
                                     std::to_string(dem.transform[0]) + ", " + std::to_string(dem.transform[3]) +
                                     "; " + std::to_string(dem.transform[1]) + " x " +
                                     std::to_string(-dem.transform[5]) + ")");
    }
  }
  const double dx = dem.transform[1], dy = -dem.transform[5];
  if (!(dx > 0 && dy > 0) || std::fabs(dx - dy) > 1e-6 * dx) {
    return Status::InvalidArgument(dem.path + ": pixels are " + std::to_string(dx) + " x " + std::to_string(dy) +
                                   " m; the base grid needs square pixels (resample with gdalwarp -tr)");
  }
  if (dem.width < 2 || dem.height < 2) return Status::InvalidArgument(dem.path + ": needs at least 2 x 2 pixels");
  const int nx = dem.width, ny = dem.height;
  std::vector<double> v(size_t(nx) * ny);
  std::vector<uint8_t> valid(v.size());
  double sum = 0;
  size_t count = 0;
  for (int j = 0; j < ny; ++j) {
    const int row = ny - 1 - j;  // node rows go north, raster rows south
    for (int i = 0; i < nx; ++i) {
      const double z = dem.At(i, row);
      const size_t k = size_t(j) * nx + i;
      if (dem.IsNodata(z)) continue;
      if (std::fabs(z) > 1e5) {
        return Status::InvalidArgument(Pixel(dem, i, row) + ": height " + std::to_string(z) +
                                       " m is beyond +-100 km (not NODATA)");
      }
      v[k] = z;
      valid[k] = 1;
      sum += z;
      ++count;
    }
  }
  if (count == 0) return Status::InvalidArgument(dem.path + ": every pixel is NODATA");
  const size_t missing = v.size() - count;
  if (missing > 0 && nodata == NodataPolicy::kRefuse) {
    // The first NODATA pixel in the raster's own order (row 0 north, columns east).
    int col = 0, row = 0;
    for (int r = 0, found = 0; r < ny && !found; ++r) {
      for (int c = 0; c < nx && !found; ++c) {
        if (!valid[size_t(ny - 1 - r) * nx + c]) {
          col = c;
          row = r;
          found = 1;
        }
      }
    }
    return Status::InvalidArgument(dem.path + ": " + std::to_string(missing) + " of " + std::to_string(v.size()) +
                                   " pixels are NODATA, the first at (column " + std::to_string(col) + ", row " +
                                   std::to_string(row) + "); --nodata refuse keeps them out (--nodata fill "
                                   "fills them from their neighbours and marks them filled)");
  }
  std::vector<uint8_t> measured = valid;
  const size_t filled = FillNodata(nx, ny, &v, &valid);
  if (filled > 0) {
    *report += "filled " + std::to_string(filled) + " NODATA nodes from their neighbours (marked filled)\n";
  }
  TerrainGrid& g = info->grid;
  g.spacing = dx;
  g.nodes_x = nx;
  g.nodes_y = ny;
  g.origin_x = dem.transform[0] + 0.5 * dx;
  g.origin_y = dem.transform[3] - (ny - 0.5) * dy;
  // Pixel-is-area: each pixel's value stands for its whole square, so the terrain
  // serves the raster's extent, half a pixel beyond the outer pixel centres.
  g.edge_margin = 0.5 * dx;
  g.z_reference = std::round(sum / double(count));
  // The DEM's own CRS (the file's, an assigned one, or the one it was warped to) wins;
  // --epsg names it only where the file has none (ReadDem refused a contradiction).
  if (dem.crs != "LOCAL") info->crs = dem.crs;
  TerrainRasters r;
  r.Resize(nx, ny);
  for (size_t k = 0; k < v.size(); ++k) r.height[k] = float(v[k] - g.z_reference);
  info->filled_nodes = int64_t(filled);
  if (filled > 0) {
    r.filled.resize(v.size());
    for (size_t k = 0; k < v.size(); ++k) r.filled[k] = measured[k] ? 0 : 1;
  }
  return r;
}

Status WriteNewTerrain(Store* store, TerrainInfo* info, const TerrainRasters& rasters) {
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  for (float h : rasters.height) {
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  info->min_height = info->grid.z_reference + lo;
  info->max_height = info->grid.z_reference + hi;
  VTIM_RETURN_IF_ERROR(store->BeginWrite());
  StatusOr<uint32_t> id = store->CreateTerrain(info);
  if (!id.ok()) {
    store->Rollback();
    return id.status();
  }
  Status s = RewriteTiles(store, *info, rasters);
  const TerrainGrid& g = info->grid;
  for (int32_t ty = 0; s.ok() && ty < g.tiles_y(); ++ty) {
    for (int32_t tx = 0; s.ok() && tx < g.tiles_x(); ++tx) {
      const std::vector<uint8_t> bits = CutFilledNodes(g, rasters, tx, ty);
      if (!bits.empty()) s = store->PutFilledNodes(TileKey{g.terrain, tx, ty}, bits);
    }
  }
  for (size_t k = 0; s.ok() && k < rasters.road_blocks.size(); ++k) {
    const TileRoadBlock& b = rasters.road_blocks[k];
    s = store->PutRoadBlock(TileKey{g.terrain, b.tx, b.ty}, b.block);
  }
  if (s.ok()) return store->Commit();
  store->Rollback();
  return s;
}

Status LoadRasters(Store* store, const TerrainInfo& info, TerrainRasters* rasters) {
  const TerrainGrid& g = info.grid;
  rasters->Resize(g.nodes_x, g.nodes_y);
  for (int32_t ty = 0; ty < g.tiles_y(); ++ty) {
    for (int32_t tx = 0; tx < g.tiles_x(); ++tx) {
      SurfaceTile t;
      VTIM_RETURN_IF_ERROR(store->ReadSurfaceTile(TileKey{g.terrain, tx, ty}, &t));
      PasteSurfaceTile(g, t, rasters);
    }
  }
  return Status::Ok();
}

Status RewriteTiles(Store* store, const TerrainInfo& info, const TerrainRasters& rasters) {
  const TerrainGrid& g = info.grid;
  Progress progress("writing " + std::to_string(size_t(g.tiles_x()) * g.tiles_y()) + " tiles",
                    size_t(g.tiles_x()) * g.tiles_y());
  size_t done = 0;
  for (int32_t ty = 0; ty < g.tiles_y(); ++ty) {
    for (int32_t tx = 0; tx < g.tiles_x(); ++tx) {
      VTIM_RETURN_IF_ERROR(store->PutSurfaceTile(CutSurfaceTile(g, rasters, tx, ty)));
      progress.Update(++done);
    }
  }
  return Status::Ok();
}

namespace {

// Calls f(cell_index, col, row, value) for every cell whose centre falls on a valid
// pixel; counts the others.
template <typename F>
Status ForEachCell(const TerrainInfo& info, const Raster& raster, std::string* report, const char* what, F&& f) {
  const TerrainGrid& g = info.grid;
  size_t outside = 0, nodata = 0, set = 0;
  for (int j = 0; j < g.cells_y(); ++j) {
    for (int i = 0; i < g.cells_x(); ++i) {
      const double x = g.origin_x + (i + 0.5) * g.spacing, y = g.origin_y + (j + 0.5) * g.spacing;
      int col = 0, row = 0;
      if (!raster.PixelOf(x, y, &col, &row)) {
        ++outside;
        continue;
      }
      const double v = raster.At(col, row);
      if (raster.IsNodata(v)) {
        ++nodata;
        continue;
      }
      VTIM_RETURN_IF_ERROR(f(size_t(j) * g.cells_x() + i, col, row, v));
      ++set;
    }
  }
  if (set == 0) return Status::InvalidArgument(raster.path + ": covers no cell of terrain '" + info.name + "'");
  *report += std::string(what) + ": set " + std::to_string(set) + " cells";
  if (outside) *report += ", " + std::to_string(outside) + " outside the raster kept";
  if (nodata) *report += ", " + std::to_string(nodata) + " on NODATA kept";
  *report += "\n";
  return Status::Ok();
}

}  // namespace

Status ApplyRciRaster(const TerrainInfo& info, const Raster& raster, TerrainRasters* rasters, std::string* report) {
  return ForEachCell(info, raster, report, "RCI", [&](size_t cell, int col, int row, double v) -> Status {
    if (!(v >= 0 && v <= 1000)) {
      return Status::InvalidArgument(Pixel(raster, col, row) + ": RCI " + std::to_string(v) +
                                     " is outside [0, 1000]");
    }
    rasters->rci[cell] = float(v);
    return Status::Ok();
  });
}

Status ApplyUscsRaster(const TerrainInfo& info, const Raster& raster, TerrainRasters* rasters, std::string* report) {
  return ForEachCell(info, raster, report, "USCS", [&](size_t cell, int col, int row, double v) -> Status {
    if (!(v >= 1 && v < kUscsCount && v == std::floor(v))) {
      return Status::InvalidArgument(Pixel(raster, col, row) + ": USCS code " + std::to_string(v) +
                                     " is not one of 1..16 (docs/STORE.md lists the codes)");
    }
    rasters->uscs[cell] = uint8_t(v);
    return Status::Ok();
  });
}

}  // namespace vtim::tools
