// Elastic-perfectly plastic behaviour and failure of the beam element (paper, Secs. "Plastic
// regime" and "Element failure"; Table "tabY-th-damp"). Axial and bending plasticity are
// uncoupled; no shear or torsion plasticity. Yielding is checked in strain and effective
// rotation terms; the plastic strain and the plastic end rotations (both ends, both bending
// axes) are history. Unloading is elastic. See docs/model.md for the choices made.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "rubble/engine/beam.hpp"
#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/simd.hpp"

namespace rubble {

// FailureCause: outcomes.hpp.

// Constant yield and failure data of one element.
struct PlasticParams {
  bool enabled = false;
  double eps_y = 0;          // elongation yield strain N^y / (E A)
  double eps_yc = 0;         // shortening yield strain N^y_c / (E A) (positive number)
  double phi_y[2] = {};      // phi^{eff,y} = B^y L / (E I) about local y and z
  double comp_coef[2] = {};  // d phi^{eff,y} / d(-eps) under compression (Eq. DMy), y and z
  double psi = 1;            // asymmetric reinforcement ratio (local y bending of beams/slabs)
  double beta = 0;           // plastic capacity
  double eps_th = 0;         // ultimate elongation (eps_u,s)
  double eps_thc = 0;        // ultimate shortening (eps_u,c, positive)
  double phi_th = 0;         // ultimate rotation 2 eps_u,s L / h
  bool failure = true;       // check the failure rule
  // Failure rule's rotation term: false (the paper's max over the ends i and both bending
  // axes j of |phi_ij| / threshold); true: per end, the root-sum-square of the two axes'
  // terms (a circular biaxial-bending interaction), then the max over the ends.
  bool rotation_resultant = false;
};

// History of one element.
struct PlasticState {
  double eps_pl = 0;
  double rot_pl[4] = {};  // plastic rotations: end 0 y, end 0 z, end 1 y, end 1 z
  // Sign of the service-load moment about local y at each end (+1 / -1), 0 = symmetric. The
  // reinforcement in tension for that sign is A_s; for the other sign psi A_s.
  std::int8_t service_sign[2] = {0, 0};
};

// Result of the return mapping: elastic parts and the plastic work increment.
struct PlasticUpdate {
  double strain_el = 0;
  Vec3 theta0_el, theta1_el;  // x components unchanged (torsion is elastic)
  double plastic_work = 0;    // [J] this update
  bool yielded = false;
};

// ---- Lane-generic pieces (as the element laws of beam.hpp: L is double or a simd pack) ------

// Yield threshold of the effective rotation for moment sign s (+1 / -1): phi_y, times psi where
// s opposes the service-load sign (0: symmetric, and always about local z), plus the
// compression bonus (Eq. DMy) when the elastic strain is negative.
template <class L>
[[gnu::always_inline]] inline L YieldRotationLaw(L phi_y, L psi, L comp_coef, L service_sign, L s,
                                                 L strain_el) {
  const L phi = (service_sign != 0.0) & (s * service_sign < 0.0) ? phi_y * psi : phi_y;
  return strain_el < 0.0 ? phi + -strain_el * comp_coef : phi;
}

// The elastic trial about one bending axis: the end rotations minus the plastic ones (a0, a1),
// the effective rotations f0 = 4 a0 + 2 a1, f1 = 2 a0 + 4 a1 and their signs.
template <class L>
struct BendingTrialOf {
  L a0, a1, f0, f1, s0, s1;
};
template <class L>
[[gnu::always_inline]] inline BendingTrialOf<L> BendingTrial(L theta0, L theta1, L rot_pl0,
                                                             L rot_pl1) {
  BendingTrialOf<L> t;
  t.a0 = theta0 - rot_pl0;
  t.a1 = theta1 - rot_pl1;
  t.f0 = 4.0 * t.a0 + 2.0 * t.a1;
  t.f1 = 2.0 * t.a0 + 4.0 * t.a1;
  t.s0 = t.f0 >= 0.0 ? simd::Splat<L>(1.0) : simd::Splat<L>(-1.0);
  t.s1 = t.f1 >= 0.0 ? simd::Splat<L>(1.0) : simd::Splat<L>(-1.0);
  return t;
}

// Yield threshold of the effective rotation at one end about one axis, for moment sign `s`.
inline double YieldRotation(const PlasticParams& p, const PlasticState& h, int end, int axis,
                            double s, double strain_el) {
  const double sign = axis == 0 ? static_cast<double>(h.service_sign[end]) : 0.0;
  return YieldRotationLaw(p.phi_y[axis], p.psi, p.comp_coef[axis], sign, s, strain_el);
}

// Return mapping: from total strain and end rotations, the elastic parts; updates `h` when
// `commit`. Bending per axis: trial effective rotations f0 = 4 a0 + 2 a1, f1 = 2 a0 + 4 a1 of
// the elastic trial rotations a = theta - theta_pl; an end that exceeds its threshold is held
// at it; when both exceed, the 2x2 system of Eqs. M-fi/M1-fi at yield at both ends is solved.
inline PlasticUpdate PlasticReturn(const BeamParams& b, const PlasticParams& p, PlasticState& h,
                                   double strain, const Vec3& theta0, const Vec3& theta1,
                                   bool commit) {
  PlasticUpdate u;
  // Axial.
  double eps_pl = h.eps_pl;
  double el = strain - eps_pl;
  if (el > p.eps_y) {
    eps_pl += el - p.eps_y;
    el = p.eps_y;
  } else if (el < -p.eps_yc) {
    eps_pl += el + p.eps_yc;
    el = -p.eps_yc;
  }
  u.strain_el = el;
  const double d_eps = eps_pl - h.eps_pl;
  u.plastic_work += b.EA * el * d_eps * b.L0;
  u.yielded = d_eps != 0;
  if (commit && d_eps != 0) h.eps_pl = eps_pl;  // no store (no dirty line) when elastic
  u.theta0_el = theta0;
  u.theta1_el = theta1;
  const double ei[2] = {b.EIy, b.EIz};
  for (int axis = 0; axis < 2; ++axis) {
    const int c = axis + 1;  // vector component: y = 1, z = 2
    const BendingTrialOf<double> trial =
        BendingTrial(theta0[c], theta1[c], h.rot_pl[axis], h.rot_pl[2 + axis]);
    double a0 = trial.a0, a1 = trial.a1;
    const double f0 = trial.f0, f1 = trial.f1, s0 = trial.s0, s1 = trial.s1;
    const double y0 = YieldRotation(p, h, 0, axis, s0, el);
    const double y1 = YieldRotation(p, h, 1, axis, s1, el);
    bool yield0 = std::abs(f0) > y0, yield1 = std::abs(f1) > y1;
    if (yield0 && !yield1) {
      a0 = (s0 * y0 - 2 * a1) / 4;
      yield1 = std::abs(2 * a0 + 4 * a1) > y1;
    } else if (yield1 && !yield0) {
      a1 = (s1 * y1 - 2 * a0) / 4;
      yield0 = std::abs(4 * a0 + 2 * a1) > y0;
    }
    if (yield0 && yield1) {
      a0 = (2 * s0 * y0 - s1 * y1) / 6;
      a1 = (2 * s1 * y1 - s0 * y0) / 6;
    }
    if (yield0 || yield1) {
      const double p0 = theta0[c] - a0, p1 = theta1[c] - a1;
      const double dp0 = p0 - h.rot_pl[axis], dp1 = p1 - h.rot_pl[2 + axis];
      const double k = ei[axis] / b.L0;
      u.plastic_work += k * (4 * a0 + 2 * a1) * dp0 + k * (2 * a0 + 4 * a1) * dp1;
      u.yielded = true;
      if (commit) {
        h.rot_pl[axis] = p0;
        h.rot_pl[2 + axis] = p1;
      }
    }
    u.theta0_el[c] = a0;
    u.theta1_el[c] = a1;
  }
  return u;
}

// The failure rule's rotation term from the utilisations u[end][axis] (PlasticParams::
// rotation_resultant).
inline double RotationTerm(const PlasticParams& p, const double (&u)[2][2]) {
  if (p.rotation_resultant) {
    return std::max(std::hypot(u[0][0], u[0][1]), std::hypot(u[1][0], u[1][1]));
  }
  double rot = 0;
  for (int axis = 0; axis < 2; ++axis) {
    for (int end = 0; end < 2; ++end) rot = std::max(rot, u[end][axis]);
  }
  return rot;
}

// Failure rule. beta = 0 (Eqs. Tbreak_b0, Cbreak_b0): elastic utilisations; beta > 0 (Eqs.
// Tbreak, Cbreak): plastic utilisations. Returns the left-hand side (>= 1: failed) and the
// cause of the dominating term.
inline double FailureIndex(const PlasticParams& p, const PlasticState& h, double strain_el,
                           const Vec3& theta0_el, const Vec3& theta1_el, FailureCause* cause) {
  double axial, rot = 0;
  if (p.beta <= 0) {
    double u[2][2];  // [end][axis] utilisation |phi^eff| / phi^{eff,y}
    for (int axis = 0; axis < 2; ++axis) {
      const int c = axis + 1;
      const double f0 = 4 * theta0_el[c] + 2 * theta1_el[c];
      const double f1 = 2 * theta0_el[c] + 4 * theta1_el[c];
      const double s0 = f0 >= 0 ? 1.0 : -1.0, s1 = f1 >= 0 ? 1.0 : -1.0;
      // Uncoupled thresholds: no compression bonus.
      u[0][axis] = std::abs(f0) / YieldRotation(p, h, 0, axis, s0, 0.0);
      u[1][axis] = std::abs(f1) / YieldRotation(p, h, 1, axis, s1, 0.0);
    }
    rot = RotationTerm(p, u);
    axial = strain_el >= 0 ? strain_el / p.eps_y : -strain_el / p.eps_yc;
    if (cause) {
      *cause = rot >= axial
                   ? FailureCause::kRotation
                   : (strain_el >= 0 ? FailureCause::kTension : FailureCause::kCompression);
    }
  } else {
    const double u[2][2] = {{std::abs(h.rot_pl[0]), std::abs(h.rot_pl[1])},
                            {std::abs(h.rot_pl[2]), std::abs(h.rot_pl[3])}};
    rot = RotationTerm(p, u) / (p.beta * p.phi_th);
    axial = h.eps_pl >= 0 ? h.eps_pl / (p.beta * (p.eps_th - p.eps_y))
                          : -h.eps_pl / (p.beta * std::abs(p.eps_thc - p.eps_yc));
    if (cause) {
      *cause = rot >= axial ? FailureCause::kRotation
                            : (h.eps_pl >= 0 ? FailureCause::kTension : FailureCause::kCompression);
    }
  }
  return axial + rot;
}

// Normalised accumulated plastic deformation: max(|eps_pl| / eps_th, max |rot_pl| / phi_th).
inline double PlasticMeasure(const PlasticParams& p, const PlasticState& h) {
  double r = 0;
  for (double v : h.rot_pl) r = std::max(r, std::abs(v));
  return std::max(p.eps_th > 0 ? std::abs(h.eps_pl) / p.eps_th : 0.0,
                  p.phi_th > 0 ? r / p.phi_th : 0.0);
}

}  // namespace rubble
