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
// The lanes take the common path only: end rotations below the series' bound, the frame's
// quaternion by any of Shepperd's four pivots (session 16's counts, before the pivots were in
// lanes: 8.3 % of the heap's batches and 4.8 % of a standing frame's left the lanes here, 97 %
// of them on the pivot alone). When one lane leaves it, all lanes of the batch are evaluated
// by BeamComputeKinematics.
#pragma once

#include <cstdint>

#include "rubble/engine/beam.hpp"
#include "rubble/engine/plastic.hpp"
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

// What the element laws of a batch read besides the kinematics: lane i's plastic data (when
// `plastic`; the caller leaves to its own loop the batches whose laws need more than the
// elastic trial, e.g. the beta = 0 failure index) and where its loads go.
struct BeamLaneLaws {
  bool plastic = false;
  // The beta = 0 failure index (FailureIndex with the max rotation term) this step, into
  // *damage[i]; a lane that fails sends the batch to the caller's loop.
  bool failure_index = false;
  const PlasticParams* params[kMaxBeamBatch] = {};
  const PlasticState* state[kMaxBeamBatch] = {};
  BeamLoads* out[kMaxBeamBatch] = {};
  float* damage[kMaxBeamBatch] = {};
};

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

// BeamKinematics of W elements, one lane each.
template <class L>
struct KinematicsOf {
  simd::V3<L> e1, e2, e3, theta0, theta1;
  L length, l0, strain, strain_rate, twist_rate, bend0, bend1, bend2, bend3;
};

// BeamComputeKinematics for *p[0 .. W), lane-wise, into `out`; false (out incomplete) when a
// lane leaves the common path. The elements need not be consecutive, and a lane may repeat
// another.
template <int W>
inline bool KinematicsLanes(const BeamParams* const* pp, const Vec3* x, const Quat* q,
                            const Vec3* v, const Vec3* w, KinematicsOf<simd::Pack<W>>& out) {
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
  // ScaledFrameQuat(c0, u, g, nu): the columns c0, u, g of the scaled frame matrix m.
  const Lanes tr = (c0.x + u.y) + g.z;
  Lanes t;
  Q4 qe;
  if (All(tr > 0.0)) {  // the trace pivot in every lane (most elements of a standing frame)
    t = nu + tr;
    qe = Q4{t, u.z - g.y, g.x - c0.z, c0.y - u.x};
  } else {
    // Shepperd's four pivots, each lane its own, chosen as ScaledFrameQuat chooses: the
    // trace, else the largest diagonal entry (y, then z, then x), with that pivot's formula.
    // A column's chord along world z has trace ~0 (~4 % of a frame's elements, more in a
    // heap of tumbled pieces), so this is a common path too.
    const Lanes m00 = c0.x, m10 = c0.y, m20 = c0.z, m01 = u.x, m11 = u.y, m21 = u.z;
    const Lanes m02 = g.x, m12 = g.y, m22 = g.z;
    const auto by_trace = tr > 0.0;
    const auto by_y = ~by_trace & (m11 > m00) & (m11 >= m22);
    const auto by_z = ~by_trace & ~by_y & (m22 > m00) & (m22 > m11);
    const Lanes t_trace = nu + tr;
    const Lanes t_y = (nu + m11) - (m22 + m00);
    const Lanes t_z = (nu + m22) - (m00 + m11);
    const Lanes t_x = (nu + m00) - (m11 + m22);
    // The pivots' quaternions (w, x, y, z), blended lane by lane.
    const auto pick = [&](Lanes if_trace, Lanes if_y, Lanes if_z, Lanes if_x) {
      return by_trace ? if_trace : by_y ? if_y : by_z ? if_z : if_x;
    };
    t = pick(t_trace, t_y, t_z, t_x);
    qe = Q4{pick(t_trace, m02 - m20, m10 - m01, m21 - m12),
            pick(m21 - m12, m01 + m10, m02 + m20, t_x), pick(m02 - m20, t_y, m12 + m21, m10 + m01),
            pick(m10 - m01, m21 + m12, t_z, m20 + m02)};
  }
  const Lanes inv_n2 = 1.0 / (4.0 * nu * t);
  if (!RotationVector(ConjMul(qe, t0), inv_n2, out.theta0) ||
      !RotationVector(ConjMul(qe, t1), inv_n2, out.theta1)) {
    return false;
  }
  const Lanes inv_nu = 1.0 / nu;
  const V3 e2 = inv_nu * u, e3 = inv_nu * g;
  Lanes l0;
  for (int i = 0; i < W; ++i) l0[i] = p[i].L0;
  const Lanes inv_l0 = 1.0 / l0;
  out.e1 = e1;
  out.e2 = e2;
  out.e3 = e3;
  out.length = length;
  out.l0 = l0;
  out.strain = (length - l0) * inv_l0;
  const V3 v0 = gather3([&](int i) -> const Vec3& { return v[p[i].n0]; });
  const V3 v1 = gather3([&](int i) -> const Vec3& { return v[p[i].n1]; });
  const V3 w0 = gather3([&](int i) -> const Vec3& { return w[p[i].n0]; });
  const V3 w1 = gather3([&](int i) -> const Vec3& { return w[p[i].n1]; });
  const V3 dv = v1 - v0;
  out.strain_rate = Dot(dv, e1) * inv_l0;
  const Lanes chord2 = Dot(dv, e3) * inv_l, chord3 = Dot(dv, e2) * inv_l;
  out.twist_rate = Dot(w1 - w0, e1);
  out.bend0 = Dot(w0, e2) + chord2;
  out.bend1 = Dot(w0, e3) - chord3;
  out.bend2 = Dot(w1, e2) + chord2;
  out.bend3 = Dot(w1, e3) - chord3;
  return true;
}

// The lanes' kinematics into BeamKinematics, one element each.
template <class L>
inline void StoreKinematics(const KinematicsOf<L>& in, BeamKinematics* k) {
  for (int i = 0; i < simd::kWidth<L>; ++i) {
    BeamKinematics& o = k[i];
    o.e1 = Lane(in.e1, i);
    o.e2 = Lane(in.e2, i);
    o.e3 = Lane(in.e3, i);
    o.L = in.length[i];
    o.strain = in.strain[i];
    o.theta0 = Lane(in.theta0, i);
    o.theta1 = Lane(in.theta1, i);
    o.strain_rate = in.strain_rate[i];
    o.twist_rate = in.twist_rate[i];
    o.bend_rate[0] = in.bend0[i];
    o.bend_rate[1] = in.bend1[i];
    o.bend_rate[2] = in.bend2[i];
    o.bend_rate[3] = in.bend3[i];
  }
}

// BeamComputeKinematics for *p[0 .. W), lane-wise; false (k untouched) when a lane leaves the
// common path.
template <int W>
inline bool Kinematics(const BeamParams* const* pp, const Vec3* x, const Quat* q, const Vec3* v,
                       const Vec3* w, BeamKinematics* k) {
  KinematicsOf<simd::Pack<W>> lanes;
  if (!KinematicsLanes<W>(pp, x, q, v, w, lanes)) return false;
  StoreKinematics(lanes, k);
  return true;
}

// BeamForces' members, one lane each.
template <class L>
struct ForcesOf {
  L N, My0, Mz0, My1, Mz1, Mt;
};

// The element laws of the lanes (elastic, or plastic with no lane yielding): their loads into
// *laws.out[i] and damping power into power[i]; false (nothing written) when a lane yields,
// which the return mapping of the caller then handles element by element.
template <int W>
inline bool LawsLanes(const BeamParams* const* pp, const BeamLaneLaws& laws,
                      const KinematicsOf<simd::Pack<W>>& k, double* power) {
  using Lanes = simd::Pack<W>;
  using V3 = simd::V3<Lanes>;
  auto gather = [](auto get) { return simd::Gather<Lanes>(get); };
  Lanes strain_el = k.strain;
  Lanes a0y = k.theta0.y, a0z = k.theta0.z, a1y = k.theta1.y, a1z = k.theta1.z;
  if (laws.plastic) {
    // PlasticReturn's elastic trial (plastic.hpp), lane-wise: the lanes go on only if no
    // lane yields, axially or about either axis, where the trial is the return's result.
    const PlasticParams* const* pl = laws.params;
    const PlasticState* const* h = laws.state;
    strain_el = k.strain - gather([&](int i) { return h[i]->eps_pl; });
    auto yields = (strain_el > gather([&](int i) { return pl[i]->eps_y; })) |
                  (strain_el < -gather([&](int i) { return pl[i]->eps_yc; }));
    const Lanes psi = gather([&](int i) { return pl[i]->psi; });
    const Lanes theta0[2] = {k.theta0.y, k.theta0.z}, theta1[2] = {k.theta1.y, k.theta1.z};
    Lanes a0[2], a1[2];
    Lanes rot = simd::Splat<Lanes>(0.0);
    for (int axis = 0; axis < 2; ++axis) {
      const BendingTrialOf<Lanes> t = BendingTrial(
          theta0[axis], theta1[axis], gather([&](int i) { return h[i]->rot_pl[axis]; }),
          gather([&](int i) { return h[i]->rot_pl[2 + axis]; }));
      const Lanes phi_y = gather([&](int i) { return pl[i]->phi_y[axis]; });
      const Lanes comp = gather([&](int i) { return pl[i]->comp_coef[axis]; });
      const Lanes sign0 = axis == 0 ? gather([&](int i) { return double(h[i]->service_sign[0]); })
                                    : simd::Splat<Lanes>(0.0);
      const Lanes sign1 = axis == 0 ? gather([&](int i) { return double(h[i]->service_sign[1]); })
                                    : simd::Splat<Lanes>(0.0);
      const Lanes y0 = YieldRotationLaw(phi_y, psi, comp, sign0, t.s0, strain_el);
      const Lanes y1 = YieldRotationLaw(phi_y, psi, comp, sign1, t.s1, strain_el);
      yields |= (simd::Abs(t.f0) > y0) | (simd::Abs(t.f1) > y1);
      a0[axis] = t.a0;
      a1[axis] = t.a1;
      if (laws.failure_index) {  // FailureIndex, beta = 0: thresholds without the bonus
        const Lanes zero = simd::Splat<Lanes>(0.0);
        const Lanes u0 = simd::Abs(t.f0) / YieldRotationLaw(phi_y, psi, comp, sign0, t.s0, zero);
        const Lanes u1 = simd::Abs(t.f1) / YieldRotationLaw(phi_y, psi, comp, sign1, t.s1, zero);
        rot = rot < u0 ? u0 : rot;  // RotationTerm's max: axes outer, ends inner
        rot = rot < u1 ? u1 : rot;
      }
    }
    if (simd::Any(yields)) return false;
    if (laws.failure_index) {
      const Lanes axial = strain_el >= 0.0
                              ? strain_el / gather([&](int i) { return pl[i]->eps_y; })
                              : -strain_el / gather([&](int i) { return pl[i]->eps_yc; });
      const Lanes index = axial + rot;
      if (simd::Any(index >= 1.0)) return false;  // fails now: the caller removes it
      for (int i = 0; i < W; ++i) *laws.damage[i] = static_cast<float>(index[i]);  // < 1
    }
    a0y = a0[0];
    a0z = a0[1];
    a1y = a1[0];
    a1z = a1[1];
  }
  ForcesOf<Lanes> f;
  ElasticForcesLaw(
      k.l0, gather([&](int i) { return pp[i]->EA; }), gather([&](int i) { return pp[i]->EIy; }),
      gather([&](int i) { return pp[i]->EIz; }), gather([&](int i) { return pp[i]->GJ; }),
      strain_el, a0y, a0z, a1y, a1z, k.theta1.x - k.theta0.x, f);
  const Lanes dissipated = DampingLaw(k.l0, gather([&](int i) { return pp[i]->gamma_L; }),
                                      gather([&](int i) { return pp[i]->gamma_T; }),
                                      gather([&](int i) { return pp[i]->gamma_B; }), k.strain_rate,
                                      k.twist_rate, k.bend0, k.bend1, k.bend2, k.bend3, f);
  V3 f1, t0, t1;
  NodalLoadsLaw(k.length, k.e1, k.e2, k.e3, f, f1, t0, t1);
  for (int i = 0; i < W; ++i) {
    BeamLoads& o = *laws.out[i];
    o.f1 = Lane(f1, i);
    o.t0 = Lane(t0, i);
    o.t1 = Lane(t1, i);
    power[i] = dissipated[i];
  }
  return true;
}

}  // namespace beam_simd
#endif  // RUBBLE_SIMD

// The loads of the W elements *p[0 .. W) (kinematics and element laws, BeamLoadsFn below):
// true when the lanes took both; false with k[0 .. W) holding the kinematics for the caller's
// element-by-element laws.
template <int W>
inline bool BeamLoadsLanes(const BeamParams* const* p, const BeamLaneLaws* laws, const Vec3* x,
                           const Quat* q, const Vec3* v, const Vec3* w, BeamKinematics* k,
                           double* power) {
#if RUBBLE_SIMD
  beam_simd::KinematicsOf<simd::Pack<W>> lanes;
  if (beam_simd::KinematicsLanes<W>(p, x, q, v, w, lanes)) {
    if (laws != nullptr && beam_simd::LawsLanes<W>(p, *laws, lanes, power)) return true;
    beam_simd::StoreKinematics(lanes, k);
    return false;
  }
#endif
  for (int i = 0; i < W; ++i) {
    const std::int32_t a = p[i]->n0, b = p[i]->n1;
    BeamComputeKinematics(*p[i], x[a], x[b], q[a], q[b], v[a], v[b], w[a], w[b], k[i]);
  }
  return false;
}

// BeamComputeKinematics of the W elements *p[0 .. W) into k[0 .. W), in W SIMD lanes where the
// common path allows, else element by element (BeamLoadsLanes without laws); W = 2 or 4 (4
// only where the code runs on AVX: from BeamBatchKernel() or in an AVX build).
template <int W>
inline void BeamComputeKinematicsLanes(const BeamParams* const* p, const Vec3* x, const Quat* q,
                                       const Vec3* v, const Vec3* w, BeamKinematics* k) {
  double unused[W];
  BeamLoadsLanes<W>(p, nullptr, x, q, v, w, k, unused);
}

// The batch kernel the element loop calls, chosen once at run time (beam_batch.cpp): `width`
// elements per call, 4 where the CPU has AVX (also in a default x86-64 build), else kBeamBatch.
// Every lane gives BeamComputeKinematics' result bit for bit at either width (no FMA in
// either), so the choice changes the speed, never the trajectory. Model::SetBeamBatchWidth
// (`rubble run --element-lanes 2`) forces the narrow kernel (A/B benchmarks, tests).
using BeamBatchFn = void (*)(const BeamParams* const* p, const Vec3* x, const Quat* q,
                             const Vec3* v, const Vec3* w, BeamKinematics* k);
// The element loop's kernel: BeamLoadsLanes of that width (laws null: kinematics only).
using BeamLoadsFn = bool (*)(const BeamParams* const* p, const BeamLaneLaws* laws, const Vec3* x,
                             const Quat* q, const Vec3* v, const Vec3* w, BeamKinematics* k,
                             double* power);
struct BeamBatchChoice {
  int width = kBeamBatch;
  BeamBatchFn fn = nullptr;
  BeamLoadsFn loads = nullptr;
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
