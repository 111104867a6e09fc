// The horizontal part of a soil step, per contact (host and device): Janosi shear
// (Eq. 13) and bulldozing (Eqs. 14-15) at each load, and the soil each contact moves
// from its rut wall onto the berm beyond.
//
// A step does it in two passes, on both backends: ContactStep reads the region as
// the compaction left it (no contact sees another's bulldozing of the same step) and
// returns what the contact does; ApplyContactMove then writes it into the columns.
// The first pass is independent per contact, so the device runs it a thread each;
// the second adds into shared columns (atomics there, load order on the host).
#pragma once

#include <cmath>
#include <cstdint>

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/shear.h"
#include "vtim/mechanics/soil_step.h"

namespace vtim {

// The columns whose centres lie in the rectangle centred at (cx, cy), `length` along
// the unit direction (ux, uy) and `width` across it; the nearest column where no
// centre does. The test of a column is rounded one operation at a time (MulRn,
// AddRn); the rectangle itself comes from ContactStep's plain float arithmetic and
// math functions, which the device may fuse or round differently by an ulp, so at a
// column's edge the two backends can take a neighbouring column (the GPU tests'
// tolerances cover it).
struct ColumnRect {
  float cx = 0, cy = 0, ux = 0, uy = 0, half_length = 0, half_width = 0;
  int32_t i0 = 0, i1 = -1, j0 = 0, j1 = -1;  // the columns' bounding range, in the region
  int32_t nearest = -1;  // where no centre lies inside: the column at (cx, cy) (-1: none)
  int32_t count = 0;     // columns in the set
};

VTIM_HOSTDEV VTIM_INLINE bool InColumnRect(const SoilRegionView& r, const ColumnRect& q, int32_t i, int32_t j) {
  const float dx = AddRn(AddRn(r.origin_x, MulRn(float(i), r.spacing)), -q.cx);
  const float dy = AddRn(AddRn(r.origin_y, MulRn(float(j), r.spacing)), -q.cy);
  const float along = AddRn(MulRn(dx, q.ux), MulRn(dy, q.uy));
  const float across = AddRn(MulRn(-dx, q.uy), MulRn(dy, q.ux));
  return fabsf(along) <= q.half_length && fabsf(across) <= q.half_width;
}

// f(column) for each column of the set, rows from the south, west to east.
template <typename F>
VTIM_HOSTDEV VTIM_INLINE void ForEachColumn(const SoilRegionView& r, const ColumnRect& q, F&& f) {
  if (q.nearest >= 0) {
    f(q.nearest);
    return;
  }
  for (int32_t j = q.j0; j <= q.j1; ++j) {
    for (int32_t i = q.i0; i <= q.i1; ++i) {
      if (InColumnRect(r, q, i, j)) f(j * r.nx + i);
    }
  }
}

VTIM_HOSTDEV VTIM_INLINE bool ColumnRectHas(const SoilRegionView& r, const ColumnRect& q, int32_t column) {
  if (q.nearest >= 0) return column == q.nearest;
  const int32_t i = column % r.nx, j = column / r.nx;
  return i >= q.i0 && i <= q.i1 && j >= q.j0 && j <= q.j1 && InColumnRect(r, q, i, j);
}

VTIM_HOSTDEV VTIM_INLINE ColumnRect MakeColumnRect(const SoilRegionView& r, float cx, float cy, float ux, float uy,
                                                   float length, float width) {
  ColumnRect q;
  q.cx = cx;
  q.cy = cy;
  q.ux = ux;
  q.uy = uy;
  q.half_length = 0.5f * length;
  q.half_width = 0.5f * width;
  const float reach = 0.5f * sqrtf(length * length + width * width) + r.spacing;
  // Clamped in float first: the range is the region's at most.
  auto lo = [](float v, int32_t n) { return int32_t(fminf(fmaxf(floorf(v), 0.0f), float(n))); };
  auto hi = [](float v, int32_t n) { return int32_t(fminf(fmaxf(ceilf(v), -1.0f), float(n - 1))); };
  q.i0 = lo((cx - reach - r.origin_x) / r.spacing, r.nx);
  q.i1 = hi((cx + reach - r.origin_x) / r.spacing, r.nx);
  q.j0 = lo((cy - reach - r.origin_y) / r.spacing, r.ny);
  q.j1 = hi((cy + reach - r.origin_y) / r.spacing, r.ny);
  ForEachColumn(r, q, [&](int32_t) { ++q.count; });
  if (q.count == 0) {
    q.nearest = ColumnAt(r, cx, cy);
    q.count = q.nearest >= 0 ? 1 : 0;
  }
  return q;
}

// What one contact does to the soil in a step.
struct ContactMove {
  int32_t column = -1;            // the column under the contact (-1: outside the region)
  float shear_displacement = 0;   // m, the contact's j (the column keeps the largest)
  float shear_work = 0;           // J, tau A |slip|, spent at the column
  float volume = 0;               // m^3 moved from `from` onto `to` (0: nothing moves)
  float mass = 0;                 // kg moved: volume x the rut wall's top-layer density
  float bulldozing_work = 0;      // J, F |bulldoze|, spent evenly over `from`
  ColumnRect from, to;
};

// Shear and bulldozing at one contact, from the region as the compaction left it:
// out's shear_force, bulldozing_force and horizontal_energy, and what the contact
// moves. (docs/MODEL.md, "Shear and bulldozing".)
VTIM_HOSTDEV VTIM_INLINE ContactMove ContactStep(const SoilRegionView& r, const SurfaceLoad& load, LoadResponse* out) {
  ContactMove m;
  const int32_t c = ColumnAt(r, load.x, load.y);
  m.column = c;
  const SoilConstants& s = r.constants[c >= 0 ? r.soil_class[c] : 0];
  const float j = hypotf(load.shear_x, load.shear_y);
  const float tau = JanosiShearStress(s.cohesion, s.tan_friction, load.fz / load.area, j, s.shear_modulus);
  out->shear_force = tau * load.area;
  out->bulldozing_force = 0;
  m.shear_displacement = j;
  m.shear_work = out->shear_force * hypotf(load.slip_x, load.slip_y);
  out->horizontal_energy = m.shear_work;
  const float push = hypotf(load.bulldoze_x, load.bulldoze_y);
  if (!(push > 0) || c < 0) return m;
  // The rut wall the contact pushes: how much higher the soil one contact width
  // ahead stands than the soil under it. Inside a uniformly sunk track there is
  // none; at the track's edge it is the rut depth.
  const float side = sqrtf(load.area);
  const float ux = load.bulldoze_x / push, uy = load.bulldoze_y / push;
  const float step = fmaxf(side, r.spacing);
  const int32_t ahead = ColumnAt(r, load.x + step * ux, load.y + step * uy);
  if (ahead < 0) return m;
  const float rut = fmaxf(0.0f, HeightChange(r, size_t(ahead)) - HeightChange(r, size_t(c)));
  out->bulldozing_force = BulldozingForce(side, rut, s.unit_weight, s.cohesion, s.n_phi, j, s.bulldozing_modulus);
  out->horizontal_energy += out->bulldozing_force * push;
  if (!(rut > 0)) return m;
  // The contact sweeps side x rut x push of the rut wall ahead of it and heaps it on
  // the failure wedge beyond: volume is conserved. Removal ahead of the contact, the
  // heap beyond it: at least one column apart each, so that a push shorter than a
  // column still moves soil from one column to the next.
  const float wedge = BermWidth(rut, atanf(s.tan_friction));
  const float a0 = fmaxf(0.5f * side + 0.5f * push, r.spacing);
  const float a1 = fmaxf(0.5f * side + push + 0.5f * wedge, a0 + r.spacing);
  m.from = MakeColumnRect(r, load.x + a0 * ux, load.y + a0 * uy, ux, uy, push, side);
  m.to = MakeColumnRect(r, load.x + a1 * ux, load.y + a1 * uy, ux, uy, wedge, side);
  if (m.from.count == 0 || m.to.count == 0) return m;  // at the region's edge: nothing moves
  // A push too small to reach past the contact's own column moves nothing.
  bool degenerate = false;
  const ColumnRect& to = m.to;
  ForEachColumn(r, m.from, [&](int32_t k) { degenerate = degenerate || k == c || ColumnRectHas(r, to, k); });
  if (degenerate) return m;
  m.volume = side * rut * push;
  // The cut soil's density: the top layer of the wall it is cut from (the node the
  // compaction left; without nodes, the middle of the class's range).
  const float density = r.nodes ? r.nodes[size_t(ahead) * size_t(r.layers)].density
                                : 0.5f * (s.min_density + s.max_density);
  m.mass = m.volume * density;
  m.bulldozing_work = out->bulldozing_force * push;
  return m;
}

// v into *p: by atomics on the device (contacts share columns), plainly on the host.
VTIM_HOSTDEV VTIM_INLINE void AddInto(float* p, float v) {
#if defined(__CUDA_ARCH__)
  atomicAdd(p, v);
#else
  *p += v;
#endif
}
// max(*p, v) into *p, for v >= 0 and *p >= 0 (their bits order as unsigned).
VTIM_HOSTDEV VTIM_INLINE void MaxInto(float* p, float v) {
#if defined(__CUDA_ARCH__)
  atomicMax(reinterpret_cast<unsigned int*>(p), __float_as_uint(v));
#else
  *p = fmaxf(*p, v);
#endif
}

// Writes a contact's move into the region's columns.
VTIM_HOSTDEV VTIM_INLINE void ApplyContactMove(const SoilRegionView& r, const ContactMove& m) {
  if (m.column < 0) return;
  SoilColumn* columns = r.columns;
  MaxInto(&columns[m.column].shear_displacement, m.shear_displacement);
  AddInto(&columns[m.column].horizontal_energy, m.shear_work);
  if (!(m.volume > 0)) return;
  const float area = r.spacing * r.spacing;
  const float removed = m.volume / (area * float(m.from.count)), heaped = m.volume / (area * float(m.to.count));
  const float work = m.bulldozing_work / float(m.from.count);
  // Its mass per area: what the wall's columns lose, the heap's gain (conserved to rounding).
  const float cut = m.mass / (area * float(m.from.count)), gained = m.mass / (area * float(m.to.count));
  ForEachColumn(r, m.from, [&](int32_t k) {
    AddInto(&columns[k].removed, removed);
    AddInto(&columns[k].bulldozed_mass, -cut);
    AddInto(&columns[k].horizontal_energy, work);
  });
  ForEachColumn(r, m.to, [&](int32_t k) {
    AddInto(&columns[k].berm, heaped);
    AddInto(&columns[k].bulldozed_mass, gained);
  });
}

}  // namespace vtim
