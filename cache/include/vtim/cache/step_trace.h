// Where a step's time goes, finer than StepPhaseTimes: spans named by string
// literals ("surface.candidates"), summed per name over every thread. For
// benchmarks and profiling on machines without a profiler (the GPU machine has no
// perf or nsys). Off unless the environment sets VTIM_STEP_TRACE=1 or a program
// calls SetStepTrace(true); a span that is off costs one relaxed load.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace vtim {

bool StepTraceOn();
void SetStepTrace(bool on);
// Adds `seconds` to the span `name` (a string literal: kept by pointer).
void AddStepTrace(const char* name, double seconds);

struct StepTraceEntry {
  std::string name;
  double seconds = 0;
  uint64_t count = 0;
};
// Every span so far, in the order each was first seen.
std::vector<StepTraceEntry> StepTraceSnapshot();
void ResetStepTrace();

// Times its scope (or up to End) into the span `name`.
class StepTraceSpan {
 public:
  explicit StepTraceSpan(const char* name) : name_(StepTraceOn() ? name : nullptr) {
    if (name_) t0_ = std::chrono::steady_clock::now();
  }
  ~StepTraceSpan() { End(); }
  StepTraceSpan(const StepTraceSpan&) = delete;
  StepTraceSpan& operator=(const StepTraceSpan&) = delete;
  void End() {
    if (!name_) return;
    AddStepTrace(name_, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count());
    name_ = nullptr;
  }

 private:
  const char* name_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace vtim
