// The paper's full step through the engines: an 8-wheel vehicle of the paper's tires
// (36 in x 12 in, 10,800 elements each) on a soil grid of 0.2 in columns and 24
// layers of 1 in, dt = 1 ms, driving at 5 m/s; StepWheels on the CUDA engine against
// the CPU engine on all cores of the same machine. Regions are each wheel's contact
// widened by 0.15 m (the 0.6 m square of gpu_soil_bench). Prints the time of a step
// on each, their ratio, and the gap to the 1 ms target.
//   gpu_step_bench [--steps N] [--cpu-steps N] [--cpu-only 1] [--trace 1]
// --trace 1 (or VTIM_STEP_TRACE=1) also prints where each engine's step went, span by
// span (vtim/cache/step_trace.h), ms a step.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "vtim/cache/step_trace.h"
#include "vtim/cache/terrain_engine.h"
#include "support/synthetic.h"
#include "vtim/cache/memory_tile_source.h"

namespace {

using namespace vtim;

double Ground(double x, double y) { return 0.05 * std::sin(0.3 * x) * std::cos(0.2 * y); }

struct Vehicle {
  TireParameters tire = PaperTire();
  std::vector<std::vector<TireElementState>> elements;
  double x = 5, y = 10;
  Vehicle() : elements(8, std::vector<TireElementState>(size_t(PaperTire().element_count()))) {}
  std::vector<WheelInput> Wheels(double speed) {
    std::vector<WheelInput> w(8);
    for (int k = 0; k < 8; ++k) {
      const double wx = x + 1.3 * (k / 2), wy = y + (k % 2 ? 1.1 : -1.1);
      w[size_t(k)].tire = &tire;
      w[size_t(k)].elements = &elements[size_t(k)];
      w[size_t(k)].state.center[0] = wx;
      w[size_t(k)].state.center[1] = wy;
      w[size_t(k)].state.center[2] = Ground(wx, wy) + tire.radius - 0.03;
      w[size_t(k)].state.velocity[0] = float(speed);
      w[size_t(k)].state.angular_velocity[1] = float(speed / (tire.radius - 0.03));
    }
    return w;
  }
};

struct Timing {
  double mean_ms = 0, best_ms = 1e30;
  double energy = 0, fz = 0;
  int loads = 0;
  int queried = 0;        // tire elements whose ground was queried, all wheels
  StepPhaseTimes phases;  // per timed step, ms
  std::vector<StepTraceEntry> trace;  // per timed step, s in all
};

void PrintTrace(const char* engine, const Timing& t, int steps) {
  if (t.trace.empty()) return;
  std::printf("  %s spans, ms a step (calls a step):", engine);
  for (const StepTraceEntry& e : t.trace) {
    std::printf(" %s %.3f (%.3g);", e.name.c_str(), 1e3 * e.seconds / (steps - 1), double(e.count) / (steps - 1));
  }
  std::printf("\n");
}

// "surface 1.2, tire 3.4, ..." ms per step.
std::string Phases(const StepPhaseTimes& p) {
  char b[256];
  std::snprintf(b, sizeof b, "surface %.1f, tire %.1f, plan %.1f, gather %.1f, vertical %.1f, finish %.1f, scatter %.1f",
                p.surface, p.tire, p.plan, p.gather, p.vertical, p.finish, p.scatter);
  return b;
}

bool Drive(Engine* e, uint32_t terrain, int steps, Timing* t) {
  Vehicle v;
  double total = 0;
  StepPhaseTimes before;
  for (int s = 0; s < steps; ++s) {
    if (s == 1) {
      before = e->stats().phases;
      ResetStepTrace();
    }
    std::vector<WheelInput> w = v.Wheels(5.0);
    std::vector<WheelResult> out;
    ApplyResult soil;
    const auto t0 = std::chrono::steady_clock::now();
    const Status st = e->StepWheels(terrain, w, 1e-3f, &out, &soil);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!st.ok()) {
      std::printf("%s: %s\n", e->backend_name().c_str(), st.ToString().c_str());
      return false;
    }
    if (s > 0) {  // the first step creates the soil tiles
      total += ms;
      t->best_ms = std::min(t->best_ms, ms);
    }
    t->energy = 0;
    t->fz = 0;
    for (const WheelResult& r : out) {
      t->energy += r.energy;
      t->fz += r.forces.force[2];
    }
    t->loads = int(soil.loads.size());
    t->queried = 0;
    for (const WheelResult& r : out) t->queried += r.queried;
    v.x += 5.0 * 1e-3;
  }
  t->mean_ms = steps > 1 ? total / (steps - 1) : 0;
  if (StepTraceOn()) t->trace = StepTraceSnapshot();
  const StepPhaseTimes after = e->stats().phases;
  const double k = steps > 1 ? 1e3 / (steps - 1) : 0;  // s in all -> ms a step
  t->phases = StepPhaseTimes{(after.surface - before.surface) * k, (after.tire - before.tire) * k,
                             (after.plan - before.plan) * k,       (after.gather - before.gather) * k,
                             (after.vertical - before.vertical) * k, (after.finish - before.finish) * k,
                             (after.scatter - before.scatter) * k};
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 20, cpu_steps = 4;
  bool cpu_only = false;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--steps") == 0) steps = std::max(2, std::atoi(argv[i + 1]));
    if (std::strcmp(argv[i], "--cpu-steps") == 0) cpu_steps = std::max(2, std::atoi(argv[i + 1]));
    if (std::strcmp(argv[i], "--cpu-only") == 0) cpu_only = std::atoi(argv[i + 1]) != 0;
    if (std::strcmp(argv[i], "--trace") == 0) SetStepTrace(std::atoi(argv[i + 1]) != 0);
  }
  std::string device;
  if (!cpu_only && !CudaBackendAvailable(&device)) {
    std::printf("gpu_step_bench: no CUDA device\n");
    return 0;
  }
  TerrainInfo info = testing::MakeInfo("paper", 301, 201, 0.1, 64);
  info.soil_grid_spacing = 0.00508;
  info.soil_columns_per_tile = 128;
  info.layer_thickness.assign(24, 0.0254);
  TerrainRasters rasters = testing::MakeRasters(info.grid, Ground);
  for (auto& c : rasters.uscs) c = uint8_t(Uscs::kCL);
  for (auto& r : rasters.rci) r = 60.0f;
  MemoryTileSource gpu_source, cpu_source;
  const uint32_t gid = gpu_source.AddTerrain(info, rasters), cid = cpu_source.AddTerrain(info, rasters);
  EngineOptions o;
  o.region_margin = 0.15;
  if (cpu_only) {  // the CPU half alone (machines without a device)
    TerrainEngine cpu(&cpu_source, o);
    Timing c;
    if (!Drive(&cpu, cid, cpu_steps, &c)) return 1;
    std::printf("8 paper wheels (%d contact loads), dt 1 ms: cpu %.1f ms per step (best %.1f, %d steps, %u threads); "
                "total Fz %.0f N, soil energy %.4g J\n",
                c.loads, c.mean_ms, c.best_ms, cpu_steps - 1, std::thread::hardware_concurrency(), c.fz, c.energy);
    std::printf("  cpu phases, ms a step: %s; %d tire elements queried\n", Phases(c.phases).c_str(), c.queried);
    PrintTrace("cpu", c, cpu_steps);
    return 0;
  }
  auto gpu = MakeEngine(Backend::kCuda, &gpu_source, o);
  EngineOptions walking = o;
  walking.device_walk_cluster_tree = true;
  MemoryTileSource walk_source;
  const uint32_t wid = walk_source.AddTerrain(info, rasters);
  auto walker = MakeEngine(Backend::kCuda, &walk_source, walking);
  EngineOptions copying = o;
  copying.device_resident_soil = false;
  MemoryTileSource copy_source;
  const uint32_t pid = copy_source.AddTerrain(info, rasters);
  auto copier = MakeEngine(Backend::kCuda, &copy_source, copying);
  if (!gpu.ok() || !walker.ok() || !copier.ok()) {
    std::printf("gpu_step_bench: %s\n",
                (!gpu.ok() ? gpu.status() : !walker.ok() ? walker.status() : copier.status()).ToString().c_str());
    return 1;
  }
  TerrainEngine cpu(&cpu_source, o);
  std::printf("device: %s; host: %u hardware threads\n", device.c_str(), std::thread::hardware_concurrency());
  Timing g, w, p, c;
  if (!Drive(gpu->get(), gid, steps, &g) || !Drive(walker->get(), wid, steps, &w) ||
      !Drive(copier->get(), pid, steps, &p) || !Drive(&cpu, cid, cpu_steps, &c)) {
    return 1;
  }
  std::printf("8 paper wheels (%d contact loads), dt 1 ms: cuda %.2f ms per step (best %.2f, %d steps), cpu %.1f ms "
              "(best %.1f, %d steps, all cores): %.1fx; target 1.0 ms: %.1fx away\n",
              g.loads, g.mean_ms, g.best_ms, steps - 1, c.mean_ms, c.best_ms, cpu_steps - 1, c.mean_ms / g.mean_ms,
              g.mean_ms / 1.0);
  std::printf("  last step: total Fz %.0f N (cuda) vs %.0f N (cpu), soil energy %.4g J vs %.4g J\n", g.fz, c.fz,
              g.energy, c.energy);
  std::printf("  cuda phases, ms a step: %s; %d tire elements queried\n", Phases(g.phases).c_str(), g.queried);
  std::printf("  cuda copying each region in and out (not resident): %.2f ms per step (best %.2f); phases: %s\n",
              p.mean_ms, p.best_ms, Phases(p.phases).c_str());
  std::printf("  cuda walking the cluster tree: %.2f ms per step (best %.2f), Fz %.0f N, soil energy %.4g J; phases: %s\n",
              w.mean_ms, w.best_ms, w.fz, w.energy, Phases(w.phases).c_str());
  std::printf("  cpu phases, ms a step: %s\n", Phases(c.phases).c_str());
  PrintTrace("cuda", g, steps);
  PrintTrace("cuda walking", w, steps);
  PrintTrace("cpu", c, cpu_steps);
  const CacheStats st = (*gpu)->stats();
  std::printf("  cuda soil on the device: %u tiles, %.1f MB; %llu fetches, %llu evictions\n", st.device_soil_tiles,
              double(st.device_soil_bytes) / 1e6, (unsigned long long)st.device_soil_fetches,
              (unsigned long long)st.device_soil_evictions);
  return 0;
}
