#include "vtim/server/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/grpcpp.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <condition_variable>
#include <iostream>
#include <thread>

#include "sessions.h"
#include "terrain_service.h"
#include "transport_security.h"
#include "vtim/db/store.h"

namespace vtim {

bool IsLoopbackAddress(const std::string& host_port) {
  std::string host = host_port;
  if (!host.empty() && host[0] == '[') {
    const size_t end = host.find(']');
    if (end == std::string::npos) return false;
    return host.substr(1, end - 1) == "::1";
  }
  const size_t colon = host.rfind(':');
  if (colon != std::string::npos) host = host.substr(0, colon);
  if (host == "localhost") return true;
  // A numeric IPv4 address in 127.0.0.0/8; a name such as "127.example.com" is not.
  int parts = 0, value = -1;
  for (char c : host) {
    if (c == '.') {
      if (value < 0 || value > 255) return false;
      ++parts;
      value = -1;
    } else if (c >= '0' && c <= '9') {
      value = (value < 0 ? 0 : value * 10) + (c - '0');
      if (value > 255) return false;
    } else {
      return false;
    }
  }
  return parts == 3 && value >= 0 && host.rfind("127.", 0) == 0;
}

Status ServerOptions::Validate() const {
  if (db_path.empty()) return Status::InvalidArgument("--db: a terrain database file is required");
  if (listen.rfind(':') == std::string::npos) {
    return Status::InvalidArgument("--listen " + listen + ": expected HOST:PORT");
  }
  const bool tls = !tls_cert_path.empty() || !tls_key_path.empty();
  if (!IsLoopbackAddress(listen)) {
    std::string missing;
    auto need = [&missing](const std::string& path, const char* option) {
      if (path.empty()) missing += std::string(missing.empty() ? "" : ", ") + option;
    };
    need(tls_cert_path, "--tls-cert FILE");
    need(tls_key_path, "--tls-key FILE");
    need(tokens_path, "--tokens FILE");
    if (!missing.empty()) {
      return Status::InvalidArgument("--listen " + listen +
                                     " is not a loopback address (127.0.0.0/8, localhost, [::1]); serving it "
                                     "needs TLS and tokens; missing: " + missing);
    }
  }
  if (tls && tls_cert_path.empty()) return Status::InvalidArgument("--tls-key needs --tls-cert FILE");
  if (tls && tls_key_path.empty()) return Status::InvalidArgument("--tls-cert needs --tls-key FILE");
  if (!tls && !tls_client_ca_path.empty()) {
    return Status::InvalidArgument("--tls-client-ca needs --tls-cert FILE and --tls-key FILE");
  }
  if (!tls && !tokens_path.empty()) {
    return Status::InvalidArgument("--tokens needs --tls-cert FILE and --tls-key FILE: tokens are accepted over TLS only");
  }
  if (!(std::isfinite(checkpoint_interval_s) && checkpoint_interval_s >= 0 && checkpoint_interval_s <= 3600)) {
    return Status::InvalidArgument("--checkpoint-interval must be in [0, 3600] s");
  }
  if (max_sessions < 1 || max_sessions > 65536) return Status::InvalidArgument("--max-sessions must be in [1, 65536]");
  if (max_inflight_steps < 1 || max_inflight_steps > 4096) {
    return Status::InvalidArgument("--max-inflight-steps must be in [1, 4096]");
  }
  if (shared) {
    if (!IsPostgresUri(db_path)) {
      return Status::InvalidArgument("--shared needs a PostgreSQL --db postgresql://...: an SQLite file has one writer");
    }
    if (read_only) return Status::InvalidArgument("--shared and --read-only exclude each other: a shared server writes");
    if (!(checkpoint_interval_s > 0)) {
      return Status::InvalidArgument("--shared needs a --checkpoint-interval above 0: other servers read the checkpoints");
    }
    if (!(std::isfinite(tile_idle_release_s) && tile_idle_release_s >= 0.1 && tile_idle_release_s <= 3600)) {
      return Status::InvalidArgument("--tile-idle-release must be in [0.1, 3600] s");
    }
  } else if (!advertise.empty()) {
    return Status::InvalidArgument("--advertise is for a --shared server");
  }
  if (!advertise.empty() && (advertise.rfind(':') == std::string::npos || advertise.find(' ') != std::string::npos)) {
    return Status::InvalidArgument("--advertise " + advertise + ": expected HOST:PORT");
  }
  if (!(std::isfinite(shutdown_grace_s) && shutdown_grace_s >= 0 && shutdown_grace_s <= 600)) {
    return Status::InvalidArgument("--shutdown-grace must be in [0, 600] s");
  }
  return engine.Validate();
}

struct Server::Impl {
  std::unique_ptr<Store> store;
  std::unique_ptr<Engine> engine;
  std::unique_ptr<SessionTable> sessions;
  // Writes the changed soil tiles every checkpoint_interval_s.
  std::thread checkpointer;
  std::mutex mu;
  std::condition_variable cv;
  bool stopping = false;
  std::unique_ptr<TerrainService> service;
  std::unique_ptr<grpc::Server> server;
  int port = 0;
  std::string host;
  std::string backend_note;  // why auto chose the CPU, if it did
  std::string security;      // TransportSecurity::description
  double shutdown_grace_s = 5.0;
  bool read_only = false;    // --read-only: nothing to write at the end
  bool shared = false;       // --shared: give every tile back at the end
};

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Server::~Server() {
  if (!impl_) return;
  if (impl_->server) {
    Shutdown();
    impl_->server->Wait();
  }
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    impl_->stopping = true;
  }
  impl_->cv.notify_all();
  if (impl_->checkpointer.joinable()) impl_->checkpointer.join();
  // A clean shutdown keeps everything acknowledged, and records the open sessions as ended.
  if (impl_->engine && !impl_->read_only) {
    Status s = impl_->engine->Checkpoint();
    if (!s.ok()) std::cerr << "vtim-server: final checkpoint failed: " << s.ToString() << std::endl;
    // A shared server's tiles go back written (the store's end would free them too).
    if (s.ok() && impl_->shared) {
      s = impl_->engine->ReleaseIdleTiles(0);
      if (!s.ok()) std::cerr << "vtim-server: giving the tiles back failed: " << s.ToString() << std::endl;
    }
  }
  if (impl_->sessions) {
    impl_->sessions->CloseAll("server stopped");
    if (impl_->read_only) return;
    Status s = impl_->sessions->Persist();
    if (!s.ok()) std::cerr << "vtim-server: recording sessions failed: " << s.ToString() << std::endl;
  }
}

StatusOr<std::unique_ptr<Server>> Server::Start(const ServerOptions& options) {
  VTIM_RETURN_IF_ERROR(options.Validate());
  // The security files first: a bad one stops the server before it opens the database.
  StatusOr<TransportSecurity> security = MakeTransportSecurity(options);
  if (!security.ok()) return security.status();
  auto impl = std::make_unique<Impl>();
  impl->security = security->description;
  StoreOptions store_options;
  store_options.read_only = options.read_only;
  store_options.shared_writer = options.shared;
  StatusOr<std::unique_ptr<Store>> store = Store::Open(options.db_path, store_options);
  if (!store.ok()) return store.status();
  impl->store = std::move(store).value();
  EngineOptions engine_options = options.engine;
  // Tiles owned by other servers are read again once a checkpoint interval old.
  if (options.shared) engine_options.shared_refresh_s = options.checkpoint_interval_s;
  StatusOr<std::unique_ptr<Engine>> engine =
      MakeEngine(options.backend, impl->store.get(), engine_options, &impl->backend_note);
  if (!engine.ok() && options.backend == Backend::kCuda) return engine.status().WithContext("--backend cuda");
  if (!engine.ok()) return engine.status();
  impl->engine = std::move(engine).value();
  std::vector<TerrainInfo> terrains;
  VTIM_RETURN_IF_ERROR(impl->engine->ListTerrains(&terrains));
  Store* store_ptr = impl->store.get();
  impl->sessions = std::make_unique<SessionTable>(
      [store_ptr](const std::vector<SessionRecord>& records) { return store_ptr->RecordSessions(records); });
  impl->sessions->SetMaxSessions(options.max_sessions);
  impl->service = std::make_unique<TerrainService>(impl->engine.get(), impl->sessions.get(),
                                                   options.engine.max_query_points, options.max_inflight_steps);
  impl->service->SetTokens(security->tokens);
  impl->service->SetShared(options.shared);
  impl->shutdown_grace_s = options.shutdown_grace_s;
  if (Status w = impl->store->CheckWritable(); !w.ok()) {
    std::cerr << "vtim-server: " << w.message()
              << "; serving reads only (Query, ReadRegion, ...): steps and checkpoints are refused" << std::endl;
  }

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, security->credentials, &impl->port);
  // gRPC sets SO_REUSEPORT by default: a second server would bind the same port and
  // take new connections at random. One server an address.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.SetMaxReceiveMessageSize(options.max_receive_bytes);
  builder.SetMaxSendMessageSize(options.max_send_bytes);
  builder.RegisterService(impl->service.get());
  impl->server = builder.BuildAndStart();
  if (!impl->server || impl->port == 0) {
    return Status::IOError("--listen " + options.listen + ": cannot listen there (address in use or invalid)");
  }
  impl->server->GetHealthCheckService()->SetServingStatus(true);
  impl->read_only = options.read_only;
  impl->shared = options.shared;
  impl->host = options.listen.substr(0, options.listen.rfind(':'));
  if (options.shared) {
    // Other servers name this one by it when they refuse a step that needs its tiles.
    const std::string advertised =
        options.advertise.empty() ? impl->host + ":" + std::to_string(impl->port) : options.advertise;
    VTIM_RETURN_IF_ERROR(
        impl->store->SetClientName("vtim-server " + advertised + " pid " + std::to_string(getpid())));
  }
  if (options.checkpoint_interval_s > 0 && !options.read_only) {
    Impl* p = impl.get();
    const auto interval = std::chrono::duration<double>(options.checkpoint_interval_s);
    const double idle_release_s = options.shared ? options.tile_idle_release_s : 0;
    impl->checkpointer = std::thread([p, interval, idle_release_s] {
      std::unique_lock<std::mutex> lock(p->mu);
      // The last failures said, so that a full disk is not a line a second.
      std::string failing, failing_records;
      while (!p->cv.wait_for(lock, interval, [p] { return p->stopping; })) {
        lock.unlock();
        Status s = p->engine->Checkpoint();
        if (!s.ok() && s.ToString() != failing) std::cerr << "vtim-server: checkpoint failed: " << s.ToString() << std::endl;
        if (s.ok() && !failing.empty()) std::cerr << "vtim-server: checkpoints succeed again" << std::endl;
        failing = s.ok() ? std::string() : s.ToString();
        s = p->sessions->Persist();
        if (!s.ok() && s.ToString() != failing_records) {
          std::cerr << "vtim-server: recording sessions failed: " << s.ToString() << std::endl;
        }
        failing_records = s.ok() ? std::string() : s.ToString();
        if (p->shared) {
          // Its connection is its tiles' ownership: once it ended, another server may
          // have taken them, and this one can write nothing; it stops at once.
          if (Status c = p->store->CheckConnection(); !c.ok()) {
            std::cerr << "vtim-server: " << c.ToString() << "; a shared server cannot go on: exiting (status 3)"
                      << std::endl;
            std::_Exit(3);
          }
          s = p->engine->ReleaseIdleTiles(idle_release_s);
          if (!s.ok()) std::cerr << "vtim-server: giving idle tiles back failed: " << s.ToString() << std::endl;
        }
        lock.lock();
      }
    });
  }
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

int Server::port() const { return impl_->port; }
std::string Server::address() const { return impl_->host + ":" + std::to_string(impl_->port); }
std::string Server::backend_name() const { return impl_->engine->backend_name(); }
std::string Server::backend_note() const { return impl_->backend_note; }
std::string Server::security() const { return impl_->security; }

void Server::Shutdown() {
  impl_->server->GetHealthCheckService()->SetServingStatus(false);
  impl_->service->BeginShutdown();
  // Calls in progress may finish; a stream a client keeps open would hold the
  // shutdown for ever, so what still runs after the grace period is cancelled.
  const auto grace = std::chrono::duration_cast<std::chrono::milliseconds>(
      std::chrono::duration<double>(impl_->shutdown_grace_s));
  impl_->server->Shutdown(std::chrono::system_clock::now() + grace);
}

void Server::Wait() { impl_->server->Wait(); }

}  // namespace vtim
