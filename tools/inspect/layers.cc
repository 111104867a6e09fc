#include "layers.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace vtim::inspect {
namespace {

std::string Number(double v) {
  std::ostringstream m;
  m.precision(12);
  m << v;
  return m.str();
}

// The value of a soil-column layer for column c of a tile with state.
float ColumnLayerValue(const SoilTile& tile, size_t c, const LayerSpec& spec, const std::vector<double>& h0,
                       double area) {
  switch (spec.layer) {
    case Layer::kDz:
      return float(DeriveColumn(tile, c, h0).change);
    case Layer::kBerm:
      return tile.column[c].berm;
    case Layer::kDensity: {
      const SoilNode& n = tile.nodes[c * size_t(tile.layers) + size_t(spec.soil_layer)];
      return n.density - n.initial_density;
    }
    case Layer::kEnergy: {
      const ColumnValues v = DeriveColumn(tile, c, h0);
      return float((v.vertical_energy + v.horizontal_energy) / area);
    }
    case Layer::kRelief:
    case Layer::kFilled:
      break;
  }
  return 0.0f;
}

// The filled layer: 1 where the node nearest the pixel centre (the DEM pixel holding
// it) was filled at import, as the server's Query answers ground_filled.
Status ReadFilled(const SoilView& view, const std::vector<double>& lx, const std::vector<double>& ly, Raster* out) {
  const TerrainInfo& t = view.terrain();
  if (t.filled_nodes == 0) return Status::Ok();  // every node measured: all 0
  const TerrainGrid& g = t.grid;
  const int32_t N = g.tile_cells;
  std::vector<std::pair<std::pair<int32_t, int32_t>, std::vector<uint8_t>>> masks;
  for (size_t j = 0; j < ly.size(); ++j) {
    const int32_t nj = std::clamp(int32_t(std::lround(ly[j] / g.spacing)), 0, g.nodes_y - 1);
    for (size_t i = 0; i < lx.size(); ++i) {
      const int32_t ni = std::clamp(int32_t(std::lround(lx[i] / g.spacing)), 0, g.nodes_x - 1);
      const std::pair<int32_t, int32_t> tile{std::min(ni / N, g.tiles_x() - 1), std::min(nj / N, g.tiles_y() - 1)};
      auto it = std::find_if(masks.begin(), masks.end(), [&](const auto& m) { return m.first == tile; });
      if (it == masks.end()) {
        std::vector<uint8_t> bits;
        VTIM_RETURN_IF_ERROR(view.store()->ReadFilledNodes(TileKey{g.terrain, tile.first, tile.second}, &bits));
        masks.emplace_back(tile, std::move(bits));
        it = masks.end() - 1;
      }
      const bool filled = FilledNodeBit(it->second, N, ni - tile.first * N, nj - tile.second * N);
      out->values[j * size_t(out->grid.nx) + i] = filled ? 1.0f : 0.0f;
    }
  }
  return Status::Ok();
}

}  // namespace

const char* LayerName(Layer layer) {
  switch (layer) {
    case Layer::kDz:
      return "dz";
    case Layer::kBerm:
      return "berm";
    case Layer::kDensity:
      return "density";
    case Layer::kEnergy:
      return "energy";
    case Layer::kRelief:
      return "relief";
    case Layer::kFilled:
      return "filled";
  }
  return "?";
}

const char* LayerUnit(Layer layer) {
  switch (layer) {
    case Layer::kDz:
    case Layer::kBerm:
    case Layer::kRelief:
      return "m";
    case Layer::kDensity:
      return "kg/m^3";
    case Layer::kEnergy:
      return "J/m^2";
    case Layer::kFilled:
      return "1 = filled";
  }
  return "";
}

StatusOr<LayerSpec> ParseLayer(const std::string& name, const std::string& depth, const TerrainInfo& terrain) {
  LayerSpec spec;
  const Layer all[] = {Layer::kDz, Layer::kBerm, Layer::kDensity, Layer::kEnergy, Layer::kRelief, Layer::kFilled};
  bool found = false;
  for (Layer l : all) {
    if (name == LayerName(l)) {
      spec.layer = l;
      found = true;
    }
  }
  if (!found) return Status::InvalidArgument("--layer '" + name + "' is not one of dz, berm, density, energy, relief, filled");
  if (!depth.empty() && spec.layer != Layer::kDensity) {
    return Status::InvalidArgument("--depth is for --layer density only");
  }
  if (spec.layer != Layer::kDensity) return spec;
  if (!depth.empty()) {
    StatusOr<double> d = ParseNumber("depth", depth);
    if (!d.ok()) return d.status();
    spec.depth = *d;
  }
  const double bottom = terrain.soil_depth();
  if (!(spec.depth >= 0 && spec.depth < bottom)) {
    return Status::OutOfRange("--depth " + Number(spec.depth) + " m is outside the soil profile of terrain '" +
                              terrain.name + "', [0, " + Number(bottom) + ") m");
  }
  double top = 0;
  for (size_t k = 0; k < terrain.layer_thickness.size(); ++k) {
    if (spec.depth < top + terrain.layer_thickness[k]) {
      spec.soil_layer = int32_t(k);
      break;
    }
    top += terrain.layer_thickness[k];
  }
  return spec;
}

int32_t ColumnOf(double local, double spacing, int32_t columns) {
  return std::clamp(int32_t(std::floor(local / spacing)), 0, columns - 1);
}

Status FindTouched(const SoilView& view, TouchedBox* out) {
  *out = TouchedBox();
  const int32_t C = view.columns_per_tile();
  const std::vector<double>& h0 = view.terrain().layer_thickness;
  return view.ForEachTile([&](const SoilTile& tile) -> Status {
    for (int32_t j = 0; j < C; ++j) {
      for (int32_t i = 0; i < C; ++i) {
        const int32_t I = tile.key.tx * C + i, J = tile.key.ty * C + j;
        if (I >= view.columns_x() || J >= view.columns_y()) continue;
        if (!DeriveColumn(tile, size_t(j) * size_t(C) + size_t(i), h0).touched) continue;
        if (!out->valid) {
          *out = TouchedBox{true, I, J, I, J};
        } else {
          out->i0 = std::min(out->i0, I);
          out->j0 = std::min(out->j0, J);
          out->i1 = std::max(out->i1, I);
          out->j1 = std::max(out->j1, J);
        }
      }
    }
    return Status::Ok();
  });
}

StatusOr<RasterGrid> GridFor(const SoilView& view, const TouchedBox& touched, const Args& args) {
  const TerrainGrid& g = view.terrain().grid;
  const double s = view.spacing();
  RasterGrid grid;
  grid.px = s;
  if (args.count("px")) {
    StatusOr<double> px = ParsePositive("px", args.at("px"));
    if (!px.ok()) return px.status();
    grid.px = *px;
  }
  WorldBox box;
  if (args.count("grid")) {
    if (args.at("grid") != "source") return Status::InvalidArgument("--grid takes 'source', not '" + args.at("grid") + "'");
    if (args.count("bbox") || args.count("px")) {
      return Status::InvalidArgument("--grid source sets the box and the pixel size: leave out --bbox and --px");
    }
    // Pixel i's centre at served_min_x + (i + 1/2) spacing: on node i of a DEM.
    grid.px = g.spacing;
    box = WorldBox{g.served_min_x(), g.served_min_y(), g.served_max_x(), g.served_max_y()};
  } else if (args.count("bbox")) {
    StatusOr<WorldBox> b = ParseBox("bbox", args.at("bbox"));
    if (!b.ok()) return b.status();
    box = *b;
    const double ex0 = g.served_min_x(), ey0 = g.served_min_y(), ex1 = g.served_max_x(), ey1 = g.served_max_y();
    if (box.x0 < ex0 || box.y0 < ey0 || box.x1 > ex1 || box.y1 > ey1) {
      return Status::OutOfRange("--bbox " + args.at("bbox") + " reaches outside terrain '" + view.terrain().name +
                                "', whose extent is " + view.ExtentText());
    }
  } else {
    if (!touched.valid) {
      return Status::FailedPrecondition("terrain '" + view.terrain().name + "' has no disturbed soil in '" +
                                        view.state_name() + "': give --bbox x0,y0,x1,y1 or --grid source");
    }
    // The touched columns' squares, widened by the margin in whole columns, in the extent.
    const int32_t m = int32_t(std::ceil(kDefaultMargin / s - 1e-9));
    const double lx0 = std::max(0.0, (touched.i0 - m) * s), ly0 = std::max(0.0, (touched.j0 - m) * s);
    const double lx1 = std::min(g.width(), (touched.i1 + 1 + m) * s);
    const double ly1 = std::min(g.height(), (touched.j1 + 1 + m) * s);
    box = WorldBox{view.WorldX(lx0), view.WorldY(ly0), view.WorldX(lx1), view.WorldY(ly1)};
  }
  grid.x0 = box.x0;
  grid.y0 = box.y0;
  const double nx = std::ceil((box.x1 - box.x0) / grid.px - 1e-6), ny = std::ceil((box.y1 - box.y0) / grid.px - 1e-6);
  if (nx > kMaxRasterSide || ny > kMaxRasterSide || nx * ny > double(kMaxRasterPixels)) {
    std::ostringstream m;
    m << "--px " << grid.px << " m makes " << nx << " x " << ny << " pixels of the box; at most " << kMaxRasterPixels
      << " pixels (" << kMaxRasterSide << " a side): raise --px or shrink --bbox";
    return Status::InvalidArgument(m.str());
  }
  grid.nx = std::max(1, int32_t(nx));
  grid.ny = std::max(1, int32_t(ny));
  return grid;
}

double ChangeWindow::At(double lx, double ly) const {
  const double u = lx / spacing - 0.5, v = ly / spacing - 0.5;
  const int32_t a0 = int32_t(std::floor(u)), b0 = int32_t(std::floor(v));
  const double fu = u - a0, fv = v - b0;
  double h[2][2];
  for (int b = 0; b < 2; ++b) {
    for (int a = 0; a < 2; ++a) {
      const int32_t I = std::clamp(a0 + a, 0, columns_x - 1) - i0, J = std::clamp(b0 + b, 0, columns_y - 1) - j0;
      h[b][a] = (I >= 0 && J >= 0 && I < nx && J < ny) ? change[size_t(J) * size_t(nx) + size_t(I)] : 0.0;
    }
  }
  return (1 - fv) * ((1 - fu) * h[0][0] + fu * h[0][1]) + fv * ((1 - fu) * h[1][0] + fu * h[1][1]);
}

Status ReadChangeWindow(const SoilView& view, double lx0, double ly0, double lx1, double ly1, ChangeWindow* out) {
  const double s = view.spacing();
  const int32_t C = view.columns_per_tile();
  out->spacing = s;
  out->columns_x = view.columns_x();
  out->columns_y = view.columns_y();
  out->i0 = ColumnOf(lx0, s, view.columns_x()) - 1;
  out->j0 = ColumnOf(ly0, s, view.columns_y()) - 1;
  out->i0 = std::max(0, out->i0);
  out->j0 = std::max(0, out->j0);
  const int32_t i1 = std::min(view.columns_x() - 1, ColumnOf(lx1, s, view.columns_x()) + 1);
  const int32_t j1 = std::min(view.columns_y() - 1, ColumnOf(ly1, s, view.columns_y()) + 1);
  out->nx = i1 - out->i0 + 1;
  out->ny = j1 - out->j0 + 1;
  out->change.assign(size_t(out->nx) * size_t(out->ny), 0.0);
  const std::vector<double>& h0 = view.terrain().layer_thickness;
  SoilTile tile;
  for (int32_t ty = out->j0 / C; ty <= j1 / C; ++ty) {
    for (int32_t tx = out->i0 / C; tx <= i1 / C; ++tx) {
      if (!view.HasState(tx, ty)) continue;
      VTIM_RETURN_IF_ERROR(view.ReadTile(TileKey{view.terrain().grid.terrain, tx, ty}, &tile));
      for (int32_t J = std::max(out->j0, ty * C); J <= std::min(j1, ty * C + C - 1); ++J) {
        for (int32_t I = std::max(out->i0, tx * C); I <= std::min(i1, tx * C + C - 1); ++I) {
          const size_t c = size_t(J - ty * C) * size_t(C) + size_t(I - tx * C);
          out->change[size_t(J - out->j0) * size_t(out->nx) + size_t(I - out->i0)] = DeriveColumn(tile, c, h0).change;
        }
      }
    }
  }
  return Status::Ok();
}

Status ReadLayer(const SoilView& view, SurfaceSampler* surface, const LayerSpec& spec, const RasterGrid& grid,
                 Raster* out) {
  out->grid = grid;
  out->values.assign(size_t(grid.nx) * size_t(grid.ny), 0.0f);
  const TerrainGrid& g = view.terrain().grid;
  const double s = view.spacing();
  // Local pixel centres, clamped into the nodes' rectangle (a box edge on the
  // extent's edge; in a DEM's outer half pixel the ground is the edge's, as served).
  std::vector<double> lx(size_t(grid.nx)), ly(size_t(grid.ny));
  for (int32_t i = 0; i < grid.nx; ++i)
    lx[size_t(i)] = std::clamp(grid.x0 + (i + 0.5) * grid.px - g.origin_x, 0.0, g.width());
  for (int32_t j = 0; j < grid.ny; ++j)
    ly[size_t(j)] = std::clamp(grid.y0 + (j + 0.5) * grid.px - g.origin_y, 0.0, g.height());
  if (spec.layer == Layer::kFilled) return ReadFilled(view, lx, ly, out);
  if (spec.layer == Layer::kRelief) {
    ChangeWindow change;
    VTIM_RETURN_IF_ERROR(ReadChangeWindow(view, lx.front(), ly.front(), lx.back(), ly.back(), &change));
    for (int32_t j = 0; j < grid.ny; ++j) {
      for (int32_t i = 0; i < grid.nx; ++i) {
        StatusOr<double> z = surface->Undisturbed(lx[size_t(i)], ly[size_t(j)]);
        if (!z.ok()) return z.status();
        out->values[size_t(j) * size_t(grid.nx) + size_t(i)] = float(*z + change.At(lx[size_t(i)], ly[size_t(j)]));
      }
    }
    return Status::Ok();
  }
  const int32_t C = view.columns_per_tile();
  std::vector<int32_t> ci(lx.size()), cj(ly.size());
  for (size_t i = 0; i < lx.size(); ++i) ci[i] = ColumnOf(lx[i], s, view.columns_x());
  for (size_t j = 0; j < ly.size(); ++j) cj[j] = ColumnOf(ly[j], s, view.columns_y());
  const std::vector<double>& h0 = view.terrain().layer_thickness;
  SoilTile tile;
  for (int32_t ty = cj.front() / C; ty <= cj.back() / C; ++ty) {
    for (int32_t tx = ci.front() / C; tx <= ci.back() / C; ++tx) {
      if (!view.HasState(tx, ty)) continue;  // no load there: every value is 0
      VTIM_RETURN_IF_ERROR(view.ReadTile(TileKey{g.terrain, tx, ty}, &tile));
      // The pixels of this tile: the columns are non-decreasing along each axis.
      const auto i_begin = std::lower_bound(ci.begin(), ci.end(), tx * C) - ci.begin();
      const auto i_end = std::lower_bound(ci.begin(), ci.end(), (tx + 1) * C) - ci.begin();
      const auto j_begin = std::lower_bound(cj.begin(), cj.end(), ty * C) - cj.begin();
      const auto j_end = std::lower_bound(cj.begin(), cj.end(), (ty + 1) * C) - cj.begin();
      for (auto j = j_begin; j < j_end; ++j) {
        for (auto i = i_begin; i < i_end; ++i) {
          const size_t c = size_t(cj[size_t(j)] - ty * C) * size_t(C) + size_t(ci[size_t(i)] - tx * C);
          out->values[size_t(j) * size_t(grid.nx) + size_t(i)] = ColumnLayerValue(tile, c, spec, h0, s * s);
        }
      }
    }
  }
  return Status::Ok();
}

Status ColumnReader::Density(int32_t I, int32_t J, std::vector<float>* density, std::vector<float>* initial) {
  const int32_t C = view_.columns_per_tile(), L = view_.layers();
  const int32_t tx = I / C, ty = J / C;
  density->assign(size_t(L), 0.0f);
  initial->assign(size_t(L), 0.0f);
  if (!view_.HasState(tx, ty)) {
    StatusOr<float> rho0 = surface_->InitialDensity((I + 0.5) * view_.spacing(), (J + 0.5) * view_.spacing());
    if (!rho0.ok()) return rho0.status();
    density->assign(size_t(L), *rho0);
    initial->assign(size_t(L), *rho0);
    return Status::Ok();
  }
  auto it =
      std::find_if(tiles_.begin(), tiles_.end(), [&](const auto& t) { return t.first == std::make_pair(tx, ty); });
  if (it == tiles_.end()) {
    if (tiles_.size() >= kMaxTiles) tiles_.erase(tiles_.begin());
    tiles_.emplace_back(std::make_pair(tx, ty), SoilTile());
    it = std::prev(tiles_.end());
    Status read = view_.ReadTile(TileKey{view_.terrain().grid.terrain, tx, ty}, &it->second);
    if (!read.ok()) {
      tiles_.pop_back();
      return read;
    }
  }
  const size_t c = size_t(J - ty * C) * size_t(C) + size_t(I - tx * C);
  const SoilNode* n = it->second.nodes.data() + c * size_t(L);
  for (int32_t k = 0; k < L; ++k) {
    (*density)[size_t(k)] = n[k].density;
    (*initial)[size_t(k)] = n[k].initial_density;
  }
  return Status::Ok();
}

}  // namespace vtim::inspect
