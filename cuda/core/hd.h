#pragma once
// One kernel, two backends: device code is written once as plain C++ functions
// and functors marked ARSIM_HD. Under nvcc they become __host__ __device__ and
// run on the GPU; under the host compiler the macro vanishes and Thrust's OpenMP
// backend runs the very same code on the CPU threads.
#if defined(__CUDACC__)
#define ARSIM_HD __host__ __device__
#define ARSIM_DEVICE_LAMBDA __host__ __device__
#else
#define ARSIM_HD
#define ARSIM_DEVICE_LAMBDA
#endif

// For the small functions of per-element loops, which the host compiler's
// heuristics otherwise leave as calls once their callers grow (a call per
// voxel costs a fusion frame tens of milliseconds on the CPU).
#if defined(__CUDACC__)
#define ARSIM_INLINE __forceinline__
#else
#define ARSIM_INLINE inline __attribute__((always_inline))
#endif

#if defined(__CUDACC__) && !defined(ARSIM_BACKEND_CPU)
#define ARSIM_BACKEND_CUDA 1
#endif
