// The element loop's batch kernel, chosen at run time: four elements per call in one AVX
// register per quantity where the CPU has AVX, even in a build for the default x86-64 target
// (SSE2, two per call). The wide kernel is one function compiled for AVX (target attribute),
// with the lane code inlined into it (flatten), so nothing else in the binary needs AVX and
// the engine's types keep their layout; without FMA either width gives every lane
// BeamComputeKinematics' result bit for bit (tests/engine/beam_batch_test.cpp).
// GCC notes that the lane helpers it instantiates here for four lanes would pass them in
// memory if called from code without AVX: they are not (flatten inlines every one of them
// into AvxWidth; its disassembly calls only libm's sqrt and atan2).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#include "rubble/engine/beam_batch.hpp"

namespace rubble {
namespace {

void DefaultWidth(const BeamParams* const* p, const Vec3* x, const Quat* q, const Vec3* v,
                  const Vec3* w, BeamKinematics* k) {
  BeamComputeKinematicsLanes<kBeamBatch>(p, x, q, v, w, k);
}
bool DefaultWidthLoads(const BeamParams* const* p, const BeamLaneLaws* laws, const Vec3* x,
                       const Quat* q, const Vec3* v, const Vec3* w, BeamKinematics* k,
                       double* power) {
  return BeamLoadsLanes<kBeamBatch>(p, laws, x, q, v, w, k, power);
}

// GCC only (simd.hpp, RUBBLE_SIMD_AVX_DISPATCH).
#if RUBBLE_SIMD_AVX_DISPATCH
__attribute__((target("avx"), flatten)) void AvxWidth(const BeamParams* const* p, const Vec3* x,
                                                      const Quat* q, const Vec3* v, const Vec3* w,
                                                      BeamKinematics* k) {
  BeamComputeKinematicsLanes<4>(p, x, q, v, w, k);
}
__attribute__((target("avx"), flatten)) bool AvxWidthLoads(const BeamParams* const* p,
                                                           const BeamLaneLaws* laws, const Vec3* x,
                                                           const Quat* q, const Vec3* v,
                                                           const Vec3* w, BeamKinematics* k,
                                                           double* power) {
  return BeamLoadsLanes<4>(p, laws, x, q, v, w, k, power);
}
#endif

}  // namespace

BeamBatchChoice BeamBatchKernelOfWidth(int width) {
#if RUBBLE_SIMD_AVX_DISPATCH
  if (width == 4 && simd::CpuHasAvx()) return {4, AvxWidth, AvxWidthLoads};
#endif
  if (width == kBeamBatch) return {kBeamBatch, DefaultWidth, DefaultWidthLoads};
  return {0, nullptr};  // this build or CPU has no kernel of that width
}

BeamBatchChoice BeamBatchKernel() {
  static const BeamBatchChoice choice = [] {
    const BeamBatchChoice wide = BeamBatchKernelOfWidth(4);
    return wide.fn != nullptr ? wide : BeamBatchKernelOfWidth(kBeamBatch);
  }();
  return choice;
}

}  // namespace rubble
