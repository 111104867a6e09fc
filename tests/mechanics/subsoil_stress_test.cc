#include "vtim/mechanics/subsoil_stress.h"
#include "vtim/mechanics/stress_batch.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>
#include <tuple>

namespace vtim {
namespace {

// Integral over the plane at depth z of f(x, y), on a polar grid out to 20000 z
// (the tail beyond holds less than 1e-4 of the slowest-decaying integrand here).
template <typename F>
double PlaneIntegral(double z, F f) {
  double sum = 0;
  const int nr = 4000, nt = 64;
  const double rmax = 20000 * z;
  for (int a = 0; a < nr; ++a) {
    // r spaced as a square law: fine near the axis, coarse far out.
    const double u0 = double(a) / nr, u1 = double(a + 1) / nr, um = 0.5 * (u0 + u1);
    const double r = rmax * um * um, dr = rmax * (u1 * u1 - u0 * u0);
    for (int t = 0; t < nt; ++t) {
      const double th = 2 * M_PI * (t + 0.5) / nt;
      sum += f(r * std::cos(th), r * std::sin(th)) * r * dr * (2 * M_PI / nt);
    }
  }
  return sum;
}

class PerFactor : public ::testing::TestWithParam<float> {};

TEST_P(PerFactor, PointLoadStressIntegratesToTheLoad) {
  const float v = GetParam(), W = 1000.0f;
  for (double z : {0.05, 0.3}) {
    const double total = PlaneIntegral(z, [&](double x, double y) { return FrohlichStress(v, W, float(x * x + y * y), float(z)); });
    EXPECT_NEAR(total, W, 2e-3 * W) << "v = " << v << ", z = " << z;
  }
}

TEST_P(PerFactor, CerrutiKeepsMomentEquilibriumAndTransmitsTheForce) {
  const float v = GetParam(), H = 500.0f;
  for (double z : {0.05, 0.3}) {
    // The vertical stress carries the moment of the surface force: integral sigma x = H z.
    const double moment = PlaneIntegral(z, [&](double x, double y) { return CerrutiStress(v, H, 0, float(x), float(y), float(z)) * x; });
    EXPECT_NEAR(moment, H * z, 3e-3 * H * z) << "v = " << v;
    // Its shear stress carries the force: integral tau_zx = H.
    const double force = PlaneIntegral(z, [&](double x, double y) { return CerrutiShearStress(v, H, float(x), float(y), float(z)); });
    EXPECT_NEAR(force, H, 3e-3 * H) << "v = " << v;
    // And the net vertical force is zero: it is antisymmetric.
    const double net = PlaneIntegral(z, [&](double x, double y) { return CerrutiStress(v, H, 0, float(x), float(y), float(z)); });
    EXPECT_NEAR(net, 0.0, 1e-3 * H);
  }
}

INSTANTIATE_TEST_SUITE_P(ConcentrationFactors, PerFactor, ::testing::Values(3.0f, 4.0f, 5.0f, 6.0f));

TEST(Boussinesq, MatchesEquation3) {
  // Eq. 3: sigma = 3 W / (2 pi z^2) / (1 + (r/z)^2)^(5/2).
  const float W = 2000, z = 0.2f, r = 0.15f;
  const double eq3 = 3.0 * W / (2 * M_PI * z * z) / std::pow(1 + (r / z) * (r / z), 2.5);
  EXPECT_NEAR(FrohlichStress(3.0f, W, r * r, z), eq3, 1e-4 * eq3);
}

TEST(Cerruti, ChangesSignAcrossTheLoad) {
  const float v = 3, H = 100, z = 0.1f;
  EXPECT_GT(CerrutiStress(v, H, 0, 0.05f, 0.01f, z), 0.0f);   // ahead of the force
  EXPECT_LT(CerrutiStress(v, H, 0, -0.05f, 0.01f, z), 0.0f);  // behind it
  EXPECT_NEAR(CerrutiStress(v, H, 0, 0.0f, 0.05f, z), 0.0f, 1e-6);  // beside it
  EXPECT_NEAR(CerrutiStress(v, H, 0, 0.05f, 0.0f, z), -CerrutiStress(v, H, 0, -0.05f, 0.0f, z), 1e-3);
  // Eq. 12 for v = 3: 3 H x z^2 / (2 pi R^5).
  const double R = std::sqrt(0.05 * 0.05 + 0.1 * 0.1);
  EXPECT_NEAR(CerrutiStress(v, H, 0, 0.05f, 0.0f, z), 3 * H * 0.05 * 0.01 / (2 * M_PI * std::pow(R, 5)), 1e-2);
}

// A uniform pressure q over an area much wider than the depth, as a grid of contact
// loads of side a, gives q at every depth, also at depths below a (near field).
TEST(LoadStress, UniformPressureReachesDepthUnchanged) {
  const float q = 100e3f, a = 0.05f;
  const int n = 121;  // 6 m x 6 m of contacts
  for (float v : {3.0f, 5.0f}) {
    for (float z : {0.01f, 0.03f, 0.1f, 0.4f}) {
      for (float offset : {0.0f, 0.5f * a, 0.37f * a}) {  // under a load, between loads, elsewhere
        double sigma = 0;
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < n; ++i) {
            SurfaceLoad L;
            L.x = (i - n / 2) * a;
            L.y = (j - n / 2) * a;
            L.fz = q * a * a;
            L.area = a * a;
            sigma += LoadStress(L, v, offset - L.x, offset * 0.5f - L.y, z);
          }
        }
        // What reaches beyond 3 m at 0.4 m depth is about (1 - (3 / 3.03)^v) of q at most.
        EXPECT_NEAR(sigma, q, 0.01 * q) << "v = " << v << " z = " << z << " offset = " << offset;
      }
    }
  }
}

// Where the near field hands over to point loads (a neighbour at R = 2 a), a grid of
// area loads used to dip by 3 to 5 % at z of 1.2 to 1.8 times the side (v = 3 to 6):
// a point load is the square's centre value, not its mean. A tire's elements are
// about 9 mm wide and its top layer's mid-depth is 12.7 mm (z = 1.41 a), in that band.
TEST(LoadStress, GridOfAreaLoadsGivesItsPressureWhereNeighboursBecomePointLoads) {
  const float q = 100e3f, a = 0.009f;
  const int n = 161;  // 1.45 m wide: beyond it, less than 1e-4 q reaches 2.5 cm deep
  for (float v : {3.0f, 4.0f, 5.0f, 6.0f}) {
    for (float depth_in_sides : {0.9f, 1.1f, 1.3f, 1.41f, 1.54f, 1.7f, 1.85f, 2.1f, 2.6f}) {
      const float z = depth_in_sides * a;
      for (float offset : {0.0f, 0.25f * a, 0.37f * a, 0.5f * a}) {
        double sigma = 0;
        for (int j = 0; j < n; ++j) {
          for (int i = 0; i < n; ++i) {
            SurfaceLoad L;
            L.x = (i - n / 2) * a;
            L.y = (j - n / 2) * a;
            L.fz = q * a * a;
            L.area = a * a;
            sigma += LoadStress(L, v, offset - L.x, offset * 0.5f - L.y, z);
          }
        }
        EXPECT_NEAR(sigma, q, 0.01 * q) << "v = " << v << " z = " << depth_in_sides << " sides, offset = " << offset / a;
      }
    }
  }
}

// A single square load against its exact integral (a fine split into point loads), at
// every distance and depth around the hand-over: within 0.5 % of its pressure.
TEST(LoadStress, SingleAreaLoadMatchesItsIntegralAcrossTheNearFieldBoundary) {
  const float a = 0.009f;
  SurfaceLoad L;
  L.fz = 100;
  L.area = a * a;
  const double q = L.fz / L.area;
  for (float v : {3.0f, 5.0f, 6.0f}) {
    for (float zr : {0.5f, 1.0f, 1.4f, 1.8f, 2.5f}) {
      for (float rr : {0.0f, 0.8f, 1.2f, 1.6f, 1.9f, 2.1f, 2.6f, 3.5f}) {
        const float z = zr * a, dx = rr * a * 0.92f, dy = rr * a * 0.39f;
        double exact = 0;
        const int m = 100;
        for (int j = 0; j < m; ++j) {
          for (int i = 0; i < m; ++i) {
            const float sx = dx - (-0.5f * a + (i + 0.5f) * a / m), sy = dy - (-0.5f * a + (j + 0.5f) * a / m);
            exact += FrohlichStress(v, L.fz / (m * m), sx * sx + sy * sy, z);
          }
        }
        EXPECT_NEAR(LoadStress(L, v, dx, dy, z), exact, 0.005 * q) << "v = " << v << " z = " << zr << " r = " << rr << " sides";
      }
    }
  }
}

// The near field's ray directions are a table (the same on host and device): each
// entry the float nearest the cosine or sine of its float angle, and their reciprocals.
TEST(LoadStress, TheNearFieldsRayTableHoldsTheRoundedCosinesAndSines) {
  for (int k = 0; k < kNearFieldRays; ++k) {
    const float th = (k + 0.5f) * (2.0f * kPi / kNearFieldRays);
    const NearFieldRays& rays = NearFieldRayTable();
    EXPECT_EQ(rays.cos[k], float(std::cos(double(th)))) << "ray " << k;
    EXPECT_EQ(rays.sin[k], float(std::sin(double(th)))) << "ray " << k;
    EXPECT_EQ(rays.inv_cos[k], 1.0f / rays.cos[k]) << "ray " << k;
    EXPECT_EQ(rays.inv_sin[k], 1.0f / rays.sin[k]) << "ray " << k;
  }
}

TEST(LoadStress, HasNoSingularityUnderALoad) {
  SurfaceLoad L;
  L.fz = 1000;
  L.area = 0.01f;  // 10 cm square: 100 kPa
  for (float z : {1e-5f, 0.001f, 0.005f, 0.02f}) {
    const float s = LoadStress(L, 3.0f, 0, 0, z);
    EXPECT_TRUE(std::isfinite(s));
    EXPECT_LE(s, 1.0e5f * 1.0001f) << "z = " << z;  // never above the contact pressure
    EXPECT_GT(s, 0.9e5f) << "z = " << z;            // and close to it just below the surface
  }
  // On the axis under the square, against the disk of equal area (closed form):
  // q (1 - (z / sqrt(a^2 + z^2))^v); the square carries a little more at depth.
  const float z = 0.05f, a = 0.1f / std::sqrt(kPi);
  const double disk = 1e5 * (1 - std::pow(z / std::sqrt(a * a + z * z), 3.0));
  EXPECT_NEAR(LoadStress(L, 3.0f, 0, 0, z), disk, 0.03 * disk);
}

TEST(ConcentrationFactor, FollowsEquation4) {
  SoilConstants s{};
  s.min_density = 1200;
  s.max_density = 1800;
  s.concentration_mode = int32_t(ConcentrationMode::kFromDensity);
  EXPECT_FLOAT_EQ(ConcentrationFactor(s, 1200), 6.0f);
  EXPECT_FLOAT_EQ(ConcentrationFactor(s, 1800), 4.0f);
  EXPECT_FLOAT_EQ(ConcentrationFactor(s, 1500), 5.0f);
  EXPECT_FLOAT_EQ(ConcentrationFactor(s, 900), 6.0f);  // clamped
  s.concentration_mode = int32_t(ConcentrationMode::kFixed);
  s.concentration_factor = 3;
  EXPECT_FLOAT_EQ(ConcentrationFactor(s, 1500), 3.0f);
}

}  // namespace
}  // namespace vtim

namespace vtim {
namespace {

// The soil step's pair loop over a patch's nodes (PatchLoadStresses) gives every
// node the sum SumLoadStresses gives it, to the bit, and each pair LoadStress's
// stress to float rounding, near pairs (shallow nodes under large clusters) and
// far ones; SharePatchEnergy shares each node's energy as node by node.
TEST(StressBatch, APatchsNodesSumAsOneNodeAtATimeDoes) {
  std::vector<SurfaceLoad> loads;
  uint32_t seed = 7;
  auto uniform = [&seed](float lo, float hi) {
    seed = seed * 1664525u + 1013904223u;
    return lo + (hi - lo) * float(seed >> 8) / float(1u << 24);
  };
  for (int i = 0; i < 300; ++i) {
    SurfaceLoad L;
    L.x = uniform(-0.3f, 0.3f);
    L.y = uniform(-0.3f, 0.3f);
    L.fz = uniform(0.0f, 50.0f);
    L.fx = uniform(-10.0f, 10.0f);
    L.fy = uniform(-10.0f, 10.0f);
    L.area = i % 10 == 0 ? 4e-3f : 8e-5f;  // some large enough for near pairs
    loads.push_back(L);
  }
  std::vector<int32_t> used;
  for (int32_t i = 0; i < int32_t(loads.size()); i += 2) used.push_back(i);
  StressBatch b;
  b.Assign(loads.data(), used.data(), used.size());
  const size_t M = 37;  // not a multiple of any vector width
  std::vector<float> cx(M), cy(M), z(M), v(M), energy(M);
  for (size_t m = 0; m < M; ++m) {
    cx[m] = uniform(-0.35f, 0.35f);
    cy[m] = uniform(-0.35f, 0.35f);
    z[m] = m % 3 == 0 ? 0.01f : uniform(0.02f, 0.6f);
    v[m] = uniform(3.0f, 6.0f);
    energy[m] = m % 4 == 0 ? 0.0f : uniform(0.0f, 2.0f);
  }
  std::vector<float> part(used.size() * M), sigma(M), one(used.size());
  PatchLoadStresses(b, loads.data(), M, cx.data(), cy.data(), z.data(), v.data(), part.data(), sigma.data());
  int near = 0;
  std::vector<double> to_nodes(loads.size(), 0.0), to_patch(loads.size(), 0.0);
  for (size_t m = 0; m < M; ++m) {
    const float s = SumLoadStresses(b, loads.data(), v[m], cx[m], cy[m], z[m], one.data());
    EXPECT_EQ(s, sigma[m]) << "node " << m;
    double sum = 0;
    float largest = 0;
    for (size_t u = 0; u < used.size(); ++u) largest = std::max(largest, std::fabs(one[u]));
    for (size_t u = 0; u < used.size(); ++u) {
      EXPECT_EQ(one[u], part[u * M + m]);
      const SurfaceLoad& L = loads[size_t(used[u])];
      const float dx = cx[m] - L.x, dy = cy[m] - L.y;
      near += dx * dx + dy * dy + z[m] * z[m] < 4.0f * L.area;
      const float exact = LoadStress(L, v[m], dx, dy, z[m]);
      // Float rounding of the pair, where the tangential part cancels the normal one
      // rounding of the node's largest pair.
      EXPECT_NEAR(part[u * M + m], exact, 2e-6f * std::fabs(exact) + 1e-6f * largest);
      sum += std::max(0.0f, one[u]);
    }
    if (!(energy[m] > 0) || !(sum > 0)) continue;
    for (size_t u = 0; u < used.size(); ++u) {
      to_nodes[size_t(used[u])] += double(energy[m]) * double(std::max(0.0f, one[u])) / sum;
    }
  }
  EXPECT_GT(near, 0);
  std::vector<double> sums(M), acc(used.size());
  SharePatchEnergy(used.size(), M, part.data(), energy.data(), used.data(), sums.data(), acc.data(), to_patch.data());
  for (size_t i = 0; i < loads.size(); ++i) EXPECT_EQ(to_nodes[i], to_patch[i]) << "load " << i;
}

// SoilParameters::cerruti_form = kPaper: the tangential load's stress is Eq. 12 as
// printed, 3 H x z^2 / (2 pi R^5), whatever the node's v; the default is the project's
// v (v - 2) H x z^(v-1) / (2 pi R^(v+2)), 2 to 3 times that under and ahead of the load.
TEST(CerrutiForm, PaperOptionGivesEquation12AsPrintedForAnyV) {
  SoilParameters p = DefaultSoilParameters(Uscs::kCL);
  p.concentration_mode = ConcentrationMode::kFixed;
  SurfaceLoad L;
  L.fx = 300;
  L.fy = 0;
  L.area = 1e-6f;  // a 1 mm square: the area correction is below 1e-4 here
  const double H = 300;
  for (double v : {3.0, 4.0, 5.0, 6.0}) {
    p.concentration_factor = v;
    for (auto [x, y, z] : {std::tuple{0.05, 0.02, 0.1}, std::tuple{0.02, 0.0, 0.05}, std::tuple{-0.1, 0.03, 0.2}}) {
      const double R = std::sqrt(x * x + y * y + z * z);
      p.cerruti_form = CerrutiForm::kPaper;
      ASSERT_TRUE(p.Validate().ok());
      SoilConstants s = MakeSoilConstants(p);
      const float fv = ConcentrationFactor(s, 1500);
      const double paper = 3 * H * x * z * z / (2 * M_PI * std::pow(R, 5));
      EXPECT_NEAR(LoadStress(L, fv, TangentialConcentrationFactor(s, fv), float(x), float(y), float(z)), paper,
                  1e-3 * std::fabs(paper))
          << "v = " << v;
      p.cerruti_form = CerrutiForm::kMomentEquilibrium;
      s = MakeSoilConstants(p);
      const double project = v * (v - 2) * H * x * std::pow(z, v - 1) / (2 * M_PI * std::pow(R, v + 2));
      EXPECT_NEAR(LoadStress(L, fv, TangentialConcentrationFactor(s, fv), float(x), float(y), float(z)), project,
                  1e-3 * std::fabs(project))
          << "v = " << v;
    }
  }
  p.cerruti_form = CerrutiForm(7);
  EXPECT_FALSE(p.Validate().ok());
}

}  // namespace
}  // namespace vtim
