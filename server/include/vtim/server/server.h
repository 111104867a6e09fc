// Server: a running vtim gRPC server over one terrain database: the store, the
// engine, the Terrain service, the health service and server reflection, in
// plaintext on loopback or over TLS with a token check of every call.
//
// Thread safety: Start() returns a server that gRPC's own threads serve; Shutdown()
// may be called from any thread, once; Wait() blocks until it has happened.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "vtim/base/status.h"
#include "vtim/cache/engine.h"

namespace vtim {

struct ServerOptions {
  std::string db_path;                   // the terrain database (must exist)
  // --read-only: serve the database without writing it (no writer lock, no
  // checkpoints): Query, ReadRegion and the other reads work; steps, loads,
  // checkpoints and snapshots are FAILED_PRECONDITION. Several read-only servers may
  // serve one file, beside its writer too; each reads a tile when it first needs it
  // and does not follow later writes. A file or folder that cannot be written is
  // served so without asking (and written once it can be).
  bool read_only = false;
  std::string listen = "127.0.0.1:50051"; // host:port; port 0 picks a free one
  Backend backend = Backend::kAuto;      // auto: CUDA where built and present, else CPU
  EngineOptions engine;                  // cache size, query limits
  // Seconds between automatic checkpoints (changed soil tiles written to the
  // database); 0 = only on Checkpoint calls, eviction and shutdown.
  double checkpoint_interval_s = 1.0;
  // Largest request and response the server accepts and sends, bytes.
  int max_receive_bytes = 8 << 20;
  int max_send_bytes = 32 << 20;
  // Open sessions at most (--max-sessions, 1 to 65536); OpenSession beyond it is
  // RESOURCE_EXHAUSTED. A session costs its tires' element memory, 20 bytes an element.
  uint32_t max_sessions = 256;
  // Steps in flight at most (--max-inflight-steps, 1 to 4096): StepWheels calls,
  // StreamWheels messages and ApplyLoads calls running or waiting for the step lock.
  // Steps run one at a time, so a step past the bound is refused at once
  // (RESOURCE_EXHAUSTED) rather than queued; raise it for more simulators than 64
  // at the price of a longer wait per step.
  uint32_t max_inflight_steps = 64;
  // Seconds a shutdown (SIGTERM, SIGINT) waits for calls in progress, streams
  // included, before it cancels them (0 to 600); then the last checkpoint runs.
  double shutdown_grace_s = 5.0;

  // Several servers on one PostgreSQL terrain (--shared; docs/ARCHITECTURE.md,
  // "Several servers, one terrain"): the database is opened as a shared writer, each
  // soil tile is written by the server that claimed it, and a step that needs a tile
  // another server owns is refused with ABORTED naming that server's address.
  // Needs a postgresql:// --db, a checkpoint interval and no --read-only.
  bool shared = false;
  // --advertise HOST:PORT: the address other servers name to clients whose steps
  // need this server's tiles (default: the address it listens on).
  std::string advertise;
  // --tile-idle-release S: a shared server gives back (checkpoints, then releases)
  // the tiles no step has written for this long, so another server may take them;
  // every tile at shutdown. (0.1 to 3600 s; checked each checkpoint interval.)
  double tile_idle_release_s = 5.0;

  // Transport security (docs/API.md, "Security"). All empty: plaintext, no tokens,
  // allowed on loopback addresses only. Any other address needs tls_cert_path,
  // tls_key_path and tokens_path. On loopback, what is given is enforced.
  std::string tls_cert_path;       // --tls-cert: PEM certificate (chain) of the server
  std::string tls_key_path;        // --tls-key: its PEM private key, unencrypted; with tls_cert_path
  std::string tls_client_ca_path;  // --tls-client-ca: PEM CAs; set: clients must present a certificate
                                   // they signed (mutual TLS); needs TLS
  std::string tokens_path;         // --tokens: tokens file (vtim/server/token_table.h); set: every call
                                   // needs a token with the method's role; needs TLS

  // Checks the fields: the paths' combinations and loopback-or-secured, not the
  // files themselves (Server::Start reads them).
  Status Validate() const;
};

// True for 127.0.0.0/8, localhost and [::1] (with any port).
bool IsLoopbackAddress(const std::string& host_port);

class Server {
 public:
  static StatusOr<std::unique_ptr<Server>> Start(const ServerOptions& options);
  ~Server();

  int port() const;                  // the bound port
  std::string address() const;       // "127.0.0.1:<port>"
  std::string backend_name() const;  // "cpu" or "cuda"
  std::string backend_note() const;  // why --backend auto chose the CPU, or empty
  std::string security() const;      // "plaintext, no tokens", "TLS, 3 tokens", "mutual TLS, 3 tokens"
  void Shutdown();
  void Wait();

  struct Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtim
