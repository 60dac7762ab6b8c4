// The Euler-Bernoulli beam element between two rotating nodes, in corotational form
// (paper Eqs. M-fi .. Mz-teta; formulas in docs/ARCHITECTURE.md and shared notes, sec. 1).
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
  Quat b0 = Quat::Identity();   // element frame at rest, in node 0's body frame
  Quat b1 = Quat::Identity();   // same for node 1
};

// Kinematics of the element at the current state: what the elastic and plastic laws need.
struct BeamKinematics {
  Vec3 e1, e2, e3;          // current element frame (e1 along the chord)
  double L = 0;             // current length
  double strain = 0;        // (L - L0) / L0
  Vec3 theta0, theta1;      // end rotations relative to the element frame (x: twist part)
  double strain_rate = 0;   // d strain / dt
  double twist_rate = 0;    // d(theta1.x - theta0.x) / dt
  double bend_rate[4] = {}; // d theta0.y, d theta0.z, d theta1.y, d theta1.z (approximate)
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

inline void BeamComputeKinematics(const BeamParams& p, const Vec3& x0, const Vec3& x1,
                                  const Quat& q0, const Quat& q1, const Vec3& v0, const Vec3& v1,
                                  const Vec3& w0, const Vec3& w1, BeamKinematics& k) {
  const Vec3 d = x1 - x0;
  k.L = d.norm();
  k.e1 = d / k.L;
  const Quat t0 = q0 * p.b0;
  const Quat t1 = q1 * p.b1;
  Vec3 y = QuatAxisY(t0) + QuatAxisY(t1);
  y -= y.dot(k.e1) * k.e1;
  k.e2 = y.normalized();
  k.e3 = k.e1.cross(k.e2);
  Mat3 frame;
  frame.col(0) = k.e1;
  frame.col(1) = k.e2;
  frame.col(2) = k.e3;
  const Quat qe(frame);
  const Quat qe_inv = qe.conjugate();
  k.theta0 = RotationVectorFromQuat(qe_inv * t0);
  k.theta1 = RotationVectorFromQuat(qe_inv * t1);
  k.strain = (k.L - p.L0) / p.L0;
  // Rates: elongation, rigid chord rotation rate, node spins relative to it.
  const Vec3 dv = v1 - v0;
  k.strain_rate = dv.dot(k.e1) / p.L0;
  const Vec3 w_chord = k.e1.cross(dv) / k.L;
  const Vec3 r0 = w0 - w_chord;
  const Vec3 r1 = w1 - w_chord;
  k.twist_rate = (w1 - w0).dot(k.e1);
  k.bend_rate[0] = r0.dot(k.e2);
  k.bend_rate[1] = r0.dot(k.e3);
  k.bend_rate[2] = r1.dot(k.e2);
  k.bend_rate[3] = r1.dot(k.e3);
}

// Elastic generalised forces (without damping) from elastic deformations.
inline void BeamElasticForces(const BeamParams& p, double strain_el, const Vec3& theta0_el,
                              const Vec3& theta1_el, double twist_el, BeamForces& f) {
  f.N = p.EA * strain_el;
  const double ky = p.EIy / p.L0, kz = p.EIz / p.L0;
  f.My0 = ky * (4.0 * theta0_el.y() + 2.0 * theta1_el.y());
  f.My1 = ky * (2.0 * theta0_el.y() + 4.0 * theta1_el.y());
  f.Mz0 = kz * (4.0 * theta0_el.z() + 2.0 * theta1_el.z());
  f.Mz1 = kz * (2.0 * theta0_el.z() + 4.0 * theta1_el.z());
  f.Mt = p.GJ / p.L0 * twist_el;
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
  const double axial_rate = k.strain_rate * p.L0;  // dL/dt
  f.N += p.gamma_L * axial_rate;
  f.Mt += p.gamma_T * k.twist_rate;
  f.My0 += p.gamma_B * k.bend_rate[0];
  f.Mz0 += p.gamma_B * k.bend_rate[1];
  f.My1 += p.gamma_B * k.bend_rate[2];
  f.Mz1 += p.gamma_B * k.bend_rate[3];
  return p.gamma_L * axial_rate * axial_rate + p.gamma_T * k.twist_rate * k.twist_rate +
         p.gamma_B * (k.bend_rate[0] * k.bend_rate[0] + k.bend_rate[1] * k.bend_rate[1] +
                      k.bend_rate[2] * k.bend_rate[2] + k.bend_rate[3] * k.bend_rate[3]);
}

// Maps generalised forces to nodal forces and moments in the world frame.
// Moment balance holds exactly: t0 + t1 + (x1 - x0) x f1 = 0.
inline void BeamNodalLoads(const BeamKinematics& k, const BeamForces& f, BeamLoads& out) {
  const double inv_l = 1.0 / k.L;
  out.f1 = -f.N * k.e1 + ((f.Mz0 + f.Mz1) * inv_l) * k.e2 - ((f.My0 + f.My1) * inv_l) * k.e3;
  out.t0 = -f.My0 * k.e2 - f.Mz0 * k.e3 + f.Mt * k.e1;
  out.t1 = -f.My1 * k.e2 - f.Mz1 * k.e3 - f.Mt * k.e1;
}

}  // namespace rubble
