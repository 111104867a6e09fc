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
