// ServerProcess: the real vtim-server binary as a child process, for tests that kill
// it, restart it, limit its files or run it as another user. Its stdout and stderr
// are read by a thread into log(); the constructor returns once it printed
// "listening on HOST:PORT" (address() is then set) or exited.
//
// Thread safety: log() and WaitForLog() may be called from any thread; the other
// methods from the test's thread. Everything the child does between fork and exec
// is async-signal-safe (argv is built before the fork).
#pragma once

#include <fcntl.h>
#include <grp.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace vtim::testing {

struct ServerProcessOptions {
  std::vector<std::string> args;    // after --db FILE --listen ADDRESS --shutdown-grace 1
  std::string listen = "127.0.0.1:0";
  rlim_t file_size_limit = RLIM_INFINITY;  // RLIMIT_FSIZE soft limit of the child, bytes
  uid_t uid = 0;                    // run as this user and group when not 0 (the test is root)
  gid_t gid = 0;
};

class ServerProcess {
 public:
  ServerProcess(const std::string& binary, const std::string& db, const ServerProcessOptions& o = {}) {
    // A connected client holds a clean stop for up to the grace period (gRPC waits for
    // it to go away); tests keep their channels, so 1 s instead of the 5 s default.
    std::vector<std::string> argv_s = {binary, "--db", db, "--listen", o.listen, "--shutdown-grace", "1"};
    argv_s.insert(argv_s.end(), o.args.begin(), o.args.end());
    std::vector<char*> argv;
    for (std::string& a : argv_s) argv.push_back(a.data());
    argv.push_back(nullptr);
    int out[2];
    if (pipe2(out, O_CLOEXEC) != 0) return;
    pid_ = fork();
    if (pid_ < 0) {
      close(out[0]);
      close(out[1]);
      return;
    }
    if (pid_ == 0) {
      dup2(out[1], STDOUT_FILENO);
      dup2(out[1], STDERR_FILENO);
      close(out[0]);
      close(out[1]);
      if (o.file_size_limit != RLIM_INFINITY) {
        const rlimit limit{o.file_size_limit, RLIM_INFINITY};
        setrlimit(RLIMIT_FSIZE, &limit);
      }
      if (o.uid != 0) {
        if (setgroups(0, nullptr) != 0 || setgid(o.gid) != 0 || setuid(o.uid) != 0) _exit(126);
      }
      execv(argv[0], argv.data());
      _exit(127);
    }
    close(out[1]);
    fd_ = out[0];
    reader_ = std::thread([this] { Read(); });
    std::string line = WaitForLog("listening on ", std::chrono::seconds(20));
    const size_t at = line.find("listening on ");
    if (at != std::string::npos) {
      address_ = line.substr(at + 13);
      address_ = address_.substr(0, address_.find('\n'));
    }
  }
  ~ServerProcess() {
    Kill();
    if (reader_.joinable()) reader_.join();
    if (fd_ >= 0) close(fd_);
  }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  pid_t pid() const { return pid_; }
  const std::string& address() const { return address_; }  // empty when it did not start
  bool running() const { return pid_ > 0; }

  // Sends the signal, waits for the exit and returns the exit status (-1 unless it
  // exited; 128 + the signal when a signal ended it).
  int Stop(int signal) {
    if (pid_ <= 0) return -1;
    kill(pid_, signal);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    if (reader_.joinable()) reader_.join();  // the pipe closes with the process
    if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  void Kill() { Stop(SIGKILL); }
  // Waits for the process to exit by itself; its status as Stop() gives it.
  int WaitExit() {
    if (pid_ <= 0) return -1;
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    if (reader_.joinable()) reader_.join();
    if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  std::string log() const {
    std::lock_guard<std::mutex> lock(mu_);
    return log_;
  }
  // The first line of the log from `from` on that contains `words`, waiting up to
  // `timeout` for it; empty when none came.
  std::string WaitForLog(const std::string& words, std::chrono::milliseconds timeout, size_t from = 0) {
    std::unique_lock<std::mutex> lock(mu_);
    std::string found;
    cv_.wait_for(lock, timeout, [&] {
      const size_t at = log_.find(words, from);
      if (at != std::string::npos) {
        const size_t begin = log_.rfind('\n', at);
        const size_t start = begin == std::string::npos ? 0 : begin + 1;
        const size_t end = log_.find('\n', at);
        if (end == std::string::npos) return false;  // the line is not complete yet
        found = log_.substr(start, end - start + 1);
        return true;
      }
      return closed_;
    });
    return found;
  }
  size_t log_size() const {
    std::lock_guard<std::mutex> lock(mu_);
    return log_.size();
  }

 private:
  void Read() {
    char buffer[4096];
    while (true) {
      const ssize_t n = read(fd_, buffer, sizeof(buffer));
      if (n <= 0) break;
      std::lock_guard<std::mutex> lock(mu_);
      log_.append(buffer, size_t(n));
      cv_.notify_all();
    }
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
    cv_.notify_all();
  }

  pid_t pid_ = -1;
  int fd_ = -1;
  std::string address_;
  std::thread reader_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::string log_;      // GUARDED_BY(mu_)
  bool closed_ = false;  // GUARDED_BY(mu_)
};

}  // namespace vtim::testing
