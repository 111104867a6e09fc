// PgServer: a real PostgreSQL server for the tests, started by the test process
// itself: initdb (once per machine, into a template folder that later processes copy),
// then postgres on a Unix socket in a fresh temporary folder, no TCP port. PostgreSQL
// refuses to run as root, so under root (CI, the development machine) the server runs
// as `nobody` (runuser), in folders that user owns. The server stops, and its folder
// goes, when the test process ends, however it ends (a watchdog shell waits on it).
//
// Where PostgreSQL is not installed, Get() returns nullptr with the reason; tests then
// GTEST_SKIP with it (VTIM_REQUIRE_POSTGRES), or fail where VTIM_PG_REQUIRED=1. Not thread-safe: tests call it from
// their main thread. Set VTIM_PG_BIN to the folder of initdb/pg_ctl to pick one.
// The server runs with fsync off (tests do not test PostgreSQL's durability) unless
// VTIM_PG_FSYNC=on (benchmarks of durable commits).
#pragma once

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>

namespace vtim::testing {

class PgServer {
 public:
  // The process's server, started on first use; nullptr with *why where none can run.
  static PgServer* Get(std::string* why) {
    static std::string failure;
    static std::unique_ptr<PgServer> server = Start(&failure);
    if (!server && why) *why = failure;
    return server.get();
  }

  ~PgServer() {
    if (getpid() != owner_) return;  // a forked child leaves the server to its parent
    Shell(AsServerUser(Quote(bin_ + "/pg_ctl") + " -D " + Quote(dir_ + "/data") + " -m immediate stop") +
          " >/dev/null 2>&1");
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  // A URI naming a database that does not exist yet, unique in this process; a store
  // opened with create_if_missing makes it.
  std::string NewDatabaseUri(const std::string& hint = "t") {
    static std::atomic<int> counter{0};
    return UriFor(hint + "_" + std::to_string(getpid()) + "_" + std::to_string(++counter));
  }
  std::string UriFor(const std::string& database) const {
    return "postgresql://vtim@/" + database + "?host=" + dir_;
  }
  const std::string& socket_dir() const { return dir_; }
  // VTIM_PG_REQUIRED=1: a test that finds no PostgreSQL fails rather than skips.
  static bool Required() {
    const char* env = std::getenv("VTIM_PG_REQUIRED");
    return env && std::string(env) == "1";
  }
  const std::string& bin() const { return bin_; }

  // Runs `sql` through psql on `uri`; its unaligned, tuples-only output without the
  // final newline ("" on failure, *ok false).
  std::string Query(const std::string& uri, const std::string& sql, bool* ok = nullptr) const {
    const std::string cmd = Quote(bin_ + "/psql") + " -X -A -t -q -v ON_ERROR_STOP=1 -d " + Quote(uri) + " -c " +
                            Quote(sql) + " 2>/dev/null";
    std::string out;
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return "";
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    const int rc = pclose(p);
    if (ok) *ok = rc == 0;
    while (!out.empty() && out.back() == '\n') out.pop_back();
    return out;
  }

 private:
  PgServer() = default;

  static std::string Quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
  }
  static int Shell(const std::string& cmd) { return std::system(cmd.c_str()); }
  static bool Root() { return geteuid() == 0; }
  static std::string AsServerUser(const std::string& cmd) {
    return Root() ? "runuser -u nobody -- sh -c " + Quote(cmd) : cmd;
  }

  static std::string FindBin() {
    if (const char* env = std::getenv("VTIM_PG_BIN"); env && *env) return env;
    std::string best;
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator("/usr/lib/postgresql", ec)) {
      const std::string bin = e.path().string() + "/bin";
      if (std::filesystem::exists(bin + "/initdb") && std::filesystem::exists(bin + "/pg_ctl") && bin > best) {
        best = bin;
      }
    }
    return best;
  }

  static std::unique_ptr<PgServer> Start(std::string* why) {
    const std::string bin = FindBin();
    if (bin.empty() || !std::filesystem::exists(bin + "/psql")) {
      *why = "PostgreSQL is not installed (no /usr/lib/postgresql/*/bin/initdb; apt-get install postgresql, "
             "or set VTIM_PG_BIN)";
      return nullptr;
    }
    if (Root() && Shell("command -v runuser >/dev/null 2>&1") != 0) {
      *why = "running as root without runuser: PostgreSQL refuses to run as root";
      return nullptr;
    }
    const std::string tmp = std::filesystem::temp_directory_path().string();
    // One initdb per machine and PostgreSQL: later test processes copy its folder.
    std::string tag = bin;
    for (char& c : tag) {
      if (c == '/') c = '_';
    }
    const std::string templ = tmp + "/vtim-pg-template-" + std::to_string(geteuid()) + tag;
    if (!std::filesystem::exists(templ + "/PG_VERSION")) {
      std::string pattern = tmp + "/vtim-pg-init-XXXXXX";
      if (!::mkdtemp(pattern.data())) {
        *why = "cannot make a temporary folder in " + tmp;
        return nullptr;
      }
      const std::string init = pattern;
      if (Root()) Shell("chown nobody " + Quote(init));
      const int rc = Shell(AsServerUser(Quote(bin + "/initdb") + " -D " + Quote(init + "/data") +
                                        " -U vtim --auth=trust -E UTF8 --locale=C --no-sync --no-instructions") +
                           " >" + Quote(init + "/initdb.log") + " 2>&1");
      if (rc != 0) {
        *why = "initdb failed; see " + init + "/initdb.log";
        return nullptr;
      }
      std::error_code ec;
      std::filesystem::rename(init + "/data", templ, ec);  // another process may have won: fine
      std::filesystem::remove_all(init, ec);
      if (!std::filesystem::exists(templ + "/PG_VERSION")) {
        *why = "initdb made no " + templ;
        return nullptr;
      }
    }
    std::string pattern = tmp + "/vtim-pg-XXXXXX";
    if (!::mkdtemp(pattern.data())) {
      *why = "cannot make a temporary folder in " + tmp;
      return nullptr;
    }
    std::unique_ptr<PgServer> s(new PgServer());
    s->bin_ = bin;
    s->dir_ = pattern;
    s->owner_ = getpid();
    const std::string data = s->dir_ + "/data";
    std::string copy = "cp -a " + Quote(templ) + " " + Quote(data) + " && chmod 700 " + Quote(data);
    if (Root()) copy += " && chown -R nobody " + Quote(s->dir_);
    if (Shell(copy) != 0) {
      *why = "cannot copy " + templ + " to " + data;
      return nullptr;
    }
    const char* fsync = std::getenv("VTIM_PG_FSYNC");
    const std::string options = "-k " + s->dir_ + " -c listen_addresses= -c fsync=" +
                                (fsync && std::string(fsync) == "on" ? "on" : "off") +
                                " -c shared_buffers=16MB -c max_connections=40";
    const int rc = Shell(AsServerUser(Quote(bin + "/pg_ctl") + " -D " + Quote(data) + " -l " +
                                      Quote(s->dir_ + "/server.log") + " -o " + Quote(options) + " -w -t 60 start") +
                         " >/dev/null 2>&1");
    if (rc != 0) {
      *why = "pg_ctl start failed; see " + s->dir_ + "/server.log";
      s->owner_ = 0;  // leave the folder for the reader of the log
      return nullptr;
    }
    // Should this process die without running destructors, the watchdog stops the server.
    Shell("(while kill -0 " + std::to_string(getpid()) + " 2>/dev/null; do sleep 1; done; " +
          AsServerUser(Quote(bin + "/pg_ctl") + " -D " + Quote(data) + " -m immediate stop") + "; rm -rf " +
          Quote(s->dir_) + ") >/dev/null 2>&1 </dev/null &");
    return s;
  }

  std::string bin_, dir_;
  pid_t owner_ = 0;
};

}  // namespace vtim::testing

// Skips the test, with the reason, where no PostgreSQL server can run here; fails it
// instead where VTIM_PG_REQUIRED=1 (tools/test.sh, so that CI runs the PostgreSQL
// tests rather than skipping them unseen). In a void function (a test body or SetUp).
#define VTIM_NO_POSTGRES(why)                                                                     \
  do {                                                                                            \
    if (::vtim::testing::PgServer::Required()) {                                                  \
      GTEST_FAIL() << "PostgreSQL: " << (why) << " (VTIM_PG_REQUIRED=1: the test may not skip)"; \
    }                                                                                             \
    GTEST_SKIP() << "PostgreSQL: " << (why);                                                      \
  } while (0)
#define VTIM_REQUIRE_POSTGRES(server_var)                                                     \
  std::string server_var##_why;                                                               \
  ::vtim::testing::PgServer* server_var = ::vtim::testing::PgServer::Get(&server_var##_why); \
  if (!server_var) VTIM_NO_POSTGRES(server_var##_why)
