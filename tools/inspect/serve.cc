#include "serve.h"

#include <arpa/inet.h>
#include <httplib.h>
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <nlohmann/json.hpp>
#include <thread>

#include "layers.h"
#include "profile.h"
#include "soil_view.h"
#include "surface.h"

namespace vtim::inspect {
namespace {

using nlohmann::json;

std::string Base64(const void* data, size_t size) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  for (size_t i = 0; i < size; i += 3) {
    const uint32_t n = uint32_t(p[i]) << 16 | (i + 1 < size ? uint32_t(p[i + 1]) << 8 : 0) |
                       (i + 2 < size ? uint32_t(p[i + 2]) : 0);
    out += kAlphabet[n >> 18 & 63];
    out += kAlphabet[n >> 12 & 63];
    out += i + 1 < size ? kAlphabet[n >> 6 & 63] : '=';
    out += i + 2 < size ? kAlphabet[n & 63] : '=';
  }
  return out;
}

// The request's query parameters as the other commands' Args (the keys they know).
Args ArgsOf(const httplib::Request& req, const std::vector<const char*>& keys) {
  Args a;
  for (const char* k : keys) {
    if (req.has_param(k) && !req.get_param_value(k).empty()) a[k] = req.get_param_value(k);
  }
  return a;
}

void Reply(httplib::Response& res, const Status& s) {
  res.status = s.code() == Status::Code::kNotFound ? 404 : s.code() == Status::Code::kInvalidArgument ||
                                                                s.code() == Status::Code::kOutOfRange ||
                                                                s.code() == Status::Code::kFailedPrecondition
                                                            ? 400
                                                            : 500;
  res.set_content(json{{"error", s.ToString()}}.dump(), "application/json");
}

// The database and what requests keep between them; one request at a time reads it.
class Site {
 public:
  explicit Site(Store* store) : store_(store) {}

  Status Terrains(json* out) {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<TerrainInfo> terrains;
    VTIM_RETURN_IF_ERROR(store_->ListTerrains(&terrains));
    json list = json::array();
    for (const TerrainInfo& t : terrains) {
      const TerrainGrid& g = t.grid;
      json states = json::array({kCurrentState});
      std::vector<SnapshotInfo> snapshots;
      VTIM_RETURN_IF_ERROR(store_->ListSnapshots(g.terrain, &snapshots));
      for (const SnapshotInfo& s : snapshots) states.push_back(s.name);
      std::vector<SessionRecord> sessions;
      VTIM_RETURN_IF_ERROR(store_->ListSessions(g.terrain, &sessions));
      json sj = json::array();
      for (const SessionRecord& r : sessions) {
        sj.push_back({{"id", r.id}, {"name", r.client_name}, {"opened", r.opened_utc}, {"closed", r.closed_utc},
                      {"end", r.end_reason}, {"steps", r.steps}, {"wheels", r.wheels}, {"energy", r.energy}});
      }
      StatusOr<int64_t> version = store_->SoilVersion(g.terrain, kCurrentState);
      if (!version.ok()) return version.status();
      json layers = json::array();
      double top = 0;
      for (double h : t.layer_thickness) layers.push_back({{"top", top}, {"bottom", top += h}});
      list.push_back({{"name", t.name},
                      {"crs", t.crs},
                      {"extent", {g.origin_x, g.origin_y, g.origin_x + g.width(), g.origin_y + g.height()}},
                      {"spacing", t.soil_grid_spacing},
                      {"layers", layers},
                      {"states", states},
                      {"sessions", sj},
                      {"version", *version}});
    }
    *out = json{{"database", store_->path()}, {"terrains", list}};
    return Status::Ok();
  }

  Status Layer(const httplib::Request& req, json* out) {
    for (const char* k : {"terrain", "layer"}) {
      if (!req.has_param(k)) return Status::InvalidArgument(std::string("parameter '") + k + "' is missing");
    }
    const Args args = ArgsOf(req, {"bbox", "px"});
    std::lock_guard<std::mutex> lock(mu_);
    // A page polling for changes: three lookups, without listing the state's tiles.
    if (req.has_param("since")) {
      StatusOr<std::string> now = VersionOf(req);
      if (now.ok() && *now == req.get_param_value("since")) {
        *out = json{{"unchanged", true}, {"version", *now}};
        return Status::Ok();
      }
    }
    StatusOr<SoilView> view =
        SoilView::Open(store_, req.get_param_value("terrain"), Param(req, "snapshot", kCurrentState));
    if (!view.ok()) return view.status();
    std::optional<SoilView> base;
    if (!Param(req, "compare", "").empty()) {
      StatusOr<SoilView> b = SoilView::Open(store_, req.get_param_value("terrain"), req.get_param_value("compare"),
                                            "compare");
      if (!b.ok()) return b.status();
      base.emplace(std::move(b).value());
    }
    StatusOr<std::string> version = VersionOf(req);
    if (!version.ok()) return version.status();
    StatusOr<LayerSpec> spec = ParseLayer(req.get_param_value("layer"), Param(req, "depth", ""), view->terrain());
    if (!spec.ok()) return spec.status();
    if (base && spec->layer == Layer::kRelief) {
      return Status::InvalidArgument("compare: a difference of reliefs is the layer dz; choose dz");
    }
    TouchedBox touched;
    if (!args.count("bbox")) VTIM_RETURN_IF_ERROR(FindTouched(*view, &touched));
    StatusOr<RasterGrid> grid = GridFor(*view, touched, args);
    if (!grid.ok()) return grid.status();
    if (int64_t(grid->nx) * grid->ny > kMaxWebPixels) {
      return Status::InvalidArgument("px " + std::to_string(grid->px) + " m makes " + std::to_string(grid->nx) + " x " +
                                     std::to_string(grid->ny) + " pixels; at most " + std::to_string(kMaxWebPixels) +
                                     ": raise px or shrink bbox");
    }
    SurfaceSampler& surface = SurfaceOf(view->terrain());
    Raster raster;
    VTIM_RETURN_IF_ERROR(ReadLayer(*view, &surface, *spec, *grid, &raster));
    if (base) {
      Raster b;
      VTIM_RETURN_IF_ERROR(ReadLayer(*base, &surface, *spec, *grid, &b));
      for (size_t i = 0; i < raster.values.size(); ++i) raster.values[i] -= b.values[i];
    }
    float lo = raster.values.empty() ? 0 : raster.values[0], hi = lo;
    for (float v : raster.values) lo = std::min(lo, v), hi = std::max(hi, v);
    *out = json{{"terrain", view->terrain().name},
                {"state", view->state_name()},
                {"compare", base ? base->state_name() : ""},
                {"layer", LayerName(spec->layer)},
                {"depth", spec->depth},
                {"soil_layer", spec->soil_layer},
                {"unit", LayerUnit(spec->layer)},
                {"version", *version},
                {"x0", grid->x0},
                {"y0", grid->y0},
                {"px", grid->px},
                {"nx", grid->nx},
                {"ny", grid->ny},
                {"min", lo},
                {"max", hi},
                {"values", Base64(raster.values.data(), raster.values.size() * sizeof(float))}};
    return Status::Ok();
  }

  Status ProfileOf(const httplib::Request& req, json* out) {
    for (const char* k : {"terrain", "from", "to"}) {
      if (!req.has_param(k)) return Status::InvalidArgument(std::string("parameter '") + k + "' is missing");
    }
    StatusOr<WorldBox> from = ParsePoint("from", req.get_param_value("from"));
    if (!from.ok()) return from.status();
    StatusOr<WorldBox> to = ParsePoint("to", req.get_param_value("to"));
    if (!to.ok()) return to.status();
    std::lock_guard<std::mutex> lock(mu_);
    StatusOr<SoilView> view =
        SoilView::Open(store_, req.get_param_value("terrain"), Param(req, "snapshot", kCurrentState));
    if (!view.ok()) return view.status();
    double step = view->spacing();
    if (req.has_param("step")) {
      StatusOr<double> s = ParsePositive("step", req.get_param_value("step"));
      if (!s.ok()) return s.status();
      step = *s;
    }
    const double length = std::hypot(to->x0 - from->x0, to->y0 - from->y0);
    step = std::max(step, length / 2000);  // at most about 2000 samples for a page
    Profile profile;
    VTIM_RETURN_IF_ERROR(
        SampleProfile(*view, &SurfaceOf(view->terrain()), from->x0, from->y0, to->x0, to->y0, step, &profile));
    json d = json::array(), before = json::array(), after = json::array(), change = json::array();
    for (const ProfileSample& p : profile.samples) {
      d.push_back(p.distance), before.push_back(p.before), after.push_back(p.after), change.push_back(p.change);
    }
    *out = json{{"distance", d}, {"before", before}, {"after", after}, {"change", change}, {"step", step}};
    return Status::Ok();
  }

 private:
  // What /api/layer shows changes with its states' soil versions (a snapshot made, a
  // reset) and with every checkpoint the server writes (which rewrites the present
  // state's tiles in place and moves the durable step): "V[-C].D". REQUIRES: mu_ held.
  StatusOr<std::string> VersionOf(const httplib::Request& req) {
    StatusOr<TerrainInfo> t = store_->FindTerrain(req.get_param_value("terrain"));
    if (!t.ok()) return t.status();
    StatusOr<int64_t> v = store_->SoilVersion(t->grid.terrain, Param(req, "snapshot", kCurrentState));
    if (!v.ok()) return v.status();
    std::string version = std::to_string(*v);
    if (!Param(req, "compare", "").empty()) {
      StatusOr<int64_t> c = store_->SoilVersion(t->grid.terrain, req.get_param_value("compare"));
      if (!c.ok()) return c.status();
      version += "-" + std::to_string(*c);
    }
    StatusOr<uint64_t> durable = store_->DurableStep();
    if (!durable.ok()) return durable.status();
    return version + "." + std::to_string(*durable);
  }
  static std::string Param(const httplib::Request& req, const char* key, const std::string& fallback) {
    return req.has_param(key) && !req.get_param_value(key).empty() ? req.get_param_value(key) : fallback;
  }
  SurfaceSampler& SurfaceOf(const TerrainInfo& t) {
    auto it = surfaces_.find(t.grid.terrain);
    if (it == surfaces_.end()) {
      it = surfaces_.emplace(t.grid.terrain, std::make_unique<SurfaceSampler>(store_, t)).first;
    }
    return *it->second;
  }

  Store* store_;
  std::mutex mu_;
  std::map<uint32_t, std::unique_ptr<SurfaceSampler>> surfaces_;  // the undisturbed surface does not change
};

}  // namespace

Status CheckLoopbackListen(const std::string& listen, std::string* host, int* port) {
  const size_t colon = listen.rfind(':');
  const auto bad = [&](const std::string& why) { return Status::InvalidArgument("--listen '" + listen + "': " + why); };
  if (colon == std::string::npos) return bad("expected HOST:PORT, e.g. 127.0.0.1:8080");
  std::string h = listen.substr(0, colon);
  if (h.size() > 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  const std::string p = listen.substr(colon + 1);
  char* end = nullptr;
  const long n = std::strtol(p.c_str(), &end, 10);
  if (p.empty() || *end != '\0' || n < 0 || n > 65535) return bad("the port must be a number in [0, 65535]");
  in_addr a4{};
  const bool loopback =
      h == "localhost" || h == "::1" || (inet_pton(AF_INET, h.c_str(), &a4) == 1 && (ntohl(a4.s_addr) >> 24) == 127);
  if (!loopback) {
    return bad("the web view serves loopback addresses only (127.0.0.1, ::1, localhost): it has no TLS and no "
               "tokens; reach it from elsewhere through an SSH tunnel");
  }
  *host = h == "localhost" ? "127.0.0.1" : h;
  *port = int(n);
  return Status::Ok();
}

Status Serve(Store* store, const Args& args, std::ostream& report) {
  std::string host;
  int port = 0;
  VTIM_RETURN_IF_ERROR(CheckLoopbackListen(Get(args, "listen", "127.0.0.1:8080"), &host, &port));
  // SIGINT and SIGTERM end the server: blocked here (the server's threads inherit the
  // mask) and waited for by one thread.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  Site site(store);
  httplib::Server http;
  const auto api = [&site](Status (Site::*call)(const httplib::Request&, json*)) {
    return [&site, call](const httplib::Request& req, httplib::Response& res) {
      json out;
      Status s = (site.*call)(req, &out);
      if (!s.ok()) return Reply(res, s);
      res.set_header("Cache-Control", "no-store");
      res.set_content(out.dump(), "application/json");
    };
  };
  http.Get("/", [](const httplib::Request&, httplib::Response& res) { res.set_content(kServePage, "text/html"); });
  http.Get("/api/terrains", [&site](const httplib::Request&, httplib::Response& res) {
    json out;
    Status s = site.Terrains(&out);
    if (!s.ok()) return Reply(res, s);
    res.set_header("Cache-Control", "no-store");
    res.set_content(out.dump(), "application/json");
  });
  http.Get("/api/layer", api(&Site::Layer));
  http.Get("/api/profile", api(&Site::ProfileOf));
  // Only GET: a read-only view.
  const auto refuse = [](const httplib::Request&, httplib::Response& res) {
    res.status = 405;
    res.set_content(json{{"error", "the web view is read-only: GET only"}}.dump(), "application/json");
  };
  http.Post(".*", refuse);
  http.Put(".*", refuse);
  http.Delete(".*", refuse);

  if (port == 0) {
    port = http.bind_to_any_port(host);
    if (port < 0) return Status::IOError("--listen " + host + ":0: cannot bind a port");
  } else if (!http.bind_to_port(host, port)) {
    return Status::IOError("--listen " + host + ":" + std::to_string(port) + ": cannot bind (in use?)");
  }
  const std::string shown = host.find(':') != std::string::npos ? "[" + host + "]" : host;
  std::cout << "serving http://" << shown << ":" << port << "/ (read-only: " << store->path() << ")" << std::endl;
  std::thread stopper([&http, stop_signals] {
    int sig = 0;
    sigwait(&stop_signals, &sig);
    http.stop();
  });
  const bool ok = http.listen_after_bind();
  if (stopper.joinable()) {
    // listen_after_bind returned without a signal (an error): wake the waiter.
    pthread_kill(stopper.native_handle(), SIGTERM);
    stopper.join();
  }
  report << "stopped\n";
  return ok ? Status::Ok() : Status::IOError("the HTTP server failed");
}

}  // namespace vtim::inspect
