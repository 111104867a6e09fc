// NurbsPatch: one high-frequency detail patch of the undisturbed surface, a rational
// B-spline height function over an axis-aligned rectangle of the terrain:
//
//   dz(x, y) = sum_ij N_i,p(u) N_j,q(v) w_ij z_ij / sum_ij N_i,p(u) N_j,q(v) w_ij
//
// with u, v mapped linearly from [x_min, x_max] x [y_min, y_max] (local coordinates)
// onto the knot vectors' domains [U[p], U[count_u]] and [V[q], V[count_v]]. Outside
// its rectangle a patch adds nothing; patches that should blend into the base surface
// have zero control heights along their border (docs/MODEL.md).
//
// The flat form (header + floats) is what the store keeps and the device reads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vtim/base/hostdev.h"
#include "vtim/base/status.h"

namespace vtim {

constexpr int kMaxNurbsDegree = 7;        // basis arrays live on the stack
constexpr int kMaxNurbsControlSide = 4096; // control points per direction

// 32 bytes, then floats: knots_u[count_u + degree_u + 1], knots_v[count_v + degree_v + 1],
// then (z, w) pairs for each control point, index j * count_u + i (rows north).
struct NurbsPatchHeader {
  int32_t degree_u = 3;  // offset 0
  int32_t degree_v = 3;  // offset 4
  int32_t count_u = 0;   // offset 8: control points along x
  int32_t count_v = 0;   // offset 12: control points along y
  float x_min = 0;       // offset 16: local coordinates of the rectangle, m
  float y_min = 0;       // offset 20
  float x_max = 0;       // offset 24
  float y_max = 0;       // offset 28
};
static_assert(sizeof(NurbsPatchHeader) == 32, "NurbsPatchHeader is 32 bytes");

VTIM_HOSTDEV VTIM_INLINE int NurbsKnotsU(const NurbsPatchHeader& h) { return h.count_u + h.degree_u + 1; }
VTIM_HOSTDEV VTIM_INLINE int NurbsKnotsV(const NurbsPatchHeader& h) { return h.count_v + h.degree_v + 1; }
VTIM_HOSTDEV VTIM_INLINE int NurbsFloats(const NurbsPatchHeader& h) {
  return NurbsKnotsU(h) + NurbsKnotsV(h) + 2 * h.count_u * h.count_v;
}

// A patch on the host: its id in the store and its flat data.
struct NurbsPatch {
  int64_t id = 0;
  NurbsPatchHeader header;
  std::vector<float> data;  // NurbsFloats(header) values, layout above

  const float* knots_u() const { return data.data(); }
  const float* knots_v() const { return data.data() + NurbsKnotsU(header); }
  const float* control() const { return data.data() + NurbsKnotsU(header) + NurbsKnotsV(header); }
};

// Checks degrees, counts, knot order (non-decreasing, non-empty domain), positive
// finite weights, finite heights and a non-empty rectangle. The message names the
// offending field, e.g. "knots_u[4] = 0.2 is less than knots_u[3] = 0.5".
Status ValidateNurbsPatch(const NurbsPatch& patch);

}  // namespace vtim
