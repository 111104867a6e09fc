// VTIM_HOSTDEV marks a function that runs both in a CPU loop and inside a CUDA kernel.
// Under a plain C++ compiler it expands to nothing. Code marked with it allocates
// nothing, throws nothing, calls nothing virtual and does no I/O.
#pragma once

#if defined(__CUDACC__)
#define VTIM_HOSTDEV __host__ __device__
#define VTIM_INLINE __forceinline__
#else
#define VTIM_HOSTDEV
#define VTIM_INLINE inline
#endif

namespace vtim {

// Float products and sums rounded one at a time on both sides: nvcc fuses a * b + c
// into one FMA (rounded once) where a host compiler without FMA rounds twice. Where
// host and device must take the same branch on a float comparison (the choice of
// load clusters), the operands are computed with these.
VTIM_HOSTDEV VTIM_INLINE float MulRn(float a, float b) {
#if defined(__CUDA_ARCH__)
  return __fmul_rn(a, b);
#else
  return a * b;
#endif
}
VTIM_HOSTDEV VTIM_INLINE float AddRn(float a, float b) {
#if defined(__CUDA_ARCH__)
  return __fadd_rn(a, b);
#else
  return a + b;
#endif
}

}  // namespace vtim
