// Writes the binary seeds of tests/fuzz/corpus/ with the project's own encoders: tile
// blobs from tile_codec (as the store holds them) and request messages of
// vtim.v1.Terrain (a method byte, then the message, as server_request_fuzzer reads
// them). Not a fuzz target; run by hand when a layout or the API changes:
//   build-fuzz/bin/make_seeds tests/fuzz/corpus
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "vtim/tile/tile_codec.h"
#include "vtim/v1/terrain.pb.h"

namespace {

using namespace vtim;
namespace fs = std::filesystem;

void Write(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

SurfaceTile Surface(int n, TileKey key) {
  SurfaceTile t;
  t.key = key;
  t.Resize(n);
  for (size_t i = 0; i < t.height.size(); ++i) t.height[i] = 0.1f * std::sin(0.3f * float(i));
  for (size_t i = 0; i < t.rci.size(); ++i) {
    t.rci[i] = 40.0f + float(i);
    t.uscs[i] = uint8_t(1 + i % 13);
  }
  return t;
}

SoilTile Soil(int columns, int layers, TileKey key) {
  SoilTile t;
  t.key = key;
  t.Resize(columns, layers);
  for (size_t i = 0; i < t.soil_class.size(); ++i) t.soil_class[i] = uint8_t(1 + i % 13);
  for (size_t i = 0; i < t.column.size(); ++i) t.column[i].berm = 0.001f * float(i);
  for (size_t i = 0; i < t.nodes.size(); ++i) {
    t.nodes[i].density = 1400.0f + float(i);
    t.nodes[i].initial_density = 1400.0f;
    t.nodes[i].peak_density = 1400.0f + float(i);
    t.nodes[i].phase = uint32_t(i % 3);
  }
  return t;
}

NurbsPatch Patch(int degree, int count) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{degree, degree, count, count, 2.0f, 3.0f, 8.0f, 9.0f};
  std::vector<float> knots;
  for (int i = 0; i <= degree; ++i) knots.push_back(0.0f);
  for (int i = 1; i < count - degree; ++i) knots.push_back(float(i) / float(count - degree));
  for (int i = 0; i <= degree; ++i) knots.push_back(1.0f);
  p.data = knots;
  p.data.insert(p.data.end(), knots.begin(), knots.end());
  for (int k = 0; k < count * count; ++k) {
    p.data.push_back(0.01f * float(k));
    p.data.push_back(1.0f + 0.1f * float(k % 3));
  }
  return p;
}

// server_request_fuzzer's method numbers (its enum Method).
enum Method : char {
  kListTerrains, kGetTerrainInfo, kQuery, kGetStats, kOpenSession, kCloseSession, kStepWheels, kStreamWheels,
  kApplyLoads, kCheckpoint, kCreateSnapshot, kListSnapshots, kResetToSnapshot, kReadRegion
};

std::string Request(Method m, const google::protobuf::Message& msg) { return std::string(1, m) + msg.SerializeAsString(); }

// The fuzz terrain is 20 m square at world (1000, 2000); its wheels are 2.
v1::StepWheelsRequest Step(double z) {
  v1::StepWheelsRequest r;
  r.set_dt(0.01);
  r.set_sequence(7);
  for (int i = 0; i < 2; ++i) {
    v1::WheelState* w = r.add_wheels();
    w->set_x(1005.0 + 2.0 * i);
    w->set_y(2005.0);
    w->set_z(z);
    w->set_qw(1.0);
    w->set_vx(2.0);
    w->set_wy(4.0);
  }
  return r;
}

void ServerSeeds(const fs::path& dir) {
  Write(dir, "list_terrains", Request(kListTerrains, v1::ListTerrainsRequest()));
  v1::GetTerrainInfoRequest info;
  info.set_terrain("fuzz");
  Write(dir, "get_terrain_info", Request(kGetTerrainInfo, info));
  v1::QueryRequest q;
  q.set_terrain("fuzz");
  for (int i = 0; i < 4; ++i) {
    q.add_x(1001.0 + 4.5 * i);
    q.add_y(2002.0 + 3.0 * i);
  }
  Write(dir, "query", Request(kQuery, q));
  q.set_fields(1u | 8u | 32u);
  Write(dir, "query_fields", Request(kQuery, q));
  Write(dir, "get_stats", Request(kGetStats, v1::GetStatsRequest()));
  v1::OpenSessionRequest open;
  open.set_name("seed");
  open.set_terrain("fuzz");
  open.set_idle_timeout_s(5);
  v1::TireSpec* tire = open.add_wheels()->mutable_tire();
  tire->set_preset("passenger-car");
  tire->set_rings(3);
  tire->set_elements(24);
  open.add_wheels()->mutable_tire()->set_radius(0.4);
  Write(dir, "open_session", Request(kOpenSession, open));
  Write(dir, "close_session", Request(kCloseSession, v1::CloseSessionRequest()));
  Write(dir, "step_wheels", Request(kStepWheels, Step(50.3)));
  Write(dir, "step_wheels_contact", Request(kStepWheels, Step(49.9)));
  Write(dir, "stream_wheels", Request(kStreamWheels, Step(50.0)));
  v1::ApplyLoadsRequest loads;
  loads.set_dt(0.01);
  for (int i = 0; i < 3; ++i) {
    v1::SurfaceLoad* l = loads.add_loads();
    l->set_x(1008.0 + 0.2 * i);
    l->set_y(2008.0);
    l->set_fz(3000.0);
    l->set_fx(200.0);
    l->set_area(0.02);
    l->set_slip_x(0.01);
    l->set_bulldoze_y(0.002);
  }
  Write(dir, "apply_loads", Request(kApplyLoads, loads));
  Write(dir, "checkpoint", Request(kCheckpoint, v1::CheckpointRequest()));
  v1::CreateSnapshotRequest snap;
  snap.set_terrain("fuzz");
  snap.set_name("after-loads");
  Write(dir, "create_snapshot", Request(kCreateSnapshot, snap));
  v1::ListSnapshotsRequest list;
  list.set_terrain("fuzz");
  Write(dir, "list_snapshots", Request(kListSnapshots, list));
  v1::ResetToSnapshotRequest reset;
  reset.set_terrain("fuzz");
  reset.set_name("seeded");
  Write(dir, "reset_to_snapshot", Request(kResetToSnapshot, reset));
  v1::ReadRegionRequest region;
  region.set_terrain("fuzz");
  region.mutable_box()->set_min_x(1007.0);
  region.mutable_box()->set_min_y(2007.0);
  region.mutable_box()->set_max_x(1009.0);
  region.mutable_box()->set_max_y(2009.0);
  Write(dir, "read_region", Request(kReadRegion, region));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_seeds CORPUS_DIR\n";
    return 2;
  }
  const fs::path root = argv[1];
  Write(root / "surface_tile_fuzzer", "n4", EncodeSurfaceTile(Surface(4, TileKey{1, 0, 0})));
  Write(root / "surface_tile_fuzzer", "n5_key", EncodeSurfaceTile(Surface(5, TileKey{3, -2, 7})));
  Write(root / "surface_tile_fuzzer", "n16", EncodeSurfaceTile(Surface(16, TileKey{1, 2, 1})));
  Write(root / "soil_tile_fuzzer", "c4_l3", EncodeSoilTile(Soil(4, 3, TileKey{1, 0, 0})));
  Write(root / "soil_tile_fuzzer", "c3_l1_key", EncodeSoilTile(Soil(3, 1, TileKey{2, 5, -4})));
  Write(root / "soil_tile_fuzzer", "c8_l12", EncodeSoilTile(Soil(8, 12, TileKey{1, 1, 1})));
  Write(root / "nurbs_patch_fuzzer", "bilinear", EncodeNurbsPatch(Patch(1, 2)));
  Write(root / "nurbs_patch_fuzzer", "bicubic_5", EncodeNurbsPatch(Patch(3, 5)));
  Write(root / "nurbs_patch_fuzzer", "quadratic_4", EncodeNurbsPatch(Patch(2, 4)));
  ServerSeeds(root / "server_request_fuzzer");
  return 0;
}
