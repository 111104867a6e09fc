#include "vtim/mechanics/bicubic.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <vector>

namespace vtim {
namespace {

// A block of `cells` cells with a one-node halo before and two after, sampled from f.
struct Block {
  std::vector<float> data;
  HaloGridView view;
  Block(int cells, float spacing, const std::function<double(double, double)>& f) {
    const int stride = cells + 3;
    data.resize(size_t(stride) * stride);
    for (int j = -1; j <= cells + 1; ++j) {
      for (int i = -1; i <= cells + 1; ++i) data[size_t(j + 1) * stride + (i + 1)] = float(f(i * spacing, j * spacing));
    }
    view = HaloGridView{data.data(), stride, 1, cells, spacing};
  }
};

TEST(Bicubic, ReproducesAPlaneWithItsSlopes) {
  auto plane = [](double x, double y) { return 2.0 + 0.3 * x - 0.7 * y; };
  Block b(16, 0.5f, plane);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0.0f, 8.0f);
  for (int k = 0; k < 1000; ++k) {
    const float x = u(rng), y = u(rng);
    const SurfaceSample s = SampleBicubic(b.view, x, y);
    EXPECT_NEAR(s.height, plane(x, y), 1e-5);
    EXPECT_NEAR(s.dhdx, 0.3, 1e-5);
    EXPECT_NEAR(s.dhdy, -0.7, 1e-5);
  }
}

TEST(Bicubic, ReproducesQuadraticsExactly) {
  auto quad = [](double x, double y) { return 0.05 * x * x + 0.02 * x * y - 0.03 * y * y + 1.0; };
  Block b(8, 1.0f, quad);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 8.0f);
  for (int k = 0; k < 1000; ++k) {
    const float x = u(rng), y = u(rng);
    const SurfaceSample s = SampleBicubic(b.view, x, y);
    EXPECT_NEAR(s.height, quad(x, y), 2e-5);
    EXPECT_NEAR(s.dhdx, 0.1 * x + 0.02 * y, 2e-5);
    EXPECT_NEAR(s.dhdy, 0.02 * x - 0.06 * y, 2e-5);
  }
}

TEST(Bicubic, PassesThroughEveryNode) {
  auto f = [](double x, double y) { return std::sin(x) * std::cos(0.5 * y); };
  Block b(8, 0.25f, f);
  for (int j = 0; j <= 8; ++j) {
    for (int i = 0; i <= 8; ++i) EXPECT_NEAR(SampleBicubic(b.view, i * 0.25f, j * 0.25f).height, f(i * 0.25, j * 0.25), 1e-6);
  }
}

// Error on a smooth surface falls as h^3: halving the spacing divides it by about 8.
TEST(Bicubic, ErrorOnASmoothSurfaceIsThirdOrder) {
  auto f = [](double x, double y) { return std::sin(1.3 * x) * std::cos(0.9 * y); };
  double err[2];
  for (int level = 0; level < 2; ++level) {
    const float h = level == 0 ? 0.2f : 0.1f;
    const int cells = int(std::lround(3.2 / h));
    Block b(cells, h, f);
    double worst = 0;
    for (int k = 0; k < 400; ++k) {
      const double x = 0.1 + 3.0 * (k % 20) / 20.0 + 0.013, y = 0.1 + 3.0 * (k / 20) / 20.0 + 0.007;
      worst = std::max(worst, std::fabs(SampleBicubic(b.view, float(x), float(y)).height - f(x, y)));
    }
    err[level] = worst;
  }
  EXPECT_LT(err[0], 1.5e-3);  // bound for h = 0.2 m on this surface
  EXPECT_GT(err[0] / err[1], 6.0);
}

TEST(Bicubic, SlopesAreContinuousAcrossCellEdges) {
  auto f = [](double x, double y) { return std::sin(2.0 * x) + 0.5 * std::cos(3.0 * y) * x; };
  Block b(8, 0.5f, f);
  for (int e = 1; e < 8; ++e) {
    const float edge = e * 0.5f, y = 1.37f, eps = 1e-3f;
    const SurfaceSample left = SampleBicubic(b.view, edge - eps, y), right = SampleBicubic(b.view, edge + eps, y);
    EXPECT_NEAR(left.dhdx, right.dhdx, 0.02) << "edge x = " << edge;
    EXPECT_NEAR(left.dhdy, right.dhdy, 0.02) << "edge x = " << edge;
  }
}

TEST(Bicubic, SlopesMatchFiniteDifferences) {
  auto f = [](double x, double y) { return std::sin(1.1 * x) * std::cos(0.7 * y) + 0.1 * x * y; };
  Block b(16, 0.25f, f);
  const float d = 1e-2f;
  for (int k = 0; k < 50; ++k) {
    const float x = 0.3f + 0.07f * k, y = 3.5f - 0.05f * k;
    const SurfaceSample s = SampleBicubic(b.view, x, y);
    const float fx = (SampleBicubic(b.view, x + d, y).height - SampleBicubic(b.view, x - d, y).height) / (2 * d);
    const float fy = (SampleBicubic(b.view, x, y + d).height - SampleBicubic(b.view, x, y - d).height) / (2 * d);
    EXPECT_NEAR(s.dhdx, fx, 5e-3);
    EXPECT_NEAR(s.dhdy, fy, 5e-3);
  }
}

// OpenCRG's evaluation: a step from one node to the next is a straight ramp across
// the cell, with no overshoot in the cells beside it, and the grid's own choice.
TEST(Bilinear, KeepsAStepARampWithoutOvershoot) {
  auto step = [](double x, double) { return x >= 2.0 ? 0.2 : 0.0; };
  Block b(8, 0.5f, step);
  b.view.interpolation = BaseInterpolation::kBilinear;
  for (float x = 0.0f; x <= 4.0f; x += 0.05f) {
    const double want = x <= 1.5f ? 0.0 : (x >= 2.0f ? 0.2 : 0.2 * (x - 1.5) / 0.5);
    EXPECT_NEAR(SampleBase(b.view, x, 1.3f).height, want, 1e-6) << x;
    EXPECT_NEAR(SampleBilinear(b.view, x, 1.3f).dhdy, 0.0, 1e-6) << x;
  }
  EXPECT_NEAR(SampleBilinear(b.view, 1.7f, 1.3f).dhdx, 0.4, 1e-5);
  // The bicubic default overshoots the same step by 2/27 of its height.
  b.view.interpolation = BaseInterpolation::kBicubic;
  EXPECT_NEAR(SampleBase(b.view, 2.0f + 0.5f / 3, 1.3f).height, 0.2 + 0.2 * 2 / 27, 1e-5);
}

TEST(Bilinear, ReproducesABilinearFunctionWithItsSlopes) {
  auto f = [](double x, double y) { return 1.0 + 0.2 * x - 0.1 * y + 0.05 * x * y; };
  Block b(4, 1.0f, f);
  std::mt19937 rng(2);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int k = 0; k < 200; ++k) {
    // Within one cell, where the function is bilinear in the cell's own coordinates.
    const float x = 1.0f + u(rng), y = 2.0f + u(rng);
    const SurfaceSample s = SampleBilinear(b.view, x, y);
    EXPECT_NEAR(s.height, f(x, y), 1e-5);
    EXPECT_NEAR(s.dhdx, 0.2 + 0.05 * y, 1e-5);
    EXPECT_NEAR(s.dhdy, -0.1 + 0.05 * x, 1e-5);
  }
}

TEST(SurfaceNormal, IsUnitAndUpward) {
  const Normal n = SurfaceNormal(SurfaceSample{0, 0.5f, -0.25f});
  EXPECT_NEAR(n.x * n.x + n.y * n.y + n.z * n.z, 1.0, 1e-6);
  EXPECT_GT(n.z, 0);
  EXPECT_NEAR(n.x / n.z, -0.5, 1e-6);
  EXPECT_NEAR(n.y / n.z, 0.25, 1e-6);
}

}  // namespace
}  // namespace vtim
