// The reference line of an OpenCRG road and the map from road coordinates (u along
// it, v to its left) to the world's x, y and z, as OpenCRG's own evaluation defines
// them (docs/TOOLS.md, "crg"):
//
//   points   P_0 = (REFERENCE_LINE_START_X, _Y); P_r = P_(r-1) + du (cos phi_r, sin phi_r)
//            with the heading channel, the x, y channels as given, or a straight line
//            at REFERENCE_LINE_START_PHI without either;
//   v axis   at P_r along M_r, the left normal of the chord P_(r-1) P_(r+1) divided
//            by its cosine to the adjacent segments (so v stays the distance from
//            them); at the ends the normal of the end segment;
//   heights  z(r, c) = grid value + Z_r + B_r v_c, with Z_r = START_Z + the sum of
//            slope * du (slope channel, or the constant REFERENCE_LINE_START_S) and
//            B_r the banking channel or the constant REFERENCE_LINE_START_B;
//   between  a grid cell is the bilinear patch of its four corners, both in x, y and
//            in z, so z(u, v) is OpenCRG's bilinear evaluation.
//
// Plain data and functions; not synchronised.
#pragma once

#include <string>
#include <vector>

#include "opencrg.h"

namespace vtim::tools {

struct CrgReferenceLine {
  std::vector<double> x, y;            // P_r, world m
  std::vector<double> miter_x, miter_y;  // M_r, |M_r| >= 1
  std::vector<double> z;               // Z_r, m
  std::vector<double> banking;         // B_r, m/m

  double NodeX(size_t r, double v) const { return x[r] + v * miter_x[r]; }
  double NodeY(size_t r, double v) const { return y[r] + v * miter_y[r]; }
};

// REQUIRES: road as ReadCrgFile returns it (rows >= 2, channels of rows values).
CrgReferenceLine BuildReferenceLine(const CrgRoad& road);

// The world height of grid node (row, col): grid value + Z_r + B_r v.
double CrgNodeHeight(const CrgRoad& road, const CrgReferenceLine& line, int row, int col);

// Report lines: the end point and heading, and how far they are from the header's
// REFERENCE_LINE_END_X, _Y, _PHI and _Z where it gives them.
std::string DescribeReferenceLine(const CrgRoad& road, const CrgReferenceLine& line);

}  // namespace vtim::tools
