// Progress: a one-line progress bar on standard error for work that takes more than
// a moment. Silent for the first half second, so quick imports print nothing.
// Not synchronised: one thread reports.
#pragma once

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>

namespace vtim::tools {

class Progress {
 public:
  Progress(std::string label, size_t total) : label_(std::move(label)), total_(total ? total : 1) {}
  ~Progress() { Finish(); }

  void Update(size_t done) {
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    if (elapsed < 0.5) return;
    const int percent = int(100.0 * double(done) / double(total_));
    if (percent == last_percent_) return;
    last_percent_ = percent;
    shown_ = true;
    const int width = 30, filled = percent * width / 100;
    std::fprintf(stderr, "\r%s [%s%s] %3d%%", label_.c_str(), std::string(size_t(filled), '#').c_str(),
                 std::string(size_t(width - filled), ' ').c_str(), percent);
    std::fflush(stderr);
  }
  void Finish() {
    if (shown_ && !finished_) {
      Update(total_);
      std::fprintf(stderr, "\n");
    }
    finished_ = true;
  }

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  size_t total_;
  Clock::time_point start_ = Clock::now();
  int last_percent_ = -1;
  bool shown_ = false, finished_ = false;
};

}  // namespace vtim::tools
