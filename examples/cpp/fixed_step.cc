// A fixed-step simulator loop on libvtim_client: a wheel carrying 400 kg (on a damper)
// drops onto the terrain and rolls east at 1 m/s for 1 s, 1 ms a step, on the session's
// stream. The server computes the tire and the soil; the loop integrates the wheel's height.
//   fixed_step [HOST:PORT] [TERRAIN] [X Y]     (default: the terrain's centre)
#include <cstdio>
#include <cstdlib>
#include <vtim/client/client.h>

namespace vc = vtim::client;

int Fail(const vtim::Status& s) {
  std::fprintf(stderr, "fixed_step: %s\n", s.ToString().c_str());
  return 1;
}

int main(int argc, char** argv) {
  const std::string terrain = argc > 2 ? argv[2] : "demo";
  auto client = vc::Client::Connect(argc > 1 ? argv[1] : "127.0.0.1:50051");
  if (!client.ok()) return Fail(client.status());
  auto info = (*client)->GetTerrainInfo(terrain);
  if (!info.ok()) return Fail(info.status());
  const vc::Extent& e = info->extent;
  const double x0 = argc > 4 ? std::atof(argv[3]) : 0.5 * (e.min_x + e.max_x);
  const double y0 = argc > 4 ? std::atof(argv[4]) : 0.5 * (e.min_y + e.max_y);
  vc::QueryResult ground;
  if (vtim::Status s = (*client)->Query(terrain, {x0}, {y0}, vc::kQueryHeight, &ground); !s.ok()) return Fail(s);

  vc::SessionOptions options;
  options.name = "fixed_step example";
  options.terrain = terrain;
  vc::TireSpec tire;  // the "paper" preset, coarser for a quick CPU step
  tire.rings = 12;
  tire.elements = 72;
  tire.radial_stiffness = 5000;
  options.wheels = {{"wheel", tire}};
  auto session = (*client)->OpenSession(options);
  if (!session.ok()) return Fail(session.status());

  constexpr double kDt = 1e-3, kMass = 400, kGravity = 9.81, kRadius = 0.4572, kSpeed = 1.0;  // s, kg, m/s^2, m, m/s
  constexpr double kDamping = 8000;  // N s/m, the suspension's damper (to the ground frame, for brevity)
  std::vector<vc::WheelState> wheel(1);
  wheel[0].x = x0, wheel[0].y = y0, wheel[0].z = ground.height[0] + kRadius;  // touching the ground
  wheel[0].vx = kSpeed, wheel[0].wy = kSpeed / kRadius;                      // rolling east
  vc::StepResult r;
  double support = 0;  // mean of fz - damper force over the last 0.2 s: the weight, once settled
  for (uint64_t k = 0; k < 1000; ++k) {
    if (vtim::Status s = (*session)->StreamStep(kDt, wheel, &r); !s.ok()) return Fail(s);
    const double lift = r.wheels[0].fz - kDamping * wheel[0].vz;  // N, up
    wheel[0].vz += (lift / kMass - kGravity) * kDt;                // semi-implicit Euler
    wheel[0].z += wheel[0].vz * kDt;
    wheel[0].x += kSpeed * kDt;
    if (k >= 800) support += lift / 200;
    if (k % 200 == 0) std::printf("t %.3f s: fz %.0f N, sinkage %.2f mm, %u contacts\n", k * kDt, r.wheels[0].fz,
                                  r.wheels[0].sinkage * 1e3, r.wheels[0].contacts);
  }
  std::printf("fz - damping over the last 0.2 s: %.1f N (weight %.1f N); sinkage %.3f mm; step %llu\n", support,
              kMass * kGravity, r.wheels[0].sinkage * 1e3, static_cast<unsigned long long>(r.step));
  if (vtim::Status s = (*session)->Close(); !s.ok()) return Fail(s);
  return 0;
}
