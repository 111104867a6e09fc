#include "run.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <tuple>

#include "control.h"
#include "dynamics.h"
#include "report.h"
#include "route.h"
#include "vehicle.h"
#include "vtim/client/client.h"

namespace vtim::drive {
namespace {

namespace vc = vtim::client;

constexpr double kProgressEveryS = 1.0;  // s of wall time between progress lines

std::atomic<bool> stop_requested{false};
static_assert(std::atomic<bool>::is_always_lock_free, "RequestStop must be async-signal-safe");

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string ExtentText(const vc::TerrainInfo& t) {
  const vc::Extent& e = t.extent;
  return "terrain '" + t.name + "', whose extent is x in [" + Num(e.min_x) + ", " + Num(e.max_x) + "], y in [" +
         Num(e.min_y) + ", " + Num(e.max_y) + "]";
}

bool Inside(const vc::Extent& e, double x, double y, double margin) {
  return x >= e.min_x + margin && x <= e.max_x - margin && y >= e.min_y + margin && y <= e.max_y - margin;
}

// The radius of a circle: or eight: shape, 0 for others.
double ShapeRadius(const std::string& shape) {
  for (const char* kind : {"circle:", "eight:"}) {
    if (shape.rfind(kind, 0) == 0) return std::atof(shape.c_str() + std::string(kind).size());
  }
  return 0;
}

vc::TireSpec ToSpec(const TireChoice& t) {
  vc::TireSpec s;
  s.preset = t.preset;
  s.radius = t.radius;
  s.width = t.width;
  s.rings = uint32_t(t.rings);
  s.elements = uint32_t(t.elements);
  s.radial_stiffness = t.radial_stiffness;
  s.interradial_stiffness = t.interradial_stiffness;
  s.radial_damping = t.radial_damping;
  s.tread_tangential_stiffness = t.tread_tangential_stiffness;
  s.tread_lateral_stiffness = t.tread_lateral_stiffness;
  return s;
}

vc::WheelState ToState(const WheelPose& p) {
  vc::WheelState w;
  w.x = p.center.x;
  w.y = p.center.y;
  w.z = p.center.z;
  w.qw = p.orientation.w;
  w.qx = p.orientation.x;
  w.qy = p.orientation.y;
  w.qz = p.orientation.z;
  w.vx = p.velocity.x;
  w.vy = p.velocity.y;
  w.vz = p.velocity.z;
  w.wx = p.angular_velocity.x;
  w.wy = p.angular_velocity.y;
  w.wz = p.angular_velocity.z;
  return w;
}

// The world xy of the unsteered axles' centre, the pure-pursuit reference point.
Point2 Reference(const VehicleDynamics& v) {
  const Vec3 p = v.position() + v.BodyAxis({v.spec().RearAxleX(), 0, 0});
  return {p.x, p.y};
}

// The local checks of the options against the vehicle and the terrain.
Status CheckAgainst(const DriveOptions& o, const VehicleSpec& spec, const vc::TerrainInfo& terrain,
                    const Path& path, Point2 start) {
  if (o.torque_mode && std::fabs(o.torque) > spec.torque_limit) {
    return Status::InvalidArgument("--torque " + Num(o.torque) + ": must be within the " + spec.name +
                                   "'s torque limit, [-" + Num(spec.torque_limit) + ", " + Num(spec.torque_limit) +
                                   "] N m");
  }
  const double radius = o.path_csv.empty() ? ShapeRadius(o.path) : 0;
  if (radius > 0 && radius < spec.MinTurningRadius()) {
    return Status::InvalidArgument("--path " + o.path + ": the " + spec.name + " turns no tighter than a radius of " +
                                   Num(std::ceil(spec.MinTurningRadius() * 10) / 10) + " m (wheelbase " +
                                   Num(spec.Wheelbase()) + " m, steering " + Num(spec.max_steer_deg) + " deg)");
  }
  if (!Inside(terrain.extent, start.x, start.y, 0)) {
    return Status::InvalidArgument("--start " + Num(start.x) + "," + Num(start.y) + ": outside " + ExtentText(terrain));
  }
  // The whole vehicle must stay on the terrain along the path.
  double reach = 0;
  for (const WheelSpec& w : spec.wheels) reach = std::max(reach, std::hypot(w.position.x, w.position.y));
  reach += spec.tire.Radius();
  for (const Point2& p : path.points()) {
    if (!Inside(terrain.extent, p.x, p.y, reach)) {
      return Status::InvalidArgument((o.path_csv.empty() ? "--path " + o.path : "--path-csv " + o.path_csv) +
                                     ": the path comes within " + Num(reach) + " m (the " + spec.name +
                                     "'s reach) of the edge of " + ExtentText(terrain) + " at (" + Num(p.x) + ", " +
                                     Num(p.y) + ")");
    }
  }
  return Status::Ok();
}

// The certificates and keys of --ca, --client-cert and --client-key.
StatusOr<vc::ConnectOptions> ReadTransport(const DriveOptions& o) {
  vc::ConnectOptions t;
  t.connect_timeout_s = o.connect_timeout_s;
  t.token = o.token;
  for (auto [file, pem, option] : {std::tuple{&o.ca_file, &t.ca_pem, "--ca"},
                                   {&o.client_cert_file, &t.client_cert_pem, "--client-cert"},
                                   {&o.client_key_file, &t.client_key_pem, "--client-key"}}) {
    if (file->empty()) continue;
    std::ifstream in(*file, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    *pem = text.str();
    if (!in || pem->empty()) return Status::InvalidArgument(std::string(option) + " " + *file + ": cannot read the file");
  }
  return t;
}

// Puts the vehicle on the ground under its wheels: tilting it moves the wheels, so the
// ground is asked for again under the tilted wheels (millimetres after two).
Status PlaceVehicle(vc::Client* client, const std::string& terrain, Point2 start, double heading,
                    VehicleDynamics* vehicle) {
  std::vector<Vec3> at = vehicle->LevelWheelCentres(start.x, start.y, heading);
  for (int pass = 0; pass < 3; ++pass) {
    std::vector<double> x, y;
    for (const Vec3& p : at) {
      x.push_back(p.x);
      y.push_back(p.y);
    }
    vc::QueryResult ground;
    VTIM_RETURN_IF_ERROR(client->Query(terrain, x, y, vc::kQueryHeight, &ground));
    vehicle->Place(start.x, start.y, heading, ground.height);
    for (size_t i = 0; i < at.size(); ++i) at[i] = vehicle->Pose(i).center;
  }
  return Status::Ok();
}

vc::SessionOptions SessionRequest(const DriveOptions& o, const VehicleSpec& spec) {
  vc::SessionOptions open;
  open.name = o.name.empty() ? "vtim-drive " + spec.name : o.name;
  open.terrain = o.terrain;
  for (const WheelSpec& w : spec.wheels) open.wheels.push_back({w.name, ToSpec(spec.tire)});
  return open;
}

RouteOptions RouteFor(const DriveOptions& o, const VehicleSpec& spec) {
  RouteOptions r;
  r.repeat = o.repeat;
  r.speed = o.torque_mode ? 1.0 : o.speed;  // with --torque only the route's steering and end are used
  r.acceleration = spec.max_acceleration;
  r.wheelbase = spec.Wheelbase();
  r.lookahead_min = std::max(3.0, 1.8 * spec.Wheelbase());
  r.max_steer = spec.max_steer_deg * kPi / 180;
  return r;
}

// Why the drive stops before its next step, or null.
const char* StopReason(const DriveOptions& o, double t, const RunSummary& sum) {
  if (stop_requested.load()) return "an interrupt";
  if (o.duration > 0 && t >= o.duration - 0.5 * o.dt) return "--duration";
  if (o.distance > 0 && sum.distance >= o.distance) return "--distance";
  return nullptr;
}

// The CSV row of one step: the state it started from and the server's outputs (the
// drive torques are known after the step).
void FillRow(double t, const VehicleDynamics& vehicle, const std::vector<WheelPose>& poses,
             const vc::StepResult& response, StepRow* row) {
  row->t = t;
  row->position = vehicle.position();
  row->euler = ToEuler(vehicle.orientation());
  row->speed = vehicle.ForwardSpeed();
  const double radius = vehicle.spec().tire.Radius();
  for (size_t i = 0; i < poses.size(); ++i) {
    const vc::WheelOutput& w = response.wheels[i];
    const WheelPose& p = poses[i];
    WheelRow& r = row->wheels[i];
    const Vec3 heading = Cross(p.axle, vehicle.BodyAxis({0, 0, 1}));
    const double along = Dot(p.velocity, heading), rim = vehicle.wheel(i).spin * radius;
    r.sinkage = w.sinkage;
    r.slip = w.slip_velocity;
    r.force = {w.fx, w.fy, w.fz};
    r.energy = w.energy;
    r.power = w.power;
    r.center = p.center;
    r.travel = vehicle.wheel(i).travel;
    r.omega = vehicle.wheel(i).spin;
    r.slip_ratio = (rim - along) / std::max({std::fabs(rim), std::fabs(along), 0.1});
    r.contacts = w.contacts;
  }
}

void PrintProgress(std::FILE* out, double t, const RunSummary& sum, double speed, double wall_s) {
  std::fprintf(out,
               "vtim-drive: t %.3f s, distance %.2f m, speed %.2f m/s, soil energy %s, %.1f steps/s, "
               "real-time factor %.4f\n",
               t, sum.distance, speed, Joules(sum.soil_energy).c_str(), double(sum.steps) / wall_s, t / wall_s);
  std::fflush(out);
}

}  // namespace

namespace {

// A refusal by the server is a run error (exit status 1), not a bad command line (2),
// whatever its gRPC code: the library maps INVALID_ARGUMENT and NOT_FOUND to the
// codes main() reads as the command line's.
Status ServerRefused(const Status& s) { return s.ok() ? s : Status::IOError(s.message()); }

}  // namespace

Status Run(const DriveOptions& o, std::FILE* progress, RunSummary* sum) {
  // The vehicle, the server, the terrain, and the options checked against them.
  StatusOr<VehicleSpec> loaded = LoadVehicle(o.vehicle);
  if (!loaded.ok()) {
    // "--vehicle buggy.json: wheels[0].position: ..." (the message starts with the file).
    const std::string m = "--vehicle " + loaded.status().message();
    return loaded.status().code() == Status::Code::kNotFound ? Status::NotFound(m) : Status::InvalidArgument(m);
  }
  VehicleSpec spec = std::move(loaded).value();
  if (o.tire_rings > 0) spec.tire = spec.tire.WithGrid(o.tire_rings, o.tire_elements);
  sum->vehicle = spec.name;
  sum->wheels = spec.wheels.size();
  sum->mass = spec.mass;
  StatusOr<vc::ConnectOptions> transport = ReadTransport(o);
  if (!transport.ok()) return transport.status();
  StatusOr<std::unique_ptr<vc::Client>> connected = vc::Client::Connect(o.server, *transport);
  if (!connected.ok()) return connected.status();
  vc::Client& client = **connected;
  StatusOr<vc::TerrainInfo> terrain = client.GetTerrainInfo(o.terrain);
  if (!terrain.ok()) return ServerRefused(terrain.status());
  StatusOr<vc::Stats> stats = client.GetStats();
  if (stats.ok()) sum->backend = stats->backend;
  // The start: given, the demo's documented point, or the extent's centre.
  Point2 start{o.start_x, o.start_y};
  double heading = o.start_heading_deg * kPi / 180;
  if (!o.has_start && o.terrain != "demo") {
    const vc::Extent& e = terrain->extent;
    start = {0.5 * (e.min_x + e.max_x), 0.5 * (e.min_y + e.max_y)};
  }
  StatusOr<Path> path = o.path_csv.empty() ? Path::FromShape(o.path, start, heading) : Path::FromCsv(o.path_csv);
  if (!path.ok()) return path.status();
  if (!o.path_csv.empty() && !o.has_start) {
    start = path->points()[0];
    heading = path->HeadingAt(0);
  }
  VTIM_RETURN_IF_ERROR(CheckAgainst(o, spec, *terrain, *path, start));
  std::unique_ptr<CsvLog> csv;
  if (!o.csv.empty()) {
    StatusOr<std::unique_ptr<CsvLog>> opened = CsvLog::Open(o.csv, spec.wheels.size());
    if (!opened.ok()) return opened.status();
    csv = std::move(opened).value();
  }

  // The vehicle on the ground, its session, its driver.
  VehicleDynamics vehicle(spec);
  VTIM_RETURN_IF_ERROR(ServerRefused(PlaceVehicle(&client, o.terrain, start, heading, &vehicle)));
  StatusOr<std::unique_ptr<vc::Session>> opened = client.OpenSession(SessionRequest(o, spec));
  if (!opened.ok()) return ServerRefused(opened.status());
  vc::Session& session = **opened;
  sum->session = session.id();
  Route route(*path, RouteFor(o, spec));
  sum->passes = route.passes();
  SpeedController controller(spec);
  const double steer_step = spec.steer_rate_deg_s * kPi / 180 * o.dt;

  std::vector<vc::WheelState> states(spec.wheels.size());
  vc::StepResult response;
  std::vector<WheelPose> poses(spec.wheels.size());
  std::vector<SpindleLoad> loads(spec.wheels.size());
  std::vector<DriveCommand> drives;
  StepRow row;
  row.wheels.resize(spec.wheels.size());
  const auto wall_start = std::chrono::steady_clock::now();
  auto next_progress = wall_start + std::chrono::duration<double>(kProgressEveryS);
  double t = 0;
  Status failure;
  for (uint64_t k = 0;; ++k) {
    // The driver: the end, the steering and the target speed.
    if (const char* reason = StopReason(o, t, *sum)) {
      sum->ended_by = reason;
      break;
    }
    const Route::Command command = route.Update({vehicle.position().x, vehicle.position().y}, Reference(vehicle),
                                                vehicle.Heading(), vehicle.ForwardSpeed(), o.dt);
    sum->passes_done = route.pass() + (command.done ? 1 : 0);
    if (command.done) {
      sum->ended_by = "the path's end";
      break;
    }
    sum->max_cross_track = std::max(sum->max_cross_track, route.cross_track());
    vehicle.SetSteering(vehicle.steering() + std::clamp(command.steer - vehicle.steering(), -steer_step, steer_step),
                        o.dt);
    // The server's step for the wheels' poses.
    for (size_t i = 0; i < poses.size(); ++i) {
      poses[i] = vehicle.Pose(i);
      states[i] = ToState(poses[i]);
    }
    failure = o.unary ? session.Step(o.dt, states, &response) : session.StreamStep(o.dt, states, &response);
    if (!failure.ok()) {
      sum->ended_by = "a server error";
      break;
    }
    for (size_t i = 0; i < loads.size(); ++i) {
      const vc::WheelOutput& w = response.wheels[i];
      loads[i] = SpindleLoad{{w.fx, w.fy, w.fz}, {w.mx, w.my, w.mz}};
      sum->soil_energy += w.energy;
      if (w.sinkage > sum->max_sinkage) {
        sum->max_sinkage = w.sinkage;
        sum->max_sinkage_wheel = int(i) + 1;
      }
    }
    // The client's step: drives, then the vehicle's dynamics.
    if (o.torque_mode) controller.Torque(route.reverse() ? -o.torque : o.torque, &drives);
    else controller.Speed(vehicle, command.speed, o.dt, &drives);
    const bool log = csv && k % uint64_t(o.csv_every) == 0;
    if (log) FillRow(t, vehicle, poses, response, &row);
    const Vec3 v = vehicle.velocity();
    vehicle.Advance(loads, drives, o.dt);
    if (log) {
      for (size_t i = 0; i < loads.size(); ++i) row.wheels[i].torque = vehicle.wheel(i).torque;
      csv->Write(row);
    }
    sum->distance += std::hypot(v.x, v.y) * o.dt;
    t += o.dt;
    sum->steps = k + 1;
    const auto now = std::chrono::steady_clock::now();
    if (progress && now >= next_progress) {
      PrintProgress(progress, t, *sum, vehicle.ForwardSpeed(), std::chrono::duration<double>(now - wall_start).count());
      next_progress = now + std::chrono::duration<double>(kProgressEveryS);
    }
  }
  sum->wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  sum->simulated_s = t;
  sum->end_position = vehicle.position();
  sum->end_heading = vehicle.Heading();
  if (session.moves() > 0) {
    sum->moved_to = session.address();
    sum->moves = session.moves();
  }
  Status closed = session.Close();
  if (csv) {
    sum->csv_rows = csv->rows();
    Status c = csv->Close();
    if (closed.ok()) closed = c;
  }
  if (!failure.ok()) return failure;
  return closed;
}

void RequestStop() { stop_requested.store(true); }

void PrintSummary(const RunSummary& s, std::FILE* out) {
  const double mean = s.simulated_s > 0 ? s.distance / s.simulated_s : 0;
  std::fprintf(out, "vtim-drive: done at %s (pass %d of %d)\n", s.ended_by.c_str(), std::max(s.passes_done, 1),
               std::max(s.passes, 1));
  std::fprintf(out, "  vehicle      %s, %zu wheels, %.0f kg; session %s on the %s backend\n", s.vehicle.c_str(),
               s.wheels, s.mass, s.session.c_str(), s.backend.c_str());
  if (s.moves > 0) {
    std::fprintf(out, "  moved        %d time%s to the server owning its ground, ending on %s\n", s.moves,
                 s.moves == 1 ? "" : "s", s.moved_to.c_str());
  }
  std::fprintf(out, "  distance     %.2f m in %.3f s simulated, mean speed %.2f m/s\n", s.distance, s.simulated_s, mean);
  std::fprintf(out, "  steps        %llu in %.1f s wall: %.1f steps/s, real-time factor %.4f\n",
               static_cast<unsigned long long>(s.steps), s.wall_s, s.wall_s > 0 ? double(s.steps) / s.wall_s : 0,
               s.wall_s > 0 ? s.simulated_s / s.wall_s : 0);
  std::fprintf(out, "  max sinkage  %.1f mm (wheel %d)\n", s.max_sinkage * 1e3, s.max_sinkage_wheel);
  std::fprintf(out, "  soil energy  %s\n", Joules(s.soil_energy).c_str());
  std::fprintf(out, "  end          x %.2f y %.2f z %.3f m, heading %.1f deg; at most %.2f m off the path\n",
               s.end_position.x, s.end_position.y, s.end_position.z, s.end_heading * 180 / kPi, s.max_cross_track);
  if (s.csv_rows > 0) std::fprintf(out, "  csv          %llu rows\n", static_cast<unsigned long long>(s.csv_rows));
}

}  // namespace vtim::drive
