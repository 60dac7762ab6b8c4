// GCC notes that the lane helpers it instantiates for four lanes would pass them in memory if
// called from code without AVX: they are not (KickDriftRangeAvx inlines every one of them, as
// beam_batch.cpp's kernel; its disassembly calls only libm).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#include <omp.h>

#include <algorithm>
#include <cstdint>

#include "rubble/engine/integrator.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/simd.hpp"

namespace rubble {

std::unique_ptr<Integrator> MakeIntegrator(IntegratorKind kind) {
  switch (kind) {
    case IntegratorKind::kGear5:
      return std::make_unique<Gear5>();
    case IntegratorKind::kVerlet:
      return std::make_unique<VelocityVerlet>();
  }
  return nullptr;
}

// ---------------------------------------------------------------- Gear5

namespace {

// r <- A r for the upper-triangular Pascal matrix A (r0 + r1 + ... + r5, r1 + 2 r2 + 3 r3 +
// 4 r4 + 5 r5, ...) by repeated additions (a Taylor shift): 15 additions per component instead
// of 10 multiplications and 15 additions; same values up to round-off. r5 is unchanged.
inline void PascalPredict(double& r0, double& r1, double& r2, double& r3, double& r4, double r5) {
  r4 += r5, r3 += r4, r2 += r3, r1 += r2, r0 += r1;  // r0 is final
  r4 += r5, r3 += r4, r2 += r3, r1 += r2;            // r1 is final
  r4 += r5, r3 += r4, r2 += r3;
  r4 += r5, r3 += r4;
  r4 += r5;
}

// Nodes per block of the predictor: its three passes over a block (Magnus terms, Pascal
// matrix on flat components, orientations) stay in the L1 cache.
constexpr std::int64_t kPredictorBlock = 32;
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are read as flat doubles");

}  // namespace

void Gear5::Initialize(Model& model, double dt) {
  dt_ = dt;
  const std::size_t n = model.NumNodes();
  for (auto& r : r_) r.assign(n, Vec3::Zero());
  for (auto& p : p_) p.assign(n, Vec3::Zero());
  q_start_.assign(n, Quat::Identity());
  loads_.Resize(n);
  Restart(model);
}

void Gear5::Restart(Model& model) {
  // Starting values of the scaled derivatives. Zero third and fourth derivatives would leave
  // a one-off velocity error O(dt^2) that persists (the scheme would be second order); they
  // are taken instead from central differences of the accelerations along the trajectory,
  // accurate enough for fourth-order global error (the fifth derivative starts at zero).
  NodeState& s = model.nodes();
  const std::size_t n = s.size();
  const double h = dt_;
  // Scratch (allocation here is fine: Restart is not part of the time-step loop).
  std::vector<Vec3> x0 = s.x, v0 = s.v, w0 = s.w;
  std::vector<Quat> q0 = s.q;
  model.ComputeForces(loads_, /*commit=*/false);
  std::vector<Vec3> a0(n), al0(n), ap(n), alp(n);
  for (std::size_t i = 0; i < n; ++i) {
    a0[i] = s.inv_mass[i] * loads_.f[i];
    al0[i] = s.inv_inertia[i] * loads_.t[i];
  }
  for (int sign = 1; sign >= -1; sign -= 2) {
    const double e = sign * h;
    for (std::size_t i = 0; i < n; ++i) {
      s.x[i] = x0[i] + e * v0[i] + (0.5 * e * e) * a0[i];
      s.v[i] = v0[i] + e * a0[i];
      s.w[i] = w0[i] + e * al0[i];
      s.q[i] = (QuatFromRotationVector(e * w0[i] + (0.5 * e * e) * al0[i]) * q0[i]).normalized();
    }
    model.ComputeForces(loads_, /*commit=*/false);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3 a = s.inv_mass[i] * loads_.f[i], al = s.inv_inertia[i] * loads_.t[i];
      if (sign > 0) {
        ap[i] = a;
        alp[i] = al;
      } else {
        // jerk = (a+ - a-) / 2h, snap = (a+ - 2 a0 + a-) / h^2
        r_[3][i] = (h * h * h / 6.0) * (ap[i] - a) / (2 * h);
        r_[4][i] = (h * h * h * h / 24.0) * (ap[i] - 2.0 * a0[i] + a) / (h * h);
        p_[3][i] = (h * h * h / 6.0) * (alp[i] - al) / (2 * h);
        p_[4][i] = (h * h * h * h / 24.0) * (alp[i] - 2.0 * al0[i] + al) / (h * h);
      }
    }
  }
  s.x = x0;
  s.v = v0;
  s.w = w0;
  s.q = q0;
  for (std::size_t i = 0; i < n; ++i) {
    r_[1][i] = h * v0[i];
    r_[2][i] = (0.5 * h * h) * a0[i];
    r_[5][i].setZero();
    p_[1][i] = h * w0[i];
    p_[2][i] = (0.5 * h * h) * al0[i];
    p_[5][i].setZero();
  }
  model.ComputeForces(loads_, /*commit=*/false);  // leave the loads of the actual state
}

void Gear5::Step(Model& model) {
  NodeState& s = model.nodes();
  const std::int64_t n = static_cast<std::int64_t>(s.size());
  const double dt = dt_, inv_dt = 1.0 / dt_, h2 = 0.5 * dt_ * dt_;
  const int nt = model.threads() > 0 ? model.threads() : omp_get_max_threads();
  Vec3 *r1 = r_[1].data(), *r2 = r_[2].data(), *r3 = r_[3].data(), *r4 = r_[4].data(),
       *r5 = r_[5].data();
  Vec3 *p0 = p_[0].data(), *p1 = p_[1].data(), *p2 = p_[2].data(), *p3 = p_[3].data(),
       *p4 = p_[4].data(), *p5 = p_[5].data();
  Vec3 *x = s.x.data(), *v = s.v.data(), *w = s.w.data();
  Quat *q = s.q.data(), *q_start = q_start_.data();
  // Nodes whose orientation is not integrated keep q (their w is).
  const std::uint8_t* oriented = s.oriented.empty() ? nullptr : s.oriented.data();
  // Predictor: Taylor series (Pascal matrix) on the scaled derivatives, by blocks of nodes.
  const std::int64_t blocks = (n + kPredictorBlock - 1) / kPredictorBlock;
#pragma omp parallel for schedule(static) num_threads(nt)
  for (std::int64_t block = 0; block < blocks; ++block) {
    const std::int64_t i0 = block * kPredictorBlock;
    const std::int64_t i1 = std::min(n, i0 + kPredictorBlock);
    // Rotation increment over the step: the integral of w (the polynomial's increment) plus
    // the second Magnus term -1/2 int(phi x phi') ds, which makes the orientation update
    // fourth order when w changes direction (exact integrals of the Gear polynomial). The
    // Magnus term needs this step's p1..p5: into p0 first, the increment is added below.
    for (std::int64_t i = i0; i < i1; ++i) {
      const Vec3 b1 = p1[i], b2 = p2[i], b3 = p3[i], b4 = p4[i], b5 = p5[i];
      p0[i] = (-0.5) * (b1.cross((1.0 / 3.0) * b2 + 0.5 * b3 + 0.6 * b4 + (2.0 / 3.0) * b5) +
                        b2.cross(0.2 * b3 + (1.0 / 3.0) * b4 + (3.0 / 7.0) * b5) +
                        b3.cross((1.0 / 7.0) * b4 + 0.25 * b5) + b4.cross((1.0 / 9.0) * b5));
    }
    // The Pascal matrix acts on every Cartesian component alike: flat arrays, vectorised
    // across nodes. p0 becomes the predicted rotation increment.
    double* __restrict xs = x[i0].data();
    double* __restrict vs = v[i0].data();
    double* __restrict ws = w[i0].data();
    double* __restrict r1s = r1[i0].data();
    double* __restrict r2s = r2[i0].data();
    double* __restrict r3s = r3[i0].data();
    double* __restrict r4s = r4[i0].data();
    const double* __restrict r5s = r5[i0].data();
    double* __restrict p0s = p0[i0].data();
    double* __restrict p1s = p1[i0].data();
    double* __restrict p2s = p2[i0].data();
    double* __restrict p3s = p3[i0].data();
    double* __restrict p4s = p4[i0].data();
    const double* __restrict p5s = p5[i0].data();
    const std::int64_t components = 3 * (i1 - i0);
    for (std::int64_t j = 0; j < components; ++j) {
      double a0 = xs[j], a1 = r1s[j], a2 = r2s[j], a3 = r3s[j], a4 = r4s[j];
      PascalPredict(a0, a1, a2, a3, a4, r5s[j]);
      xs[j] = a0, r1s[j] = a1, r2s[j] = a2, r3s[j] = a3, r4s[j] = a4;
      vs[j] = inv_dt * a1;
      double b0 = p0s[j], b1 = p1s[j], b2 = p2s[j], b3 = p3s[j], b4 = p4s[j];
      PascalPredict(b0, b1, b2, b3, b4, p5s[j]);
      p0s[j] = b0, p1s[j] = b1, p2s[j] = b2, p3s[j] = b3, p4s[j] = b4;
      ws[j] = inv_dt * b1;
    }
    for (std::int64_t i = i0; i < i1; ++i) {
      if (oriented != nullptr && !oriented[i]) continue;
      const Quat q0 = q[i];
      q_start[i] = q0;
      q[i] = QuatRenormalized(QuatMul(QuatFromRotationVector(p0[i]), q0));
    }
  }
  const double power = model.ComputeForces(loads_);
  // Corrector with the error in the second derivative.
#pragma omp parallel for schedule(static) num_threads(nt)
  for (std::int64_t i = 0; i < n; ++i) {
    const Vec3 d = (h2 * s.inv_mass[i]) * loads_.f[i] - r2[i];
    s.x[i] += kC[0] * d;
    r1[i] += kC[1] * d;
    r2[i] += kC[2] * d;
    r3[i] += kC[3] * d;
    r4[i] += kC[4] * d;
    r5[i] += kC[5] * d;
    s.v[i] = inv_dt * r1[i];
    const Vec3 dr = (h2 * s.inv_inertia[i]) * loads_.t[i] - p2[i];
    const Vec3 increment = p0[i] + kC[0] * dr;
    p1[i] += kC[1] * dr;
    p2[i] += kC[2] * dr;
    p3[i] += kC[3] * dr;
    p4[i] += kC[4] * dr;
    p5[i] += kC[5] * dr;
    s.w[i] = inv_dt * p1[i];
    if (oriented != nullptr && !oriented[i]) continue;
    q[i] = QuatRenormalized(QuatMul(QuatFromRotationVector(increment), q_start[i]));
  }
  model.AccumulateDamping(power * dt);
  model.AccumulateExternalWork(dt);
}

void Gear5::SaveState(Checkpoint& cp) const {
  const std::string name = Name();
  cp.PutBytes("integrator/name", StateType::kU8, name.size(), 1, name.data());
  // The scaled derivatives 1..5 of positions and rotation vectors (r0 are the positions; p0
  // and q_start_ are scratch of one step).
  for (int k = 1; k <= 5; ++k) {
    cp.Put("integrator/r" + std::to_string(k), r_[k]);
    cp.Put("integrator/p" + std::to_string(k), p_[k]);
  }
}

namespace {

void CheckIntegratorName(const Checkpoint& cp, const std::string& name) {
  std::vector<std::uint8_t> saved;
  cp.Get("integrator/name", saved);
  const std::string text(saved.begin(), saved.end());
  if (text != name) {
    throw InputError("checkpoint of integrator '" + text + "', this run uses '" + name + "'");
  }
}

}  // namespace

void Gear5::RestoreState(const Checkpoint& cp, std::size_t nodes) {
  CheckIntegratorName(cp, Name());
  const std::int64_t n = static_cast<std::int64_t>(nodes);
  for (int k = 1; k <= 5; ++k) {
    cp.Get("integrator/r" + std::to_string(k), r_[k], n);
    cp.Get("integrator/p" + std::to_string(k), p_[k], n);
  }
}

// ---------------------------------------------------------------- VelocityVerlet

void VelocityVerlet::Initialize(Model& model, double dt) {
  dt_ = dt;
  loads_.Resize(model.NumNodes());
  Restart(model);
}

void VelocityVerlet::Restart(Model& model) {
  last_power_ = model.ComputeForces(loads_, /*commit=*/false);
}

void VelocityVerlet::SaveState(Checkpoint& cp) const {
  const std::string name = Name();
  cp.PutBytes("integrator/name", StateType::kU8, name.size(), 1, name.data());
  // The loads of the last evaluation (the next step's first kick) and its damping power.
  cp.Put("integrator/f", loads_.f);
  cp.Put("integrator/t", loads_.t);
  cp.PutScalar("integrator/last_power", last_power_);
}

void VelocityVerlet::RestoreState(const Checkpoint& cp, std::size_t nodes) {
  CheckIntegratorName(cp, Name());
  const std::int64_t n = static_cast<std::int64_t>(nodes);
  cp.Get("integrator/f", loads_.f, n);
  cp.Get("integrator/t", loads_.t, n);
  last_power_ = cp.GetScalar<double>("integrator/last_power");
}

namespace {

// VerletKickDrift for node i alone, without its rotation (a node whose orientation is not
// integrated: NodeState::oriented).
inline void KickDriftTranslateNode(NodeState& s, const NodeLoads& l, std::int64_t i, double dt,
                                   double half) {
  s.v[i] += (half * s.inv_mass[i]) * l.f[i];
  s.w[i] += (half * s.inv_inertia[i]) * l.t[i];
  s.x[i] += dt * s.v[i];
}

// VerletKickDrift for node i alone.
inline void KickDriftNode(NodeState& s, const NodeLoads& l, std::int64_t i, double dt,
                          double half) {
  KickDriftTranslateNode(s, l, i, dt, half);
  s.q[i] = QuatRenormalized(QuatMul(QuatFromRotationVector(dt * s.w[i]), s.q[i]));
}

#if RUBBLE_SIMD
// KickDriftTranslateNode's v, w and x for nodes i .. i + W in W lanes, not yet stored.
template <int W>
struct KickedLanes {
  simd::V3<simd::Pack<W>> v, w, x;
};

template <int W>
[[gnu::always_inline]] inline KickedLanes<W> KickLanes(const NodeState& s, const NodeLoads& l,
                                                       std::int64_t i, double dt, double half) {
  using L = simd::Pack<W>;
  using simd::Splat;
  const auto load3 = [](const Vec3* p) {
    return simd::Gather3<L>([&](int k) -> const Vec3& { return p[k]; });
  };
  const auto load = [](const double* p) { return simd::Gather<L>([&](int k) { return p[k]; }); };
  const L h = Splat<L>(half);
  KickedLanes<W> out;
  out.v = load3(&s.v[i]) + (h * load(&s.inv_mass[i])) * load3(&l.f[i]);
  out.w = load3(&s.w[i]) + (h * load(&s.inv_inertia[i])) * load3(&l.t[i]);
  out.x = load3(&s.x[i]) + Splat<L>(dt) * out.v;
  return out;
}

template <int W>
[[gnu::always_inline]] inline void StoreKicked(NodeState& s, std::int64_t i,
                                               const KickedLanes<W>& kicked) {
  for (int k = 0; k < W; ++k) {
    s.v[i + k] = simd::Lane(kicked.v, k);
    s.w[i + k] = simd::Lane(kicked.w, k);
    s.x[i + k] = simd::Lane(kicked.x, k);
  }
}

// KickDriftNode for nodes i .. i + W in W lanes, the same operations in the same order
// (math.hpp's HalfAngleSeries, QuatMul, RenormalizeFactor; Eigen's
// squared norms: (x^2 + y^2) + z^2 for a Vec3, (x^2 + z^2) + (y^2 + w^2) for a Quat's
// coefficients x, y, z, w); false, with nothing written, when a lane needs the other branch of
// either.
template <int W>
[[gnu::always_inline]] inline bool KickDriftLanes(NodeState& s, const NodeLoads& l, std::int64_t i,
                                                  double dt, double half) {
  using L = simd::Pack<W>;
  using V = simd::V3<L>;
  using simd::Splat;
  const KickedLanes<W> kicked = KickLanes<W>(s, l, i, dt, half);
  const V phi = Splat<L>(dt) * kicked.w;
  const L a2 = simd::SquaredNorm(phi);
  if (!simd::All(a2 < Splat<L>(kHalfAngleSeriesLimit))) return false;
  L c, sh;
  HalfAngleSeries(a2, c, sh);
  const simd::Q4<L> dq{c, sh * phi.x, sh * phi.y, sh * phi.z};
  const simd::Q4<L> q =
      simd::Mul(dq, simd::GatherQ<L>([&](int k) -> const Quat& { return s.q[i + k]; }));
  const L n2 = (q.x * q.x + q.z * q.z) + (q.y * q.y + q.w * q.w);
  if (!simd::All(simd::Abs(n2 - Splat<L>(1.0)) < Splat<L>(kRenormalizeLimit))) return false;
  const L r = RenormalizeFactor(n2);
  StoreKicked<W>(s, i, kicked);
  for (int k = 0; k < W; ++k) {
    s.q[i + k] = Quat(r[k] * q.w[k], r[k] * q.x[k], r[k] * q.y[k], r[k] * q.z[k]);
  }
  return true;
}

// Nodes [begin, end), all oriented or none.
template <int W>
[[gnu::always_inline]] inline void KickDriftRunLanes(NodeState& s, const NodeLoads& l,
                                                     std::int64_t begin, std::int64_t end,
                                                     double dt, bool oriented) {
  const double half = 0.5 * dt;
  std::int64_t i = begin;
  if (!oriented) {
    for (; i + W <= end; i += W) StoreKicked<W>(s, i, KickLanes<W>(s, l, i, dt, half));
    for (; i < end; ++i) KickDriftTranslateNode(s, l, i, dt, half);
    return;
  }
  for (; i + W <= end; i += W) {
    if (KickDriftLanes<W>(s, l, i, dt, half)) continue;
    for (int k = 0; k < W; ++k) KickDriftNode(s, l, i + k, dt, half);
  }
  for (; i < end; ++i) KickDriftNode(s, l, i, dt, half);
}
#endif

// The end of the run of nodes from `begin` (before `end`) that are all oriented or all not
// (NodeState::oriented; empty: all are).
std::int64_t RunEnd(const NodeState& s, std::int64_t begin, std::int64_t end) {
  if (s.oriented.empty()) return end;
  const std::uint8_t* o = s.oriented.data();
  const std::uint8_t first = o[begin];
  std::int64_t i = begin + 1;
  while (i < end && o[i] == first) ++i;
  return i;
}

template <class Run>
inline void ForEachRun(const NodeState& s, std::int64_t begin, std::int64_t end, Run run) {
  for (std::int64_t i = begin; i < end;) {
    const std::int64_t stop = RunEnd(s, i, end);
    run(i, stop, s.oriented.empty() || s.oriented[i] != 0);
    i = stop;
  }
}

#if RUBBLE_SIMD
template <int W>
[[gnu::always_inline]] inline void KickDriftRangeLanes(NodeState& s, const NodeLoads& l,
                                                       std::int64_t begin, std::int64_t end,
                                                       double dt) {
  ForEachRun(s, begin, end, [&](std::int64_t b, std::int64_t e, bool oriented) {
    KickDriftRunLanes<W>(s, l, b, e, dt, oriented);
  });
}
#endif

void KickDriftRangeOneByOne(NodeState& s, const NodeLoads& l, std::int64_t begin, std::int64_t end,
                            double dt) {
  const double half = 0.5 * dt;
  ForEachRun(s, begin, end, [&](std::int64_t b, std::int64_t e, bool oriented) {
    if (oriented) {
      for (std::int64_t i = b; i < e; ++i) KickDriftNode(s, l, i, dt, half);
    } else {
      for (std::int64_t i = b; i < e; ++i) KickDriftTranslateNode(s, l, i, dt, half);
    }
  });
}

// Four lanes in a build for the default x86-64 target, on a CPU with AVX: one function
// compiled for AVX with the lanes inlined into it (simd.hpp, RUBBLE_SIMD_AVX_DISPATCH).
#if RUBBLE_SIMD_AVX_DISPATCH
__attribute__((target("avx"), flatten)) void KickDriftRangeAvx(NodeState& s, const NodeLoads& l,
                                                               std::int64_t begin, std::int64_t end,
                                                               double dt) {
  KickDriftRangeLanes<4>(s, l, begin, end, dt);
}
#endif

}  // namespace

int VerletKickDrift(NodeState& s, const NodeLoads& l, std::int64_t begin, std::int64_t end,
                    double dt, int width) {
  if (width == 0 || width >= 4) {
#if RUBBLE_SIMD && defined(__AVX__)
    KickDriftRangeLanes<4>(s, l, begin, end, dt);
    return 4;
#elif RUBBLE_SIMD_AVX_DISPATCH
    static const bool avx = simd::CpuHasAvx();
    if (avx) {
      KickDriftRangeAvx(s, l, begin, end, dt);
      return 4;
    }
#endif
  }
#if RUBBLE_SIMD
  if (width != 1) {
    KickDriftRangeLanes<2>(s, l, begin, end, dt);
    return 2;
  }
#endif
  KickDriftRangeOneByOne(s, l, begin, end, dt);
  return 1;
}

void VelocityVerlet::Step(Model& model) {
  NodeState& s = model.nodes();
  const std::int64_t n = static_cast<std::int64_t>(s.size());
  const double dt = dt_, half = 0.5 * dt_;
  const int nt = model.threads() > 0 ? model.threads() : omp_get_max_threads();
  // The first node loop in one contiguous range per thread, as schedule(static) splits it
  // (the element loop's ranges follow the same node order: docs/PERFORMANCE.md).
#pragma omp parallel num_threads(nt)
  {
    const std::int64_t team = omp_get_num_threads(), t = omp_get_thread_num();
    const std::int64_t q = n / team, r = n % team;
    const std::int64_t begin = t * q + std::min(t, r);
    VerletKickDrift(s, loads_, begin, begin + q + (t < r ? 1 : 0), dt);
  }
  const double power = model.ComputeForces(loads_);
  // The second half kick and the step's external work (the contacts' dissipated power at the
  // new velocities) in one region.
#pragma omp parallel num_threads(nt)
  {
#pragma omp for schedule(static)
    for (std::int64_t i = 0; i < n; ++i) {
      s.v[i] += (half * s.inv_mass[i]) * loads_.f[i];
      s.w[i] += (half * s.inv_inertia[i]) * loads_.t[i];
    }
    model.AccumulateExternalWorkInTeam(dt);
  }
  // Trapezoid on the dissipated power (both evaluations used half-step velocities).
  model.AccumulateDamping(0.5 * (power + last_power_) * dt);
  last_power_ = power;
}

}  // namespace rubble
