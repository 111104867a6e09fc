// The tire contacts of a step's wheels on the GPU (Eqs. 1-2 and the contacts' Janosi
// shear): every candidate element of every wheel a thread, from the same host/device
// functions as the CPU's TireContacts (tire.h). Host API without CUDA types.
// Thread safety: one call at a time (the engine's step lock).
#pragma once

#include <memory>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/tire.h"

namespace vtim {

class DeviceTires {
 public:
  static StatusOr<std::unique_ptr<DeviceTires>> Create();
  ~DeviceTires();
  DeviceTires(const DeviceTires&) = delete;
  DeviceTires& operator=(const DeviceTires&) = delete;

  // out[w][k]: TireContacts' contact of jobs[w]'s candidate k. The inputs go over in
  // one copy, two kernels run (this step's element lengths, then the contacts), and
  // the contacts come back in one copy.
  Status Contacts(const std::vector<TireContactJob>& jobs, float dt, std::vector<std::vector<ElementContact>>* out);

 private:
  DeviceTires() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtim
