// A simulator's own tire on vtim: a rigid wheel (radius 0.4 m, width 0.3 m, 800 kg,
// driven at 20 % slip, 0.3 m/s east) whose contact patch is computed here and sent each
// step as surface loads (ApplyLoads). The soil's answer is fed back into the wheel:
// the deepest sinkage under the patch sets how deep the wheel rides (and with it the
// next patch's length), the loads' shear forces are its thrust, and the step's
// compaction energy per metre travelled its compaction resistance (docs/API.md,
// "Your own tire"). examples/python/rigid_wheel.py is the same wheel in Python.
//   rigid_wheel [HOST:PORT] [TERRAIN] [X Y]     (default: the terrain's centre)
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vtim/client/client.h>

namespace vc = vtim::client;

namespace {

constexpr double kRadius = 0.4, kWidth = 0.3, kMass = 800, kGravity = 9.81;  // m, m, kg, m/s^2
constexpr double kSpeed = 0.3, kSlip = 0.2, kDt = 0.01;                       // m/s, -, s
constexpr double kMinContactLength = 0.05;  // m, the patch of a wheel that has not sunk yet
constexpr int kAlong = 6, kAcross = 3;      // patch elements
constexpr int kSteps = 300;                 // 0.9 m; the last 100 steps are averaged

int Fail(const vtim::Status& s) {
  std::fprintf(stderr, "rigid_wheel: %s\n", s.ToString().c_str());
  return 1;
}

// The front half of the contact: from under the axle (d = 0) to where the rim enters
// the soil, d = sqrt(2 R z - z^2) ahead. Uniform pressure; each element's Janosi shear
// displacement is the slip accumulated since it entered, kSlip * (length - d).
void Patch(double xc, double yc, double sinkage, const std::vector<vc::LoadOutput>& last,
           std::vector<vc::SurfaceLoad>* loads) {
  const double z = std::min(sinkage, kRadius);
  const double length = std::max(std::sqrt(2 * kRadius * z - z * z), kMinContactLength);
  loads->resize(kAlong * kAcross);
  for (int i = 0; i < kAlong; ++i) {
    for (int j = 0; j < kAcross; ++j) {
      vc::SurfaceLoad& l = (*loads)[i * kAcross + j];
      const double d = (i + 0.5) / kAlong * length;
      l.x = xc + d;
      l.y = yc + ((j + 0.5) / kAcross - 0.5) * kWidth;
      l.area = length * kWidth / (kAlong * kAcross);
      l.fz = kMass * kGravity / (kAlong * kAcross);
      l.shear_x = -kSlip * (length - d);  // the tread moves back over the soil
      l.slip_x = -kSlip * kSpeed * kDt;
      // The thrust pushes the soil back: last step's shear force of this element.
      l.fx = last.empty() ? 0.0 : -last[i * kAcross + j].shear_force;
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  const std::string terrain = argc > 2 ? argv[2] : "demo";
  auto client = vc::Client::Connect(argc > 1 ? argv[1] : "127.0.0.1:50051");
  if (!client.ok()) return Fail(client.status());
  auto info = (*client)->GetTerrainInfo(terrain);
  if (!info.ok()) return Fail(info.status());
  const vc::Extent& e = info->extent;
  double x = argc > 4 ? std::atof(argv[3]) : 0.5 * (e.min_x + e.max_x);
  const double y = argc > 4 ? std::atof(argv[4]) : 0.5 * (e.min_y + e.max_y), x0 = x;
  auto session = (*client)->OpenSession({"rigid_wheel example", terrain, {}, 0});  // no wheels: loads only
  if (!session.ok()) return Fail(session.status());

  std::vector<vc::SurfaceLoad> loads;
  vc::LoadsResult r;
  vc::QueryResult ground;
  double sinkage = 0, thrust = 0, compaction = 0, bulldozing = 0, mean[4] = {0, 0, 0, 0};
  for (int k = 0; k < kSteps; ++k) {
    Patch(x, y, sinkage, r.loads, &loads);
    if (vtim::Status s = (*session)->ApplyLoads(kDt, loads, &r); !s.ok()) return Fail(s);
    // The soil's answer, back into the wheel.
    sinkage = thrust = bulldozing = 0;
    for (const vc::LoadOutput& l : r.loads) {
      sinkage = std::max(sinkage, l.sinkage);
      thrust += l.shear_force;
      bulldozing += l.bulldozing_force;
    }
    compaction = r.vertical_energy / (kSpeed * kDt);  // J per m of travel = N
    x += kSpeed * kDt;
    if (k % 50 == 0) {
      if (vtim::Status s = (*client)->Query(terrain, {x}, {y}, vc::kQueryHeight, &ground); !s.ok()) return Fail(s);
      std::printf("t %.2f s: sinkage %.2f mm, axle z %.4f m, thrust %.1f N, compaction resistance %.1f N\n", k * kDt,
                  sinkage * 1e3, ground.height[0] + kRadius, thrust, compaction);
    }
    if (k >= kSteps - 100) {
      const double now[4] = {sinkage, thrust, compaction, bulldozing};
      for (int i = 0; i < 4; ++i) mean[i] += now[i] / 100;
    }
  }
  // The rut the wheel left over its last 0.25 m, in one batch of 10 points.
  std::vector<double> rx, ry;
  for (int i = 0; i < 10; ++i) rx.push_back(x - 0.3 + 0.025 * i), ry.push_back(y);
  if (vtim::Status s = (*client)->Query(terrain, rx, ry, vc::kQueryHeightChange, &ground); !s.ok()) return Fail(s);
  double rut = 0;
  for (float h : ground.height_change) rut += double(h) / 10;
  std::printf("steady: sinkage %.6f m, thrust %.4f N, compaction resistance %.4f N, bulldozing %.4f N, "
              "drawbar pull %.4f N, rut %.6f m (from x %.2f m)\n",
              mean[0], mean[1], mean[2], mean[3], mean[1] - mean[2] - mean[3], rut, x0);
  if (vtim::Status s = (*session)->Close(); !s.ok()) return Fail(s);
  return 0;
}
