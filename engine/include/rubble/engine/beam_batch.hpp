// The element kinematics of several elements at once, in the lanes of SIMD registers.
//
// BeamComputeKinematics is bound by the latency of one long dependent chain per element (three
// sqrt, four divisions, quaternion products, the log map), not by its operation count: the
// core cannot reach the next element's independent work while one element's chain is in
// flight. Evaluating kBeamBatch elements in the lanes of one set of registers runs that many
// chains for about the price of one (docs/PERFORMANCE.md, "Element kernel").
//
// The formulas and the order of every operation are those of BeamComputeKinematics, so each
// lane gives that function's result to round-off (bit for bit with the default x86-64 flags).
// The lanes take the common path only (Shepperd's trace pivot, end rotations below the
// series' bound, about 96 % of the elements of a standing frame); when one lane leaves it, all
// lanes of the batch are evaluated by BeamComputeKinematics.
#pragma once

#include <cstdint>

#include "rubble/engine/beam.hpp"
#include "rubble/engine/simd.hpp"

namespace rubble {

// Elements per BeamComputeKinematicsBatch call: 4 with AVX (one 256-bit register per
// quantity), 2 with SSE2, 1 without GCC vector extensions. Wider batches run out of registers.
// A build without AVX (the default x86-64 target) still runs batches of 4 on a CPU that has
// it: BeamBatchKernel() chooses at run time (beam_batch.cpp); kMaxBeamBatch bounds both.
#if RUBBLE_SIMD && defined(__AVX__)
inline constexpr int kBeamBatch = 4;
#elif RUBBLE_SIMD
inline constexpr int kBeamBatch = 2;
#else
inline constexpr int kBeamBatch = 1;
#endif
inline constexpr int kMaxBeamBatch = RUBBLE_SIMD ? 4 : 1;

#if RUBBLE_SIMD
namespace beam_simd {

// The lane arithmetic is simd.hpp's; W lanes of doubles.
using simd::All;
using simd::AxisY;
using simd::ConjMul;
using simd::Cross;
using simd::Dot;
using simd::Lane;
using simd::Mul;
using simd::NegateWhere;
using simd::Sqrt;

// RotationVectorFromScaledQuat's series branch; false when a lane needs the other branch.
template <class L>
inline bool RotationVector(const simd::Q4<L>& q, L inv_n2, simd::V3<L>& out) {
  const L v2 = (q.x * q.x + q.y * q.y) + q.z * q.z;
  const L s2 = v2 * inv_n2;
  if (!All(s2 < 2.5e-3)) return false;
  const L s4 = s2 * s2;
  const L lo = 2.0 + s2 * (1.0 / 3.0);
  const L hi = 3.0 / 20.0 + s2 * (5.0 / 56.0);
  const L f = NegateWhere(q.w < 0.0, (lo + s4 * (hi + s4 * (35.0 / 576.0))) * Sqrt(inv_n2));
  out = {f * q.x, f * q.y, f * q.z};
  return true;
}

// BeamComputeKinematics for *p[0 .. W), lane-wise; false (k untouched) when a lane leaves the
// common path. The elements need not be consecutive, and a lane may repeat another.
template <int W>
inline bool Kinematics(const BeamParams* const* pp, const Vec3* x, const Quat* q, const Vec3* v,
                       const Vec3* w, BeamKinematics* k) {
  using Lanes = simd::Pack<W>;
  using V3 = simd::V3<Lanes>;
  using Q4 = simd::Q4<Lanes>;
  struct Ref {  // p[i] reads as before: the element of lane i
    const BeamParams* const* pp;
    const BeamParams& operator[](int i) const { return *pp[i]; }
  } p{pp};
  auto gather3 = [](auto get) { return simd::Gather3<Lanes>(get); };
  auto gather_q = [](auto get) { return simd::GatherQ<Lanes>(get); };
  const V3 x0 = gather3([&](int i) -> const Vec3& { return x[p[i].n0]; });
  const V3 x1 = gather3([&](int i) -> const Vec3& { return x[p[i].n1]; });
  const Q4 q0 = gather_q([&](int i) -> const Quat& { return q[p[i].n0]; });
  const Q4 q1 = gather_q([&](int i) -> const Quat& { return q[p[i].n1]; });
  const Q4 b0 = gather_q([&](int i) -> const Quat& { return p[i].b0; });
  const Q4 b1 = gather_q([&](int i) -> const Quat& { return p[i].b1; });
  const V3 d = x1 - x0;
  const Lanes l2 = Dot(d, d);
  const Lanes length = Sqrt(l2);
  const Lanes inv_l2 = 1.0 / l2, inv_l = 1.0 / length;
  const V3 e1 = inv_l * d;
  const Q4 t0 = Mul(q0, b0), t1 = Mul(q1, b1);
  const V3 y = AxisY(t0) + AxisY(t1);
  const Lanes yd = Dot(y, d);
  const Lanes nu = Sqrt(Dot(y, y) - yd * yd * inv_l2);
  const V3 u = y - (yd * inv_l2) * d;
  const V3 g = Cross(e1, y);
  const V3 c0 = nu * e1;
  // ScaledFrameQuat(c0, u, g, nu), trace pivot.
  const Lanes tr = (c0.x + u.y) + g.z;
  if (!All(tr > 0.0)) return false;
  const Lanes t = nu + tr;
  const Q4 qe{t, u.z - g.y, g.x - c0.z, c0.y - u.x};
  const Lanes inv_n2 = 1.0 / (4.0 * nu * t);
  V3 theta0, theta1;
  if (!RotationVector(ConjMul(qe, t0), inv_n2, theta0) ||
      !RotationVector(ConjMul(qe, t1), inv_n2, theta1)) {
    return false;
  }
  const Lanes inv_nu = 1.0 / nu;
  const V3 e2 = inv_nu * u, e3 = inv_nu * g;
  Lanes l0;
  for (int i = 0; i < W; ++i) l0[i] = p[i].L0;
  const Lanes inv_l0 = 1.0 / l0;
  const Lanes strain = (length - l0) * inv_l0;
  const V3 v0 = gather3([&](int i) -> const Vec3& { return v[p[i].n0]; });
  const V3 v1 = gather3([&](int i) -> const Vec3& { return v[p[i].n1]; });
  const V3 w0 = gather3([&](int i) -> const Vec3& { return w[p[i].n0]; });
  const V3 w1 = gather3([&](int i) -> const Vec3& { return w[p[i].n1]; });
  const V3 dv = v1 - v0;
  const Lanes strain_rate = Dot(dv, e1) * inv_l0;
  const Lanes chord2 = Dot(dv, e3) * inv_l, chord3 = Dot(dv, e2) * inv_l;
  const Lanes twist_rate = Dot(w1 - w0, e1);
  const Lanes bend0 = Dot(w0, e2) + chord2, bend1 = Dot(w0, e3) - chord3;
  const Lanes bend2 = Dot(w1, e2) + chord2, bend3 = Dot(w1, e3) - chord3;
  for (int i = 0; i < W; ++i) {
    BeamKinematics& o = k[i];
    o.e1 = Lane(e1, i);
    o.e2 = Lane(e2, i);
    o.e3 = Lane(e3, i);
    o.L = length[i];
    o.strain = strain[i];
    o.theta0 = Lane(theta0, i);
    o.theta1 = Lane(theta1, i);
    o.strain_rate = strain_rate[i];
    o.twist_rate = twist_rate[i];
    o.bend_rate[0] = bend0[i];
    o.bend_rate[1] = bend1[i];
    o.bend_rate[2] = bend2[i];
    o.bend_rate[3] = bend3[i];
  }
  return true;
}

}  // namespace beam_simd
#endif  // RUBBLE_SIMD

// BeamComputeKinematics of the W elements *p[0 .. W) into k[0 .. W), in W SIMD lanes where the
// common path allows, else element by element; W = 2 or 4 (4 only where the code runs on AVX:
// from BeamBatchKernel() or in an AVX build).
template <int W>
inline void BeamComputeKinematicsLanes(const BeamParams* const* p, const Vec3* x, const Quat* q,
                                       const Vec3* v, const Vec3* w, BeamKinematics* k) {
#if RUBBLE_SIMD
  if (beam_simd::Kinematics<W>(p, x, q, v, w, k)) return;
#endif
  for (int i = 0; i < W; ++i) {
    const std::int32_t a = p[i]->n0, b = p[i]->n1;
    BeamComputeKinematics(*p[i], x[a], x[b], q[a], q[b], v[a], v[b], w[a], w[b], k[i]);
  }
}

// The batch kernel the element loop calls, chosen once at run time (beam_batch.cpp): `width`
// elements per call, 4 where the CPU has AVX (also in a default x86-64 build), else kBeamBatch.
// Every lane gives BeamComputeKinematics' result bit for bit at either width (no FMA in
// either), so the choice changes the speed, never the trajectory. RUBBLE_BEAM_BATCH=2 in the
// environment forces the narrow kernel (A/B benchmarks, tests).
using BeamBatchFn = void (*)(const BeamParams* const* p, const Vec3* x, const Quat* q,
                             const Vec3* v, const Vec3* w, BeamKinematics* k);
struct BeamBatchChoice {
  int width = kBeamBatch;
  BeamBatchFn fn = nullptr;
};
BeamBatchChoice BeamBatchKernel();
// The kernel of `width` elements per call, or {0, nullptr} where this build or CPU has none
// (kBeamBatch always exists; 4 also in a default x86-64 GCC build on an AVX CPU).
BeamBatchChoice BeamBatchKernelOfWidth(int width);

// BeamComputeKinematics of the kBeamBatch elements *p[0 .. kBeamBatch) into k[0 .. kBeamBatch),
// with the node arrays x, q, v, w indexed by the elements' n0 and n1. A lane may repeat
// another (a short batch); a degenerate lane sends the whole batch down the scalar path, so
// callers leave failed elements out (Model::ComputeForces batches the intact ones).
inline void BeamComputeKinematicsBatch(const BeamParams* const* p, const Vec3* x, const Quat* q,
                                       const Vec3* v, const Vec3* w, BeamKinematics* k) {
  BeamComputeKinematicsLanes<kBeamBatch>(p, x, q, v, w, k);
}
// The same for the kBeamBatch consecutive elements p[0 .. kBeamBatch).
inline void BeamComputeKinematicsBatch(const BeamParams* p, const Vec3* x, const Quat* q,
                                       const Vec3* v, const Vec3* w, BeamKinematics* k) {
  const BeamParams* lanes[kBeamBatch];
  for (int i = 0; i < kBeamBatch; ++i) lanes[i] = p + i;
  BeamComputeKinematicsBatch(lanes, x, q, v, w, k);
}

}  // namespace rubble
