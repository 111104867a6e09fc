// vtim-server: serves one terrain database over gRPC.
//   vtim-server --db FILE [--listen 127.0.0.1:50051] [--backend auto|cpu|cuda] ...
// (vtim-server --help lists the options; Rows() below holds them, one row each.)
// Prints "listening on HOST:PORT" once it serves; SIGINT or SIGTERM shut it down
// cleanly.
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "vtim/cli/command_line.h"
#include "vtim/db/store.h"
#include "vtim/server/server.h"

namespace {

// The options, one row each: to add one, add a row (a flag: value nullptr, and its
// apply sees ""). apply stores the value in the options and returns "" or what is
// wrong with it, which vtim-server prints after "vtim-server: " and exits 2.
using Apply = std::function<std::string(const std::string& value, vtim::ServerOptions* o)>;
struct OptionRow {
  const char* name;
  const char* value;
  const char* help;
  Apply apply;
};

// An integer in [lo, hi] from `text` into *out; false when it is not one.
bool IntegerIn(const std::string& text, long lo, long hi, long* out) {
  char* end = nullptr;
  errno = 0;
  *out = std::strtol(text.c_str(), &end, 10);
  return !text.empty() && *end == '\0' && errno == 0 && *out >= lo && *out <= hi;
}

// A number in [lo, hi] from `text` into *out; false when it is not one.
bool NumberIn(const std::string& text, double lo, double hi, double* out) {
  char* end = nullptr;
  *out = std::strtod(text.c_str(), &end);
  return !text.empty() && *end == '\0' && *out >= lo && *out <= hi;
}

// A file name, not empty, into *field.
Apply FileInto(std::string vtim::ServerOptions::*field) {
  return [field](const std::string& v, vtim::ServerOptions* o) -> std::string {
    if (v.empty()) return "needs a file";
    o->*field = v;
    return "";
  };
}

// A count in [0, 1000000] stored by `set`.
Apply CountInto(std::function<void(vtim::ServerOptions*, long)> set) {
  return [set](const std::string& v, vtim::ServerOptions* o) -> std::string {
    long n = 0;
    if (!IntegerIn(v, 0, 1000000, &n)) return "needs a non-negative integer";
    set(o, n);
    return "";
  };
}

const std::vector<OptionRow>& Rows() {
  static const std::vector<OptionRow> rows = {
      {"--db", "DB",
       "terrain database made by vtim-import: an SQLite file, or a PostgreSQL database "
       "postgresql://[user@]host[:port]/name",
       FileInto(&vtim::ServerOptions::db_path)},
      {"--read-only", nullptr, "serve the --db file without writing it: reads work, steps and other writes are refused",
       [](const std::string&, vtim::ServerOptions* o) -> std::string {
         o->read_only = true;
         return "";
       }},
      {"--listen", "HOST:PORT",
       "address to serve (default 127.0.0.1:50051; port 0 picks one); other than loopback it needs\n"
       "--tls-cert, --tls-key and --tokens",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         o->listen = v;
         return "";
       }},
      {"--backend", "NAME", "auto (default): CUDA where built and a device is present, else cpu; cpu; cuda",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         if (v == "auto") o->backend = vtim::Backend::kAuto;
         else if (v == "cpu") o->backend = vtim::Backend::kCpu;
         else if (v == "cuda") o->backend = vtim::Backend::kCuda;
         else return "must be auto, cpu or cuda";
         return "";
       }},
      {"--cache-tiles", "N", "tile slots in the cache (default 1024)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         long n = 0;
         if (!IntegerIn(v, 4, 1l << 22, &n)) return "must be in [4, 4194304]";
         o->engine.cache_tiles = uint32_t(n);
         return "";
       }},
      {"--checkpoint-interval", "S", "seconds between automatic checkpoints (default 1; 0: none)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         return NumberIn(v, 0, 3600, &o->checkpoint_interval_s) ? "" : "must be in [0, 3600] s";
       }},
      {"--soil-cache-tiles", "N", "soil state tiles kept in memory (default 256)",
       CountInto([](vtim::ServerOptions* o, long n) { o->engine.soil_cache_tiles = uint32_t(n); })},
      {"--device-soil-tiles", "N", "cuda: soil tiles kept on the GPU (default 0: twice --soil-cache-tiles)",
       CountInto([](vtim::ServerOptions* o, long n) { o->engine.device_soil_tiles = uint32_t(n); })},
      {"--step-threads", "N", "threads of a soil step (default 0: all cores)",
       CountInto([](vtim::ServerOptions* o, long n) { o->engine.step_threads = int(n); })},
      {"--batch-window-us", "N",
       "a batch of sessions' steps waits up to N us for more (default 0; steps arriving during a\n"
       "pass are batched into the next anyway)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         long n = 0;
         if (!IntegerIn(v, 0, 1000000, &n)) return "must be in [0, 1000000]";
         o->engine.batch_window_us = uint32_t(n);
         return "";
       }},
      {"--shared", nullptr,
       "one of several servers on one PostgreSQL terrain: each soil tile is written by the server that\n"
       "claimed it; a step needing another's tile is ABORTED naming it (docs/ARCHITECTURE.md)",
       [](const std::string&, vtim::ServerOptions* o) -> std::string {
         o->shared = true;
         return "";
       }},
      {"--advertise", "HOST:PORT", "--shared: the address others name to clients (default: the listening one)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         if (v.empty() || v.rfind(':') == std::string::npos) return "needs HOST:PORT";
         o->advertise = v;
         return "";
       }},
      {"--tile-idle-release", "S",
       "--shared: give back tiles no step wrote for S s, 0.1 to 3600 (default 5), written first",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         return NumberIn(v, 0.1, 3600, &o->tile_idle_release_s) ? "" : "must be in [0.1, 3600] s";
       }},
      {"--tls-cert", "FILE", "PEM certificate (chain) of the server: serve TLS",
       FileInto(&vtim::ServerOptions::tls_cert_path)},
      {"--tls-key", "FILE", "PEM private key of that certificate, unencrypted",
       FileInto(&vtim::ServerOptions::tls_key_path)},
      {"--tls-client-ca", "FILE", "PEM CA certificates: clients must present a certificate they signed",
       FileInto(&vtim::ServerOptions::tls_client_ca_path)},
      {"--tokens", "FILE",
       "lines 'read TOKEN' or 'write TOKEN': every call needs 'authorization: Bearer TOKEN' with the\n"
       "method's role (needs TLS)",
       FileInto(&vtim::ServerOptions::tokens_path)},
      {"--max-sessions", "N", "open sessions at most, 1 to 65536 (default 256)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         long n = 0;
         if (!IntegerIn(v, 1, 65536, &n)) return "must be in [1, 65536]";
         o->max_sessions = uint32_t(n);
         return "";
       }},
      {"--max-inflight-steps", "N",
       "steps running or waiting at most, 1 to 4096; more are refused at once (default 64)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         long n = 0;
         if (!IntegerIn(v, 1, 4096, &n)) return "must be in [1, 4096]";
         o->max_inflight_steps = uint32_t(n);
         return "";
       }},
      {"--shutdown-grace", "S", "seconds a shutdown waits for calls in progress, 0 to 600 (default 5)",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         return NumberIn(v, 0, 600, &o->shutdown_grace_s) ? "" : "must be in [0, 600] s";
       }},
      {"--memory-budget-mb", "N",
       "MiB for the caches, open sessions and a step's soil regions, 16 to 1073741824 (default: half the "
       "machine's memory); what would pass it is refused",
       [](const std::string& v, vtim::ServerOptions* o) -> std::string {
         long n = 0;
         if (!IntegerIn(v, 16, 1l << 30, &n)) return "must be in [16, 1073741824] MiB";
         o->engine.memory_budget_bytes = uint64_t(n) << 20;
         return "";
       }},
  };
  return rows;
}

}  // namespace

int main(int argc, char** argv) {
  std::unique_ptr<CLI::App> app = vtim::cli::NewApp(
      "vtim-server",
      "vtim-server: serves one terrain database over gRPC. Prints \"listening on HOST:PORT\" once it\n"
      "serves; SIGINT or SIGTERM shut it down cleanly.",
      "Exit status: 0 shut down by a signal, 1 could not start, 2 a bad command line.");
  for (const OptionRow& row : Rows()) {
    if (row.value) {
      app->add_option(row.name, row.help)->type_name(row.value);
    } else {
      app->add_flag(row.name, row.help);
    }
  }
  if (const int exit = vtim::cli::Parse(app.get(), argc, argv); exit >= 0) return exit;
  vtim::ServerOptions options;
  const std::map<std::string, std::string> given = vtim::cli::GivenOptions(*app);
  for (const OptionRow& row : Rows()) {
    auto it = given.find(row.name + 2);
    if (it == given.end()) continue;
    if (const std::string error = row.apply(it->second, &options); !error.empty()) {
      std::cerr << "vtim-server: " << row.name << " " << error << "\n(vtim-server --help lists the options)\n";
      return vtim::cli::kUsageError;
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
