#include "vtim/mechanics/tire.h"

#include <gtest/gtest.h>

#include <cmath>

namespace vtim {
namespace {

// Flat rigid ground at z = 0, or a plane of slope `slope` in x.
struct Ground {
  float slope = 0;
  TerrainSample At(double x) const {
    TerrainSample s;
    s.height = float(slope * x);
    const float inv = 1.0f / std::sqrt(1 + slope * slope);
    s.normal[0] = -slope * inv;
    s.normal[1] = 0;
    s.normal[2] = inv;
    return s;
  }
};

SoilConstants Sand() { return MakeSoilConstants(DefaultSoilParameters(Uscs::kSM)); }

struct Step {
  WheelForces forces;
  std::vector<SurfaceLoad> loads;
  size_t candidates = 0;
};

Step StepTire(const TireParameters& t, const WheelState& w, std::vector<TireElementState>* state, const Ground& g = {},
         float dt = 1e-3f) {
  std::vector<int32_t> index;
  std::vector<double> x, y;
  TireCandidates(t, w, g.slope * w.center[0] + 0.02, &index, &x, &y);  // terrain within 2 cm of the plane
  std::vector<TerrainSample> samples;
  for (size_t k = 0; k < index.size(); ++k) samples.push_back(g.At(x[k]));
  Step s;
  s.candidates = index.size();
  std::vector<int32_t> load_element;
  TireForces(t, w, Sand(), dt, index, samples, state->data(), &s.loads, &load_element, &s.forces);
  return s;
}

TireParameters Springs() {  // radial springs only: the closed form applies
  TireParameters t = PaperTire();
  t.interradial_stiffness = 0;
  t.radial_damping = 0;
  return t;
}

TEST(Tire, CarriesItsLoadOnRigidGroundWithTheDeflectionKPredicts) {
  const TireParameters t = Springs();
  const double W = 20e3;
  // Continuum of elements: F(d) = rings k (N / 2 pi) (4/3) d^1.5 sqrt(2 / R).
  const double predicted =
      std::pow(W / (t.rings * t.radial_stiffness * (t.elements / (2 * M_PI)) * (4.0 / 3.0) * std::sqrt(2 / t.radius)),
               2.0 / 3.0);
  double lo = 0.0, hi = 0.2;
  for (int it = 0; it < 60; ++it) {  // bisection on the deflection
    const double d = 0.5 * (lo + hi);
    WheelState w;
    w.center[2] = t.radius - d;
    std::vector<TireElementState> state(size_t(t.element_count()));
    (StepTire(t, w, &state).forces.force[2] < W ? lo : hi) = d;
  }
  EXPECT_NEAR(lo, predicted, 0.03 * predicted) << "deflection " << lo << " m, predicted " << predicted << " m";
}

TEST(Tire, AtRestOnFlatGroundTheForceIsVerticalAndTheMomentZero) {
  const TireParameters t = PaperTire();
  WheelState w;
  w.center[2] = t.radius - 0.04;
  std::vector<TireElementState> state(size_t(t.element_count()));
  StepTire(t, w, &state);  // settle the damping's memory
  const Step s = StepTire(t, w, &state);
  EXPECT_GT(s.forces.force[2], 5e3);
  EXPECT_NEAR(s.forces.force[0], 0.0, 1e-3 * s.forces.force[2]);
  EXPECT_NEAR(s.forces.force[1], 0.0, 1e-3 * s.forces.force[2]);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(s.forces.moment[a], 0.0, 1e-3 * s.forces.force[2] * t.radius);
  // The activity array queried only a band of the tire, and the contacts are a part of it.
  EXPECT_LT(s.candidates, size_t(t.element_count() / 5));
  EXPECT_GT(s.forces.contacts, 0);
  EXPECT_LE(size_t(s.forces.contacts), s.candidates);
  // The soil carries exactly what the wheel feels.
  double fz = 0;
  for (const SurfaceLoad& L : s.loads) fz += L.fz;
  EXPECT_NEAR(fz, s.forces.force[2], 1e-3 * fz);
}

TEST(Tire, UnderDriveSlipTractionAndTheAxleMomentBalance) {
  const TireParameters t = PaperTire();
  WheelState w;
  w.center[2] = t.radius - 0.04;
  w.velocity[0] = 2.0f;
  w.angular_velocity[1] = 2.0f / float(t.radius - 0.02) * 1.2f;  // 20 % drive slip (rolling forward: +y spin)
  std::vector<TireElementState> state(size_t(t.element_count()));
  Step s;
  for (int i = 0; i < 50; ++i) s = StepTire(t, w, &state);  // shear displacement builds up
  // Spinning faster than rolling, the contact slides backward: the soil pushes the tire forward.
  EXPECT_GT(s.forces.force[0], 0.05 * s.forces.force[2]);
  // The moment about the axle is what the traction exerts below the centre: My = -r Fx,
  // r between the deflected and the undeformed radius.
  const double r = -s.forces.moment[1] / s.forces.force[0];
  EXPECT_GT(r, t.radius - 0.06);
  EXPECT_LT(r, t.radius);
  double fx = 0;
  for (const SurfaceLoad& L : s.loads) fx += L.fx;
  EXPECT_NEAR(fx, -s.forces.force[0], 1e-3 * std::fabs(fx));  // action and reaction
  EXPECT_GT(s.forces.slip_velocity, 0.2);  // about (omega r - v)
}

TEST(Tire, NoForceOutOfContact) {
  const TireParameters t = PaperTire();
  WheelState w;
  w.center[2] = t.radius + 0.01;
  std::vector<TireElementState> state(size_t(t.element_count()));
  const Step s = StepTire(t, w, &state);
  EXPECT_EQ(s.forces.contacts, 0);
  EXPECT_TRUE(s.loads.empty());
  for (int a = 0; a < 3; ++a) {
    EXPECT_EQ(s.forces.force[a], 0.0);
    EXPECT_EQ(s.forces.moment[a], 0.0);
  }
}

TEST(Tire, TheRestForceDoesNotDependOnTheWheelsRotation) {
  const TireParameters t = Springs();
  double reference = 0;
  for (int k = 0; k < 8; ++k) {
    const float angle = 0.11f * k;  // about the axle (y)
    WheelState w;
    w.center[2] = t.radius - 0.04;
    w.orientation[0] = std::cos(0.5f * angle);
    w.orientation[2] = std::sin(0.5f * angle);
    std::vector<TireElementState> state(size_t(t.element_count()));
    const double fz = StepTire(t, w, &state).forces.force[2];
    if (k == 0) reference = fz;
    EXPECT_NEAR(fz, reference, 0.02 * reference) << "angle " << angle;
  }
}

TEST(Tire, OnASlopeTheForceFollowsTheNormal) {
  const TireParameters t = Springs();
  Ground g;
  g.slope = 0.2f;
  WheelState w;
  // Centre above the slope so that it is 4 cm into it along the normal.
  const float nz = 1.0f / std::sqrt(1.04f);
  w.center[0] = 1.0;
  w.center[2] = 0.2 + (t.radius - 0.04) / nz;
  std::vector<TireElementState> state(size_t(t.element_count()));
  const Step s = StepTire(t, w, &state, g);
  ASSERT_GT(s.forces.contacts, 0);
  // Radial springs push along the normal's direction: force x / z = -slope.
  EXPECT_NEAR(s.forces.force[0] / s.forces.force[2], -0.2, 0.02);
}

TEST(TireParameters, ValidateNamesTheField) {
  TireParameters t;
  t.rings = 0;
  EXPECT_NE(t.Validate().message().find("rings"), std::string::npos);
  t = TireParameters();
  t.radius = -1;
  EXPECT_NE(t.Validate().message().find("radius"), std::string::npos);
  EXPECT_TRUE(PaperTire().Validate().ok());
  EXPECT_TRUE(PassengerCarTire().Validate().ok());
  EXPECT_EQ(PaperTire().element_count(), 10800);
}

}  // namespace
}  // namespace vtim
