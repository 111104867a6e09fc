// The GPU's vertical soil step (direct summation) on the paper's case: regions of
// one wheel at 0.2 in columns, 24 layers of 1 in, under the contact of a 36 in x
// 12 in tire at 0.2 in (about 3,600 loads). Prints pairs per second and the time of
// the paper's full step (8 such wheels) by direct summation, against the 1 ms target.
//   gpu_soil_bench [--repeat N]
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "soil_step_cuda.h"

int main(int argc, char** argv) {
  using namespace vtim;
  int repeat = 5;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--repeat") == 0) repeat = std::atoi(argv[i + 1]);
  }
  std::string name;
  if (!CudaDeviceAvailable(&name)) {
    std::printf("gpu_soil_bench: no CUDA device\n");
    return 0;
  }
  const float grid = 0.00508f;
  const int n = int(0.6f / grid), layers = 24;
  std::vector<float> thickness(size_t(layers), 0.0254f);
  std::vector<SoilNode> nodes(size_t(n) * n * layers, RestingNode(1250));
  std::vector<SoilColumn> columns(size_t(n) * n);
  std::vector<uint8_t> classes(size_t(n) * n, uint8_t(Uscs::kCL));
  std::array<SoilConstants, kUscsCount> constants{};
  for (int c = 0; c < kUscsCount; ++c) constants[size_t(c)] = MakeSoilConstants(DefaultSoilParameters(Uscs(c)));
  SoilRegionView region{n, n, layers, grid, -0.3f, -0.3f, thickness.data(), nodes.data(), columns.data(),
                        classes.data(), constants.data()};
  std::vector<SurfaceLoad> loads;
  for (float y = -0.1524f + 0.5f * grid; y < 0.1524f; y += grid) {
    for (float x = -0.1524f + 0.5f * grid; x < 0.1524f; x += grid) {
      SurfaceLoad L;
      L.x = x;
      L.y = y;
      L.area = grid * grid;
      L.fz = 150e3f * std::max(0.0f, 1.0f - x * x / (0.1524f * 0.1524f)) * L.area;
      L.fx = 0.1f * L.fz;
      loads.push_back(L);
    }
  }
  std::printf("device: %s\n", name.c_str());
  std::printf("one wheel: %zu nodes x %zu loads = %.3g direct pairs\n", nodes.size(), loads.size(),
              double(nodes.size()) * double(loads.size()));
  // (ratio, walk, each patch's clusters with their layers found first; false: every
  // block tests every cluster).
  struct Case {
    float ratio;
    bool walk;
    bool ranges;
  };
  const Case cases[] = {{0.0f, false, true}, {0.25f, false, true}, {0.25f, false, false}, {0.25f, true, false},
                        {0.5f, false, true},  {0.5f, false, false}, {0.5f, true, false}};
  for (auto [ratio, walk, ranges] : cases) {
    std::vector<float> stress;
    std::vector<double> energy;
    CudaStepTiming t;
    double best_kernel = 1e30, best_total = 1e30;
    for (int r = 0; r < repeat; ++r) {
      std::fill(nodes.begin(), nodes.end(), RestingNode(1250));
      if (!StepSoilRegionVerticalCuda(region, loads, 1e-3f, &stress, &energy, &t, nullptr, nullptr, ratio, walk, ranges).ok()) {
        return 1;
      }
      best_kernel = std::min(best_kernel, t.kernel_ms);
      best_total = std::min(best_total, t.total_ms);
    }
    // The pairs summed, as the kernel counted them (every block's clusters times its columns).
    const double pairs = double(t.pairs);
    std::printf("cluster ratio %.2f (%s%s): %.3g pairs, kernel (best of %d) %.3f ms = %.3g pairs/s, with copies "
                "%.3f ms; 8 wheels %.2f ms (target 1.0 ms)\n",
                ratio, walk ? "tree walk" : "scan", walk ? "" : ranges ? " of each patch's clusters and layers" : " of every cluster", pairs, repeat, best_kernel,
                pairs / (best_kernel * 1e-3), best_total, 8 * best_kernel);
  }
  return 0;
}
