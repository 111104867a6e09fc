// Server: a running vtim gRPC server over one terrain database: the store, the
// engine, the Terrain service, the health service and server reflection.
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
  std::string listen = "127.0.0.1:50051"; // host:port; port 0 picks a free one
  Backend backend = Backend::kAuto;      // auto: CUDA where built and present, else CPU
  EngineOptions engine;                  // cache size, query limits
  // Largest request and response the server accepts and sends, bytes.
  // Seconds between automatic checkpoints (changed soil tiles written to the
  // database); 0 = only on Checkpoint calls, eviction and shutdown.
  double checkpoint_interval_s = 1.0;
  int max_receive_bytes = 8 << 20;
  int max_send_bytes = 32 << 20;

  // Checks the fields; only loopback addresses are allowed (no TLS yet).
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
  void Shutdown();
  void Wait();

  struct Impl;

 private:
  explicit Server(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtim
