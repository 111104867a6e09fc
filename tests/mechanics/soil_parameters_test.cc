#include "vtim/mechanics/soil_parameters.h"

#include <cmath>

#include "vtim/mechanics/soil_state.h"

#include <gtest/gtest.h>

namespace vtim {
namespace {

TEST(SoilParameters, EveryClassDefaultIsValid) {
  for (int c = 0; c < kUscsCount; ++c) {
    const SoilParameters p = DefaultSoilParameters(Uscs(c));
    EXPECT_TRUE(p.Validate().ok()) << UscsName(Uscs(c)) << ": " << p.Validate().ToString();
    EXPECT_LT(p.min_dry_density, p.vcc_density) << UscsName(Uscs(c));
    EXPECT_LT(p.vcc_density, p.max_dry_density) << UscsName(Uscs(c));
  }
}

TEST(SoilParameters, ClassesDiffer) {
  EXPECT_GT(DefaultSoilParameters(Uscs::kCH).cohesion, DefaultSoilParameters(Uscs::kSP).cohesion);
  EXPECT_GT(DefaultSoilParameters(Uscs::kGW).friction_angle, DefaultSoilParameters(Uscs::kCH).friction_angle);
  EXPECT_DOUBLE_EQ(DefaultSoilParameters(Uscs::kCL).vcc_stress, 140.35e3);  // the seed paper's sigma_k
}

TEST(InitialState, DenserWhereTheConeIndexIsHigherAndOnTheVirginCurve) {
  const SoilParameters cl = DefaultSoilParameters(Uscs::kCL);
  float last = 0;
  for (float rci : {20.0f, 40.0f, 80.0f, 160.0f, 300.0f}) {
    const float rho = InitialDensity(cl, rci);
    EXPECT_GT(rho, last) << "RCI " << rci;
    EXPECT_GE(rho, cl.min_dry_density);
    EXPECT_LE(rho, cl.max_dry_density);
    last = rho;
  }
  // RCI 40 psi: sigma_p = 40 * 6894.757 / 5 = 55.2 kPa on the CL virgin curve.
  EXPECT_NEAR(InitialDensity(cl, 40), 1400 + 300 * std::log10(55158.0 / 140350.0), 0.5);
  EXPECT_DOUBLE_EQ(InitialPreconsolidation(0), 20e3);
}

TEST(SoilParameters, ValidateNamesTheField) {
  SoilParameters p;
  p.max_dry_density = p.min_dry_density - 1;
  EXPECT_NE(p.Validate().message().find("max_dry_density"), std::string::npos);
  p = SoilParameters();
  p.saturation = 1.5;
  EXPECT_NE(p.Validate().message().find("saturation"), std::string::npos);
}

TEST(Uscs, NamesRoundTrip) {
  for (int c = 1; c < kUscsCount; ++c) {
    ASSERT_TRUE(ParseUscs(UscsName(Uscs(c))).has_value());
    EXPECT_EQ(int(*ParseUscs(UscsName(Uscs(c)))), c);
  }
  EXPECT_EQ(ParseUscs("cl"), Uscs::kCL);
  EXPECT_FALSE(ParseUscs("XX").has_value());
}

}  // namespace
}  // namespace vtim
