#include "vtim/mechanics/soil_step.h"

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <thread>
#include <unordered_map>

#include "vtim/mechanics/compaction.h"
#include "vtim/mechanics/contact_step.h"
#include "vtim/mechanics/shear.h"
#include "vtim/mechanics/thread_pool.h"

namespace vtim {
namespace {

bool Finite(float v) { return std::isfinite(v); }

constexpr float kMaxLoadDisplacement = 1e3f;  // m, |shear|, |slip| and |bulldoze| of a load
// m^2, the smallest contact area: fz / area (fz <= 1e7 N) stays far inside float's
// range. A denormal area of 6e-41 m^2 (> 0, so accepted) made the pressure infinite
// and the load's outputs NaN. A tire element is about 1e-4 m^2.
constexpr float kMinLoadArea = 1e-12f;

Status CheckLoad(const SurfaceLoad& L, size_t i) {
  // The load's name, made only for an error (a step checks some 10^4 loads).
  const auto at = [i] { return "loads[" + std::to_string(i) + "]."; };
  const float fields[] = {L.x, L.y, L.fz, L.fx, L.fy, L.area, L.shear_x, L.shear_y, L.slip_x, L.slip_y,
                          L.bulldoze_x, L.bulldoze_y};
  const char* names[] = {"x", "y", "fz", "fx", "fy", "area", "shear_x", "shear_y", "slip_x", "slip_y",
                         "bulldoze_x", "bulldoze_y"};
  for (size_t k = 0; k < std::size(fields); ++k) {
    if (!Finite(fields[k])) return Status::InvalidArgument(at() + names[k] + " is not finite");
  }
  if (!(L.area >= kMinLoadArea && L.area <= 1.0f)) return Status::InvalidArgument(at() + "area must be in [1e-12, 1] m^2");
  if (L.fz < 0) return Status::InvalidArgument(at() + "fz must be >= 0 N (a load presses down)");
  if (L.fz > 1e7f || std::fabs(L.fx) > 1e7f || std::fabs(L.fy) > 1e7f) {
    return Status::InvalidArgument(at() + "forces must be below 1e7 N");
  }
  // No contact moves a kilometre in a step (dt <= 1 s); beyond it the bulldozing
  // geometry overflows float (a push of 1e38 m reached infinity and NaN columns).
  for (float d : {L.shear_x, L.shear_y, L.slip_x, L.slip_y, L.bulldoze_x, L.bulldoze_y}) {
    if (std::fabs(d) > kMaxLoadDisplacement) {
      return Status::InvalidArgument(at() + "shear, slip and bulldoze displacements must be below 1e3 m");
    }
  }
  return Status::Ok();
}

// Local coordinates of column c's centre.
float ColumnX(const SoilRegionView& r, size_t c) { return r.origin_x + float(c % size_t(r.nx)) * r.spacing; }
float ColumnY(const SoilRegionView& r, size_t c) { return r.origin_y + float(c / size_t(r.nx)) * r.spacing; }

}  // namespace

void NodeDepths(const SoilRegionView& r, size_t column, float* depth) {
  const SoilNode* n = r.nodes + column * size_t(r.layers);
  float top = 0;
  for (int k = 0; k < r.layers; ++k) {
    const float h = LayerThickness(n[k], r.layer_thickness[k]);
    depth[k] = top + 0.5f * h;
    top += h;
  }
}

Status ValidateDt(double dt, const char* field) {
  // float(dt) > 0: the soil steps in float32, where a dt below 1.4e-45 s is 0.
  if (std::isfinite(dt) && dt > 0 && float(dt) > 0 && dt <= double(kMaxStepDt)) return Status::Ok();
  std::ostringstream m;
  m << field << " = " << dt << " s is outside (0, " << kMaxStepDt << "] s";
  return Status::InvalidArgument(m.str());
}

// Whether CheckLoad accepts L, without a branch per field: a step checks some 10^4
// loads, nearly always all good, and only a refused one needs CheckLoad's message.
// (A comparison with NaN is false, so each bound also rejects what is not finite.)
static bool LoadAccepted(const SurfaceLoad& L) {
  bool ok = std::fabs(L.x) <= FLT_MAX && std::fabs(L.y) <= FLT_MAX;
  ok &= L.area >= kMinLoadArea && L.area <= 1.0f;
  ok &= L.fz >= 0.0f && L.fz <= 1e7f && std::fabs(L.fx) <= 1e7f && std::fabs(L.fy) <= 1e7f;
  for (float d : {L.shear_x, L.shear_y, L.slip_x, L.slip_y, L.bulldoze_x, L.bulldoze_y}) {
    ok &= std::fabs(d) <= kMaxLoadDisplacement;
  }
  return ok;
}

Status ValidateLoads(const std::vector<SurfaceLoad>& loads, float dt) {
  VTIM_RETURN_IF_ERROR(ValidateDt(dt));
  bool all = true;
  for (const SurfaceLoad& L : loads) all &= LoadAccepted(L);
  if (all) return Status::Ok();
  for (size_t i = 0; i < loads.size(); ++i) VTIM_RETURN_IF_ERROR(CheckLoad(loads[i], i));
  return Status::Ok();
}

Status CheckRegion(const SoilRegionView& r) {
  if (r.nx <= 0 || r.ny <= 0 || r.layers <= 0 || !(r.spacing > 0) || !(r.nodes || r.column_sinkage) || !r.columns ||
      !r.soil_class ||
      !r.constants || !r.layer_thickness) {
    return Status::InvalidArgument("the soil region is empty or incomplete");
  }
  return Status::Ok();
}

Status StepSoilRegion(const SoilRegionView& r, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load,
                      StepTotals* totals) {
  VTIM_RETURN_IF_ERROR(ValidateLoads(loads, dt));
  VTIM_RETURN_IF_ERROR(CheckRegion(r));
  VerticalResult vertical;
  StepSoilVertical(r, loads, dt, options, scratch, per_load, &vertical);
  SoilRegionView after = r;
  after.column_sinkage = vertical.column_sinkage.data();
  const double bulldozed = StepSoilContacts(after, loads, per_load);
  FinishSoilStep(after, loads, dt, vertical, bulldozed, per_load, totals);
  return Status::Ok();
}

int32_t FrontierBound(const SoilRegionView& r, const ClusterHierarchy& h, float ratio) {
  if (ratio <= 0) return 1;
  const double width = double(kSoilPatch - 1) * r.spacing;
  int64_t bound = 1;
  for (size_t l = 1; l < h.levels.size(); ++l) {
    const double c = h.levels[l].cell;
    // Not far: within c / ratio of the patch in x and in y; cells of side c met by
    // an interval of that length, one more for rounding.
    // In double: for a tiny ratio side^2 passes any integer, the level's size does not.
    const double side = std::ceil((width + 2.0 * c / ratio) / c) + 3.0;
    const double cells = std::min(side * side, double(h.levels[l].loads.size()));
    bound = std::max<int64_t>(bound, int64_t(cells));
  }
  return int32_t(bound);
}

std::vector<float> LayerMidDepths(const SoilRegionView& r) {
  std::vector<float> z(size_t(r.layers));
  float top = 0;
  for (int k = 0; k < r.layers; ++k) {
    z[size_t(k)] = top + 0.5f * r.layer_thickness[k];
    top += r.layer_thickness[k];
  }
  return z;
}

void ShareClusterEnergy(const ClusterHierarchy& h, const double* shares, const std::vector<SurfaceLoad>& loads,
                        std::vector<double>* per_load) {
  for (size_t l = 0; l < h.levels.size(); ++l) {
    const LoadLevel& level = h.levels[l];
    for (size_t cluster = 0; cluster < level.loads.size(); ++cluster) {
      const double energy = shares[size_t(h.level_offset[l]) + cluster];
      if (energy == 0) continue;
      if (level.members.empty()) {
        (*per_load)[cluster] += energy;
        continue;
      }
      const std::vector<uint32_t>& m = level.members[cluster];
      double fz = 0;
      for (uint32_t i : m) fz += loads[i].fz;
      for (uint32_t i : m) (*per_load)[i] += fz > 0 ? energy * loads[i].fz / fz : energy / double(m.size());
    }
  }
}

// The most levels whose subtrees ShareClusterEnergyByLoad walks (BuildClusterHierarchy
// builds 8).
constexpr size_t kMaxClusterLevels = 16;

void ShareClusterEnergyByLoad(const ClusterHierarchy& h, const double* const* shares, size_t sets,
                              const std::vector<SurfaceLoad>& loads, ThreadPool* pool, int threads,
                              ShareByLoadBuffers* b, std::vector<double>* per_load) {
  const size_t N = loads.size();
  if (h.levels.empty() || N == 0) return;
  // One cluster's share of set s to its members: ShareClusterEnergy's body.
  const auto share = [&](size_t s, size_t l, size_t c) {
    const LoadLevel& level = h.levels[l];
    const double energy = shares[s][size_t(h.level_offset[l]) + c];
    if (energy == 0) return;
    if (level.members.empty()) {
      (*per_load)[c] += energy;
      return;
    }
    const std::vector<uint32_t>& m = level.members[c];
    double fz = 0;
    for (uint32_t i : m) fz += loads[i].fz;
    for (uint32_t i : m) (*per_load)[i] += fz > 0 ? energy * loads[i].fz / fz : energy / double(m.size());
  };
  // The subtrees of one level (the highest with enough clusters to go round) hold
  // disjoint sets of loads, and a subtree's clusters are one run of each level below
  // (each level is ordered by its parents). A task takes one subtree: every set in
  // turn, its clusters from level 0 up to the subtree's root, then the root's
  // ancestors' shares to the root's members. Each load so takes its additions in the
  // loop's order (set by set, level by level), and no two tasks touch one load.
  const size_t levels = h.levels.size();
  if (levels > kMaxClusterLevels) {  // not built by BuildClusterHierarchy: the loop itself
    for (size_t s = 0; s < sets; ++s) ShareClusterEnergy(h, shares[s], loads, per_load);
    return;
  }
  const size_t wanted = 4 * size_t(std::max(1, pool ? pool->size() : threads));
  size_t root = 0;
  for (size_t l = levels; l-- > 0;) {
    if (h.levels[l].loads.size() >= wanted || l == 0) {
      root = l;
      break;
    }
  }
  if (h.levels[0].members.empty()) {
    // The direct sum: cluster i is load i, its share its own.
    ParallelFor(pool, threads, (N + 511) / 512, [&](size_t k, int) {
      for (size_t i = k * 512; i < std::min(N, (k + 1) * 512); ++i) {
        for (size_t s = 0; s < sets; ++s) share(s, 0, i);
      }
    });
    return;
  }
  // The normal force of the clusters above the roots, over their members in order.
  b->cluster_fz.resize(h.loads.size());
  for (size_t l = root + 1; l < levels; ++l) {
    const LoadLevel& level = h.levels[l];
    for (size_t c = 0; c < level.members.size(); ++c) {
      double fz = 0;
      for (uint32_t i : level.members[c]) fz += loads[i].fz;
      b->cluster_fz[size_t(h.level_offset[l]) + c] = fz;
    }
  }
  ParallelFor(pool, threads, h.levels[root].loads.size(), [&](size_t r, int) {
    // The subtree's run at each level, from the root down.
    int32_t first[kMaxClusterLevels], last[kMaxClusterLevels];
    first[root] = int32_t(r);
    last[root] = int32_t(r) + 1;
    for (size_t l = root; l > 0; --l) {
      const int32_t f = h.level_offset[l] + first[l], e = h.level_offset[l] + last[l] - 1;
      first[l - 1] = h.child_first[size_t(f)] - h.level_offset[l - 1];
      last[l - 1] = h.child_first[size_t(e)] + h.child_count[size_t(e)] - h.level_offset[l - 1];
    }
    const std::vector<uint32_t>& mine = h.levels[root].members[r];
    for (size_t s = 0; s < sets; ++s) {
      for (size_t l = 0; l <= root; ++l) {
        for (int32_t c = first[l]; c < last[l]; ++c) share(s, l, size_t(c));
      }
      int32_t up = h.cells[size_t(h.level_offset[root]) + r].parent;
      for (size_t l = root + 1; l < levels && up >= 0; ++l, up = h.cells[size_t(up)].parent) {
        const double energy = shares[s][size_t(up)];
        if (energy == 0) continue;
        const double fz = b->cluster_fz[size_t(up)];
        const size_t count = h.levels[l].members[size_t(up - h.level_offset[l])].size();
        for (uint32_t i : mine) (*per_load)[i] += fz > 0 ? energy * loads[i].fz / fz : energy / double(count);
      }
    }
  });
}

void UsedClusters(const ClusterHierarchy& h, const PatchBox& p, float z, float ratio,
                  std::vector<std::vector<int32_t>>* walk, std::vector<std::vector<int32_t>>* walk_used,
                  std::vector<int32_t>* used) {
  const size_t levels = h.levels.size();
  if (walk->size() < levels) walk->resize(levels);
  if (walk_used->size() < levels) walk_used->resize(levels);
  for (size_t l = 0; l < levels; ++l) {
    (*walk)[l].clear();
    (*walk_used)[l].clear();
  }
  std::vector<int32_t>& top = (*walk)[levels - 1];
  for (int32_t i = 0; i < h.top_count; ++i) top.push_back(h.top_first + i);
  for (size_t l = levels; l-- > 0;) {
    std::vector<int32_t>& here = (*walk)[l];
    std::vector<int32_t>& use = (*walk_used)[l];
    for (const int32_t c : here) {
      if (ClusterFar(h.cells[size_t(c)], p, z, ratio)) {
        use.push_back(c);
      } else if (l > 0) {
        std::vector<int32_t>& below = (*walk)[l - 1];
        const int32_t first = h.child_first[size_t(c)], count = h.child_count[size_t(c)];
        for (int32_t j = 0; j < count; ++j) below.push_back(first + j);
      }
    }
  }
  used->clear();
  for (size_t l = 0; l < levels; ++l) used->insert(used->end(), (*walk_used)[l].begin(), (*walk_used)[l].end());
}

void SumVertical(const SoilRegionView& r, const SoilStepScratch& s, VerticalResult* out) {
  const float area = r.spacing * r.spacing;
  out->compacted_volume = out->vertical_energy = 0;
  out->max_stress = 0;
  for (size_t n = 0; n < r.node_count(); ++n) {
    out->compacted_volume += double(s.compression[n]) * area;
    out->vertical_energy += s.energy[n];
    out->max_stress = std::max(out->max_stress, s.stress[n]);
  }
}

void ColumnSinkages(const SoilRegionView& r, VerticalResult* out) {
  out->column_sinkage.resize(r.column_count());
  for (size_t c = 0; c < r.column_count(); ++c) {
    out->column_sinkage[c] = ColumnSinkage(r.nodes + c * size_t(r.layers), r.layer_thickness, r.layers);
  }
}

void BuildStepClusters(const std::vector<SurfaceLoad>& loads, const SoilStepOptions& options, SoilStepScratch* scratch) {
  BuildClusterHierarchy(loads, options.cluster_ratio, &scratch->hierarchy);
  scratch->clusters_ready = true;
  scratch->clusters_for = loads.data();
  scratch->clusters_count = loads.size();
}

void StepSoilVertical(const SoilRegionView& r, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load,
                      VerticalResult* out) {
  const size_t nodes = r.node_count();
  const int L = r.layers;
  const float area = r.spacing * r.spacing;
  scratch->stress.assign(nodes, 0.0f);
  scratch->compression.assign(nodes, 0.0f);
  scratch->energy.assign(nodes, 0.0f);
  per_load->assign(loads.size(), LoadResponse());
  const float ratio = options.cluster_ratio;
  if (!(scratch->clusters_ready && scratch->clusters_for == loads.data() && scratch->clusters_count == loads.size())) {
    BuildClusterHierarchy(loads, ratio, &scratch->hierarchy);
  }
  scratch->clusters_ready = false;
  const ClusterHierarchy& h = scratch->hierarchy;
  const std::vector<float> layer_z = LayerMidDepths(r);
  const int32_t patches_x = SoilPatchesX(r), patches = patches_x * SoilPatchesY(r);

  // 1-2. Per patch and layer: the clusters its nodes sum; per node, their stress (at
  //      the depths of the step's start), the node's compaction, and its energy shared
  //      among the clusters by their share of its stress (so per-load energies add up
  //      to the total). A patch's depths are all taken before any of its nodes moves.
  const int threads = options.pool ? options.pool->size()
                      : options.threads > 0 ? options.threads
                                            : int(std::max(1u, std::thread::hardware_concurrency()));
  // Each thread's buffers, kept in the scratch: a loop of steps allocates none here.
  if (scratch->threads.size() < size_t(threads)) scratch->threads.resize(size_t(threads));
  for (int t = 0; t < threads; ++t) {
    SoilStepScratch::Thread& th = scratch->threads[size_t(t)];
    th.share.assign(h.loads.size(), 0.0);
    th.pairs = 0;
  }
  ParallelFor(options.pool, threads, size_t(patches), [&](size_t patch, int t) {
    SoilStepScratch::Thread& th = scratch->threads[size_t(t)];
    const int32_t px = int32_t(patch) % patches_x, py = int32_t(patch) / patches_x;
    const PatchBox box = SoilPatchBox(r, px, py);
    std::vector<size_t>& cols = th.columns;
    cols.clear();
    for (int32_t j = py * kSoilPatch; j < std::min(r.ny, (py + 1) * kSoilPatch); ++j) {
      for (int32_t i = px * kSoilPatch; i < std::min(r.nx, (px + 1) * kSoilPatch); ++i) cols.push_back(size_t(j) * r.nx + i);
    }
    std::vector<float>& depth = th.depth;
    depth.resize(cols.size() * size_t(L));
    for (size_t m = 0; m < cols.size(); ++m) NodeDepths(r, cols[m], &depth[m * size_t(L)]);
    std::vector<int32_t>& used = th.used;
    std::vector<float>& part = th.part;
    std::vector<double>& to = th.share;
    for (int k = 0; k < L; ++k) {
      UsedClusters(h, box, layer_z[size_t(k)], ratio, &th.walk, &th.walk_used, &used);
      th.batch.Assign(h.loads.data(), used.data(), used.size());
      th.pairs += int64_t(used.size()) * int64_t(cols.size());
      // The patch's nodes of this layer side by side: their stresses from every
      // cluster at once (part[u][m]), each node's sum in the clusters' order.
      const size_t M = cols.size(), U = used.size();
      for (std::vector<float>* a : {&th.node_x, &th.node_y, &th.node_z, &th.node_v, &th.node_vt, &th.sigma}) a->resize(M);
      th.node_energy.resize(M);
      th.share_sum.resize(M);
      part.resize(U * M);
      for (size_t m = 0; m < M; ++m) {
        const size_t c = cols[m], n = c * size_t(L) + size_t(k);
        th.node_x[m] = ColumnX(r, c);
        th.node_y[m] = ColumnY(r, c);
        th.node_z[m] = depth[m * size_t(L) + size_t(k)];
        th.node_v[m] = ConcentrationFactor(r.constants[r.soil_class[c]], r.nodes[n].density);
        th.node_vt[m] = TangentialConcentrationFactor(r.constants[r.soil_class[c]], th.node_v[m]);
      }
      PatchLoadStresses(th.batch, h.loads.data(), M, th.node_x.data(), th.node_y.data(), th.node_z.data(),
                        th.node_v.data(), part.data(), th.sigma.data(), th.node_vt.data());
      bool any_energy = false;
      for (size_t m = 0; m < M; ++m) {
        const size_t c = cols[m], n = c * size_t(L) + size_t(k);
        const SoilConstants& s = r.constants[r.soil_class[c]];
        const float sigma = th.sigma[m];
        scratch->stress[n] = sigma;
        const NodeStep step = UpdateSoilNode(s, r.layer_thickness[k], area, sigma, dt, &r.nodes[n]);
        scratch->compression[n] = step.compression;
        scratch->energy[n] = step.energy;
        th.node_energy[m] = step.energy;
        any_energy = any_energy || step.energy > 0;
      }
      if (!any_energy) continue;
      // Each compressed node's energy shared among the clusters by their share of its
      // stress: per node the positive parts summed in the clusters' order, then each
      // cluster's shares added in the nodes' order (as node by node).
      th.share_acc.resize(U);
      SharePatchEnergy(U, M, part.data(), th.node_energy.data(), used.data(), th.share_sum.data(), th.share_acc.data(),
                       to.data());
    }
  });
  // The clusters' shares to their loads, every thread's in turn (as ShareClusterEnergy
  // of one thread's after another), the loads side by side on the pool.
  std::vector<double>& energy = scratch->load_energy;
  energy.assign(loads.size(), 0.0);
  int64_t total_pairs = 0;
  scratch->share_sets.clear();
  for (int t = 0; t < threads; ++t) {
    const SoilStepScratch::Thread& th = scratch->threads[size_t(t)];
    scratch->share_sets.push_back(th.share.data());
    total_pairs += th.pairs;
  }
  ShareClusterEnergyByLoad(h, scratch->share_sets.data(), scratch->share_sets.size(), loads, options.pool, threads,
                           &scratch->share_by_load, &energy);
  for (size_t i = 0; i < loads.size(); ++i) (*per_load)[i].vertical_energy = float(energy[i]);
  out->pairs = total_pairs;
  SumVertical(r, *scratch, out);
  ColumnSinkages(r, out);
  if (!options.keep_stress) scratch->stress.clear();
}

double StepSoilContacts(const SoilRegionView& r, const std::vector<SurfaceLoad>& loads,
                        std::vector<LoadResponse>* per_load) {
  std::vector<ContactMove> moves(loads.size());
  for (size_t i = 0; i < loads.size(); ++i) moves[i] = ContactStep(r, loads[i], &(*per_load)[i]);
  double volume = 0;
  for (const ContactMove& m : moves) {
    ApplyContactMove(r, m);
    volume += m.volume;
  }
  return volume;
}

void FinishSoilStep(const SoilRegionView& r, const std::vector<SurfaceLoad>& loads, float dt,
                    const VerticalResult& vertical, double bulldozed_volume, std::vector<LoadResponse>* per_load,
                    StepTotals* totals) {
  *totals = StepTotals();
  totals->stress_pairs = vertical.pairs >= 0 ? vertical.pairs : int64_t(r.node_count()) * int64_t(loads.size());
  totals->bulldozed_volume = bulldozed_volume;
  totals->compacted_volume = vertical.compacted_volume;
  totals->vertical_energy = vertical.vertical_energy;
  totals->max_stress = vertical.max_stress;
  // The sinkage under each load after the step.
  for (size_t c = 0; c < r.column_count(); ++c) totals->max_sinkage = std::max(totals->max_sinkage, -HeightChange(r, c));
  for (size_t i = 0; i < loads.size(); ++i) {
    LoadResponse& out = (*per_load)[i];
    const int32_t c = ColumnAt(r, loads[i].x, loads[i].y);
    out.sinkage = c >= 0 ? std::max(0.0f, -HeightChange(r, size_t(c))) : 0.0f;
    out.power = (out.vertical_energy + out.horizontal_energy) / dt;
    totals->horizontal_energy += out.horizontal_energy;
  }
  totals->power = (totals->vertical_energy + totals->horizontal_energy) / dt;
}

}  // namespace vtim
