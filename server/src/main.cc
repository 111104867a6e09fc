// vtim-server: serves one terrain database over gRPC.
//   vtim-server --db FILE [--listen 127.0.0.1:50051] [--backend auto|cpu|cuda]
//               [--cache-tiles N] [--tls-cert FILE --tls-key FILE [--tls-client-ca FILE]]
//               [--tokens FILE]
// Prints "listening on HOST:PORT" once it serves; SIGINT or SIGTERM shut it down
// cleanly.
#include <csignal>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <thread>

#include "vtim/db/store.h"
#include "vtim/server/server.h"

namespace {

const char* kUsage =
    "usage: vtim-server --db FILE [--listen HOST:PORT] [--backend auto|cpu|cuda] [--cache-tiles N]\n"
    "                   [--checkpoint-interval S] [--soil-cache-tiles N] [--device-soil-tiles N]\n"
    "                   [--step-threads N] [--batch-window-us N]\n"
    "                   [--tls-cert FILE --tls-key FILE [--tls-client-ca FILE]] [--tokens FILE]\n"
    "                   [--max-sessions N] [--max-inflight-steps N] [--shutdown-grace S] [--read-only]\n"
    "                   [--memory-budget-mb N]\n"
    "  --db FILE        terrain database made by vtim-import: an SQLite file, or a\n"
    "                   PostgreSQL database postgresql://[user@]host[:port]/name\n"
    "  --read-only      serve FILE without writing it: reads work, steps and other writes are refused\n"
    "  --memory-budget-mb N     memory for caches, sessions and a step's regions (default: half the\n"
    "                           machine's memory); what would pass it is refused\n"
    "  --listen ADDR    address to serve (default 127.0.0.1:50051; port 0 picks one); other than\n"
    "                   loopback it needs --tls-cert, --tls-key and --tokens\n"
    "  --backend NAME   auto (default): CUDA where built and a device is present, else cpu\n"
    "  --cache-tiles N  tile slots in the cache (default 1024)\n"
    "  --checkpoint-interval S  seconds between automatic checkpoints (default 1; 0: none)\n"
    "  --soil-cache-tiles N     soil state tiles kept in memory (default 256)\n"
    "  --device-soil-tiles N    cuda: soil tiles kept on the GPU (default 0: twice --soil-cache-tiles)\n"
    "  --step-threads N         threads of a soil step (default 0: all cores)\n"
    "  --batch-window-us N      a batch of sessions' steps waits up to N us for more (default 0;\n"
    "                           steps arriving during a pass are batched into the next anyway)\n"
    "  --tls-cert FILE          PEM certificate (chain) of the server: serve TLS\n"
    "  --tls-key FILE           PEM private key of that certificate, unencrypted\n"
    "  --tls-client-ca FILE     PEM CA certificates: clients must present a certificate they signed\n"
    "  --tokens FILE            lines 'read TOKEN' or 'write TOKEN': every call needs\n"
    "                           'authorization: Bearer TOKEN' with the method's role (needs TLS)\n"
    "  --max-sessions N         open sessions at most (default 256)\n"
    "  --max-inflight-steps N   steps running or waiting at most; more are refused at once (default 64)\n"
    "  --shutdown-grace S       seconds a shutdown waits for calls in progress (default 5)\n";

int Fail(const std::string& m) {
  std::cerr << "vtim-server: " << m << "\n" << kUsage;
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  vtim::ServerOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> const char* {
      if (i + 1 >= argc) return nullptr;
      (void)name;
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    } else if (a == "--memory-budget-mb") {
      const char* v = value("--memory-budget-mb");
      char* end = nullptr;
      const long long n = v ? std::strtoll(v, &end, 10) : -1;
      if (!v || *end != '\0' || n < 16 || n > (1ll << 30)) return Fail("--memory-budget-mb must be in [16, 1073741824] MiB");
      options.engine.memory_budget_bytes = uint64_t(n) << 20;
    } else if (a == "--read-only") {
      options.read_only = true;
    } else if (a == "--db") {
      const char* v = value("--db");
      if (!v) return Fail("--db needs a file");
      options.db_path = v;
    } else if (a == "--listen") {
      const char* v = value("--listen");
      if (!v) return Fail("--listen needs HOST:PORT");
      options.listen = v;
    } else if (a == "--tls-cert" || a == "--tls-key" || a == "--tls-client-ca" || a == "--tokens") {
      const char* v = value(a.c_str());
      if (!v || *v == '\0') return Fail(a + " needs a file");
      if (a == "--tls-cert") options.tls_cert_path = v;
      else if (a == "--tls-key") options.tls_key_path = v;
      else if (a == "--tls-client-ca") options.tls_client_ca_path = v;
      else options.tokens_path = v;
    } else if (a == "--backend") {
      const char* v = value("--backend");
      const std::string b = v ? v : "";
      if (b == "auto") options.backend = vtim::Backend::kAuto;
      else if (b == "cpu") options.backend = vtim::Backend::kCpu;
      else if (b == "cuda") options.backend = vtim::Backend::kCuda;
      else return Fail("--backend must be auto, cpu or cuda");
    } else if (a == "--cache-tiles") {
      const char* v = value("--cache-tiles");
      char* end = nullptr;
      const unsigned long n = v ? std::strtoul(v, &end, 10) : 0;
      if (!v || *end != '\0' || n == 0 || n > (1ul << 22)) return Fail("--cache-tiles must be in [4, 4194304]");
      options.engine.cache_tiles = uint32_t(n);
    } else if (a == "--checkpoint-interval") {
      const char* v = value("--checkpoint-interval");
      char* end = nullptr;
      const double s = v ? std::strtod(v, &end) : -1;
      if (!v || *end != '\0' || !(s >= 0 && s <= 3600)) return Fail("--checkpoint-interval must be in [0, 3600] s");
      options.checkpoint_interval_s = s;
    } else if (a == "--max-sessions" || a == "--max-inflight-steps") {
      const char* v = value(a.c_str());
      char* end = nullptr;
      const long n = v ? std::strtol(v, &end, 10) : -1;
      const long top = a == "--max-sessions" ? 65536 : 4096;
      if (!v || *end != '\0' || n < 1 || n > top) return Fail(a + " must be in [1, " + std::to_string(top) + "]");
      if (a == "--max-sessions") options.max_sessions = uint32_t(n);
      else options.max_inflight_steps = uint32_t(n);
    } else if (a == "--shutdown-grace") {
      const char* v = value("--shutdown-grace");
      char* end = nullptr;
      const double s = v ? std::strtod(v, &end) : -1;
      if (!v || *end != '\0' || !(s >= 0 && s <= 600)) return Fail("--shutdown-grace must be in [0, 600] s");
      options.shutdown_grace_s = s;
    } else if (a == "--batch-window-us") {
      const char* v = value("--batch-window-us");
      char* end = nullptr;
      const long n = v ? std::strtol(v, &end, 10) : -1;
      if (!v || *end != '\0' || n < 0 || n > 1000000) return Fail("--batch-window-us must be in [0, 1000000]");
      options.engine.batch_window_us = uint32_t(n);
    } else if (a == "--soil-cache-tiles" || a == "--step-threads" || a == "--device-soil-tiles") {
      const char* v = value(a.c_str());
      char* end = nullptr;
      const long n = v ? std::strtol(v, &end, 10) : -1;
      if (!v || *end != '\0' || n < 0 || n > 1000000) return Fail(a + " needs a non-negative integer");
      if (a == "--soil-cache-tiles") options.engine.soil_cache_tiles = uint32_t(n);
      else if (a == "--device-soil-tiles") options.engine.device_soil_tiles = uint32_t(n);
      else options.engine.step_threads = int(n);
    } else {
      return Fail("unknown argument '" + a + "'");
    }
  }

  // A file-size limit or a closed pipe is an error of the call that met it, not the
  // end of the server: SQLite reports EFBIG as a failed write (docs/RELIABILITY.md).
  std::signal(SIGXFSZ, SIG_IGN);
  std::signal(SIGPIPE, SIG_IGN);
  // Signals go to a waiting thread, not to gRPC's threads.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  vtim::StatusOr<std::unique_ptr<vtim::Server>> server = vtim::Server::Start(options);
  if (!server.ok()) {
    std::cerr << "vtim-server: " << server.status().ToString() << "\n";
    return 1;
  }
  const std::string note = (*server)->backend_note();
  std::cout << "vtim-server: serving " << vtim::RedactUriPassword(options.db_path) << " with the "
            << (*server)->backend_name() << " backend"
            << (note.empty() ? "" : " (" + note + ")") << "; " << (*server)->security() << "\nlistening on " << (*server)->address() << std::endl;
  int received = 0;
  sigwait(&signals, &received);
  std::cout << "vtim-server: " << (received == SIGINT ? "SIGINT" : "SIGTERM") << ", shutting down" << std::endl;
  (*server)->Shutdown();
  (*server)->Wait();
  std::cout << "vtim-server: stopped" << std::endl;
  return 0;
}
