// Client-side helpers for tests that drive a real server over gRPC: a channel, the
// coarse test tire, a session, rolling-wheel steps and load patches on the demo
// terrain, and the soil state read back (Query, ReadRegion) to compare states.
// Every call has a deadline, so a dead server fails a test instead of hanging it.
// Stateless functions; thread-safe as gRPC stubs are.
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "demo_terrain.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim::testing {

inline std::unique_ptr<v1::Terrain::Stub> Connect(const std::string& address) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  return v1::Terrain::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
}

inline void SetDeadline(grpc::ClientContext* ctx, double seconds = 20) {
  ctx->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::duration<double>(seconds)));
}

// 12 rings x 72 elements: a CPU step of a few ms.
inline v1::TireSpec CoarseTire() {
  v1::TireSpec t;
  t.set_preset("paper");
  t.set_rings(12);
  t.set_elements(72);
  t.set_radial_stiffness(5000);
  return t;
}

// Opens a session of `wheels` coarse tires on the demo terrain; the id, or empty.
inline std::string OpenSession(v1::Terrain::Stub* stub, const std::string& name, int wheels = 1,
                               double idle_timeout_s = 30, grpc::Status* status = nullptr) {
  v1::OpenSessionRequest req;
  req.set_name(name);
  req.set_terrain("demo");
  req.set_idle_timeout_s(idle_timeout_s);
  for (int i = 0; i < wheels; ++i) *req.add_wheels()->mutable_tire() = CoarseTire();
  v1::OpenSessionResponse resp;
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  grpc::Status s = stub->OpenSession(&ctx, req, &resp);
  if (status) *status = s;
  return s.ok() ? resp.session() : std::string();
}

// One wheel rolling east at 0.5 m/s through (x, y), pressed 3 cm into the demo's ground.
inline v1::StepWheelsRequest RollingStep(const std::string& session, double x, double y, uint64_t sequence = 0) {
  v1::StepWheelsRequest req;
  req.set_session(session);
  req.set_dt(0.02);
  req.set_sequence(sequence);
  v1::WheelState* w = req.add_wheels();
  w->set_x(x);
  w->set_y(y);
  w->set_z(tools::DemoBaseHeight(x, y) + 0.4572 - 0.03);
  w->set_qw(1);
  w->set_vx(0.5);
  w->set_wy(0.5 / 0.43);
  return req;
}

// A 4 x 4 patch of 5 cm loads at 400 kPa around (x, y).
inline v1::ApplyLoadsRequest LoadPatch(const std::string& session, double x, double y, double dt = 0.05) {
  v1::ApplyLoadsRequest req;
  req.set_session(session);
  req.set_dt(dt);
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      v1::SurfaceLoad* l = req.add_loads();
      l->set_x(x + 0.05 * i);
      l->set_y(y + 0.05 * j);
      l->set_area(0.0025);
      l->set_fz(0.0025 * 400e3);
    }
  }
  return req;
}

inline grpc::Status GetStats(v1::Terrain::Stub* stub, v1::Stats* out) {
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  return stub->GetStats(&ctx, v1::GetStatsRequest(), out);
}

inline grpc::Status Checkpoint(v1::Terrain::Stub* stub, v1::CheckpointResponse* out = nullptr) {
  v1::CheckpointResponse r;
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  grpc::Status s = stub->Checkpoint(&ctx, v1::CheckpointRequest(), &r);
  if (out) *out = r;
  return s;
}

// Height, height change and normal on a grid of points over the box (world m).
struct Surface {
  grpc::Status status;
  std::vector<double> height;
  std::vector<float> change, normal_z;
  bool operator==(const Surface& o) const {
    return height == o.height && change == o.change && normal_z == o.normal_z;
  }
};
inline Surface QuerySurface(v1::Terrain::Stub* stub, double x0, double y0, double x1, double y1, double step = 0.05) {
  v1::QueryRequest q;
  q.set_terrain("demo");
  q.set_fields(v1::QUERY_FIELD_HEIGHT | v1::QUERY_FIELD_HEIGHT_CHANGE | v1::QUERY_FIELD_NORMAL);
  for (double y = y0; y <= y1 + 1e-9; y += step) {
    for (double x = x0; x <= x1 + 1e-9; x += step) {
      q.add_x(x);
      q.add_y(y);
    }
  }
  v1::QueryResponse r;
  grpc::ClientContext ctx;
  SetDeadline(&ctx);
  Surface out;
  out.status = stub->Query(&ctx, q, &r);
  out.height.assign(r.height().begin(), r.height().end());
  out.change.assign(r.height_change().begin(), r.height_change().end());
  out.normal_z.assign(r.normal_z().begin(), r.normal_z().end());
  return out;
}

// The soil state in the box as ReadRegion streams it: per tile its key, then every
// column's height change, berm and energy and every node's density.
struct Region {
  grpc::Status status;
  std::vector<int32_t> tiles;  // tx, ty of each tile sent
  std::vector<float> values;
  bool operator==(const Region& o) const { return tiles == o.tiles && values == o.values; }
};
inline Region ReadRegion(v1::Terrain::Stub* stub, double x0, double y0, double x1, double y1) {
  v1::ReadRegionRequest req;
  req.set_terrain("demo");
  req.mutable_box()->set_min_x(x0);
  req.mutable_box()->set_min_y(y0);
  req.mutable_box()->set_max_x(x1);
  req.mutable_box()->set_max_y(y1);
  grpc::ClientContext ctx;
  SetDeadline(&ctx, 60);
  auto reader = stub->ReadRegion(&ctx, req);
  Region out;
  v1::RegionTile t;
  while (reader->Read(&t)) {
    out.tiles.push_back(t.tx());
    out.tiles.push_back(t.ty());
    out.values.insert(out.values.end(), t.height_change().begin(), t.height_change().end());
    out.values.insert(out.values.end(), t.berm().begin(), t.berm().end());
    out.values.insert(out.values.end(), t.energy().begin(), t.energy().end());
    out.values.insert(out.values.end(), t.density().begin(), t.density().end());
  }
  out.status = reader->Finish();
  return out;
}

}  // namespace vtim::testing
