#include "vtim/mechanics/subsoil_stress.h"

#include <gtest/gtest.h>

#include <cmath>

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
