// Real processes for tests: vtim-server on a free loopback port (its port read from
// the "listening on" line it prints), and command-line tools run to completion with
// their output captured. POSIX only. Not thread-safe; one test owns each object.
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace vtim::testing {

// Runs `argv` (argv[0] the binary) with stdout and stderr sent to files in `dir`.
class ChildProcess {
 public:
  ChildProcess(const std::vector<std::string>& argv, const std::string& dir, const std::string& tag)
      : out_file_(dir + "/" + tag + ".out"), err_file_(dir + "/" + tag + ".err") {
    pid_ = fork();
    if (pid_ == 0) {
      std::FILE* out = std::freopen(out_file_.c_str(), "w", stdout);
      std::FILE* err = std::freopen(err_file_.c_str(), "w", stderr);
      if (!out || !err) _exit(126);
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~ChildProcess() {
    if (pid_ > 0 && !waited_) {
      kill(pid_, SIGKILL);
      Wait();
    }
  }
  // The exit status (-1 when killed by a signal).
  int Wait() {
    if (waited_) return status_;
    int status = 0;
    waitpid(pid_, &status, 0);
    waited_ = true;
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return status_;
  }
  bool Running() {
    if (waited_) return false;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == 0) return true;
    waited_ = true;
    status_ = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return false;
  }
  std::string Stdout() const { return Read(out_file_); }
  std::string Stderr() const { return Read(err_file_); }

 private:
  static std::string Read(const std::string& file) {
    std::ifstream in(file);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  std::string out_file_, err_file_;
  pid_t pid_ = -1;
  bool waited_ = false;
  int status_ = -1;
};

// vtim-server as its own process on 127.0.0.1:0; address() is empty if it did not start.
class ServerProcess {
 public:
  ServerProcess(const std::string& binary, const std::vector<std::string>& extra_args) {
    int out[2];
    if (pipe(out) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], STDOUT_FILENO);
      close(out[0]);
      std::vector<std::string> argv{binary, "--listen", "127.0.0.1:0"};
      argv.insert(argv.end(), extra_args.begin(), extra_args.end());
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
    close(out[1]);
    std::FILE* f = fdopen(out[0], "r");
    char line[512];
    while (f && std::fgets(line, sizeof(line), f)) {
      const std::string s(line);
      const size_t at = s.find("listening on ");
      if (at != std::string::npos) {
        address_ = s.substr(at + 13);
        while (!address_.empty() && (address_.back() == '\n' || address_.back() == '\r')) address_.pop_back();
        break;
      }
    }
    out_ = f;  // kept open so that the server's later lines do not hit a closed pipe
  }
  ~ServerProcess() { Stop(SIGTERM); }
  const std::string& address() const { return address_; }
  // Sends the signal and returns the exit status (-1 unless it exited).
  int Stop(int signal) {
    if (pid_ <= 0) return -1;
    kill(pid_, signal);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    if (out_) std::fclose(out_);
    out_ = nullptr;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

 private:
  pid_t pid_ = -1;
  std::FILE* out_ = nullptr;
  std::string address_;
};

}  // namespace vtim::testing
