// Several vtim-servers on one PostgreSQL terrain (docs/ARCHITECTURE.md, "Several
// servers, one terrain"), CPU backend, on this machine: steps per second and latency
// percentiles with 1, 2 and 3 shared servers (one simulator each, driving ground of
// its own) beside one lone server on the same database, and the cost of a soil tile
// changing hands (a step on a tile another server has just given back, against a
// step on a tile already owned). Starts its own PostgreSQL (tests/support/pg_server.h)
// and real vtim-server processes.
//   multiserver_bench --server-bin build/bin/vtim-server [--seconds S] [--handoffs N]
// A simulator's step: ApplyLoads of four 4 x 4 patches of 5 cm loads at 400 kPa (a
// vehicle's four contact patches, 1.6 m track, 2.6 m wheelbase) moving 5 cm a step.
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "demo_terrain.h"
#include "support/pg_server.h"
#include "support/server_process.h"
#include "vtim/db/store.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace {

using Clock = std::chrono::steady_clock;
using vtim::v1::Terrain;

[[noreturn]] void Fail(const std::string& what) {
  std::fprintf(stderr, "multiserver_bench: %s\n", what.c_str());
  std::exit(1);
}

std::unique_ptr<Terrain::Stub> Connect(const std::string& address) {
  return Terrain::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
}

std::string OpenSession(Terrain::Stub* stub, const std::string& name) {
  vtim::v1::OpenSessionRequest req;
  req.set_name(name);
  req.set_terrain("demo");
  vtim::v1::OpenSessionResponse resp;
  grpc::ClientContext ctx;
  const grpc::Status s = stub->OpenSession(&ctx, req, &resp);
  if (!s.ok()) Fail("OpenSession: " + s.error_message());
  return resp.session();
}

vtim::v1::ApplyLoadsRequest Vehicle(const std::string& session, double x, double y) {
  vtim::v1::ApplyLoadsRequest req;
  req.set_session(session);
  req.set_dt(0.01);
  for (double wx : {0.0, 2.6}) {
    for (double wy : {-0.8, 0.8}) {
      for (int j = 0; j < 4; ++j) {
        for (int i = 0; i < 4; ++i) {
          vtim::v1::SurfaceLoad* l = req.add_loads();
          l->set_x(x + wx + 0.05 * i);
          l->set_y(y + wy + 0.05 * j);
          l->set_area(0.0025);
          l->set_fz(0.0025 * 400e3);
        }
      }
    }
  }
  return req;
}

// One step; its latency (s) and status.
grpc::Status Step(Terrain::Stub* stub, const vtim::v1::ApplyLoadsRequest& req, double* seconds) {
  vtim::v1::ApplyLoadsResponse resp;
  grpc::ClientContext ctx;
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  const Clock::time_point t0 = Clock::now();
  grpc::Status s = stub->ApplyLoads(&ctx, req, &resp);
  *seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return s;
}

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * double(v.size())))];
}

struct Servers {
  std::vector<std::unique_ptr<vtim::testing::ServerProcess>> processes;
  std::vector<std::unique_ptr<Terrain::Stub>> stubs;
};

Servers Start(const std::string& bin, const std::string& uri, int n, const std::vector<std::string>& args) {
  Servers s;
  for (int i = 0; i < n; ++i) {
    vtim::testing::ServerProcessOptions o;
    o.args = args;
    s.processes.push_back(std::make_unique<vtim::testing::ServerProcess>(bin, uri, o));
    if (s.processes.back()->address().empty()) Fail("a server did not start: " + s.processes.back()->log());
    s.stubs.push_back(Connect(s.processes.back()->address()));
  }
  return s;
}

// One simulator per server, each on a line of its own (y = 40, 60, 80 m), for `seconds`.
void Throughput(const char* label, Servers& servers, double seconds, double y_offset) {
  const size_t n = servers.stubs.size();
  std::vector<std::vector<double>> latency(n);
  std::vector<std::thread> threads;
  const Clock::time_point end =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  for (size_t i = 0; i < n; ++i) {
    threads.emplace_back([&, i] {
      Terrain::Stub* stub = servers.stubs[i].get();
      const std::string session = OpenSession(stub, "bench");
      double x = 20;
      for (int k = 0; Clock::now() < end; ++k, x += 0.05) {
        double t = 0;
        const grpc::Status s = Step(stub, Vehicle(session, x, 40 + 20 * double(i) + y_offset), &t);
        if (!s.ok()) Fail(std::string(label) + ": ApplyLoads: " + s.error_message());
        if (k >= 5) latency[i].push_back(t);  // the first steps create the tiles
      }
    });
  }
  for (std::thread& t : threads) t.join();
  std::vector<double> all;
  for (const auto& l : latency) all.insert(all.end(), l.begin(), l.end());
  std::printf("%-28s %d server%s  %8.1f steps/s  p50 %6.2f ms  p99 %6.2f ms  (%zu steps)\n", label, int(n),
              n == 1 ? " " : "s", double(all.size()) / seconds, 1e3 * Percentile(all, 0.5), 1e3 * Percentile(all, 0.99),
              all.size());
}

}  // namespace

int main(int argc, char** argv) {
  std::string bin;
  double seconds = 5;
  int handoffs = 20;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--server-bin")) bin = argv[i + 1];
    else if (!std::strcmp(argv[i], "--seconds")) seconds = std::atof(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--handoffs")) handoffs = std::atoi(argv[i + 1]);
    else Fail(std::string("unknown option ") + argv[i]);
  }
  if (bin.empty()) Fail("usage: multiserver_bench --server-bin PATH [--seconds S] [--handoffs N]");
  std::string why;
  vtim::testing::PgServer* pg = vtim::testing::PgServer::Get(&why);
  if (!pg) Fail("PostgreSQL: " + why);
  const std::string uri = pg->NewDatabaseUri("bench");
  {
    vtim::StoreOptions o;
    o.create_if_missing = true;
    vtim::StatusOr<std::unique_ptr<vtim::Store>> store = vtim::Store::Open(uri, o);
    if (!store.ok()) Fail(store.status().ToString());
    std::string report;
    const vtim::Status made = vtim::tools::BuildDemoTerrain(store->get(), vtim::tools::kDemoTerrainName, &report);
    if (!made.ok()) Fail(made.ToString());
  }
  const std::vector<std::string> common = {"--backend", "cpu", "--checkpoint-interval", "1"};
  std::vector<std::string> shared = common;
  shared.insert(shared.end(), {"--shared", "--tile-idle-release", "5"});
  {
    Servers lone = Start(bin, uri, 1, common);
    Throughput("lone server (not shared)", lone, seconds, 0);
  }
  for (int n = 1; n <= 3; ++n) {
    Servers s = Start(bin, uri, n, shared);
    Throughput("shared", s, seconds, 2.0 * n);  // fresh ground each run
  }

  // A tile changing hands: A steps fresh ground, gives it back once idle (0.1 s here),
  // and B's first step there claims it and reads A's checkpoint.
  std::vector<std::string> quick = common;
  quick[3] = "0.05";  // --checkpoint-interval
  quick.insert(quick.end(), {"--shared", "--tile-idle-release", "0.1"});
  Servers two = Start(bin, uri, 2, quick);
  const std::string on_a = OpenSession(two.stubs[0].get(), "a"), on_b = OpenSession(two.stubs[1].get(), "b");
  std::vector<double> claiming, owned, waited;
  for (int h = 0; h < handoffs; ++h) {
    const double x = 20 + 13.0 * (h / 5), y = 100 + 13.0 * (h % 5);  // ground of its own each time
    double t = 0;
    for (int k = 0; k < 3; ++k) {
      const grpc::Status a = Step(two.stubs[0].get(), Vehicle(on_a, x + 0.05 * k, y), &t);
      if (!a.ok()) Fail("A's step: " + a.error_message());
    }
    const Clock::time_point released_from = Clock::now();
    grpc::Status s;
    do {
      s = Step(two.stubs[1].get(), Vehicle(on_b, x, y), &t);
      if (s.error_code() == grpc::StatusCode::ABORTED) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    } while (s.error_code() == grpc::StatusCode::ABORTED &&
             Clock::now() - released_from < std::chrono::seconds(10));
    if (!s.ok()) Fail("B never took the tile: " + s.error_message());
    waited.push_back(std::chrono::duration<double>(Clock::now() - released_from).count() - t);
    claiming.push_back(t);
    for (int k = 1; k < 4; ++k) {
      const grpc::Status b = Step(two.stubs[1].get(), Vehicle(on_b, x + 0.05 * k, y), &t);
      if (!b.ok()) Fail("B's step: " + b.error_message());
      owned.push_back(t);
    }
  }
  std::printf("tile changing hands (%d times): first step on the new owner p50 %.2f ms p99 %.2f ms; "
              "its next steps p50 %.2f ms; waited for the release p50 %.0f ms (idle 100 ms, checks every 50 ms)\n",
              handoffs, 1e3 * Percentile(claiming, 0.5), 1e3 * Percentile(claiming, 0.99), 1e3 * Percentile(owned, 0.5),
              1e3 * Percentile(waited, 0.5));
  return 0;
}
