// OpenCRG's evaluation of a road at a point (x, y), from a tile's RoadBlock
// (tile/road_block.h). Host and device: the CPU query path and the CUDA surface
// kernel call the same function.
//
// As OpenCRG's C API (crgEvalxy2uv, crgEvaluv2z):
//  1. the cell along the reference line: from the nearest reference point, move up
//     while (P - P2).(P3 - P1) > 0 and down while (P - P1).(P2 - P0) < 0, where P1, P2
//     are the cell's cross sections and P0, P3 their neighbours (the ends repeated);
//     the point then lies between the normals of the chords P0P2 through P1 and P1P3
//     through P2;
//  2. v = (P2 - P1) x (P - P1) / |P2 - P1|, the distance from the segment's line,
//     positive to the left; the fraction along the cell s = ta / (ta + tb), with
//     ta = (P2 - P0).(P - P1) / (P2 - P0).(P2 - P1), tb = (P3 - P1).(P2 - P) / (P3 - P1).(P2 - P1);
//  3. z bilinear in (s, v) between the cell's four nodes (the node heights hold the
//     reference line's z and the banking, so this is OpenCRG's z(u, v) exactly).
// Slopes are the derivatives of the same expressions (chain rule through s and v),
// so normals come from the evaluation that gives the heights.
//
// A point is on the road when it falls inside a cell of a piece (0 <= s <= 1 and v
// within the long sections); beyond the road's ends and edges it is not, and the
// terrain's grid answers there.
#pragma once

#include <cmath>

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/surface_sample.h"
#include "vtim/tile/road_block.h"

namespace vtim {

// Slack on s and v, relative: a point on the line between two pieces, or on the
// road's edge, rounded to either side, is still answered by the road.
constexpr float kRoadEdgeSlack = 1e-5f;

// One piece's answer at local (x, y); false when the point is not over its cells.
VTIM_HOSTDEV VTIM_INLINE bool SampleRoadPiece(const float* block, const RoadPieceHeader& p, float x, float y,
                                              SurfaceSample* out) {
  if (!(x >= p.x_min && x <= p.x_max && y >= p.y_min && y <= p.y_max)) return false;
  const int rows = p.rows, cols = p.cols;
  const float* X = block + p.data_offset;
  const float* Y = X + rows;
  const float* V = Y + rows;
  const float* Z = V + cols;
  // Cells i (between rows i - 1 and i) whose neighbours the piece holds.
  const int lo = p.first_row == 0 ? 1 : 2;
  const int hi = p.first_row + rows == p.road_rows ? rows - 1 : rows - 2;
  if (lo > hi) return false;
  const float px = x - p.x_min, py = y - p.y_min;
  int i = lo - 1;
  float best = 3.4e38f;
  for (int k = lo - 1; k <= hi; ++k) {
    const float dx = px - X[k], dy = py - Y[k];
    const float d2 = dx * dx + dy * dy;
    if (d2 < best) {
      best = d2;
      i = k;
    }
  }
  i = i < lo ? lo : (i > hi ? hi : i);
  // Up while P lies beyond the normal through P2 (OpenCRG's first loop).
  while (i < hi) {
    const int i3 = i + 1 < rows ? i + 1 : rows - 1;
    if ((px - X[i]) * (X[i3] - X[i - 1]) + (py - Y[i]) * (Y[i3] - Y[i - 1]) > 0.0f) ++i; else break;
  }
  // Down while P lies before the normal through P1 (the second).
  while (i > lo) {
    const int i0 = i >= 2 ? i - 2 : 0;
    if ((px - X[i - 1]) * (X[i] - X[i0]) + (py - Y[i - 1]) * (Y[i] - Y[i0]) < 0.0f) --i; else break;
  }
  const int i0 = i >= 2 ? i - 2 : 0, i3 = i + 1 < rows ? i + 1 : rows - 1;
  const float x0 = X[i0], y0 = Y[i0], x1 = X[i - 1], y1 = Y[i - 1], x2 = X[i], y2 = Y[i], x3 = X[i3], y3 = Y[i3];
  const float dx = x2 - x1, dy = y2 - y1;              // the segment P1P2
  const float t1x = x2 - x0, t1y = y2 - y0;            // the chord P0P2
  const float t2x = x3 - x1, t2y = y3 - y1;            // the chord P1P3
  const float n1 = t1x * dx + t1y * dy, n2 = t2x * dx + t2y * dy;
  const float len = sqrtf(dx * dx + dy * dy);
  if (!(n1 > 0.0f && n2 > 0.0f && len > 0.0f)) return false;
  const float ta = (t1x * (px - x1) + t1y * (py - y1)) / n1;
  const float tb = (t2x * (x2 - px) + t2y * (y2 - py)) / n2;
  const float sum = ta + tb;
  if (!(sum > 0.0f)) return false;
  float s = ta / sum;
  if (!(s >= -kRoadEdgeSlack && s <= 1.0f + kRoadEdgeSlack)) return false;
  s = s < 0.0f ? 0.0f : (s > 1.0f ? 1.0f : s);
  float v = (dx * (py - y1) - dy * (px - x1)) / len;
  const float slack = kRoadEdgeSlack * (V[cols - 1] - V[0]);
  if (!(v >= V[0] - slack && v <= V[cols - 1] + slack)) return false;
  v = v < V[0] ? V[0] : (v > V[cols - 1] ? V[cols - 1] : v);
  // The long sections' interval of v (binary search: their spacing may vary).
  int c = 0, c1 = cols - 1;
  while (c1 - c > 1) {
    const int mid = (c + c1) / 2;
    if (v < V[mid]) c1 = mid; else c = mid;
  }
  const float w = V[c + 1] - V[c];
  const float t = (v - V[c]) / w;
  const float* za = Z + (i - 1) * cols + c;  // cross section P1
  const float* zb = Z + i * cols + c;        // cross section P2
  const float z00 = za[0], z01 = za[1], z10 = zb[0], z11 = zb[1];
  const float h1 = z00 + t * (z01 - z00), h2 = z10 + t * (z11 - z10);  // along v at P1, P2
  const float dh_ds = h2 - h1;
  const float dh_dv = ((1.0f - s) * (z01 - z00) + s * (z11 - z10)) / w;
  // ds/dP = (tb dta - ta dtb) / (ta + tb)^2 with dta = T1 / n1, dtb = -T2 / n2; dv/dP = (-dy, dx) / len.
  const float inv2 = 1.0f / (sum * sum);
  const float ds_dx = (tb * t1x / n1 + ta * t2x / n2) * inv2;
  const float ds_dy = (tb * t1y / n1 + ta * t2y / n2) * inv2;
  out->height = h1 + s * dh_ds;
  out->dhdx = dh_ds * ds_dx - dh_dv * dy / len;
  out->dhdy = dh_ds * ds_dy + dh_dv * dx / len;
  return true;
}

// The road's answer at local (x, y) from a tile's block: the first piece that holds
// the point; false (and *out unchanged) where none does. A null block holds none.
VTIM_HOSTDEV VTIM_INLINE bool EvaluateRoad(const float* block, float x, float y, SurfaceSample* out) {
  if (block == nullptr) return false;
  const RoadBlockHeader* h = reinterpret_cast<const RoadBlockHeader*>(block);
  const RoadPieceHeader* pieces = reinterpret_cast<const RoadPieceHeader*>(block + sizeof(RoadBlockHeader) / 4);
  for (int k = 0; k < h->piece_count; ++k) {
    if (SampleRoadPiece(block, pieces[k], x, y, out)) return true;
  }
  return false;
}

}  // namespace vtim
