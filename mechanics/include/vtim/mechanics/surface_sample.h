// SurfaceSample: a height and its first derivatives at one point. Host and device.
#pragma once

#include <cmath>

#include "vtim/base/hostdev.h"

namespace vtim {

struct SurfaceSample {
  float height = 0;  // m (relative to the terrain's z_reference where it is a total)
  float dhdx = 0;    // slope east, m/m
  float dhdy = 0;    // slope north, m/m

  VTIM_HOSTDEV SurfaceSample& operator+=(const SurfaceSample& o) {
    height += o.height;
    dhdx += o.dhdx;
    dhdy += o.dhdy;
    return *this;
  }
};

// Unit upward normal of the surface z = h(x, y): (-h_x, -h_y, 1) / |.|.
struct Normal {
  float x = 0, y = 0, z = 1;
};
VTIM_HOSTDEV VTIM_INLINE Normal SurfaceNormal(const SurfaceSample& s) {
  const float inv = 1.0f / sqrtf(s.dhdx * s.dhdx + s.dhdy * s.dhdy + 1.0f);
  return Normal{-s.dhdx * inv, -s.dhdy * inv, inv};
}

}  // namespace vtim
