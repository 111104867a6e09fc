// The device query pipeline: 1e5 points hashed to tile keys, de-duplicated and looked
// up (target: at most 50 us), evaluated, and the whole query through the CUDA engine
// against the CPU engine on the same machine; and page-in throughput into a cold
// device cache against the measured host-to-device bandwidth. Results go into
// docs/PERFORMANCE.md.
//   gpu_query_bench [--repeat N]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <thread>

#include "vtim/cache/terrain_engine.h"
#include "device_surface_cache.h"
#include "support/synthetic.h"
#include "vtim/cache/memory_tile_source.h"

namespace {

double Hills(double x, double y) { return 5.0 * std::sin(0.01 * x) * std::cos(0.013 * y) + 0.002 * x; }

double Seconds(std::chrono::steady_clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

int main(int argc, char** argv) {
  using namespace vtim;
  int repeat = 20;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--repeat") == 0) repeat = std::max(1, std::atoi(argv[i + 1]));
  }
  std::string device;
  if (!CudaBackendAvailable(&device)) {
    std::printf("gpu_query_bench: no CUDA device\n");
    return 0;
  }
  std::printf("device: %s, host threads: %u\n", device.c_str(), std::thread::hardware_concurrency());
  // 2 km x 2 km at 1 m, tiles of 64 x 64 cells (1024 tiles, about 40 MB).
  MemoryTileSource source;
  TerrainInfo info = testing::MakeInfo("bench", 2049, 2049, 1.0, 64);
  const uint32_t id = source.AddTerrain(info, testing::MakeRasters(info.grid, Hills));
  info.grid.terrain = id;
  EngineOptions options;  // cache_tiles 1024, max_query_points 131072
  auto gpu = MakeEngine(Backend::kCuda, &source, options);
  if (!gpu.ok()) {
    std::printf("gpu_query_bench: %s\n", gpu.status().ToString().c_str());
    return 1;
  }
  TerrainEngine cpu(&source, options);
  const double upload_gbs = DeviceSurfaceCache::MeasureUploadBandwidth(64u << 20);
  std::printf("pinned host-to-device copy: %.1f GB/s (64 MiB)\n", upload_gbs);

  // The pipeline alone, on a cache of its own, for areas of 16 and 256 tiles.
  for (double side : {256.0, 1024.0}) {
    auto cache = DeviceSurfaceCache::Create(1024, 131072, [&](const TerrainGrid&, const TileKey& k, SurfaceTile* tile,
                                                               std::vector<NurbsPatch>* patches) {
      patches->clear();
      return source.ReadSurfaceTile(k, tile);
    });
    if (!cache.ok()) return 1;
    const size_t n = 100000;
    std::vector<double> x(n), y(n), base(n);
    std::vector<float> sx(n), sy(n), rci(n);
    std::vector<uint8_t> uscs(n);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(0, side);
    for (size_t i = 0; i < n; ++i) {
      x[i] = u(rng);
      y[i] = u(rng);
    }
    DeviceQueryTiming cold, t, best;
    best.keys_ms = best.evaluate_ms = best.total_ms = best.upload_ms = best.download_ms = 1e30;
    if (!(*cache)->Evaluate(info.grid, x.data(), y.data(), n, base.data(), sx.data(), sy.data(), rci.data(),
                            uscs.data(), &cold).ok()) return 1;
    for (int r = 0; r < repeat; ++r) {
      if (!(*cache)->Evaluate(info.grid, x.data(), y.data(), n, base.data(), sx.data(), sy.data(), rci.data(),
                              uscs.data(), &t).ok()) return 1;
      best.keys_ms = std::min(best.keys_ms, t.keys_ms);
      best.evaluate_ms = std::min(best.evaluate_ms, t.evaluate_ms);
      best.upload_ms = std::min(best.upload_ms, t.upload_ms);
      best.download_ms = std::min(best.download_ms, t.download_ms);
      best.total_ms = std::min(best.total_ms, t.total_ms);
    }
    std::printf("1e5 points over %.0f m x %.0f m (%u tiles), warm, best of %d: hash+dedupe+lookup %.1f us "
                "(target 50 us), evaluate %.1f us, upload %.1f us, download %.1f us, whole call %.1f us\n",
                side, side, t.unique_tiles, repeat, best.keys_ms * 1e3, best.evaluate_ms * 1e3, best.upload_ms * 1e3,
                best.download_ms * 1e3, best.total_ms * 1e3);
    std::printf("  cold page-in: %u tiles, %.2f MB in %.2f ms = %.2f GB/s of the staged bytes (copy floor %.2f ms at "
                "%.1f GB/s; the rest is reading and packing on the host)\n",
                cold.missed_tiles, cold.paged_bytes / 1e6, cold.page_in_ms,
                cold.paged_bytes / (cold.page_in_ms * 1e-3) / 1e9, cold.paged_bytes / (upload_gbs * 1e9) * 1e3,
                upload_gbs);
  }

  // The whole query through the engines (validation, soil change, assembly included).
  for (double side : {256.0, 1024.0}) {
    const size_t n = 100000;
    std::vector<double> x(n), y(n);
    std::mt19937 rng(9);
    std::uniform_real_distribution<double> u(0, side);
    for (size_t i = 0; i < n; ++i) {
      x[i] = info.grid.origin_x + u(rng);
      y[i] = info.grid.origin_y + u(rng);
    }
    const QueryBatch batch{id, x.data(), y.data(), n, kQueryAll};
    double best_gpu = 1e30, best_cpu = 1e30;
    QueryResult r;
    for (int k = 0; k < 2; ++k) {  // warm both caches
      if (!(*gpu)->Query(batch, &r).ok() || !cpu.Query(batch, &r).ok()) return 1;
    }
    for (int rep = 0; rep < repeat; ++rep) {
      auto t0 = std::chrono::steady_clock::now();
      if (!(*gpu)->Query(batch, &r).ok()) return 1;
      best_gpu = std::min(best_gpu, Seconds(std::chrono::steady_clock::now() - t0));
      t0 = std::chrono::steady_clock::now();
      if (!cpu.Query(batch, &r).ok()) return 1;
      best_cpu = std::min(best_cpu, Seconds(std::chrono::steady_clock::now() - t0));
    }
    std::printf("Engine::Query, 1e5 points, all fields, over %.0f m: cuda %.3f ms (%.1f M points/s), cpu %.3f ms "
                "(%.1f M points/s), %.1fx\n",
                side, best_gpu * 1e3, n / best_gpu / 1e6, best_cpu * 1e3, n / best_cpu / 1e6, best_cpu / best_gpu);
  }
  return 0;
}
