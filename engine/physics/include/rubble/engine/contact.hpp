// Contacts between spheres and with the ground (paper Sec. "Hertzian contact between the
// spheres", Table "tabMDimpacts"; the law and its choices are in docs/contacts.md).
//
// Law (per contact; history-free with the paper's friction):
//   normal      F_n = max(0, Y V + gamma_n u)      V overlap volume, u approach speed
//   tangential  F_t = -min(mu F_n, gamma_t |v_t|) v_t / |v_t|    v_t slip at the contact point
//   rolling     T   = -gamma_w (w_b - w_a) on b, +gamma_w (w_b - w_a) on a
// With [contact] friction = "spring" the tangential force has a history instead (static
// friction, as the Cundall-Strack law of LAMMPS' gran/hertz/history): a slip displacement xi
// accumulates v_t dt (turned into the current tangent plane, its length kept),
//   F_t = -k_t xi - gamma_t v_t,  k_t = tangential_stiffness x Y pi a^2  (a: contact radius),
// and where |F_t| > mu_static F_n the contact slips: F_t is cut to mu_static F_n and xi reset
// so that -k_t xi - gamma_t v_t gives the cut force. xi is zero for a new contact and dropped
// when the spheres part. The whole F_t stays in the dissipative part of the loads (its stored
// energy, k_t xi^2 / 2 per contact, is counted in the contact dissipation account; see
// docs/model.md).
// V is the exact lens volume of two spheres or the cap volume of a sphere below the ground
// plane z = 0. The contact point is the centre of the intersection circle (the lens plane, or
// the ground plane), so the tangential force gives torques on both spheres, and force and
// torque balance exactly. The stored energy is Y times the integral of V over the overlap
// (closed forms below), so F = dE/d delta.
//
// Who collides: every pair of spheres except (a) two spheres joined by an intact element, and
// (b) two spheres that already overlap in the rest configuration and are joined through a
// path of two intact elements. Nodes held in position (pinned or clamped) do not touch the
// ground and not each other. See docs/model.md for the reasoning.
//
// Neighbour search: a Verlet list (cut-off r_a + r_b + skin) over a hashed cell grid, rebuilt
// only when some sphere moved more than skin/2 since the last build, or when a removal may
// have ended a rule-(b) exclusion. Excluded pairs are not in the list, so an intact standing
// structure costs only the skin check. A pair freed by an element removal goes on a short
// extra list until the next build. Each pair is stored once, under its owner; the owner's
// side is summed directly, the other side is written into a slot ordered by the receiving
// sphere and gathered per sphere, so forces do not depend on the thread count. Builds reuse
// their buffers and grow them geometrically: after the first builds no step allocates.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "rubble/engine/adjacency.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/simd.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

struct NodeState;
struct NodeLoads;
struct BeamParams;
class Checkpoint;

// ---- Overlap geometry (closed forms; docs/contacts.md) -----------------------------

// Lens volume of two spheres of radii r1, r2 at overlap delta = r1 + r2 - d (0 < delta):
//   V = (pi / 12) delta^2 (3 S - delta - 3 D^2 / (S - delta)),  S = r1 + r2, D = r1 - r2,
// which is the textbook pi (S - d)^2 (d^2 + 2 d S - 3 D^2) / (12 d). Once the smaller sphere
// is inside the larger (d <= |D|) the volume stays that of the smaller sphere.
inline double LensVolume(double r1, double r2, double delta) {
  if (!(delta > 0.0)) return 0.0;
  const double s = r1 + r2, dd = r1 - r2;
  const double d = s - delta;
  const double r_min = r1 < r2 ? r1 : r2;
  if (d <= std::abs(dd)) return (4.0 / 3.0) * kPi * r_min * r_min * r_min;
  return (kPi / 12.0) * delta * delta * (3.0 * s - delta - 3.0 * dd * dd / d);
}

// Squared radius of the intersection circle of two spheres at centre distance d, and the
// distance from sphere 1's centre to the lens plane: l1 = (d^2 + r1^2 - r2^2) / (2 d).
// dV/d delta = pi a^2 (the contact stiffness is Y pi a^2).
inline double LensPlaneDistance(double r1, double r2, double d) {
  return (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
}
inline double LensContactRadius2(double r1, double r2, double delta) {
  const double d = r1 + r2 - delta;
  if (d <= std::abs(r1 - r2)) return 0.0;
  const double l1 = LensPlaneDistance(r1, r2, d);
  return r1 * r1 - l1 * l1;
}

// Integral of the lens volume over the overlap, int_0^delta V(x) dx, exactly:
//   (pi / 12) [S delta^3 - delta^4 / 4 - 3 D^2 G],  G = int_0^delta x^2 / (S - x) dx
//   G = S^2 (-ln(1 - t) - t - t^2 / 2) = S^2 sum_{k >= 3} t^k / k,  t = delta / S
// (the series for small t, where the logarithm would cancel). Past full inclusion of the
// smaller sphere the volume is constant and the integral grows linearly.
double LensVolumeIntegral(double r1, double r2, double delta);

// Cap of a sphere of radius r below a plane at depth h = r - (height of the centre):
//   V = pi h^2 (3 r - h) / 3,  dV/dh = pi (2 r h - h^2) = pi a^2,
//   int_0^h V = pi (r h^3 / 3 - h^4 / 12).
// Past h = 2 r (the whole sphere below the plane) V stays 4/3 pi r^3.
inline double CapVolume(double r, double h) {
  if (!(h > 0.0)) return 0.0;
  if (h >= 2.0 * r) return (4.0 / 3.0) * kPi * r * r * r;
  return kPi * h * h * (3.0 * r - h) / 3.0;
}
inline double CapContactRadius2(double r, double h) {
  if (!(h > 0.0) || h >= 2.0 * r) return 0.0;
  return h * (2.0 * r - h);
}
double CapVolumeIntegral(double r, double h);

// ---- The contact law: one kernel for one contact or several in SIMD lanes -----------------
//
// The law's pieces are templates on the lane type L: double with vectors V = Vec3 (one
// contact, the scalar law below) or a pack of lanes with V = simd::V3<L> (several sphere
// pairs at once, ContactModel's force loop). The normal and tangential pieces are shared by
// the sphere pairs and the ground; the same operations in the same order in every
// instantiation, so each lane gives the one-contact result bit for bit (simd.hpp).

// Geometry of a lens contact on the common path (0 < d < ra + rb, neither sphere inside the
// other): unit normal n from a to b, distances la, lb of the lens plane from the centres
// (la = (d^2 + ra^2 - rb^2) / (2 d)), lens volume and squared contact radius.
template <class L, class V>
struct LensGeometry {
  V n;
  L la, lb, volume, a2;
};

template <class L, class V>
[[gnu::always_inline]] inline LensGeometry<L, V> LensContactGeometry(const V& dx, L d, L ra, L rb) {
  using simd::Splat;
  const L rs = ra + rb;
  const L inv_d = Splat<L>(1.0) / d;
  const L delta = rs - d;
  const L dr = ra - rb;
  LensGeometry<L, V> g;
  g.n = inv_d * dx;
  g.volume = Splat<L>(kPi / 12.0) * delta * delta *
             (Splat<L>(3.0) * rs - delta - Splat<L>(3.0) * dr * dr * inv_d);
  g.la = Splat<L>(0.5) * (d + dr * rs * inv_d);  // (d^2 + ra^2 - rb^2) / (2 d)
  g.lb = d - g.la;
  g.a2 = ra * ra - g.la * g.la;
  return g;
}

// Normal force F_n = max(0, Y V - gamma_n vn) from the elastic part Y V and the normal
// relative speed vn (approach speed u = -vn); its dissipated power (F_n - Y V) u into `power`.
template <class L>
[[gnu::always_inline]] inline L NormalForce(const ContactCoefficients& c, L elastic, L vn,
                                            L& power) {
  using simd::Splat;
  const L fn_trial = elastic - Splat<L>(c.gamma_n) * vn;
  const L fn = fn_trial > Splat<L>(0.0) ? fn_trial : Splat<L>(0.0);
  power = -(fn - elastic) * vn;
  return fn;
}

// The viscous tangential law F_t = -min(mu F_n, gamma_t |v_t|) v_t / |v_t| at slip vt
// (|vt|^2 = vt2), and its power -F_t . v_t. The minimum is compared squared: the viscous
// branch (always, with the paper's mu) needs neither |v_t| nor a division, and the Coulomb
// branch's square root and division are computed only when a lane takes it.
template <class L, class V>
[[gnu::always_inline]] inline V ViscousTangentialForce(const ContactCoefficients& c, L fn,
                                                       const V& vt, L vt2, L& power) {
  using simd::Splat;
  const L coulomb = Splat<L>(c.mu) * fn;
  const L gt = Splat<L>(c.gamma_t);
  const auto coulomb_binds = coulomb * coulomb < gt * gt * vt2;
  L scale = gt;  // |F_t|/|v_t|
  if (simd::Any(coulomb_binds)) scale = coulomb_binds ? coulomb / simd::Sqrt(vt2) : gt;
  power = scale * vt2;
  return (-scale) * vt;
}

// The loads of a sphere pair (a, b) at lens geometry g: force f on b (a gets -f) and its
// dissipative part fd (damping and friction; the rest is the elastic Y V n), torques ta, tb
// on a and b (all dissipative) and the dissipated power. `tangential(fn, n, vt, vt2, a2,
// power)` is the tangential law (force on b).
template <class L, class V, class Tangential>
[[gnu::always_inline]] inline void PairLaw(const ContactCoefficients& c,
                                           const LensGeometry<L, V>& g, const V& va, const V& vb,
                                           const V& wa, const V& wb, Tangential&& tangential, V& f,
                                           V& fd, V& ta, V& tb, L& power) {
  using simd::Splat;
  // Velocity of b relative to a at the contact point (lever arms la n and -lb n).
  const V vc = (vb - va) - simd::Cross(g.lb * wb + g.la * wa, g.n);
  const L vn = simd::Dot(vc, g.n);
  const L elastic = Splat<L>(c.Y) * g.volume;
  L p;
  const L fn = NormalForce(c, elastic, vn, p);
  V fdis = (fn - elastic) * g.n;
  const V vt = vc - vn * g.n;
  const L vt2 = simd::SquaredNorm(vt);
  L pt = Splat<L>(0.0);
  const V ft = tangential(fn, g.n, vt, vt2, g.a2, pt);
  fdis += ft;
  p += pt;
  const V m = simd::Cross(g.n, ft);
  ta = -g.la * m;  // (la n) x (-F_t)
  tb = -g.lb * m;  // (-lb n) x F_t
  const V wrel = wb - wa;
  const L gw = Splat<L>(c.gamma_w);
  ta += gw * wrel;  // rolling friction
  tb -= gw * wrel;
  p += gw * simd::SquaredNorm(wrel);
  f = fdis + elastic * g.n;
  fd = fdis;
  power = p;
}

// The tangential spring of one contact under friction = "spring": `xi` holds its slip
// displacement [m] and receives the new one; `dt` is the time since xi was last updated
// (the slip v_t dt is added); `kappa` is k_t / (Y pi a^2). A null spring is the viscous law.
struct TangentialSpring {
  Vec3* xi = nullptr;
  double dt = 0;
  double kappa = 1;
};

// Tangential force on b (on the sphere, for the ground) at slip velocity vt (|vt|^2 = vt2) in
// the tangent plane of normal n, normal force fn and contact radius^2 a2, and its power
// -F_t . v_t into `power`: the viscous law, or the spring law when `spring` is given.
[[gnu::always_inline]] inline Vec3 TangentialForce(const ContactCoefficients& c, double fn,
                                                   const Vec3& n, const Vec3& vt, double vt2,
                                                   double a2, const TangentialSpring* spring,
                                                   double& power) {
  if (spring == nullptr) return ViscousTangentialForce(c, fn, vt, vt2, power);
  Vec3 xi = *spring->xi;
  const double l2 = xi.squaredNorm();
  if (l2 > 0.0) {  // into the current tangent plane, length kept
    xi -= xi.dot(n) * n;
    const double p2 = xi.squaredNorm();
    xi *= p2 > 0.0 ? std::sqrt(l2 / p2) : 0.0;
  }
  xi += spring->dt * vt;
  const double kt = spring->kappa * c.Y * kPi * a2;
  Vec3 ft = (-kt) * xi - c.gamma_t * vt;
  const double cap = c.mu_static * fn;
  const double f2 = ft.squaredNorm();
  if (f2 > cap * cap) {  // slip: the force cut to the Coulomb cone, xi to match it
    ft *= cap / std::sqrt(f2);
    if (kt > 0.0) {
      xi = (-1.0 / kt) * (ft + c.gamma_t * vt);
    } else {
      xi.setZero();
    }
  }
  *spring->xi = xi;
  power = -ft.dot(vt);
  return ft;
}

// Loads of one sphere pair (a, b): force on b (a gets -f) and its dissipative part (damping
// and friction; the rest is the elastic Y V n), torques on a and b (all dissipative).
struct PairLoads {
  Vec3 f = Vec3::Zero();
  Vec3 fd = Vec3::Zero();
  Vec3 ta = Vec3::Zero();
  Vec3 tb = Vec3::Zero();
};

// Contact of spheres a and b (one pair: PairLaw with double lanes, and the cases the SIMD
// lanes leave out). Returns false (and leaves `out` alone) when they do not overlap.
// `power` gets the dissipated power (normal damping, friction, rolling friction): >= 0 for
// the viscous law; with a `spring`, the tangential part is -F_t . v_t, which is negative while
// the spring is being unloaded (its stored energy returns).
[[gnu::always_inline]] inline bool SpherePairContact(const ContactCoefficients& c, const Vec3& xa,
                                                     const Vec3& xb, const Vec3& va, const Vec3& vb,
                                                     const Vec3& wa, const Vec3& wb, double ra,
                                                     double rb, PairLoads& out, double& power,
                                                     const TangentialSpring* spring = nullptr) {
  const Vec3 dx = xb - xa;
  const double d2 = dx.squaredNorm();
  const double rs = ra + rb;
  if (!(d2 < rs * rs)) return false;
  const double d = std::sqrt(d2);
  if (!(d > 1e-12 * rs)) return false;  // coincident centres: no direction
  LensGeometry<double, Vec3> g = LensContactGeometry(dx, d, ra, rb);
  if (!(d > std::abs(ra - rb))) {  // one sphere inside the other
    const double r_min = ra < rb ? ra : rb;
    g.volume = (4.0 / 3.0) * kPi * r_min * r_min * r_min;
    g.la = ra < rb ? 0.0 : d;
    g.lb = d - g.la;
    g.a2 = 0.0;
  }
  PairLaw(
      c, g, va, vb, wa, wb,
      [&](double fn, const Vec3& n, const Vec3& vt, double vt2, double a2, double& pt) {
        return TangentialForce(c, fn, n, vt, vt2, a2, spring, pt);
      },
      out.f, out.fd, out.ta, out.tb, power);
  return true;
}

// Contact of a sphere with the ground plane z = 0 (normal +z, contact point at the plane
// below the centre). Adds force and torque to f, t and the dissipative part of the force to
// fd; returns false without contact.
[[gnu::always_inline]] inline bool GroundContact(const ContactCoefficients& c, const Vec3& x,
                                                 const Vec3& v, const Vec3& w, double r, Vec3& f,
                                                 Vec3& t, Vec3& fd, double& power,
                                                 const TangentialSpring* spring = nullptr) {
  const double h = r - x.z();
  if (!(h > 0.0)) return false;
  const double volume = CapVolume(r, h);
  const double lever = x.z();  // contact point = x - lever e_z
  // v + w x (-lever e_z)
  const Vec3 vc(v.x() - lever * w.y(), v.y() + lever * w.x(), v.z());
  const double vn = vc.z();
  const double elastic = c.Y * volume;
  double p;
  const double fn = NormalForce(c, elastic, vn, p);
  Vec3 force(0.0, 0.0, fn - elastic);  // dissipative part first
  Vec3 torque = (-c.gamma_w) * w;
  p += c.gamma_w * w.squaredNorm();
  const double vt2 = vc.x() * vc.x() + vc.y() * vc.y();
  double pt = 0.0;
  const Vec3 ft = TangentialForce(c, fn, Vec3::UnitZ(), Vec3(vc.x(), vc.y(), 0.0), vt2,
                                  CapContactRadius2(r, h), spring, pt);
  const double fx = ft.x(), fy = ft.y();
  force.x() += fx;
  force.y() += fy;
  // (-lever e_z) x (fx, fy, 0) = lever (fy, -fx, 0)
  torque.x() += lever * fy;
  torque.y() -= lever * fx;
  p += pt;
  fd += force;
  force.z() += elastic;
  f += force;
  t += torque;
  power = p;
  return true;
}

// ---- The contact module ----------------------------------------------------------------------

// Diagnostics of the neighbour search.
struct ContactStats {
  std::int64_t rebuilds = 0;  // neighbour-list builds so far
  std::int64_t pairs = 0;     // pairs in the list (within cut-off + skin)
  std::int64_t ground_candidates = 0;
  std::int64_t active_spheres = 0;   // spheres with anything in the list
  std::int64_t touching = 0;         // sphere pairs in contact at the last evaluation (not those
                                     // skipped among sleeping spheres)
  std::int64_t touching_ground = 0;  // spheres on the ground at the last evaluation
  double skin = 0;                   // [m]
  double cell = 0;                   // [m] cell edge of the last build
};

// Time-step bound from contacts (see ContactModel::EstimateStability).
struct ContactStability {
  double omega = 0;  // [rad/s] stiffness bound, sqrt(k / m)
  std::int32_t omega_node = -1;
  double damping_rate = 0;  // [1/s] damping bound, c / m
  std::int32_t damping_node = -1;
};

class ContactModel {
 public:
  // Prepares the search for the spheres of `s` (radius, supports, rest positions = current
  // positions) and the element graph (exclusion rule). Throws InputError (message naming
  // `source` and the [contact] key) for a negative, zero or non-finite coefficient.
  void Initialize(const ContactOptions& options, const NodeState& s,
                  const std::vector<BeamParams>& elements, const std::string& source);

  bool enabled() const { return options_.enabled; }
  const ContactOptions& options() const { return options_; }

  // Adds the contact forces and torques at the current state to `out` and returns the
  // dissipated power [W] at the velocities of this evaluation. `intact` is the element flag
  // array. Allocation-free, except in a rebuild that outgrows the buffers. With the spring
  // friction law, `time` [s] is the clock of this evaluation: the springs slip by v_t times
  // the time since the last committed evaluation, and keep the result only with `commit`
  // (a trial evaluation, e.g. an integrator's start-up, leaves them as they were).
  double AddForces(const NodeState& s, const std::uint8_t* intact, NodeLoads& out, int threads,
                   double time = 0.0, bool commit = true);

  // Power of the dissipative contact loads of the last AddForces at the velocities of `s`
  // (the integrator's end-of-step velocities): -sum (f_d . v + t . w) [W]. For velocity
  // Verlet this is the exact discrete work of those loads over the step (docs/model.md).
  double DissipatedPower(const NodeState& s, int threads) const;
  // The same as a step of a parallel region (every thread of the team calls it and gets the
  // sum; it has one barrier), bit for bit DissipatedPower(s, team size): an integrator's node
  // loop and this share one region (VelocityVerlet::Step).
  double DissipatedPowerInTeam(const NodeState& s) const;

  // Y times the integral of the overlap volume over all current contacts [J].
  double ElasticEnergy(const NodeState& s, const std::uint8_t* intact) const;

  // The Model calls this when the element joining spheres n0 and n1 is removed: from then on
  // they may collide (rule a); rule (b) exclusions are re-evaluated by a rebuild.
  void OnElementRemoved(std::int32_t n0, std::int32_t n1, const std::uint8_t* intact);

  // Upper estimates for the explicit time step: per free sphere, the stiffness Y pi a^2 and
  // the damping coefficients of kStabilityContacts sphere contacts along one line plus the
  // ground, with a the intersection radius at an overlap of max_overlap x radius.
  ContactStability EstimateStability(const NodeState& s) const;

  const ContactStats& stats() const { return stats_; }

  // Sleeping ([contact] sleep_velocity > 0; docs/contacts.md, "Sleeping spheres"). After every
  // step: a free sphere (no intact element, no support) at or below sleep_velocity (|v| and
  // |w| r) for sleep_time falls asleep: v = w = 0 and zero inverse mass and inertia, so the
  // integrator leaves it where it is. An asleep sphere wakes when a listed neighbour (either
  // side of a pair of the Verlet list, or of an extra pair) moves faster than sleep_velocity: it
  // takes the next step frozen with all its pairs evaluated ("waking"), then moves. Pass 1
  // skips an owner that is asleep with every listed partner asleep (those loads act on frozen
  // spheres only), the gather its ground contact. Returns the kinetic energy taken from the
  // spheres put to sleep [J] (the Model books it as contact dissipation). Allocation-free.
  bool sleeping() const { return sleep_on_; }
  double UpdateSleep(NodeState& s, double time, int threads);
  // After RestoreState (the node state and element flags restored from the same checkpoint):
  // which spheres may sleep from the restored `intact` flags, the sleeping spheres' inverse
  // masses to zero, the skip flags from the restored states.
  void FreezeSleeping(NodeState& s, const std::uint8_t* intact);
  // Before a restore into a model that may have spheres asleep: their inverse masses back.
  void ThawSleeping(NodeState& s);
  // Spheres asleep or waking after the last UpdateSleep.
  std::int64_t asleep() const { return asleep_; }
  // Per sphere: 0 awake, 1 asleep, 2 waking (empty when sleeping is off).
  const std::vector<std::uint8_t>& sleep_state() const { return sleep_; }
  static constexpr std::uint8_t kAwake = 0, kAsleep = 1, kWaking = 2;

  // Sphere pairs per batch of the pair law's SIMD lanes (contact.cpp): 2 or 4 where this build
  // and CPU have them (4 needs AVX; 1 in a build without vector extensions). Every width gives
  // every pair the scalar law's loads bit for bit, so the choice changes the speed, never the
  // trajectory. The default is the widest (`rubble run --contact-lanes` picks another);
  // SetPairLanes throws std::invalid_argument for a width not available.
  static bool PairLanesAvailable(int width);
  static int DefaultPairLanes();
  int pair_lanes() const { return pair_lanes_; }
  void SetPairLanes(int width);
  // Spheres and listed pairs in each thread's owner range of the last force evaluation
  // (empty before one): how evenly pass 1's work is split (tests, diagnostics).
  struct OwnerRange {
    std::int64_t spheres = 0, pairs = 0;
  };
  std::vector<OwnerRange> OwnerRanges() const;

  // The search's state for a checkpoint (names "contact/..."): the Verlet list as built (its
  // reference positions decide the next rebuild; its order is the force sum's), the pairs
  // freed since, the flags and the statistics. Restore validates the sizes against the `n`
  // spheres and throws InputError.
  void SaveState(Checkpoint& cp) const;
  void RestoreState(const Checkpoint& cp, std::size_t n);

  // Number of sphere contacts counted per sphere by EstimateStability (an alternating mode
  // along a line of spheres, as the highest mode of a chain: 4 k / m).
  static constexpr double kStabilityContacts = 2.0;

 private:
  // The Verlet list: every pair once, grouped by owner (CSR fwd_offset), with the reverse
  // side: pair k's loads on `other` go to slot rev_slot[k] of other's range in rev_offset.
  struct NeighbourList {
    std::vector<std::int32_t> owner, other;  // [K]
    std::vector<std::int32_t> fwd_offset, rev_offset, rev_slot;
    std::vector<std::int32_t> rev_owner;  // [K] owner of reverse slot r (sleeping only)
    std::vector<std::int32_t> active;     // spheres with entries or near the ground
    std::vector<std::uint8_t> ground;     // [N] 1 = ground candidate
    std::vector<Vec3> x_build;            // positions at the build
    double cell = 0;
  };
  struct Entry {
    std::int32_t owner, other;
  };
  struct CellKey {
    std::int32_t x, y, z;
  };

  // Builds `list` from the current positions. Called by every thread of a parallel region
  // (the work is shared; results do not depend on the team size) or outside one (serial).
  void Build(const NodeState& s, const std::uint8_t* intact, NeighbourList& list) const;
  void FinishBuild(const NodeState& s, NeighbourList& list, int nt) const;  // CSRs, active set
  bool NeedsRebuild(const NodeState& s, const NeighbourList& list, int threads) const;
  // True when the candidate pair (a, b) must not collide now (rules a and b).
  bool Excluded(const NodeState& s, std::int32_t a, std::int32_t b,
                const std::uint8_t* intact) const;
  // Spring law across a rebuild: the non-zero springs of the listed and extra pairs, sorted
  // by (lower, higher) node, before the build; a new list's pair takes its old spring.
  void CollectSprings();
  Vec3 CarriedSpring(std::int32_t a, std::int32_t b) const;

  ContactOptions options_;
  double skin_ = 0;
  double r_max_ = 0;
  bool built_ = false;
  bool dirty_ = true;
  bool rule_b_possible_ = false;         // some two-hop pair overlaps at rest
  NodeElementAdjacency bonds_;           // node -> elements (adjacency.hpp)
  std::vector<std::int32_t> bond_node_;  // [2 E] the other end's node of each bonds_ entry
  std::int32_t BondElement(std::int32_t k) const {
    return NodeElementAdjacency::Element(bonds_.entry[k]);
  }
  std::vector<Vec3> x_rest_;
  std::vector<std::uint8_t> held_;  // 1 = position fixed (pinned or clamped)
  NeighbourList list_;
  // Per-pair scratch, sized with the list.
  struct OtherLoads {  // loads of a pair on its `other` sphere (zero when not touching)
    Vec3 f = Vec3::Zero(), fd = Vec3::Zero(), t = Vec3::Zero();
  };
  std::vector<OtherLoads> other_loads_;        // [K], in reverse-CSR order (shared receivers only)
  std::vector<OtherLoads> rev_acc_;            // [N] scatter accumulators of the other receivers
  std::vector<std::uint8_t> shared_receiver_;  // [N] 1 = pairs from several owner ranges
  int partition_threads_ = 0;                  // team size shared_receiver_ was computed for
  // Ends of the threads' owner ranges in list_.active: owner_end_[t + 1] is thread t's end
  // (owner_end_[0] = 0). Split by work, a sphere plus its pairs (MarkSharedReceivers).
  std::vector<std::int64_t> owner_end_;
  std::int64_t OwnerRangeEnd(int t) const { return owner_end_[static_cast<std::size_t>(t + 1)]; }
  void MarkSharedReceivers(int team);
  // AddForces' steps, in its order (contact.cpp). All but AddExtraPairs run inside its one
  // parallel region, called by every thread.
  struct SpringStep {  // the spring law's part of an evaluation
    bool on = false;   // friction = "spring"
    double dt = 0, kappa = 1;
    bool commit = true;
  };
  struct ThreadSums {  // dissipated power, touching pairs, spheres on the ground
    double power = 0, touching = 0, on_ground = 0;
  };
  void SkinCheck(const NodeState& s, const NeighbourList& list, double& worst) const;
  void Rebuild(const NodeState& s, const std::uint8_t* intact, bool springs);
  void PartitionOwners();
  void SumOwnerPairs(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                     ThreadSums& sums);
  template <int W>
  void SumOwnerPairsLanes(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                          ThreadSums& sums);
  void SumOwnerPairsAvx(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                        ThreadSums& sums);  // SumOwnerPairsLanes<4> compiled for AVX
  int pair_lanes_ = DefaultPairLanes();
  void GatherAndGround(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                       ThreadSums& sums);
  void AddExtraPairs(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                     ThreadSums& sums);
  // Per-sphere dissipative contact force and contact torque of the last AddForces (zero
  // outside the active set).
  std::vector<Vec3> node_fd_, node_t_;
  mutable std::vector<double> thread_partials_;
  void DissipatedPowerPart(const NodeState& s) const;
  double DissipatedPowerSum(const NodeState& s, int slots) const;
  // Build scratch (hashed cell grid, per-thread entry buffers), reused between builds.
  mutable std::vector<std::int32_t> cell_start_, cell_items_, cell_fill_;
  mutable std::vector<CellKey> cell_key_;
  mutable std::vector<std::vector<Entry>> thread_entries_;
  // Pairs freed by element removals since the last build, with their loads of the last step.
  std::vector<std::array<std::int32_t, 2>> extra_pairs_;
  std::vector<PairLoads> extra_loads_;
  std::vector<std::uint8_t> extra_touch_;
  // Spring friction law (options_.friction): slip displacements of the listed pairs (list
  // order), of the extra pairs and of each sphere on the ground, and the clock of their last
  // committed update.
  bool springs_ = false;
  std::vector<Vec3> pair_xi_, extra_xi_, ground_xi_;
  double spring_time_ = 0.0;
  bool spring_time_set_ = false;
  struct SpringCarry {
    std::int32_t lo, hi;
    Vec3 xi;
  };
  std::vector<SpringCarry> carry_;  // rebuild scratch
  ContactStats stats_;
  // Sleeping (UpdateSleep): per sphere its state, pass 1's skip flag, "faster than
  // sleep_velocity" at the last update, "may sleep" (free), the time it became slow (-1: not
  // slow) and its inverse mass and inertia while frozen.
  bool sleep_on_ = false;
  double sleep_v2_ = 0.0;
  std::vector<std::uint8_t> sleep_, sleep_skip_, sleep_fast_, sleep_free_;
  std::vector<double> slow_since_, sleep_inv_mass_, sleep_inv_inertia_;
  std::int64_t asleep_ = 0;  // asleep or waking: pass 1 reads the skip flags while > 0
  void SleepFreeFlag(std::int32_t i, const std::uint8_t* intact);
  // Sphere i's inverse mass and inertia kept aside and zeroed (it stays where it is), or back.
  void Freeze(NodeState& s, std::size_t i);
  void Thaw(NodeState& s, std::size_t i) const;
  // skip[i] = asleep with every forward partner asleep: a worksharing loop of a parallel
  // region (with its barrier), after UpdateSleep's wake pass and after a rebuild.
  void SleepSkipFlags();
  void FillReverseOwners(NeighbourList& list) const;
};

}  // namespace rubble
