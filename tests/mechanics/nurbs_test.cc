#include "vtim/mechanics/nurbs.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace vtim {
namespace {

TEST(NurbsBasis, MatchesHandComputedQuadraticValues) {
  // Degree 2, knots 0 0 0 1 2 3 4 4 4: at u = 2.5 (span 4) the non-zero functions are
  // N_2 = (3 - u)^2 / 2 = 1/8, N_3 = 3/4, N_4 = (u - 2)^2 / 2 = 1/8, with slopes
  // -1/2, 0, 1/2.
  const float knots[] = {0, 0, 0, 1, 2, 3, 4, 4, 4};
  const int span = FindKnotSpan(knots, 2, 6, 2.5f);
  ASSERT_EQ(span, 4);
  float N[kMaxNurbsDegree + 1], dN[kMaxNurbsDegree + 1];
  BasisFunctions(knots, span, 2, 2.5f, N, dN);
  EXPECT_NEAR(N[0], 0.125, 1e-7);
  EXPECT_NEAR(N[1], 0.75, 1e-7);
  EXPECT_NEAR(N[2], 0.125, 1e-7);
  EXPECT_NEAR(dN[0], -0.5, 1e-6);
  EXPECT_NEAR(dN[1], 0.0, 1e-6);
  EXPECT_NEAR(dN[2], 0.5, 1e-6);
}

TEST(NurbsBasis, BernsteinCaseOnASingleSpan) {
  // Knots 0 0 0 0 1 1 1 1: the cubic Bernstein polynomials.
  const float knots[] = {0, 0, 0, 0, 1, 1, 1, 1};
  float N[kMaxNurbsDegree + 1], dN[kMaxNurbsDegree + 1];
  const float u = 0.3f;
  BasisFunctions(knots, FindKnotSpan(knots, 3, 4, u), 3, u, N, dN);
  const float v = 1 - u;
  EXPECT_NEAR(N[0], v * v * v, 1e-6);
  EXPECT_NEAR(N[1], 3 * u * v * v, 1e-6);
  EXPECT_NEAR(N[2], 3 * u * u * v, 1e-6);
  EXPECT_NEAR(N[3], u * u * u, 1e-6);
  EXPECT_NEAR(dN[0], -3 * v * v, 1e-5);
  EXPECT_NEAR(dN[3], 3 * u * u, 1e-5);
}

TEST(NurbsBasis, PartitionOfUnityForEveryDegreeAndKnotVector) {
  std::mt19937 rng(3);
  for (int degree = 1; degree <= kMaxNurbsDegree; ++degree) {
    for (int trial = 0; trial < 20; ++trial) {
      const int count = degree + 1 + int(rng() % 6);
      std::vector<float> knots;
      float t = 0;
      for (int i = 0; i < count + degree + 1; ++i) {
        if (i > degree && i <= count) t += 0.1f + float(rng() % 100) / 50.0f;  // non-uniform interior
        knots.push_back(t);
      }
      std::uniform_real_distribution<float> du(knots[degree], knots[count]);
      for (int k = 0; k < 20; ++k) {
        const float u = du(rng);
        float N[kMaxNurbsDegree + 1], dN[kMaxNurbsDegree + 1];
        BasisFunctions(knots.data(), FindKnotSpan(knots.data(), degree, count, u), degree, u, N, dN);
        float sum = 0, dsum = 0;
        for (int i = 0; i <= degree; ++i) {
          EXPECT_GE(N[i], -1e-6f);
          sum += N[i];
          dsum += dN[i];
        }
        EXPECT_NEAR(sum, 1.0, 1e-5) << "degree " << degree << " u " << u;
        EXPECT_NEAR(dsum, 0.0, 1e-3) << "degree " << degree << " u " << u;
      }
    }
  }
}

// A patch over [0, 2] x [0, 1] from flat data.
NurbsPatch Patch(int du, int dv, int cu, int cv, std::vector<float> ku, std::vector<float> kv, std::vector<float> z,
                 std::vector<float> w) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{du, dv, cu, cv, 0.0f, 0.0f, 2.0f, 1.0f};
  p.data = ku;
  p.data.insert(p.data.end(), kv.begin(), kv.end());
  for (size_t i = 0; i < z.size(); ++i) {
    p.data.push_back(z[i]);
    p.data.push_back(w[i]);
  }
  return p;
}

TEST(NurbsPatch, RationalQuadraticMatchesItsClosedForm) {
  // Along u: z = (0, 1, 0) with weights (1, 3, 1) on one Bezier span; every row of v
  // is the same, so dz(u) = 2 u (1 - u) w / ((1 - u)^2 + 2 u (1 - u) w + u^2).
  const float w = 3.0f;
  NurbsPatch p = Patch(2, 1, 3, 2, {0, 0, 0, 1, 1, 1}, {0, 0, 1, 1}, {0, 1, 0, 0, 1, 0}, {1, w, 1, 1, w, 1});
  ASSERT_TRUE(ValidateNurbsPatch(p).ok());
  for (float u : {0.1f, 0.25f, 0.5f, 0.8f}) {
    const float x = 2.0f * u;
    const float num = 2 * u * (1 - u) * w, den = (1 - u) * (1 - u) + 2 * u * (1 - u) * w + u * u;
    const SurfaceSample s = EvaluateNurbsPatch(p.header, p.data.data(), x, 0.4f);
    EXPECT_NEAR(s.height, num / den, 1e-6) << "u = " << u;
    EXPECT_NEAR(s.dhdy, 0.0, 1e-6);
  }
  EXPECT_NEAR(EvaluateNurbsPatch(p.header, p.data.data(), 1.0f, 0.5f).height, w / (1 + w), 1e-6);
}

TEST(NurbsPatch, SlopesMatchFiniteDifferences) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> zd(-0.2f, 0.2f), wd(0.5f, 2.0f);
  std::vector<float> z(5 * 4), w(5 * 4);
  for (size_t i = 0; i < z.size(); ++i) {
    z[i] = zd(rng);
    w[i] = wd(rng);
  }
  NurbsPatch p = Patch(3, 2, 5, 4, {0, 0, 0, 0, 0.4f, 1, 1, 1, 1}, {0, 0, 0, 0.5f, 1, 1, 1}, z, w);
  ASSERT_TRUE(ValidateNurbsPatch(p).ok());
  const float d = 1e-3f;
  for (int k = 0; k < 40; ++k) {
    const float x = 0.05f + 0.047f * k, y = 0.03f + 0.023f * k;
    const SurfaceSample s = EvaluateNurbsPatch(p.header, p.data.data(), x, y);
    const float fx = (EvaluateNurbsPatch(p.header, p.data.data(), x + d, y).height -
                      EvaluateNurbsPatch(p.header, p.data.data(), x - d, y).height) / (2 * d);
    const float fy = (EvaluateNurbsPatch(p.header, p.data.data(), x, y + d).height -
                      EvaluateNurbsPatch(p.header, p.data.data(), x, y - d).height) / (2 * d);
    EXPECT_NEAR(s.dhdx, fx, 2e-3) << "at " << x << ", " << y;
    EXPECT_NEAR(s.dhdy, fy, 2e-3) << "at " << x << ", " << y;
  }
}

TEST(NurbsPatch, AddsNothingOutsideItsRectangle) {
  NurbsPatch p = Patch(1, 1, 2, 2, {0, 0, 1, 1}, {0, 0, 1, 1}, {1, 1, 1, 1}, {1, 1, 1, 1});
  EXPECT_NEAR(EvaluateNurbsPatch(p.header, p.data.data(), 1.0f, 0.5f).height, 1.0, 1e-6);
  EXPECT_EQ(EvaluateNurbsPatch(p.header, p.data.data(), -0.01f, 0.5f).height, 0.0f);
  EXPECT_EQ(EvaluateNurbsPatch(p.header, p.data.data(), 1.0f, 1.01f).height, 0.0f);
}

TEST(NurbsPatch, ValidationNamesTheBadField) {
  NurbsPatch p = Patch(1, 1, 2, 2, {0, 0.5f, 0.2f, 1}, {0, 0, 1, 1}, {1, 1, 1, 1}, {1, 1, 1, 1});
  Status s = ValidateNurbsPatch(p);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("knots_u[2]"), std::string::npos) << s.message();
  NurbsPatch q = Patch(1, 1, 2, 2, {0, 0, 1, 1}, {0, 0, 1, 1}, {1, 1, 1, 1}, {1, -1, 1, 1});
  s = ValidateNurbsPatch(q);
  EXPECT_NE(s.message().find("weights[0][1]"), std::string::npos) << s.message();
  NurbsPatch r = q;
  r.header.degree_u = 9;
  EXPECT_NE(ValidateNurbsPatch(r).message().find("degree_u"), std::string::npos);
}

}  // namespace
}  // namespace vtim
