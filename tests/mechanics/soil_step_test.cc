#include "vtim/mechanics/soil_step.h"
#include "vtim/mechanics/thread_pool.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

namespace vtim {
namespace {

// A block of columns of one class with its own storage.
struct Block {
  int nx, ny, layers;
  float spacing;
  std::vector<float> thickness;
  std::vector<SoilNode> nodes;
  std::vector<SoilColumn> columns;
  std::vector<uint8_t> classes;
  std::array<SoilConstants, kUscsCount> constants{};
  SoilRegionView view;

  Block(int nx_, int ny_, float spacing_, Uscs soil = Uscs::kCL, float rho0 = 1250)
      : nx(nx_), ny(ny_), layers(12), spacing(spacing_) {
    thickness.assign(size_t(layers), 0.05f);
    nodes.assign(size_t(nx) * ny * layers, RestingNode(rho0));
    columns.assign(size_t(nx) * ny, SoilColumn());
    classes.assign(size_t(nx) * ny, uint8_t(soil));
    for (int c = 0; c < kUscsCount; ++c) constants[size_t(c)] = MakeSoilConstants(DefaultSoilParameters(Uscs(c)));
    view = SoilRegionView{nx, ny, layers, spacing, 0.0f, 0.0f, thickness.data(), nodes.data(),
                          columns.data(), classes.data(), constants.data()};
  }
  double LayerMass() const {  // per unit density of water: sum rho H A
    double m = 0;
    for (size_t c = 0; c < columns.size(); ++c) {
      for (int k = 0; k < layers; ++k) {
        const SoilNode& n = nodes[c * size_t(layers) + size_t(k)];
        m += double(n.density) * LayerThickness(n, thickness[size_t(k)]) * spacing * spacing;
      }
    }
    return m;
  }
  double SurfaceVolumeChange() const {
    double v = 0;
    for (size_t c = 0; c < columns.size(); ++c) v += double(HeightChange(view, c)) * spacing * spacing;
    return v;
  }
};

// A 0.2 m x 0.3 m patch of 4 x 6 loads at 150 kPa centred at (x, y).
std::vector<SurfaceLoad> Patch(float x, float y, float pressure = 150e3f) {
  std::vector<SurfaceLoad> loads;
  for (int j = 0; j < 6; ++j) {
    for (int i = 0; i < 4; ++i) {
      SurfaceLoad L;
      L.x = x - 0.075f + 0.05f * i;
      L.y = y - 0.125f + 0.05f * j;
      L.area = 0.0025f;
      L.fz = pressure * L.area;
      loads.push_back(L);
    }
  }
  return loads;
}

TEST(SoilStep, CompactionConservesMassAndSinkageIsTheLayersVolumeChange) {
  Block b(30, 30, 0.04f);
  const double mass0 = b.LayerMass();
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  double compacted = 0;
  for (int step = 0; step < 20; ++step) {
    ASSERT_TRUE(StepSoilRegion(b.view, Patch(0.6f, 0.6f), 0.01f, {}, &scratch, &per_load, &totals).ok());
    compacted += totals.compacted_volume;
  }
  EXPECT_GT(compacted, 0.0);
  EXPECT_NEAR(b.LayerMass(), mass0, 1e-6 * mass0);
  EXPECT_NEAR(b.SurfaceVolumeChange(), -compacted, 1e-3 * compacted);
  EXPECT_GT(totals.max_sinkage, 0.0f);
  // The first load of the patch is at (0.525, 0.475): column (13, 12).
  EXPECT_NEAR(per_load[0].sinkage, -HeightChange(b.view, size_t(12 * 30 + 13)), 1e-6);
}

TEST(SoilStep, TheRutIsWiderThanTheContactPatchAndDeepestUnderIt) {
  Block b(40, 40, 0.025f);
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  for (int step = 0; step < 10; ++step) {
    ASSERT_TRUE(StepSoilRegion(b.view, Patch(0.5f, 0.5f, 300e3f), 0.02f, {}, &scratch, &per_load, &totals).ok());
  }
  const auto depth = [&](float x, float y) {
    return -HeightChange(b.view, size_t(std::lround(y / 0.025f)) * 40 + size_t(std::lround(x / 0.025f)));
  };
  EXPECT_GT(depth(0.5f, 0.5f), depth(0.5f, 0.4f));
  EXPECT_GT(depth(0.5f, 0.5f), depth(0.5f, 0.7f));
  EXPECT_GT(depth(0.625f, 0.5f), 0.0f);  // beyond the patch's edge (0.1 m from the centre in x)
  EXPECT_GT(depth(0.5f, 0.7f), 0.0f);    // beyond its edge in y
}

TEST(SoilStep, EnergyNeverDecreasesAndPerLoadSharesAddUpToTheTotal) {
  Block b(24, 24, 0.05f);
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  double last = 0;
  for (int step = 0; step < 30; ++step) {
    const float pressure = step < 15 ? 200e3f : 0.0f;  // load, then release
    std::vector<SurfaceLoad> loads = Patch(0.6f, 0.6f, pressure);
    ASSERT_TRUE(StepSoilRegion(b.view, loads, 0.01f, {}, &scratch, &per_load, &totals).ok());
    double node_energy = 0;
    for (const SoilNode& n : b.nodes) node_energy += n.energy;
    EXPECT_GE(node_energy, last);
    if (step >= 16) {
      EXPECT_NEAR(node_energy, last, 1e-12) << "no energy in rebound";
    }
    double shares = 0;
    for (const LoadResponse& r : per_load) shares += r.vertical_energy;
    EXPECT_NEAR(shares, totals.vertical_energy, 1e-4 * totals.vertical_energy + 1e-12);
    EXPECT_NEAR(totals.power, (totals.vertical_energy + totals.horizontal_energy) / 0.01, 1e-6 + 1e-5 * totals.power);
    last = node_energy;
  }
  EXPECT_GT(last, 0.0);
}

TEST(SoilStep, BulldozingMovesRutSoilIntoBermsConservingVolume) {
  Block b(40, 40, 0.025f, Uscs::kSM);
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  for (int step = 0; step < 10; ++step) {  // make a rut
    ASSERT_TRUE(StepSoilRegion(b.view, Patch(0.5f, 0.5f, 400e3f), 0.02f, {}, &scratch, &per_load, &totals).ok());
  }
  double compacted_before = -b.SurfaceVolumeChange();
  std::vector<SurfaceLoad> loads = Patch(0.5f, 0.5f, 400e3f);
  for (SurfaceLoad& L : loads) {
    L.bulldoze_x = 0.005f;  // the contact slides 5 mm sideways (east)
    L.shear_x = 0.05f;
  }
  ASSERT_TRUE(StepSoilRegion(b.view, loads, 0.02f, {}, &scratch, &per_load, &totals).ok());
  EXPECT_GT(totals.bulldozed_volume, 0.0);
  double berm = 0, removed = 0;
  for (const SoilColumn& c : b.columns) {
    berm += c.berm * 0.025 * 0.025;
    removed += c.removed * 0.025 * 0.025;
  }
  EXPECT_NEAR(berm, removed, 1e-9);
  EXPECT_NEAR(berm, totals.bulldozed_volume, 1e-6 * berm);
  // Sinkage plus berms equals the volume change of the layers (bulldozing moves, compaction removes).
  EXPECT_NEAR(b.SurfaceVolumeChange(), -(compacted_before + totals.compacted_volume), 1e-6 + 1e-3 * compacted_before);
  // The loads cover columns 17 to 23 (x = 0.425 to 0.575 m): berms lie east of them,
  // none west.
  double east = 0, west = 0;
  for (int j = 0; j < 40; ++j) {
    for (int i = 0; i < 40; ++i) {
      if (i >= 24) east += b.columns[size_t(j * 40 + i)].berm;
      if (i <= 16) west += b.columns[size_t(j * 40 + i)].berm;
    }
  }
  EXPECT_GT(east, 0.0);
  EXPECT_EQ(west, 0.0);
  double force = 0, horizontal = 0;
  for (const LoadResponse& r : per_load) {
    force += r.bulldozing_force;
    horizontal += r.horizontal_energy;
  }
  EXPECT_GT(force, 0.0);
  EXPECT_NEAR(horizontal, totals.horizontal_energy, 1e-6);
}

// Every contact bulldozes from the ground as the compaction left it, not as the
// contacts before it in the list left it: the loads in reverse order move the same
// soil (the device runs the contacts a thread each), up to the order of the sums.
TEST(SoilStep, BulldozingDoesNotDependOnTheOrderOfTheLoads) {
  Block a(40, 40, 0.025f, Uscs::kSM), b(40, 40, 0.025f, Uscs::kSM);
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  for (int step = 0; step < 10; ++step) {
    ASSERT_TRUE(StepSoilRegion(a.view, Patch(0.5f, 0.5f, 400e3f), 0.02f, {}, &scratch, &per_load, &totals).ok());
    ASSERT_TRUE(StepSoilRegion(b.view, Patch(0.5f, 0.5f, 400e3f), 0.02f, {}, &scratch, &per_load, &totals).ok());
  }
  // A row of small contacts a column apart across the rut's east wall, pushing east:
  // each one's wall and berm are its neighbours' columns.
  std::vector<SurfaceLoad> loads;
  for (int k = 0; k < 6; ++k) {
    SurfaceLoad L;
    L.x = 0.525f + 0.025f * float(k);
    L.y = 0.5f;
    L.area = 1e-4f;
    L.fz = 20.0f;
    L.bulldoze_x = 0.004f;
    L.shear_x = 0.05f;
    loads.push_back(L);
  }
  std::vector<SurfaceLoad> reversed(loads.rbegin(), loads.rend());
  std::vector<LoadResponse> ra, rb;
  StepTotals ta, tb;
  ASSERT_TRUE(StepSoilRegion(a.view, loads, 0.02f, {}, &scratch, &ra, &ta).ok());
  ASSERT_TRUE(StepSoilRegion(b.view, reversed, 0.02f, {}, &scratch, &rb, &tb).ok());
  ASSERT_GT(ta.bulldozed_volume, 0.0);
  EXPECT_NEAR(tb.bulldozed_volume, ta.bulldozed_volume, 1e-6 * ta.bulldozed_volume);
  for (size_t i = 0; i < loads.size(); ++i) {
    EXPECT_EQ(rb[loads.size() - 1 - i].bulldozing_force, ra[i].bulldozing_force) << i;
    EXPECT_EQ(rb[loads.size() - 1 - i].shear_force, ra[i].shear_force) << i;
  }
  float peak = 0;
  for (const SoilColumn& c : a.columns) peak = std::max({peak, c.berm, c.removed});
  ASSERT_GT(peak, 0.0f);
  for (size_t c = 0; c < a.columns.size(); ++c) {
    EXPECT_NEAR(b.columns[c].berm, a.columns[c].berm, 1e-5f * peak) << c;
    EXPECT_NEAR(b.columns[c].removed, a.columns[c].removed, 1e-5f * peak) << c;
    EXPECT_EQ(b.columns[c].shear_displacement, a.columns[c].shear_displacement) << c;
  }
}

// The device's seam: the contact and finish stages on a region without nodes, from
// the vertical stage's result (each column's sinkage and the sums over the nodes, as
// the GPU hands them back), do what they do with the nodes: the same shear and
// bulldozing, columns and totals.
TEST(SoilStep, FinishingFromColumnSinkageAndNodeSumsIsFinishingFromTheNodes) {
  Block a(40, 40, 0.025f, Uscs::kSM), b(40, 40, 0.025f, Uscs::kSM);
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  for (int step = 0; step < 10; ++step) {  // the same rut in both
    ASSERT_TRUE(StepSoilRegion(a.view, Patch(0.5f, 0.5f, 400e3f), 0.02f, {}, &scratch, &per_load, &totals).ok());
    ASSERT_TRUE(StepSoilRegion(b.view, Patch(0.5f, 0.5f, 400e3f), 0.02f, {}, &scratch, &per_load, &totals).ok());
  }
  std::vector<SurfaceLoad> loads = Patch(0.5f, 0.5f, 400e3f);
  for (SurfaceLoad& L : loads) {
    L.bulldoze_x = 0.005f;
    L.shear_x = 0.05f;
    L.slip_x = 0.002f;
  }
  SoilStepOptions options;
  options.keep_stress = true;
  // a: the host's whole step.
  SoilStepScratch sa;
  std::vector<LoadResponse> ra;
  StepTotals ta;
  ASSERT_TRUE(StepSoilRegion(a.view, loads, 0.02f, options, &sa, &ra, &ta).ok());
  // b: the vertical stage, then the contacts and the finish from its result alone,
  // the nodes hidden (as the GPU hands the result back).
  SoilStepScratch sb;
  std::vector<LoadResponse> rb;
  VerticalResult vertical;
  StepSoilVertical(b.view, loads, 0.02f, options, &sb, &rb, &vertical);
  // The result is the nodes' own: sinkage per column and the sums over the nodes.
  ASSERT_EQ(vertical.column_sinkage.size(), b.columns.size());
  for (size_t c = 0; c < b.columns.size(); ++c) ASSERT_EQ(vertical.column_sinkage[c], CompactionSinkage(b.view, c)) << c;
  double compacted = 0;
  for (size_t n = 0; n < sb.compression.size(); ++n) compacted += double(sb.compression[n]) * (0.025f * 0.025f);
  EXPECT_EQ(vertical.compacted_volume, compacted);
  SoilRegionView hidden = b.view;
  hidden.nodes = nullptr;
  hidden.column_sinkage = vertical.column_sinkage.data();
  ASSERT_TRUE(CheckRegion(hidden).ok());
  StepTotals tb;
  const double bulldozed = StepSoilContacts(hidden, loads, &rb);
  FinishSoilStep(hidden, loads, 0.02f, vertical, bulldozed, &rb, &tb);
  EXPECT_GT(ta.bulldozed_volume, 0.0);
  EXPECT_DOUBLE_EQ(tb.bulldozed_volume, ta.bulldozed_volume);
  EXPECT_DOUBLE_EQ(tb.compacted_volume, ta.compacted_volume);
  EXPECT_DOUBLE_EQ(tb.vertical_energy, ta.vertical_energy);
  EXPECT_DOUBLE_EQ(tb.horizontal_energy, ta.horizontal_energy);
  EXPECT_EQ(tb.max_stress, ta.max_stress);
  EXPECT_EQ(tb.max_sinkage, ta.max_sinkage);
  EXPECT_EQ(tb.stress_pairs, ta.stress_pairs);
  for (size_t i = 0; i < loads.size(); ++i) {
    EXPECT_EQ(rb[i].sinkage, ra[i].sinkage) << i;
    EXPECT_EQ(rb[i].bulldozing_force, ra[i].bulldozing_force) << i;
    EXPECT_EQ(rb[i].horizontal_energy, ra[i].horizontal_energy) << i;
  }
  for (size_t c = 0; c < a.columns.size(); ++c) {
    ASSERT_EQ(b.columns[c].berm, a.columns[c].berm) << c;
    ASSERT_EQ(b.columns[c].removed, a.columns[c].removed) << c;
  }
}

TEST(SoilStep, JanosiShearEnergyIsForceTimesSlip) {
  Block b(10, 10, 0.05f, Uscs::kSM);
  SurfaceLoad L;
  L.x = L.y = 0.25f;
  L.area = 0.0025f;
  L.fz = 250.0f;
  L.shear_x = 0.02f;
  L.slip_x = 0.001f;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  ASSERT_TRUE(StepSoilRegion(b.view, {L}, 0.001f, {}, &scratch, &per_load, &totals).ok());
  const SoilConstants& s = b.constants[size_t(Uscs::kSM)];
  const float tau = (s.cohesion + 1e5f * s.tan_friction) * (1 - std::exp(-0.02f / s.shear_modulus));
  EXPECT_NEAR(per_load[0].shear_force, tau * 0.0025f, 1e-3);
  EXPECT_NEAR(per_load[0].horizontal_energy, tau * 0.0025f * 0.001f, 1e-6);
  EXPECT_FLOAT_EQ(b.columns[size_t(5 * 10 + 5)].shear_displacement, 0.02f);
}

TEST(SoilStep, ThreadsDoNotChangeTheResult) {
  Block one(20, 20, 0.05f), two(20, 20, 0.05f);
  SoilStepScratch scratch;
  std::vector<LoadResponse> r1, r2;
  StepTotals t1, t2;
  SoilStepOptions single, dual;
  single.threads = 1;
  dual.threads = 2;
  for (int step = 0; step < 5; ++step) {
    ASSERT_TRUE(StepSoilRegion(one.view, Patch(0.5f, 0.5f), 0.01f, single, &scratch, &r1, &t1).ok());
    ASSERT_TRUE(StepSoilRegion(two.view, Patch(0.5f, 0.5f), 0.01f, dual, &scratch, &r2, &t2).ok());
  }
  for (size_t n = 0; n < one.nodes.size(); ++n) ASSERT_EQ(one.nodes[n].density, two.nodes[n].density);
  EXPECT_NEAR(t1.vertical_energy, t2.vertical_energy, 1e-9);
}

// The contact of the paper's tire at 0.2 in: a paraboloid of 150 kPa peak with a
// tractive part, on a 0.3 m square.
std::vector<SurfaceLoad> TireContact(float x0, float y0) {
  std::vector<SurfaceLoad> loads;
  const float a = 0.1524f, grid = 0.00508f;
  for (float y = -a + 0.5f * grid; y < a; y += grid) {
    for (float x = -a + 0.5f * grid; x < a; x += grid) {
      SurfaceLoad L;
      L.x = x0 + x;
      L.y = y0 + y;
      L.area = grid * grid;
      L.fz = 150e3f * std::max(0.0f, 1.0f - x * x / (a * a)) * L.area;
      L.fx = 0.1f * L.fz;
      loads.push_back(L);
    }
  }
  return loads;
}

// The tree code against the direct sum, at r = 0.25 and at the engines' default
// r = 0.5, on three grids of soil under the paper tire's contact (3,600 loads of
// 0.2 in): 2 cm columns of 5 cm layers, the demo's 10 cm columns of 5 cm layers and
// the paper's 0.2 in columns of 1 in layers (the shallowest nodes, 12.7 mm deep).
// Measured: at most 0.054 % (r = 0.25) and 0.375 % (r = 0.5) of the peak; r = 0.75
// passes 1 % (1.5 to 2.4 %).
TEST(SoilStep, ClusteredSuperpositionStaysWithinOnePercentOfThePeakStress) {
  const std::vector<SurfaceLoad> loads = TireContact(0.4f, 0.4f);
  ASSERT_EQ(loads.size(), 3600u);
  struct Grid {
    int columns;
    float spacing, layer;  // m
  };
  for (const Grid g : {Grid{40, 0.02f, 0.05f}, Grid{8, 0.1f, 0.05f}, Grid{158, 0.00508f, 0.0254f}}) {
    SoilStepOptions exact;
    exact.keep_stress = true;
    Block reference(g.columns, g.columns, g.spacing);
    reference.thickness.assign(12, g.layer);
    SoilStepScratch direct;
    std::vector<LoadResponse> r0;
    StepTotals t0;
    ASSERT_TRUE(StepSoilRegion(reference.view, loads, 0.01f, exact, &direct, &r0, &t0).ok());
    const float peak = *std::max_element(direct.stress.begin(), direct.stress.end());
    for (float ratio : {0.25f, 0.5f, 0.75f}) {
      Block b(g.columns, g.columns, g.spacing);
      b.thickness.assign(12, g.layer);
      SoilStepOptions o = exact;
      o.cluster_ratio = ratio;
      SoilStepScratch scratch;
      std::vector<LoadResponse> r;
      StepTotals t;
      ASSERT_TRUE(StepSoilRegion(b.view, loads, 0.01f, o, &scratch, &r, &t).ok());
      float worst = 0;
      for (size_t n = 0; n < scratch.stress.size(); ++n) worst = std::max(worst, std::fabs(scratch.stress[n] - direct.stress[n]));
      const std::string at = "grid " + std::to_string(g.spacing) + " m x " + std::to_string(g.layer) + " m, ratio " +
                             std::to_string(ratio);
      if (ratio <= 0.5f) {  // the settings that meet the 1 % bound; coarser ones are reported only
        EXPECT_LT(worst, 0.01f * peak) << at << ": " << worst << " Pa of a " << peak << " Pa peak";
        EXPECT_LT(t.stress_pairs * 5, t0.stress_pairs) << at;
        EXPECT_NEAR(t.vertical_energy, t0.vertical_energy, 0.02 * t0.vertical_energy) << at;
      }
      double shares = 0;
      for (const LoadResponse& l : r) shares += l.vertical_energy;
      EXPECT_NEAR(shares, t.vertical_energy, 1e-4 * t.vertical_energy);
      std::printf("%s: %lld pairs of %lld direct, largest stress error %.3g%% of the peak\n", at.c_str(),
                  static_cast<long long>(t.stress_pairs), static_cast<long long>(t0.stress_pairs), 100.0 * worst / peak);
    }
  }
}

// SoilParameters::cerruti_form reaches the step: with the paper's form a tangential
// load's stress at every node is LoadStress with vt = 3 for the node's v, otherwise
// with vt = v (here v = 5 fixed; the stress is the first step's, before compaction).
TEST(SoilStep, TheCerrutiFormOfTheSoilClassSetsTheTangentialStress) {
  SurfaceLoad L;
  L.x = 0.25f;
  L.y = 0.25f;
  L.fz = 1.0f;
  L.fx = 300.0f;
  L.fy = -100.0f;
  L.area = 0.0025f;
  std::vector<float> stress[2];
  for (CerrutiForm form : {CerrutiForm::kMomentEquilibrium, CerrutiForm::kPaper}) {
    Block b(11, 11, 0.05f);
    SoilParameters p = DefaultSoilParameters(Uscs::kCL);
    p.concentration_mode = ConcentrationMode::kFixed;
    p.concentration_factor = 5;
    p.cerruti_form = form;
    b.constants[size_t(Uscs::kCL)] = MakeSoilConstants(p);
    SoilStepScratch scratch;
    std::vector<LoadResponse> per_load;
    StepTotals totals;
    SoilStepOptions o;
    o.keep_stress = true;
    ASSERT_TRUE(StepSoilRegion(b.view, {L}, 0.001f, o, &scratch, &per_load, &totals).ok());
    ASSERT_EQ(scratch.stress.size(), b.nodes.size());
    const float vt = form == CerrutiForm::kPaper ? 3.0f : 5.0f;
    for (int c = 0; c < b.nx * b.ny; ++c) {
      const float dx = float(c % b.nx) * b.spacing - L.x, dy = float(c / b.nx) * b.spacing - L.y;
      for (int k = 0; k < b.layers; ++k) {
        const float z = 0.025f + 0.05f * float(k), expected = LoadStress(L, 5.0f, vt, dx, dy, z);
        const float got = scratch.stress[size_t(c) * size_t(b.layers) + size_t(k)];
        ASSERT_NEAR(got, expected, 1e-4f * std::fabs(expected) + 1e-3f) << "column " << c << " layer " << k;
      }
    }
    stress[form == CerrutiForm::kPaper ? 1 : 0] = scratch.stress;
  }
  // Two columns (10 cm) ahead of the load, 7.5 cm down: the project's form is
  // (v (v - 2) / 3)(z / R)^2 = 1.8 times the paper's there, 1.9 with the squares'
  // corrections (the normal part of 1 N is below 1e-3 of it).
  const size_t ahead = size_t(5 * 11 + 7) * 12 + 1;
  EXPECT_GT(stress[0][ahead], 1.8f * stress[1][ahead]);
  EXPECT_LT(stress[0][ahead], 2.0f * stress[1][ahead]);
}

TEST(SoilStep, BadLoadsAreRefusedNamingTheFieldAndNothingChanges) {
  Block b(10, 10, 0.05f);
  const std::vector<SoilNode> before = b.nodes;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  std::vector<SurfaceLoad> loads = Patch(0.25f, 0.25f);
  loads[3].fz = NAN;
  Status s = StepSoilRegion(b.view, loads, 0.01f, {}, &scratch, &per_load, &totals);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("loads[3].fz"), std::string::npos) << s.message();
  loads = Patch(0.25f, 0.25f);
  loads[0].area = 0;
  EXPECT_NE(StepSoilRegion(b.view, loads, 0.01f, {}, &scratch, &per_load, &totals).message().find("loads[0].area"),
            std::string::npos);
  EXPECT_NE(StepSoilRegion(b.view, Patch(0.25f, 0.25f), -1.0f, {}, &scratch, &per_load, &totals).message().find("dt"),
            std::string::npos);
  for (size_t n = 0; n < before.size(); ++n) ASSERT_EQ(b.nodes[n].density, before[n].density);
}

// Found by server_request_fuzzer (tests/fuzz/regressions/server_request_fuzzer/
// apply_loads_bulldoze_1e38): a finite bulldoze motion of 1e38 m made the push
// infinite, the swept columns' bounds -inf, and their conversion to long undefined.
// ValidateLoads at every field's bounds: the values on them are accepted, those just
// outside, infinities and NaN refused naming the load (and the field where it is not
// finite): its check of all loads at once refuses exactly what the field-by-field
// check does.
TEST(SoilStep, ValidateLoadsRefusesExactlyWhatLiesOutsideEachBound) {
  struct Case {
    float SurfaceLoad::*field;
    const char* name;
    float lo, hi;  // the accepted range, closed
  };
  const float big = std::numeric_limits<float>::max();
  const Case cases[] = {{&SurfaceLoad::x, "x", -big, big},          {&SurfaceLoad::y, "y", -big, big},
                        {&SurfaceLoad::fz, "fz", 0.0f, 1e7f},       {&SurfaceLoad::fx, "fx", -1e7f, 1e7f},
                        {&SurfaceLoad::fy, "fy", -1e7f, 1e7f},      {&SurfaceLoad::area, "area", 1e-12f, 1.0f},
                        {&SurfaceLoad::shear_x, "shear_x", -1e3f, 1e3f}, {&SurfaceLoad::shear_y, "shear_y", -1e3f, 1e3f},
                        {&SurfaceLoad::slip_x, "slip_x", -1e3f, 1e3f},   {&SurfaceLoad::slip_y, "slip_y", -1e3f, 1e3f},
                        {&SurfaceLoad::bulldoze_x, "bulldoze_x", -1e3f, 1e3f},
                        {&SurfaceLoad::bulldoze_y, "bulldoze_y", -1e3f, 1e3f}};
  const float inf = std::numeric_limits<float>::infinity();
  for (const Case& c : cases) {
    // named: whether the message names the field (not finite) or its group (a range).
    const auto check = [&](float value, bool accepted, bool named = false) {
      std::vector<SurfaceLoad> loads = Patch(0.25f, 0.25f);
      loads[5].*c.field = value;
      const Status s = ValidateLoads(loads, 0.01f);
      if (accepted) {
        EXPECT_TRUE(s.ok()) << c.name << " = " << value << ": " << s.message();
      } else {
        EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << c.name << " = " << value;
        const std::string expected = named ? std::string("loads[5].") + c.name : std::string("loads[5].");
        EXPECT_NE(s.message().find(expected), std::string::npos) << s.message();
      }
    };
    check(c.lo, true);
    check(c.hi, true);
    check(std::nextafter(c.lo, -inf), false);
    check(std::nextafter(c.hi, inf), false);
    check(inf, false, true);
    check(-inf, false, true);
    check(NAN, false, true);
  }
}

TEST(SoilStep, DisplacementsBeyondAKilometreAreRefused) {
  Block b(10, 10, 0.05f);
  const std::vector<SoilNode> before = b.nodes;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  std::vector<SurfaceLoad> loads = Patch(0.25f, 0.25f);
  loads[2].bulldoze_x = 1e38f;
  Status s = StepSoilRegion(b.view, loads, 0.01f, {}, &scratch, &per_load, &totals);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("loads[2].shear, slip and bulldoze displacements must be below 1e3 m"), std::string::npos)
      << s.message();
  for (size_t n = 0; n < before.size(); ++n) ASSERT_EQ(b.nodes[n].density, before[n].density);
}

// server_request_fuzzer's input regressions/server_request_fuzzer/apply_loads_area_denormal:
// an area of 5.9e-41 m^2 is above 0 in float, and 3 kN on it made the outputs NaN.
TEST(SoilStep, AContactAreaBelowAPicoSquareMetreIsRefused) {
  Block b(10, 10, 0.05f);
  const std::vector<SoilNode> before = b.nodes;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  std::vector<SurfaceLoad> loads = Patch(0.25f, 0.25f);
  loads[1].area = 5.877471754111438e-41f;
  Status s = StepSoilRegion(b.view, loads, 0.01f, {}, &scratch, &per_load, &totals);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("loads[1].area must be in [1e-12, 1] m^2"), std::string::npos) << s.message();
  for (size_t n = 0; n < before.size(); ++n) ASSERT_EQ(b.nodes[n].density, before[n].density);
  loads[1].area = 1e-12f;  // the smallest area allowed: finite answers
  ASSERT_TRUE(StepSoilRegion(b.view, loads, 0.01f, {}, &scratch, &per_load, &totals).ok());
  for (const LoadResponse& r : per_load) {
    EXPECT_TRUE(std::isfinite(r.sinkage) && std::isfinite(r.vertical_energy) && std::isfinite(r.horizontal_energy) &&
                std::isfinite(r.shear_force) && std::isfinite(r.bulldozing_force));
  }
}

}  // namespace
}  // namespace vtim

namespace vtim {
namespace {

// The tree the device walks: siblings are one run, every cluster's parent holds it,
// and walking from the top (testing a cluster only when its parent was not far)
// finds exactly the clusters that ClusterUsed picks from all of them, for patches
// anywhere and at any depth; the frontier never passes FrontierBound.
TEST(SoilStep, WalkingTheClusterTreeFindsTheClustersOfTheScan) {
  const std::vector<SurfaceLoad> loads = TireContact(0.4f, 0.4f);
  const ClusterHierarchy h = BuildClusterHierarchy(loads, 0.25f);
  ASSERT_GT(h.levels.size(), 3u);
  for (size_t i = 0; i < h.cells.size(); ++i) {
    const int32_t p = h.cells[i].parent;
    if (p < 0) continue;
    EXPECT_GE(int32_t(i), h.child_first[size_t(p)]);
    EXPECT_LT(int32_t(i), h.child_first[size_t(p)] + h.child_count[size_t(p)]);
    EXPECT_LE(h.cells[size_t(p)].x0, h.cells[i].x0);
    EXPECT_GE(h.cells[size_t(p)].x1, h.cells[i].x1);
  }
  Block b(60, 60, 0.02f);
  b.thickness.assign(12, 0.05f);
  const int32_t bound = FrontierBound(b.view, h, 0.25f);
  const std::vector<float> z = LayerMidDepths(b.view);
  int32_t widest = 0;
  for (int32_t py = 0; py < SoilPatchesY(b.view); py += 2) {
    for (int32_t px = 0; px < SoilPatchesX(b.view); px += 3) {
      const PatchBox box = SoilPatchBox(b.view, px, py);
      for (int k = 0; k < 12; k += 3) {
        std::vector<int32_t> scan, walk, frontier;
        for (int32_t i = 0; i < int32_t(h.cells.size()); ++i) {
          if (ClusterUsed(h.cells.data(), i, box, z[size_t(k)], 0.25f)) scan.push_back(i);
        }
        std::vector<int32_t> round;
        for (int32_t i = 0; i < h.top_count; ++i) round.push_back(h.top_first + i);
        while (!round.empty()) {
          std::vector<int32_t> next;
          for (int32_t c : round) {
            if (ClusterFar(h.cells[size_t(c)], box, z[size_t(k)], 0.25f)) {
              walk.push_back(c);
            } else {
              frontier.push_back(c);
              for (int32_t j = 0; j < h.child_count[size_t(c)]; ++j) next.push_back(h.child_first[size_t(c)] + j);
            }
          }
          widest = std::max(widest, int32_t(frontier.size()));
          frontier.clear();
          round = next;
        }
        std::sort(walk.begin(), walk.end());
        ASSERT_EQ(walk, scan) << "patch (" << px << ", " << py << "), layer " << k;
      }
    }
  }
  EXPECT_LE(widest, bound);
  std::printf("cluster tree: %zu clusters in %zu levels, widest frontier %d, bound %d\n", h.cells.size(),
              h.levels.size(), widest, bound);
}

// The host's walk (UsedClusters, what the CPU step sums) gives the scan's clusters in
// the scan's order, so every node's stress is summed as before: for patches anywhere
// and at every depth, with the tree code and with the direct sum.
TEST(SoilStep, TheHostsWalkGivesTheScansClustersInItsOrder) {
  const std::vector<SurfaceLoad> loads = TireContact(0.4f, 0.4f);
  for (const float ratio : {0.0f, 0.25f, 0.5f}) {
    const ClusterHierarchy h = BuildClusterHierarchy(loads, ratio);
    Block b(60, 60, 0.02f);
    b.thickness.assign(12, 0.05f);
    const std::vector<float> z = LayerMidDepths(b.view);
    std::vector<std::vector<int32_t>> walk, walk_used;
    size_t compared = 0;
    for (int32_t py = 0; py < SoilPatchesY(b.view); ++py) {
      for (int32_t px = 0; px < SoilPatchesX(b.view); ++px) {
        const PatchBox box = SoilPatchBox(b.view, px, py);
        for (int k = 0; k < 12; ++k) {
          std::vector<int32_t> scan, used;
          for (int32_t i = 0; i < int32_t(h.cells.size()); ++i) {
            if (ClusterUsed(h.cells.data(), i, box, z[size_t(k)], ratio)) scan.push_back(i);
          }
          UsedClusters(h, box, z[size_t(k)], ratio, &walk, &walk_used, &used);
          ASSERT_EQ(used, scan) << "ratio " << ratio << ", patch (" << px << ", " << py << "), layer " << k;
          compared += scan.size();
        }
      }
    }
    EXPECT_GT(compared, size_t(0));
  }
}

// The energy shares to the loads load by load, on a pool (ShareClusterEnergyByLoad),
// are the cluster-by-cluster loop's (ShareClusterEnergy of one set after another) to
// the bit: for the tree code and the direct sum, with shares of zero and clusters
// whose loads carry no normal force (shared equally), on a pool and on threads of
// its own.
TEST(SoilStep, SharingEnergyLoadByLoadOnAPoolIsTheClusterLoopToTheBit) {
  std::vector<SurfaceLoad> loads = TireContact(0.4f, 0.4f);
  for (size_t i = 0; i < loads.size(); ++i) {
    if (i % 7 == 0 || (loads[i].x > 0.1f && loads[i].y > 0.1f)) loads[i].fz = 0;  // some clusters carry none
  }
  ThreadPool pool(2);
  for (const float ratio : {0.0f, 0.25f, 0.5f}) {
    const ClusterHierarchy h = BuildClusterHierarchy(loads, ratio);
    std::vector<std::vector<double>> sets(3, std::vector<double>(h.loads.size()));
    uint32_t seed = 11;
    for (std::vector<double>& set : sets) {
      for (double& e : set) {
        seed = seed * 1664525u + 1013904223u;
        e = seed % 5 == 0 ? 0.0 : double(seed >> 8) * 1e-9;
      }
    }
    std::vector<double> loop(loads.size(), 0.0);
    for (const std::vector<double>& set : sets) ShareClusterEnergy(h, set.data(), loads, &loop);
    const double* pointers[3] = {sets[0].data(), sets[1].data(), sets[2].data()};
    for (ThreadPool* p : {&pool, static_cast<ThreadPool*>(nullptr)}) {
      ShareByLoadBuffers buffers;
      std::vector<double> by_load(loads.size(), 0.0);
      ShareClusterEnergyByLoad(h, pointers, 3, loads, p, 3, &buffers, &by_load);
      for (size_t i = 0; i < loads.size(); ++i) {
        ASSERT_EQ(by_load[i], loop[i]) << "ratio " << ratio << ", load " << i << (p ? ", pool" : ", threads");
      }
    }
    double total = 0;
    for (double e : loop) total += e;
    EXPECT_GT(total, 0);
  }
}

}  // namespace
}  // namespace vtim
