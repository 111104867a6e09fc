#include "vtim/mechanics/soil_parameters.h"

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
