// Helpers of the CUDA backend's host code (internal to cache/cuda): a CUDA error as a
// Status, device buffers kept between calls, pinned staging, and packing many arrays
// into one copy.
#pragma once

#include <cuda_runtime.h>

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim {

inline Status CudaError(cudaError_t e, const char* what) {
  return Status::Internal(std::string(what) + ": " + cudaGetErrorString(e));
}

#define VTIM_CUDA_OK(expr, what)                         \
  do {                                                   \
    cudaError_t vtim_e_ = (expr);                        \
    if (vtim_e_ != cudaSuccess) return CudaError(vtim_e_, what); \
  } while (0)

// Per thread: device buffers grown as needed and kept between steps (a cudaMalloc
// costs more than a small step), a stream and its events.
struct Workspace {
  cudaStream_t stream = nullptr;
  cudaEvent_t ev[4] = {};
  struct Buffer {
    void* p = nullptr;
    size_t bytes = 0;
  };
  Buffer buffers[24];
  ~Workspace() {
    for (Buffer& b : buffers) cudaFree(b.p);
    for (cudaEvent_t e : ev) {
      if (e) cudaEventDestroy(e);
    }
    if (stream) cudaStreamDestroy(stream);
  }
  Status Init() {
    if (stream) return Status::Ok();
    VTIM_CUDA_OK(cudaStreamCreateWithFlags(&stream, cudaStreamNonBlocking), "cudaStreamCreate");
    for (cudaEvent_t& e : ev) VTIM_CUDA_OK(cudaEventCreate(&e), "cudaEventCreate");
    return Status::Ok();
  }
  // Buffer `slot` with room for `count` T, grown by a quarter beyond the need.
  template <typename T>
  Status Get(int slot, T** out, size_t count) {
    Buffer& b = buffers[slot];
    const size_t need = std::max<size_t>(1, count) * sizeof(T);
    if (b.bytes < need) {
      cudaFree(b.p);
      b.p = nullptr;
      b.bytes = 0;
      const cudaError_t e = cudaMalloc(&b.p, need + need / 4);
      if (e != cudaSuccess) {
        cudaGetLastError();  // not sticky: a later launch must not report it
        b.p = nullptr;
        return CudaError(e, "cudaMalloc");
      }
      b.bytes = need + need / 4;
    }
    *out = static_cast<T*>(b.p);
    return Status::Ok();
  }
};

// Pinned host memory, grown as needed (a step's inputs are packed into it and sent
// in one copy; its small results come back into it).
struct PinnedBuffer {
  void* p = nullptr;
  size_t bytes = 0;
  ~PinnedBuffer() { cudaFreeHost(p); }
  Status Reserve(size_t need) {
    if (bytes >= need) return Status::Ok();
    cudaFreeHost(p);
    p = nullptr;
    bytes = 0;
    VTIM_CUDA_OK(cudaMallocHost(&p, need + need / 4), "cudaMallocHost");
    bytes = need + need / 4;
    return Status::Ok();
  }
};

// Packs arrays one after another at 16-byte boundaries; the same offsets address the
// device copy.
class Packer {
 public:
  template <typename T>
  size_t Add(const T* data, size_t count) {
    const size_t at = (size_ + 15) & ~size_t(15);
    pieces_.push_back(Piece{at, static_cast<const void*>(data), count * sizeof(T)});
    size_ = at + count * sizeof(T);
    return at;
  }
  // Room for count T's, written by the caller into the packed buffer at the offset
  // returned (CopyTo leaves it as it is).
  template <typename T>
  size_t Reserve(size_t count) {
    const size_t at = (size_ + 15) & ~size_t(15);
    size_ = at + count * sizeof(T);
    return at;
  }
  size_t size() const { return std::max<size_t>(size_, 16); }
  void CopyTo(char* out) const {
    for (const Piece& p : pieces_) {
      if (p.bytes) std::memcpy(out + p.at, p.data, p.bytes);
    }
  }

 private:
  struct Piece {
    size_t at;
    const void* data;
    size_t bytes;
  };
  std::vector<Piece> pieces_;
  size_t size_ = 0;
};

}  // namespace vtim
