#include "vtim/cache/step_trace.h"

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <mutex>

namespace vtim {
namespace {

bool FromEnvironment() {
  const char* v = std::getenv("VTIM_STEP_TRACE");
  return v && *v && std::strcmp(v, "0") != 0;
}

std::atomic<bool> g_on{FromEnvironment()};

struct Span {
  const char* name;
  double seconds;
  uint64_t count;
};

std::mutex g_mu;
std::vector<Span> g_spans;  // GUARDED_BY(g_mu); a few dozen names

}  // namespace

bool StepTraceOn() { return g_on.load(std::memory_order_relaxed); }
void SetStepTrace(bool on) { g_on.store(on, std::memory_order_relaxed); }

void AddStepTrace(const char* name, double seconds) {
  std::lock_guard<std::mutex> lock(g_mu);
  for (Span& s : g_spans) {
    if (s.name == name || std::strcmp(s.name, name) == 0) {
      s.seconds += seconds;
      ++s.count;
      return;
    }
  }
  g_spans.push_back(Span{name, seconds, 1});
}

std::vector<StepTraceEntry> StepTraceSnapshot() {
  std::lock_guard<std::mutex> lock(g_mu);
  std::vector<StepTraceEntry> out;
  out.reserve(g_spans.size());
  for (const Span& s : g_spans) out.push_back(StepTraceEntry{s.name, s.seconds, s.count});
  return out;
}

void ResetStepTrace() {
  std::lock_guard<std::mutex> lock(g_mu);
  g_spans.clear();
}

}  // namespace vtim
