// Bicubic interpolation of gridded heights with analytic first derivatives.
//
// Cubic convolution with a = -1/2 (Catmull-Rom, Keys 1981): the interpolant passes
// through every node, its first derivatives are continuous across cell edges (C1),
// it reproduces polynomials up to degree 2 exactly, and its error for a smooth
// surface is O(h^3). Each point reads a 4 x 4 block of nodes. Host and device.
//
// SampleBilinear is the alternative a terrain may choose (TerrainGrid::interpolation):
// OpenCRG's evaluation, continuous but with slopes that jump at cell edges.
// SampleBase picks the grid's one.
#pragma once

#include <cmath>

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/surface_sample.h"
#include "vtim/tile/terrain_grid.h"

namespace vtim {

// Weights of nodes -1, 0, 1, 2 for a point at t in [0, 1] of the cell [0, 1].
VTIM_HOSTDEV VTIM_INLINE void CatmullRomWeights(float t, float w[4], float dw[4]) {
  const float t2 = t * t, t3 = t2 * t;
  w[0] = 0.5f * (-t3 + 2.0f * t2 - t);
  w[1] = 0.5f * (3.0f * t3 - 5.0f * t2 + 2.0f);
  w[2] = 0.5f * (-3.0f * t3 + 4.0f * t2 + t);
  w[3] = 0.5f * (t3 - t2);
  dw[0] = 0.5f * (-3.0f * t2 + 4.0f * t - 1.0f);
  dw[1] = 0.5f * (9.0f * t2 - 10.0f * t);
  dw[2] = 0.5f * (-9.0f * t2 + 8.0f * t + 1.0f);
  dw[3] = 0.5f * (3.0f * t2 - 2.0f * t);
}

// A block of node heights with a halo: node (i, j) of the block's cells is at
// data[(j + halo) * stride + (i + halo)], for i, j in [-1, cells + 1].
struct HaloGridView {
  const float* data = nullptr;
  int stride = 0;     // floats per row
  int halo = 1;       // halo nodes before node 0
  int cells = 0;      // cells per side of the block
  float spacing = 1;  // m between nodes
  BaseInterpolation interpolation = BaseInterpolation::kBicubic;  // what SampleBase does
};

// Height and slopes at (x, y), metres from the block's node (0, 0). Points outside
// [0, cells * spacing] are clamped to the block's edge cells (extrapolated by the
// edge cubic).
VTIM_HOSTDEV VTIM_INLINE SurfaceSample SampleBicubic(const HaloGridView& g, float x, float y) {
  const float inv_h = 1.0f / g.spacing;
  const float fx = x * inv_h, fy = y * inv_h;
  int ci = int(floorf(fx)), cj = int(floorf(fy));
  ci = ci < 0 ? 0 : (ci > g.cells - 1 ? g.cells - 1 : ci);
  cj = cj < 0 ? 0 : (cj > g.cells - 1 ? g.cells - 1 : cj);
  float wx[4], dwx[4], wy[4], dwy[4];
  CatmullRomWeights(fx - float(ci), wx, dwx);
  CatmullRomWeights(fy - float(cj), wy, dwy);
  SurfaceSample s;
  const float* base = g.data + (cj - 1 + g.halo) * g.stride + (ci - 1 + g.halo);
  for (int b = 0; b < 4; ++b) {
    const float* row = base + b * g.stride;
    float r = 0, dr = 0;
    for (int a = 0; a < 4; ++a) {
      r += wx[a] * row[a];
      dr += dwx[a] * row[a];
    }
    s.height += wy[b] * r;
    s.dhdx += wy[b] * dr;
    s.dhdy += dwy[b] * r;
  }
  s.dhdx *= inv_h;
  s.dhdy *= inv_h;
  return s;
}

// Height and slopes at (x, y) from the cell's 4 nodes, bilinearly; clamped to the
// block's edge cells as SampleBicubic, and level beyond them. On a cell edge the slope
// is the upper cell's.
VTIM_HOSTDEV VTIM_INLINE SurfaceSample SampleBilinear(const HaloGridView& g, float x, float y) {
  const float inv_h = 1.0f / g.spacing;
  const float fx = x * inv_h, fy = y * inv_h;
  int ci = int(floorf(fx)), cj = int(floorf(fy));
  ci = ci < 0 ? 0 : (ci > g.cells - 1 ? g.cells - 1 : ci);
  cj = cj < 0 ? 0 : (cj > g.cells - 1 ? g.cells - 1 : cj);
  // Beyond the block's edge the edge value holds (no linear extrapolation).
  float t = fx - float(ci), u = fy - float(cj);
  t = t < 0.0f ? 0.0f : (t > 1.0f ? 1.0f : t);
  u = u < 0.0f ? 0.0f : (u > 1.0f ? 1.0f : u);
  const float* row0 = g.data + (cj + g.halo) * g.stride + (ci + g.halo);
  const float* row1 = row0 + g.stride;
  const float h00 = row0[0], h10 = row0[1], h01 = row1[0], h11 = row1[1];
  const float south = h00 + t * (h10 - h00), north = h01 + t * (h11 - h01);
  SurfaceSample s;
  s.height = south + u * (north - south);
  s.dhdx = ((1.0f - u) * (h10 - h00) + u * (h11 - h01)) * inv_h;
  s.dhdy = (north - south) * inv_h;
  return s;
}

// The grid's own interpolation (HaloGridView::interpolation).
VTIM_HOSTDEV VTIM_INLINE SurfaceSample SampleBase(const HaloGridView& g, float x, float y) {
  return g.interpolation == BaseInterpolation::kBilinear ? SampleBilinear(g, x, y) : SampleBicubic(g, x, y);
}

}  // namespace vtim
