// The Euler-Bernoulli beam element between two rotating nodes, in corotational form
// (paper Eqs. M-fi .. Mz-teta; formulas in docs/model.md and shared notes, sec. 1).
//
// Rotations are measured from the current chord, so a rigid motion gives exactly zero load, and
// the axial force acts along the rotating chord (P-Delta effects, buckling). Internal damping
// acts on the elastic rates: elongation (gamma_L), twist (gamma_T) and the end bending rotations
// relative to the chord (gamma_B), as the paper's Table "tabY-th-damp".
#pragma once

#include <cstdint>

#include "rubble/engine/math.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

// Constant data of one element (built once by the Model).
struct BeamParams {
  std::int32_t n0 = 0, n1 = 0;  // node indices
  double L0 = 1;                // rest length [m]
  double EA = 0, EIy = 0, EIz = 0, GJ = 0;
  double gamma_L = 0, gamma_T = 0, gamma_B = 0;
  Quat b0 = Quat::Identity();  // element frame at rest, in node 0's body frame
  Quat b1 = Quat::Identity();  // same for node 1
};

// Kinematics of the element at the current state: what the elastic and plastic laws need.
struct BeamKinematics {
  Vec3 e1, e2, e3;           // current element frame (e1 along the chord)
  double L = 0;              // current length
  double strain = 0;         // (L - L0) / L0
  Vec3 theta0, theta1;       // end rotations relative to the element frame (x: twist part)
  double strain_rate = 0;    // d strain / dt
  double twist_rate = 0;     // d(theta1.x - theta0.x) / dt
  double bend_rate[4] = {};  // d theta0.y, d theta0.z, d theta1.y, d theta1.z (approximate)
};

// Generalised internal forces: N (tension positive), bending moments at both ends about local
// y and z (the M of Eq. M-fi), and the torsion moment Mt.
struct BeamForces {
  double N = 0;
  double My0 = 0, Mz0 = 0, My1 = 0, Mz1 = 0;
  double Mt = 0;
};

// Nodal loads of one element (force on node 0 is -f1).
struct BeamLoads {
  Vec3 f1 = Vec3::Zero();
  Vec3 t0 = Vec3::Zero();
  Vec3 t1 = Vec3::Zero();
};

// The element frame and the end rotations follow docs/model.md (shared notes, sec. 1):
// e1 along the chord, e2 the mean of the ends' second axes normal to e1, e3 = e1 x e2, and
// theta = log(E^T T) at each end. The computation is arranged for a short dependency chain:
// the chord is not normalised before the projection, e2's length comes from dot products, and
// the quaternion of E is formed unnormalised from the unnormalised axes with its norm known
// in closed form, so no sqrt or division waits on another (docs/PERFORMANCE.md).
inline void BeamComputeKinematics(const BeamParams& p, const Vec3& x0, const Vec3& x1,
                                  const Quat& q0, const Quat& q1, const Vec3& v0, const Vec3& v1,
                                  const Vec3& w0, const Vec3& w1, BeamKinematics& k) {
  const Vec3 d = x1 - x0;
  const double l2 = d.squaredNorm();
  const double length = std::sqrt(l2);
  const double inv_l2 = 1.0 / l2, inv_l = 1.0 / length;
  const Vec3 e1 = inv_l * d;
  const Quat t0 = QuatMul(q0, p.b0);  // end frames in the world
  const Quat t1 = QuatMul(q1, p.b1);
  const Vec3 y = QuatAxisY(t0) + QuatAxisY(t1);
  // u = y minus its chord component = |u| e2; g = e1 x y = e1 x u = |u| e3.
  const double yd = y.dot(d);
  const double nu = std::sqrt(y.squaredNorm() - yd * yd * inv_l2);
  const Vec3 u = y - (yd * inv_l2) * d;
  const Vec3 g = e1.cross(y);
  double n2;
  const Quat qe = ScaledFrameQuat(nu * e1, u, g, nu, n2);  // |qe|^2 = n2
  const double inv_n2 = 1.0 / n2;
  // conj(qe) t has the norm of qe (t is a unit quaternion).
  k.theta0 = RotationVectorFromScaledQuat(QuatConjMul(qe, t0), inv_n2);
  k.theta1 = RotationVectorFromScaledQuat(QuatConjMul(qe, t1), inv_n2);
  const double inv_nu = 1.0 / nu;
  const Vec3 e2 = inv_nu * u, e3 = inv_nu * g;
  k.e1 = e1;
  k.e2 = e2;
  k.e3 = e3;
  k.L = length;
  const double inv_l0 = 1.0 / p.L0;
  k.strain = (length - p.L0) * inv_l0;
  // Rates: elongation, rigid chord rotation rate w_c = e1 x dv / L, node spins relative to it.
  // Its components: w_c . e2 = dv . e3 / L, w_c . e3 = -dv . e2 / L.
  const Vec3 dv = v1 - v0;
  k.strain_rate = dv.dot(e1) * inv_l0;
  const double chord2 = dv.dot(e3) * inv_l, chord3 = dv.dot(e2) * inv_l;
  k.twist_rate = (w1 - w0).dot(e1);
  k.bend_rate[0] = w0.dot(e2) + chord2;
  k.bend_rate[1] = w0.dot(e3) - chord3;
  k.bend_rate[2] = w1.dot(e2) + chord2;
  k.bend_rate[3] = w1.dot(e3) - chord3;
}

// ---- The element laws: one kernel for one element or several in SIMD lanes ---------------
//
// As the contact law (contact.hpp): templates on the lane type L, double with vectors V = Vec3
// (one element, the functions below them) or a pack of lanes with V = simd::V3<L> (the element
// loop's batches, beam_batch.hpp). The same operations in the same order in every
// instantiation, so each lane gives the one-element result bit for bit (simd.hpp). F is any
// struct with BeamForces' six members (BeamForces, or its lane form).

// Elastic generalised forces (without damping) from the elastic strain, the elastic end
// rotations about local y (a0y, a1y) and z (a0z, a1z), and the elastic twist.
template <class L, class F>
[[gnu::always_inline]] inline void ElasticForcesLaw(L l0, L ea, L ei_y, L ei_z, L gj, L strain_el,
                                                    L a0y, L a0z, L a1y, L a1z, L twist_el, F& f) {
  const L inv_l0 = 1.0 / l0;  // one division instead of three
  f.N = ea * strain_el;
  const L ky = ei_y * inv_l0, kz = ei_z * inv_l0;
  f.My0 = ky * (4.0 * a0y + 2.0 * a1y);
  f.My1 = ky * (2.0 * a0y + 4.0 * a1y);
  f.Mz0 = kz * (4.0 * a0z + 2.0 * a1z);
  f.Mz1 = kz * (2.0 * a0z + 4.0 * a1z);
  f.Mt = (gj * inv_l0) * twist_el;
}

// Adds the internal damping (rates of BeamKinematics) to `f`; returns the dissipated power [W].
template <class L, class F>
[[gnu::always_inline]] inline L DampingLaw(L l0, L gamma_l, L gamma_t, L gamma_b, L strain_rate,
                                           L twist_rate, L b0, L b1, L b2, L b3, F& f) {
  const L axial_rate = strain_rate * l0;  // dL/dt
  f.N += gamma_l * axial_rate;
  f.Mt += gamma_t * twist_rate;
  f.My0 += gamma_b * b0;
  f.Mz0 += gamma_b * b1;
  f.My1 += gamma_b * b2;
  f.Mz1 += gamma_b * b3;
  return gamma_l * axial_rate * axial_rate + gamma_t * twist_rate * twist_rate +
         gamma_b * (b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3);
}

// Maps generalised forces to nodal forces and moments in the world frame (element frame e1,
// e2, e3, current length). Moment balance holds exactly: t0 + t1 + (x1 - x0) x f1 = 0.
template <class L, class V, class F>
[[gnu::always_inline]] inline void NodalLoadsLaw(L length, const V& e1, const V& e2, const V& e3,
                                                 const F& f, V& f1, V& t0, V& t1) {
  const L inv_l = 1.0 / length;
  f1 = -f.N * e1 + ((f.Mz0 + f.Mz1) * inv_l) * e2 - ((f.My0 + f.My1) * inv_l) * e3;
  t0 = -f.My0 * e2 - f.Mz0 * e3 + f.Mt * e1;
  t1 = -f.My1 * e2 - f.Mz1 * e3 - f.Mt * e1;
}

// Elastic generalised forces (without damping) from elastic deformations.
inline void BeamElasticForces(const BeamParams& p, double strain_el, const Vec3& theta0_el,
                              const Vec3& theta1_el, double twist_el, BeamForces& f) {
  ElasticForcesLaw(p.L0, p.EA, p.EIy, p.EIz, p.GJ, strain_el, theta0_el.y(), theta0_el.z(),
                   theta1_el.y(), theta1_el.z(), twist_el, f);
}

// Strain energy of the elastic deformations.
inline double BeamElasticEnergy(const BeamParams& p, double strain_el, const Vec3& theta0_el,
                                const Vec3& theta1_el, double twist_el) {
  const double a0 = theta0_el.y(), a1 = theta1_el.y();
  const double c0 = theta0_el.z(), c1 = theta1_el.z();
  return 0.5 * p.EA * p.L0 * strain_el * strain_el +
         2.0 * p.EIy / p.L0 * (a0 * a0 + a0 * a1 + a1 * a1) +
         2.0 * p.EIz / p.L0 * (c0 * c0 + c0 * c1 + c1 * c1) +
         0.5 * p.GJ / p.L0 * twist_el * twist_el;
}

// Adds the internal damping to `f` and returns the dissipated power [W].
inline double BeamAddDamping(const BeamParams& p, const BeamKinematics& k, BeamForces& f) {
  return DampingLaw(p.L0, p.gamma_L, p.gamma_T, p.gamma_B, k.strain_rate, k.twist_rate,
                    k.bend_rate[0], k.bend_rate[1], k.bend_rate[2], k.bend_rate[3], f);
}

// Maps generalised forces to nodal forces and moments in the world frame.
inline void BeamNodalLoads(const BeamKinematics& k, const BeamForces& f, BeamLoads& out) {
  NodalLoadsLaw(k.L, k.e1, k.e2, k.e3, f, out.f1, out.t0, out.t1);
}

}  // namespace rubble
