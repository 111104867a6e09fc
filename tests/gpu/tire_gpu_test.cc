// The device's tire contacts against the CPU's TireContacts: the same host/device
// functions give the same lengths, forces, loads and element state within float
// tolerance, with and without tread masses, for several wheels at once. Skips
// without a device.
#include <gtest/gtest.h>

#include <cmath>

#include "soil_step_cuda.h"
#include "tire_cuda.h"

namespace vtim {
namespace {

// Rough ground under a wheel: heights and tilted normals from a few sines.
TerrainSample GroundAt(double x, double y) {
  TerrainSample s;
  s.height = float(0.02 * std::sin(7 * x) + 0.015 * std::cos(5 * y) + 0.1 * x);
  const float gx = float(0.14 * std::cos(7 * x) + 0.1), gy = float(-0.075 * std::sin(5 * y));
  const float inv = 1.0f / std::sqrt(1 + gx * gx + gy * gy);
  s.normal[0] = -gx * inv;
  s.normal[1] = -gy * inv;
  s.normal[2] = inv;
  return s;
}

struct Wheel {
  TireParameters tire;
  WheelState state;
  std::vector<TireElementState> elements;
  std::vector<int32_t> candidates;
  std::vector<TerrainSample> samples;
};

Wheel MakeWheel(double x, bool tread, float spin) {
  Wheel w;
  w.tire = PaperTire();
  if (tread) {
    w.tire.tread_tangential_stiffness = 2e4;
    w.tire.tread_lateral_stiffness = 1e4;
  }
  w.state.center[0] = x;
  w.state.center[1] = 0.3;
  w.state.center[2] = 0.1 * x + w.tire.radius - 0.04;
  const float half = 0.05f;  // a small steer about z
  w.state.orientation[0] = std::cos(half);
  w.state.orientation[3] = std::sin(half);
  w.state.velocity[0] = 2.0f;
  w.state.velocity[1] = 0.3f;
  w.state.angular_velocity[1] = spin;
  w.elements.assign(size_t(w.tire.element_count()), TireElementState());
  // Some memory from earlier steps, so that damping and shear have a history.
  for (size_t e = 0; e < w.elements.size(); e += 3) {
    w.elements[e].length = float(w.tire.radius) - 0.01f;
    w.elements[e].shear_x = 0.002f;
    w.elements[e].tread_y = 0.001f;
  }
  std::vector<double> cx, cy;
  TireCandidates(w.tire, w.state, w.state.center[2] - w.tire.radius + 0.1, &w.candidates, &cx, &cy);
  for (size_t k = 0; k < cx.size(); ++k) w.samples.push_back(GroundAt(cx[k], cy[k]));
  return w;
}

TEST(GpuTire, ContactsMatchTheCpuForSeveralWheels) {
  std::string name;
  if (!CudaDeviceAvailable(&name)) GTEST_SKIP() << "no CUDA device here: the GPU tests run on the device machine";
  auto tires = DeviceTires::Create();
  ASSERT_TRUE(tires.ok()) << tires.status().ToString();
  const SoilConstants soil = MakeSoilConstants(DefaultSoilParameters(Uscs::kSM));
  std::vector<Wheel> wheels = {MakeWheel(1.0, false, 4.0f), MakeWheel(2.5, true, 5.5f), MakeWheel(4.0, false, 0.0f)};
  std::vector<TireContactJob> jobs;
  for (const Wheel& w : wheels) {
    jobs.push_back(TireContactJob{&w.tire, &w.state, soil, &w.candidates, &w.samples, w.elements.data()});
  }
  const float dt = 1e-3f;
  std::vector<std::vector<ElementContact>> device;
  ASSERT_TRUE((*tires)->Contacts(jobs, dt, &device).ok());
  ASSERT_EQ(device.size(), wheels.size());
  size_t active = 0;
  for (size_t w = 0; w < wheels.size(); ++w) {
    const Wheel& wh = wheels[w];
    std::vector<ElementContact> host;
    TireContacts(wh.tire, wh.state, soil, dt, wh.candidates, wh.samples, wh.elements.data(), &host);
    ASSERT_EQ(device[w].size(), host.size());
    ASSERT_GT(host.size(), 100u);
    float scale = 0;
    for (const ElementContact& c : host) scale = std::max(scale, c.pressing);
    ASSERT_GT(scale, 0.0f);
    for (size_t k = 0; k < host.size(); ++k) {
      const ElementContact &a = host[k], &b = device[w][k];
      ASSERT_EQ(a.active, b.active) << "wheel " << w << " candidate " << k;
      if (!a.active) continue;
      ++active;
      const float tol = 1e-4f * scale;
      EXPECT_NEAR(b.pressing, a.pressing, tol) << w << " " << k;
      for (int i = 0; i < 3; ++i) {
        EXPECT_NEAR(b.tire[i], a.tire[i], tol) << w << " " << k;
        EXPECT_NEAR(b.rel[i], a.rel[i], 1e-6f) << w << " " << k;
      }
      EXPECT_NEAR(b.load.x, a.load.x, 1e-6f);
      EXPECT_NEAR(b.load.fx, a.load.fx, tol);
      EXPECT_NEAR(b.load.fy, a.load.fy, tol);
      EXPECT_NEAR(b.load.bulldoze_y, a.load.bulldoze_y, 1e-7f);
      EXPECT_NEAR(b.next.length, a.next.length, 1e-6f);
      EXPECT_NEAR(b.next.shear_x, a.next.shear_x, 1e-7f);
      EXPECT_NEAR(b.next.tread_x, a.next.tread_x, 1e-7f);
      EXPECT_NEAR(b.next.tread_y, a.next.tread_y, 1e-7f);
    }
  }
  EXPECT_GT(active, 300u);
  std::printf("tire contacts: %zu active of %zu candidates on 3 wheels, as on the CPU\n", active,
              wheels[0].candidates.size() + wheels[1].candidates.size() + wheels[2].candidates.size());
}

}  // namespace
}  // namespace vtim
