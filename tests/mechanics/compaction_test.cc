#include "vtim/mechanics/compaction.h"

#include <gtest/gtest.h>

#include <cmath>

#include "vtim/mechanics/shear.h"

namespace vtim {
namespace {

SoilConstants Clay() {
  SoilParameters p = DefaultSoilParameters(Uscs::kCL);
  p.compression_time = 0.1;
  p.rebound_time = 0.05;
  return MakeSoilConstants(p);
}

// Runs a node under constant stress for `duration` in steps of dt.
SoilNode Hold(const SoilConstants& s, SoilNode n, float sigma, double duration, double dt, double* energy = nullptr) {
  const int steps = int(std::lround(duration / dt));
  double e = 0;
  for (int i = 0; i < steps; ++i) e += UpdateSoilNode(s, 0.0254f, 0.0025f, sigma, float(dt), &n).energy;
  if (energy) *energy = e;
  return n;
}

TEST(Compaction, ConstantStressFollowsTheExponentialOfEquation11) {
  const SoilConstants s = Clay();
  const float sigma = 300e3f, rho0 = 1250;
  const float rho_eq = EquilibriumDensity(s, rho0, sigma);
  ASSERT_GT(rho_eq, rho0);
  EXPECT_NEAR(rho_eq, VirginDensity(s, sigma), 1e-3);  // virgin soil: on the VCC
  for (double t : {0.05, 0.1, 0.3}) {
    const SoilNode n = Hold(s, RestingNode(rho0), sigma, t, 1e-3);
    const double expected = rho_eq + (rho0 - rho_eq) * std::exp(-t / 0.1);
    EXPECT_NEAR(n.density, expected, 0.05) << "t = " << t;
  }
}

TEST(Compaction, EndStateUnderConstantStressDoesNotDependOnDt) {
  const SoilConstants s = Clay();
  const SoilNode reference = Hold(s, RestingNode(1250), 250e3f, 0.2, 1e-4);
  for (double dt : {1e-3, 1e-2, 1e-1}) {
    const SoilNode n = Hold(s, RestingNode(1250), 250e3f, 0.2, dt);
    EXPECT_NEAR(n.density, reference.density, 0.02) << "dt = " << dt;
  }
}

// With tau_c = 1 s a step moves a node nearly at equilibrium by (gap) dt / tau_c; once
// that is below half an ulp of the density (6e-5 kg/m^3 at 1250 to 2048) float32 rounded
// it away and the node stopped short: 0.06 kg/m^3 at dt = 1 ms, 0.6 at 0.1 ms.
TEST(Compaction, SlowRelaxationReachesItsClosedFormAtAnyDt) {
  SoilParameters p = DefaultSoilParameters(Uscs::kCL);
  p.compression_time = 1.0;
  p.rebound_time = 0.2;
  const SoilConstants s = MakeSoilConstants(p);
  const float sigma = 300e3f, rho0 = 1250;
  const double rho_eq = EquilibriumDensity(s, rho0, sigma);
  for (double dt : {1e-4, 2.5e-4, 1e-3, 5e-3}) {
    for (double t : {3.0, 12.0}) {
      const SoilNode n = Hold(s, RestingNode(rho0), sigma, t, dt);
      const double expected = rho_eq + (rho0 - rho_eq) * std::exp(-t / 1.0);
      EXPECT_NEAR(double(n.density) + n.density_residual, expected, 0.01) << "dt = " << dt << " t = " << t;
      EXPECT_NEAR(n.density, expected, 0.01) << "dt = " << dt << " t = " << t;
    }
    // Unloaded, it rebounds by R_c toward peak - R_c, with tau_r.
    SoilNode n = Hold(s, RestingNode(rho0), sigma, 12.0, dt);
    const double peak = double(n.density) + n.density_residual;
    n = Hold(s, n, 0.0f, 3.0, dt);
    EXPECT_NEAR(double(n.density) + n.density_residual, peak - p.rebound_constant, 0.01) << "dt = " << dt;
  }
}

TEST(Compaction, BelowPreconsolidationItCompactsOnlyAlongTheRecompressionLine) {
  const SoilConstants s = Clay();
  // Load to 400 kPa long enough to reach the VCC, unload (rebound), reload to 200 kPa.
  SoilNode n = Hold(s, RestingNode(1250), 400e3f, 2.0, 1e-3);
  const float peak = n.peak_density;
  EXPECT_NEAR(peak, VirginDensity(s, 400e3f), 0.1);
  n = Hold(s, n, 0.0f, 1.0, 1e-3);
  ASSERT_LT(n.density, peak);
  n = Hold(s, n, 200e3f, 2.0, 1e-3);
  const float lsig_p = Log10Preconsolidation(s, peak);
  const float recompression = peak - s.recompression_index * (lsig_p - std::log10(200e3f));
  EXPECT_NEAR(n.density, recompression, 0.1);
  EXPECT_GT(VirginDensity(s, 200e3f), 0.0f);
  EXPECT_LT(n.density, peak);  // never back onto the virgin curve below sigma_p
  EXPECT_LT(VirginDensity(s, 200e3f), recompression);  // and not down to the VCC either
}

TEST(Compaction, ReboundTakesTheRulesBranchOnEachSideOfTwiceTheReboundConstant) {
  const SoilConstants s = Clay();
  const float rc = s.rebound_constant;
  // Large gain (>= 2 R_c): rebound by R_c.
  SoilNode big = Hold(s, RestingNode(1250), 400e3f, 1.0, 1e-3);
  const float gain_big = big.density - 1250;
  ASSERT_GE(gain_big, 2 * rc);
  const float top_big = big.density;
  big = Hold(s, big, 0.0f, 1.0, 1e-3);
  EXPECT_NEAR(top_big - big.density, rc, 0.01);
  // Small gain (< 2 R_c): a short, light load just past the preconsolidation stress.
  const float sigma_p = std::pow(10.0f, Log10Preconsolidation(s, 1250));
  SoilNode small = Hold(s, RestingNode(1250), sigma_p * 1.05f, 0.01, 1e-3);
  const float gain_small = small.density - 1250;
  ASSERT_GT(gain_small, 0.0f);
  ASSERT_LT(gain_small, 2 * rc);
  const float top_small = small.density;
  small = Hold(s, small, 0.0f, 1.0, 1e-3);
  EXPECT_NEAR(top_small - small.density, 0.5f * gain_small, 0.01);
}

TEST(Compaction, EnergyGrowsOnlyInCompressionAndNeverDecreases) {
  const SoilConstants s = Clay();
  SoilNode n = RestingNode(1250);
  float last = 0;
  for (int i = 0; i < 3000; ++i) {
    const float sigma = 300e3f * std::max(0.0f, std::sin(float(i) * 0.01f));  // loads and releases
    const float before = n.density;
    const NodeStep step = UpdateSoilNode(s, 0.0254f, 0.0025f, sigma, 1e-3f, &n);
    EXPECT_GE(n.energy, last);
    if (n.density <= before) EXPECT_EQ(step.energy, 0.0f) << "step " << i;
    if (step.energy > 0) {
      EXPECT_GT(n.density, before);
      EXPECT_NEAR(step.energy, sigma * 0.0025f * step.compression, 1e-9 + 1e-5 * step.energy);
    }
    last = n.energy;
  }
  EXPECT_GT(n.energy, 0.0f);
}

TEST(Compaction, LightStressOnVirginSoilDoesNothing) {
  const SoilConstants s = Clay();
  const float sigma_p = std::pow(10.0f, Log10Preconsolidation(s, 1250));
  SoilNode n = Hold(s, RestingNode(1250), 0.5f * sigma_p, 1.0, 1e-3);
  EXPECT_FLOAT_EQ(n.density, 1250.0f);
  EXPECT_EQ(n.energy, 0.0f);
}

TEST(Compaction, LayerThicknessConservesMass) {
  SoilNode n = RestingNode(1250);
  n.density = 1500;
  EXPECT_FLOAT_EQ(LayerThickness(n, 0.03f) * n.density, 0.03f * 1250.0f);
}

TEST(Janosi, ReachesSixtyThreePercentAtTheShearModulus) {
  const float c = 5e3f, tanphi = std::tan(0.5f), sigma = 80e3f, K = 0.02f;
  const float tau_max = c + sigma * tanphi;
  EXPECT_NEAR(JanosiShearStress(c, tanphi, sigma, K, K) / tau_max, 0.632, 1e-3);
  EXPECT_NEAR(JanosiShearStress(c, tanphi, sigma, 10 * K, K) / tau_max, 1.0, 1e-4);
  EXPECT_EQ(JanosiShearStress(c, tanphi, sigma, 0, K), 0.0f);
}

TEST(Bulldozing, PassiveCoefficientForKnownAngles) {
  EXPECT_NEAR(PassiveCoefficient(0.0f), 1.0, 1e-6);
  EXPECT_NEAR(PassiveCoefficient(30.0f * float(M_PI) / 180), 3.0, 1e-5);
  EXPECT_NEAR(PassiveCoefficient(45.0f * float(M_PI) / 180), 5.8284, 1e-3);
  // Eq. 14 at failure for a 0.3 m contact 5 cm deep in phi = 30 deg, c = 2 kPa sand.
  const float F = BulldozingForce(0.3f, 0.05f, 16e3f, 2e3f, 3.0f, 1.0f, 0.01f);
  EXPECT_NEAR(F, 0.3 * (0.5 * 16e3 * 0.0025 * 3 + 2 * 2e3 * 0.05 * std::sqrt(3.0)), 0.5);
  EXPECT_NEAR(BermWidth(0.05f, 30.0f * float(M_PI) / 180), 0.05 / std::tan(30 * M_PI / 180), 1e-5);
}

}  // namespace
}  // namespace vtim
