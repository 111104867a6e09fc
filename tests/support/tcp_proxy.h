// A loopback TCP proxy for tests: it forwards every connection to a real server's port
// and can drop them all (Cut) to show what a client does when the network fails under
// it (gRPC answers UNAVAILABLE), then take connections again (Restore) on the same
// port. One thread, poll(2); bytes pass unchanged.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace vtim::testing {

class TcpProxy {
 public:
  // Forwards 127.0.0.1:port() to 127.0.0.1:target_port. port() is 0 if it could not listen.
  explicit TcpProxy(int target_port) : target_port_(target_port) {
    if (!Listen()) return;
    thread_ = std::thread([this] { Run(); });
  }
  ~TcpProxy() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    std::lock_guard<std::mutex> lock(mu_);
    CloseAll();
    if (listen_fd_ >= 0) close(listen_fd_);
  }
  TcpProxy(const TcpProxy&) = delete;
  TcpProxy& operator=(const TcpProxy&) = delete;

  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

  // Closes every connection and stops listening: a connect is refused until Restore.
  void Cut() {
    std::lock_guard<std::mutex> lock(mu_);
    CloseAll();
    if (listen_fd_ >= 0) close(listen_fd_);
    listen_fd_ = -1;
  }
  // Listens on the same port again.
  bool Restore() {
    std::lock_guard<std::mutex> lock(mu_);
    return Listen();
  }
  // Connections accepted so far.
  int accepted() const { return accepted_; }

 private:
  struct Pair {
    int client, server;
  };

  bool Listen() {
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(uint16_t(port_));
    if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0 || listen(fd, 16) != 0) {
      close(fd);
      return false;
    }
    socklen_t len = sizeof(a);
    getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    listen_fd_ = fd;
    return true;
  }
  void CloseAll() {
    for (const Pair& p : pairs_) close(p.client), close(p.server);
    pairs_.clear();
  }
  int ConnectTarget() const {
    int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = htons(uint16_t(target_port_));
    if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
      close(fd);
      return -1;
    }
    return fd;
  }
  // Moves what is readable on `from` to `to`; false when either side is done.
  static bool Forward(int from, int to) {
    char buf[16384];
    ssize_t n = read(from, buf, sizeof(buf));
    if (n <= 0) return false;
    for (ssize_t off = 0; off < n;) {
      ssize_t w = write(to, buf + off, size_t(n - off));
      if (w <= 0) return false;
      off += w;
    }
    return true;
  }
  void Run() {
    while (!stop_) {
      std::lock_guard<std::mutex> lock(mu_);
      std::vector<pollfd> fds;
      if (listen_fd_ >= 0) fds.push_back({listen_fd_, POLLIN, 0});
      for (const Pair& p : pairs_) fds.push_back({p.client, POLLIN, 0}), fds.push_back({p.server, POLLIN, 0});
      if (poll(fds.data(), fds.size(), 10) <= 0) continue;
      size_t i = 0;
      if (listen_fd_ >= 0) {
        if (fds[0].revents & POLLIN) {
          int c = accept(listen_fd_, nullptr, nullptr);
          int s = c >= 0 ? ConnectTarget() : -1;
          if (s >= 0) {
            pairs_.push_back({c, s});
            ++accepted_;
          } else if (c >= 0) {
            close(c);
          }
        }
        i = 1;
      }
      std::vector<Pair> kept;
      const size_t polled = (fds.size() - i) / 2;  // pairs_ grew by the one just accepted
      for (size_t k = 0; k < polled; ++k) {
        const Pair& p = pairs_[k];
        const pollfd& pc = fds[i + 2 * k];
        const pollfd& ps = fds[i + 2 * k + 1];
        bool ok = true;
        if (pc.revents & (POLLIN | POLLHUP | POLLERR)) ok = Forward(p.client, p.server);
        if (ok && (ps.revents & (POLLIN | POLLHUP | POLLERR))) ok = Forward(p.server, p.client);
        if (ok) {
          kept.push_back(p);
        } else {
          close(p.client), close(p.server);
        }
      }
      // Connections accepted during this pass were not polled yet.
      for (size_t k = polled; k < pairs_.size(); ++k) kept.push_back(pairs_[k]);
      pairs_ = std::move(kept);
    }
  }

  const int target_port_;
  int port_ = 0;
  int listen_fd_ = -1;
  std::vector<Pair> pairs_;
  std::mutex mu_;
  std::atomic<bool> stop_{false};
  std::atomic<int> accepted_{0};
  std::thread thread_;
};

}  // namespace vtim::testing
