#include "terrain_service.h"

#include "status_map.h"
#include "text_fields.h"
#include "token_auth.h"
#include "vtim/base/quote.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iostream>
#include <sstream>

namespace vtim {
namespace {

void ToProto(const TerrainInfo& t, v1::TerrainInfo* out) {
  out->set_name(t.name);
  out->set_crs(t.crs);
  out->set_description(t.description);
  v1::Extent* e = out->mutable_extent();
  e->set_min_x(t.grid.served_min_x());
  e->set_min_y(t.grid.served_min_y());
  e->set_max_x(t.grid.served_max_x());
  e->set_max_y(t.grid.served_max_y());
  out->set_base_spacing(t.grid.spacing);
  out->set_nodes_x(uint32_t(t.grid.nodes_x));
  out->set_nodes_y(uint32_t(t.grid.nodes_y));
  out->set_tile_cells(uint32_t(t.grid.tile_cells));
  out->set_min_height(t.min_height);
  out->set_max_height(t.max_height);
  out->set_nurbs_patch_count(uint64_t(t.nurbs_patch_count));
  out->set_soil_grid_spacing(t.soil_grid_spacing);
  for (double l : t.layer_thickness) out->add_layer_thickness(l);
}

grpc::Status Invalid(const std::string& m) { return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, m); }

}  // namespace

grpc::Status TerrainService::ListTerrains(grpc::ServerContext*, const v1::ListTerrainsRequest*,
                                          v1::ListTerrainsResponse* response) {
  std::vector<TerrainInfo> list;
  Status s = engine_->ListTerrains(&list);
  if (!s.ok()) return ToGrpcStatus(s);
  for (const TerrainInfo& t : list) ToProto(t, response->add_terrains());
  return grpc::Status::OK;
}

grpc::Status TerrainService::GetTerrainInfo(grpc::ServerContext*, const v1::GetTerrainInfoRequest* request,
                                            v1::TerrainInfo* response) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status());
  ToProto(*t, response);
  return grpc::Status::OK;
}

grpc::Status TerrainService::Query(grpc::ServerContext*, const v1::QueryRequest* request,
                                   v1::QueryResponse* response) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  if (request->x_size() != request->y_size()) {
    return Invalid("x has " + std::to_string(request->x_size()) + " values and y has " +
                   std::to_string(request->y_size()) + ": they must have the same length");
  }
  if (uint32_t(request->x_size()) > max_query_points_) {
    return Invalid("x, y: " + std::to_string(request->x_size()) + " points exceed the limit of " +
                   std::to_string(max_query_points_) + " points per Query");
  }
  if (request->fields() & ~uint32_t(kQueryAll)) {
    return Invalid("fields: bit mask " + std::to_string(request->fields()) + " has bits above " +
                   std::to_string(kQueryAll) + " (QueryField)");
  }
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  QueryBatch batch;
  batch.terrain = t->grid.terrain;
  batch.x = request->x().data();
  batch.y = request->y().data();
  batch.count = size_t(request->x_size());
  batch.fields = request->fields() == 0 ? kQueryAll : request->fields();
  QueryResult r;
  Status s = engine_->Query(batch, &r);
  if (!s.ok()) return ToGrpcStatus(s);
  response->mutable_height()->Assign(r.height.begin(), r.height.end());
  response->mutable_undisturbed_height()->Assign(r.undisturbed_height.begin(), r.undisturbed_height.end());
  response->mutable_height_change()->Assign(r.height_change.begin(), r.height_change.end());
  response->mutable_normal_x()->Assign(r.normal_x.begin(), r.normal_x.end());
  response->mutable_normal_y()->Assign(r.normal_y.begin(), r.normal_y.end());
  response->mutable_normal_z()->Assign(r.normal_z.begin(), r.normal_z.end());
  response->mutable_rci()->Assign(r.rci.begin(), r.rci.end());
  response->mutable_uscs()->Reserve(int(r.uscs.size()));
  for (uint8_t c : r.uscs) response->add_uscs(v1::UscsClass(c));
  response->mutable_ground_filled()->Reserve(int(r.ground_filled.size()));
  for (uint8_t f : r.ground_filled) response->add_ground_filled(f != 0);
  return grpc::Status::OK;
}

namespace {

Status TireFromSpec(const v1::TireSpec& spec, TireParameters* out) {
  if (spec.preset() == "paper" || spec.preset().empty()) {
    *out = PaperTire();
  } else if (spec.preset() == "passenger-car") {
    *out = PassengerCarTire();
  } else {
    return Status::InvalidArgument("preset " + QuoteUserText(spec.preset()) + " is not \"paper\" or \"passenger-car\"");
  }
  if (spec.radius() != 0) out->radius = spec.radius();
  if (spec.width() != 0) out->width = spec.width();
  if (spec.rings() != 0) out->rings = int32_t(std::min<uint32_t>(spec.rings(), 1u << 20));
  if (spec.elements() != 0) out->elements = int32_t(std::min<uint32_t>(spec.elements(), 1u << 20));
  if (spec.radial_stiffness() != 0) out->radial_stiffness = spec.radial_stiffness();
  if (spec.interradial_stiffness() != 0) out->interradial_stiffness = spec.interradial_stiffness();
  if (spec.radial_damping() != 0) out->radial_damping = spec.radial_damping();
  if (spec.tread_tangential_stiffness() != 0) out->tread_tangential_stiffness = spec.tread_tangential_stiffness();
  if (spec.tread_lateral_stiffness() != 0) out->tread_lateral_stiffness = spec.tread_lateral_stiffness();
  return out->Validate();
}

bool Finite(std::initializer_list<double> values) {
  for (double v : values) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

// A session is stepped and closed by the token that opened it alone.
grpc::Status Owned(const Session& s, const std::string& caller) {
  if (s.owner == caller) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                      "session: opened with another token; only the token that opened a session may step or close it");
}

grpc::Status Refused(const std::string& m) { return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, m); }

const char* CallName(bool loads) { return loads ? "ApplyLoads" : "StepWheels"; }

// The rule of numbered steps (docs/API.md, "Steps applied exactly once"), for
// `request` (a StepWheels or, with `loads`, an ApplyLoads request) numbered
// `sequence`. OK with *replay set and *response the recorded answer when it is the
// session's last applied step sent again; OK when it is the next one, the session's
// first numbered step, or 0 in a session that numbers none; FailedPrecondition naming
// both numbers otherwise. *digest: the request's hash, for RecordStep.
// REQUIRES: s.step_mu held.
grpc::Status CheckSequence(const Session& s, uint64_t sequence, bool loads, const google::protobuf::Message& request,
                           google::protobuf::Message* response, size_t* digest, bool* replay) {
  *replay = false;
  *digest = sequence ? std::hash<std::string>()(request.SerializeAsString()) : 0;
  const std::string last = std::to_string(s.last_sequence);
  if (sequence == 0) {
    if (s.last_sequence == 0) return grpc::Status::OK;
    return Refused("sequence: 0 (unnumbered) after step " + last +
                   "; a session that numbers its steps numbers every one (the next is " +
                   std::to_string(s.last_sequence + 1) + ")");
  }
  const std::string given = std::to_string(sequence);
  if (sequence == s.last_sequence) {
    if (s.last_was_loads != loads) {
      return Refused("sequence: " + given + " was this session's " + CallName(s.last_was_loads) + " step, not " +
                     CallName(loads));
    }
    // Sent again, a step is the same request; another one under its number (a
    // client that gave the number back after a call whose outcome it never learnt)
    // is not answered with the old step's answer.
    if (s.last_request != *digest) {
      return Refused("sequence: " + given + " is this session's last applied step, sent then with another request; "
                     "that one was applied: number this one " + std::to_string(sequence + 1));
    }
    *replay = true;
    response->ParseFromString(s.last_answer);
    return grpc::Status::OK;
  }
  // A session's first numbered step may be any number (a client may count across
  // sessions); from there they go up by one.
  if (s.last_sequence == 0 || sequence == s.last_sequence + 1) return grpc::Status::OK;
  if (sequence < s.last_sequence) {
    return Refused("sequence: " + given + " is older than the session's last applied step, " + last +
                   "; only the last may be sent again (it is answered as before and changes nothing)");
  }
  return Refused("sequence: " + given + " after " + last + " leaves a gap; the next is " +
                 std::to_string(s.last_sequence + 1));
}

// Keeps an applied numbered step's answer for its retry (CheckSequence).
// REQUIRES: s.step_mu held.
void RecordStep(Session& s, uint64_t sequence, bool loads, size_t digest, const google::protobuf::Message& response) {
  if (sequence == 0) return;
  s.last_sequence = sequence;
  s.last_was_loads = loads;
  s.last_answer = response.SerializeAsString();
  s.last_request = digest;
}

// The engine's one bound (kMaxStepDt), checked before any work.
grpc::Status CheckDt(double dt) {
  Status s = ValidateDt(dt);
  return s.ok() ? grpc::Status::OK : Invalid(s.message());
}

}  // namespace

std::string TerrainService::Caller(grpc::ServerContext* ctx) const {
  return tokens_ && ctx ? tokens_->CallerOf(ctx->client_metadata()) : std::string();
}

grpc::Status TerrainService::OpenSession(grpc::ServerContext* ctx, const v1::OpenSessionRequest* request,
                                         v1::OpenSessionResponse* response) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (request->name().size() > 128) return Invalid("name: at most 128 bytes");
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  if (size_t(request->wheels_size()) > SessionTable::kMaxWheels) {
    return Invalid("wheels: " + std::to_string(request->wheels_size()) + " wheels exceed the limit of " +
                   std::to_string(SessionTable::kMaxWheels));
  }
  const double timeout = request->idle_timeout_s() == 0 ? 30.0 : request->idle_timeout_s();
  if (!(std::isfinite(timeout) && timeout > 0 && timeout <= 3600)) {
    return Invalid("idle_timeout_s must be in (0, 3600] s");
  }
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  std::vector<TireParameters> tires;
  int64_t elements = 0;
  for (int i = 0; i < request->wheels_size(); ++i) {
    TireParameters p;
    Status s = TireFromSpec(request->wheels(i).tire(), &p);
    if (!s.ok()) return Invalid("wheels[" + std::to_string(i) + "].tire: " + s.message());
    tires.push_back(p);
    elements += p.element_count();
  }
  if (elements > SessionTable::kMaxElements) {
    return Invalid("wheels: the tires have " + std::to_string(elements) + " elements in all, over the limit of " +
                   std::to_string(SessionTable::kMaxElements) + " per session");
  }
  // Its tires' memory, before it exists.
  MemoryBudget& budget = engine_->memory_budget();
  const uint64_t bytes = kSessionBytes + uint64_t(elements) * kSessionBytesPerElement;
  if (Status m = budget.Reserve(bytes, "a session of " + std::to_string(elements) + " tire elements"); !m.ok()) {
    return ToGrpcStatus(m);
  }
  MemoryReservation memory(&budget, bytes);
  StatusOr<std::shared_ptr<Session>> s = sessions_->Open(request->name(), t->grid.terrain, t->grid.origin_x,
                                                         t->grid.origin_y, t->grid.z_reference, tires, timeout,
                                                         Caller(ctx));
  if (!s.ok()) return ToGrpcStatus(s.status());
  (*s)->memory = std::move(memory);
  response->set_session((*s)->id);
  for (const TireParameters& p : tires) response->add_elements(uint32_t(p.element_count()));
  return grpc::Status::OK;
}

grpc::Status TerrainService::CloseSession(grpc::ServerContext* ctx, const v1::CloseSessionRequest* request,
                                          v1::CloseSessionResponse*) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  StatusOr<std::shared_ptr<Session>> found = sessions_->Touch(request->session());
  if (!found.ok()) return ToGrpcStatus(found.status());
  if (grpc::Status mine = Owned(**found, Caller(ctx)); !mine.ok()) return mine;
  return ToGrpcStatus(sessions_->Close(request->session()));
}

StatusOr<std::shared_ptr<Session>> TerrainService::SteppedSession(const std::string& id, uint64_t sequence,
                                                                   grpc::Status* ended) {
  StatusOr<std::shared_ptr<Session>> found = sessions_->Touch(id);
  if (found.ok() || sequence == 0) {
    if (!found.ok()) *ended = ToGrpcStatus(found.status());
    return found;
  }
  // A numbered step of a session that has ended (closed, expired, or the server that
  // held it stopped or died): what the soil state holds says whether it was applied.
  StatusOr<StepTag> tag = engine_->LastStepTag(id);
  const std::string who = "session " + QuoteUserText(id) + ": it has ended (closed, expired or its server stopped)";
  if (!tag.ok()) {
    *ended = grpc::Status(grpc::StatusCode::NOT_FOUND,
                          who + ", and no numbered step of it is applied; step " + std::to_string(sequence) +
                              " was not applied: open a new session and send it there");
  } else if (tag->sequence == sequence) {
    *ended = grpc::Status(grpc::StatusCode::ALREADY_EXISTS,
                          who + "; its step " + std::to_string(sequence) + " was applied (server step " +
                              std::to_string(tag->step) + ") and must not be sent again; its answer went with the session");
  } else {
    *ended = grpc::Status(grpc::StatusCode::NOT_FOUND,
                          who + "; its last applied step was " + std::to_string(tag->sequence) + ", so step " +
                              std::to_string(sequence) + (sequence > tag->sequence ? " was not applied: open a new session and send it there" : " was applied before it"));
  }
  return found.status();
}

grpc::Status TerrainService::Busy() const {
  return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                      "the server has " + std::to_string(admission_.limit()) +
                          " steps in flight, its limit (--max-inflight-steps); retry when one has completed");
}

grpc::Status TerrainService::Step(const std::string& caller, const v1::StepWheelsRequest& request,
                                  v1::StepWheelsResponse* response) {
  if (Status text = CheckTextFields(request); !text.ok()) return ToGrpcStatus(text);
  const StepAdmission::Ticket ticket = admission_.Enter();
  if (!ticket.admitted()) return Busy();
  grpc::Status dt = CheckDt(request.dt());
  if (!dt.ok()) return dt;
  grpc::Status ended;
  StatusOr<std::shared_ptr<Session>> found = SteppedSession(request.session(), request.sequence(), &ended);
  if (!found.ok()) return ended;
  Session& s = **found;
  if (grpc::Status mine = Owned(s, caller); !mine.ok()) return mine;
  std::lock_guard<std::mutex> lock(s.step_mu);
  bool replay = false;
  size_t digest = 0;
  if (grpc::Status order = CheckSequence(s, request.sequence(), false, request, response, &digest, &replay); !order.ok()) {
    return order;
  }
  if (replay) return grpc::Status::OK;
  if (size_t(request.wheels_size()) != s.tires.size()) {
    return Invalid("wheels: " + std::to_string(request.wheels_size()) + " given, the session has " +
                   std::to_string(s.tires.size()));
  }
  std::vector<WheelInput> wheels(s.tires.size());
  for (size_t i = 0; i < wheels.size(); ++i) {
    const v1::WheelState& w = request.wheels(int(i));
    const std::string at = "wheels[" + std::to_string(i) + "]";
    if (!Finite({w.x(), w.y(), w.z(), w.qw(), w.qx(), w.qy(), w.qz(), w.vx(), w.vy(), w.vz(), w.wx(), w.wy(), w.wz()})) {
      return Invalid(at + ": every field must be finite");
    }
    const double qn = std::sqrt(w.qw() * w.qw() + w.qx() * w.qx() + w.qy() * w.qy() + w.qz() * w.qz());
    if (!(qn > 0.5 && qn < 2.0)) {
      return Invalid(at + ": the orientation quaternion's norm is " + std::to_string(qn) +
                     "; it is normalised, but must lie in (0.5, 2)");
    }
    if (std::sqrt(w.vx() * w.vx() + w.vy() * w.vy() + w.vz() * w.vz()) > 300 ||
        std::sqrt(w.wx() * w.wx() + w.wy() * w.wy() + w.wz() * w.wz()) > 1000) {
      return Invalid(at + ": velocities above 300 m/s or 1000 rad/s");
    }
    WheelInput& in = wheels[i];
    in.tire = &s.tires[i];
    in.elements = &s.elements[i];
    in.state.center[0] = w.x() - s.origin_x;
    in.state.center[1] = w.y() - s.origin_y;
    in.state.center[2] = w.z() - s.z_reference;
    const float q[4] = {float(w.qw() / qn), float(w.qx() / qn), float(w.qy() / qn), float(w.qz() / qn)};
    std::copy(q, q + 4, in.state.orientation);
    in.state.velocity[0] = float(w.vx());
    in.state.velocity[1] = float(w.vy());
    in.state.velocity[2] = float(w.vz());
    in.state.angular_velocity[0] = float(w.wx());
    in.state.angular_velocity[1] = float(w.wy());
    in.state.angular_velocity[2] = float(w.wz());
  }
  // A refused step leaves the tires' memory as it was (the engine writes it only
  // when the step succeeded).
  std::vector<WheelResult> out;
  ApplyResult soil;
  const StepTag tag{s.id, request.sequence(), 0};
  Status st = engine_->StepWheels(s.terrain, wheels, float(request.dt()), &out, &soil, &tag);
  if (!st.ok()) return ToGrpcStatus(st);
  response->set_step(soil.step);
  response->set_sequence(request.sequence());
  double energy = 0;
  for (const WheelResult& r : out) {
    v1::WheelOutput* o = response->add_wheels();
    o->set_fx(r.forces.force[0]);
    o->set_fy(r.forces.force[1]);
    o->set_fz(r.forces.force[2]);
    o->set_mx(r.forces.moment[0]);
    o->set_my(r.forces.moment[1]);
    o->set_mz(r.forces.moment[2]);
    o->set_sinkage(r.sinkage);
    o->set_contact_area(r.forces.contact_area);
    o->set_slip_velocity(r.forces.slip_velocity);
    o->set_energy(r.energy);
    o->set_power(r.power);
    o->set_contacts(uint32_t(r.forces.contacts));
    o->set_queried(uint32_t(r.queried));
    energy += r.energy;
  }
  response->set_energy(energy);
  response->set_power(energy / request.dt());
  sessions_->CountStep(*found, energy);
  RecordStep(s, request.sequence(), false, digest, *response);
  return grpc::Status::OK;
}

grpc::Status TerrainService::Refused(grpc::ServerContext* ctx, grpc::Status status) {
  const std::string owner = TileOwnerAddress(status);
  if (!owner.empty()) ctx->AddTrailingMetadata(kTileOwnerMetadata, owner);
  return status;
}

grpc::Status TerrainService::NotShared(const char* what) const {
  if (!shared_) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                      std::string(what) + " is refused on a terrain shared by several servers (--shared): it needs "
                      "every server's tiles written at one instant; stop the others and serve it from one server");
}

grpc::Status TerrainService::StepWheels(grpc::ServerContext* ctx, const v1::StepWheelsRequest* request,
                                        v1::StepWheelsResponse* response) {
  return Refused(ctx, Step(Caller(ctx), *request, response));
}

grpc::Status TerrainService::StreamWheels(
    grpc::ServerContext* ctx, grpc::ServerReaderWriter<v1::StepWheelsResponse, v1::StepWheelsRequest>* stream) {
  const std::string caller = Caller(ctx);
  v1::StepWheelsRequest request;
  while (stream->Read(&request)) {
    if (shutting_down_.load(std::memory_order_acquire)) {
      return grpc::Status(grpc::StatusCode::UNAVAILABLE,
                          "the server is shutting down; this message was not applied (reconnect, open a session and send it again)");
    }
    v1::StepWheelsResponse response;
    grpc::Status s = Step(caller, request, &response);
    if (!s.ok()) return Refused(ctx, s);
    if (!stream->Write(response)) break;  // the client went away
  }
  return grpc::Status::OK;
}

grpc::Status TerrainService::ApplyLoads(grpc::ServerContext* ctx, const v1::ApplyLoadsRequest* request,
                                        v1::ApplyLoadsResponse* response) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  const StepAdmission::Ticket ticket = admission_.Enter();
  if (!ticket.admitted()) return Busy();
  grpc::Status dt = CheckDt(request->dt());
  if (!dt.ok()) return dt;
  if (request->loads_size() > kMaxLoads) {
    return Invalid("loads: " + std::to_string(request->loads_size()) + " loads exceed the limit of " +
                   std::to_string(kMaxLoads));
  }
  grpc::Status ended;
  StatusOr<std::shared_ptr<Session>> found = SteppedSession(request->session(), request->sequence(), &ended);
  if (!found.ok()) return ended;
  Session& s = **found;
  if (grpc::Status mine = Owned(s, Caller(ctx)); !mine.ok()) return mine;
  std::lock_guard<std::mutex> lock(s.step_mu);
  bool replay = false;
  size_t digest = 0;
  if (grpc::Status order = CheckSequence(s, request->sequence(), true, *request, response, &digest, &replay); !order.ok()) {
    return order;
  }
  if (replay) return grpc::Status::OK;
  std::vector<SurfaceLoad> loads;
  for (int i = 0; i < request->loads_size(); ++i) {
    const v1::SurfaceLoad& l = request->loads(i);
    if (!Finite({l.x(), l.y()})) return Invalid("loads[" + std::to_string(i) + "]: x and y must be finite");
    SurfaceLoad L;
    L.x = float(l.x() - s.origin_x);
    L.y = float(l.y() - s.origin_y);
    L.fz = float(l.fz());
    L.fx = float(l.fx());
    L.fy = float(l.fy());
    L.area = float(l.area());
    L.shear_x = float(l.shear_x());
    L.shear_y = float(l.shear_y());
    L.slip_x = float(l.slip_x());
    L.slip_y = float(l.slip_y());
    L.bulldoze_x = float(l.bulldoze_x());
    L.bulldoze_y = float(l.bulldoze_y());
    loads.push_back(L);
  }
  ApplyResult r;
  const StepTag tag{s.id, request->sequence(), 0};
  Status st = engine_->ApplyLoads(s.terrain, loads, float(request->dt()), &r, &tag);
  if (!st.ok()) return Refused(ctx, ToGrpcStatus(st));
  response->set_step(r.step);
  sessions_->CountStep(*found, r.totals.vertical_energy + r.totals.horizontal_energy);
  for (const LoadResponse& l : r.loads) {
    v1::LoadOutput* o = response->add_loads();
    o->set_sinkage(l.sinkage);
    o->set_vertical_energy(l.vertical_energy);
    o->set_horizontal_energy(l.horizontal_energy);
    o->set_power(l.power);
    o->set_shear_force(l.shear_force);
    o->set_bulldozing_force(l.bulldozing_force);
  }
  response->set_vertical_energy(r.totals.vertical_energy);
  response->set_horizontal_energy(r.totals.horizontal_energy);
  response->set_power(r.totals.power);
  response->set_compacted_volume(r.totals.compacted_volume);
  response->set_bulldozed_volume(r.totals.bulldozed_volume);
  response->set_max_sinkage(r.totals.max_sinkage);
  response->set_max_stress(r.totals.max_stress);
  response->set_sequence(request->sequence());
  RecordStep(s, request->sequence(), true, digest, *response);
  return grpc::Status::OK;
}

grpc::Status TerrainService::Checkpoint(grpc::ServerContext*, const v1::CheckpointRequest*,
                                        v1::CheckpointResponse* response) {
  CheckpointResult r;
  Status s = engine_->Checkpoint(&r);
  if (!s.ok()) {
    std::cerr << "vtim-server: Checkpoint call failed: " << s.ToString() << std::endl;
    return ToGrpcStatus(s);
  }
  s = sessions_->Persist();  // the sessions' records go with every checkpoint
  if (!s.ok()) return ToGrpcStatus(s.WithContext("recording sessions"));
  response->set_step(r.durable_step);
  response->set_tiles_written(uint32_t(r.tiles_written));
  return grpc::Status::OK;
}

grpc::Status TerrainService::CreateSnapshot(grpc::ServerContext*, const v1::CreateSnapshotRequest* request,
                                            v1::CreateSnapshotResponse*) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (grpc::Status shared = NotShared("CreateSnapshot"); !shared.ok()) return shared;
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  if (request->name().empty() || request->name().size() > 128) return Invalid("name: 1 to 128 bytes");
  if (const size_t c = FirstControlCharacter(request->name()); c != std::string::npos) {
    return Invalid("name: no control characters (byte " + std::to_string(c) + " of " +
                   QuoteUserText(request->name()) + ")");
  }
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  return ToGrpcStatus(engine_->CreateSnapshot(t->grid.terrain, request->name()));
}

grpc::Status TerrainService::ListSnapshots(grpc::ServerContext*, const v1::ListSnapshotsRequest* request,
                                           v1::ListSnapshotsResponse* response) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  std::vector<SnapshotInfo> list;
  Status s = engine_->ListSnapshots(t->grid.terrain, &list);
  if (!s.ok()) return ToGrpcStatus(s);
  for (const SnapshotInfo& i : list) {
    v1::Snapshot* o = response->add_snapshots();
    o->set_name(i.name);
    o->set_version(i.version);
    o->set_created_utc(i.created_utc);
  }
  return grpc::Status::OK;
}

grpc::Status TerrainService::ResetToSnapshot(grpc::ServerContext*, const v1::ResetToSnapshotRequest* request,
                                             v1::ResetToSnapshotResponse*) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (grpc::Status shared = NotShared("ResetToSnapshot"); !shared.ok()) return shared;
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  return ToGrpcStatus(engine_->ResetToSnapshot(t->grid.terrain, request->name()));
}

grpc::Status TerrainService::ReadRegion(grpc::ServerContext*, const v1::ReadRegionRequest* request,
                                        grpc::ServerWriter<v1::RegionTile>* writer) {
  if (Status text = CheckTextFields(*request); !text.ok()) return ToGrpcStatus(text);
  if (request->terrain().empty()) return Invalid("terrain: a terrain name is required");
  StatusOr<TerrainInfo> t = engine_->FindTerrain(request->terrain());
  if (!t.ok()) return ToGrpcStatus(t.status().WithContext("terrain"));
  const v1::Extent& b = request->box();
  if (!Finite({b.min_x(), b.min_y(), b.max_x(), b.max_y()}) || b.max_x() < b.min_x() || b.max_y() < b.min_y()) {
    return Invalid("box: min and max must be finite, with min <= max");
  }
  if (request->fields() & ~uint32_t(15)) return Invalid("fields: bits above 8 (RegionField) are not defined");
  const uint32_t fields = request->fields() == 0 ? 15u : request->fields();
  const LocalBox box{b.min_x() - t->grid.origin_x, b.min_y() - t->grid.origin_y, b.max_x() - t->grid.origin_x,
                     b.max_y() - t->grid.origin_y};
  std::vector<RegionTile> tiles;
  Status s = engine_->ReadRegion(t->grid.terrain, box, &tiles);
  if (!s.ok()) return ToGrpcStatus(s);
  for (const RegionTile& r : tiles) {
    v1::RegionTile m;
    m.set_tx(r.tx);
    m.set_ty(r.ty);
    m.set_x0(r.x0 + t->grid.origin_x);
    m.set_y0(r.y0 + t->grid.origin_y);
    m.set_spacing(t->soil_grid_spacing);
    m.set_columns_x(uint32_t(r.columns_x));
    m.set_columns_y(uint32_t(r.columns_y));
    m.set_layers(uint32_t(r.layers));
    if (fields & 1) m.mutable_height_change()->Assign(r.height_change.begin(), r.height_change.end());
    if (fields & 2) m.mutable_berm()->Assign(r.berm.begin(), r.berm.end());
    if (fields & 4) m.mutable_energy()->Assign(r.energy.begin(), r.energy.end());
    if (fields & 8) m.mutable_density()->Assign(r.density.begin(), r.density.end());
    if (!writer->Write(m)) break;
  }
  return grpc::Status::OK;
}

grpc::Status TerrainService::GetStats(grpc::ServerContext*, const v1::GetStatsRequest*, v1::Stats* response) {
  const CacheStats s = engine_->stats();
  response->set_backend(engine_->backend_name());
  response->set_queries(s.queries);
  response->set_points(s.points);
  response->set_tile_hits(s.hits);
  response->set_tile_misses(s.misses);
  response->set_tile_evictions(s.evictions);
  response->set_bytes_paged_in(s.bytes_paged_in);
  response->set_resident_tiles(s.resident_tiles);
  response->set_capacity_tiles(s.capacity_tiles);
  response->set_steps(s.steps);
  response->set_soil_tiles(s.soil_tiles);
  response->set_dirty_soil_tiles(s.dirty_soil_tiles);
  response->set_soil_tiles_created(s.soil_tiles_created);
  response->set_soil_tiles_written(s.soil_tiles_written);
  response->set_sessions(uint32_t(sessions_->size()));
  response->set_durable_step(s.durable_step);
  response->set_checkpoints(s.checkpoints);
  response->set_write_error(s.write_error);
  response->set_write_failures(s.write_failures);
  for (const TileQuarantine::Entry& e : s.quarantined) {
    v1::QuarantinedTile* q = response->add_quarantined_tiles();
    q->set_terrain(e.terrain);
    q->set_kind(TileQuarantine::KindName(e.kind));
    q->set_tx(e.key.tx);
    q->set_ty(e.key.ty);
    q->set_reason(e.reason);
  }
  response->set_steps_refused_busy(admission_.refused());
  response->set_steps_in_flight(admission_.in_flight());
  response->set_device_soil_tiles(s.device_soil_tiles);
  response->set_device_soil_bytes(s.device_soil_bytes);
  response->set_device_soil_fetches(s.device_soil_fetches);
  response->set_device_soil_evictions(s.device_soil_evictions);
  response->set_soil_evictions(s.evictions_soil);
  response->set_soil_passes(s.soil_passes);
  return grpc::Status::OK;
}

}  // namespace vtim
