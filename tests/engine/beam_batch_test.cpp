// BeamComputeKinematicsBatch (SIMD lanes) against BeamComputeKinematics, element by element.
#include "rubble/engine/beam_batch.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "rubble/engine/math.hpp"
#include "rubble/engine/plastic.hpp"

namespace rubble {
namespace {

constexpr double kRoundOff = 1e-14;  // relative to each quantity's scale

// n elements between 2n nodes: chords of length ~0.2-0.5 m in random directions, random body
// frames at rest, then node displacements, rotations (`scale` rad) and velocities.
struct Batch {
  std::vector<Vec3> x, v, w;
  std::vector<Quat> q;
  std::vector<BeamParams> elements;
};

// aligned: chords near world x and body frames near the world's, as in a frame's beams, so that
// every lane takes the common path at small `scale`.
Batch MakeBatch(std::mt19937& rng, int n, double scale, bool aligned = false) {
  std::uniform_real_distribution<double> u(-1, 1);
  auto random_vec = [&] { return Vec3(u(rng), u(rng), u(rng)); };
  Batch b;
  for (int e = 0; e < n; ++e) {
    const Vec3 x0 = 10.0 * random_vec();
    const Vec3 dir = aligned ? Vec3(Vec3::UnitX() + 0.1 * random_vec()) : random_vec();
    const Vec3 chord = (0.2 + 0.3 * std::abs(u(rng))) * dir.normalized();
    const Quat q0 = QuatFromRotationVector((aligned ? 0.1 : 2.0) * random_vec());
    const Quat q1 = QuatFromRotationVector((aligned ? 0.1 : 2.0) * random_vec());
    // Rest frame: e1 along the chord, e3 from world z (as the Model builds it).
    Mat3 rest;
    rest.col(0) = chord.normalized();
    rest.col(2) = (Vec3::UnitZ() - Vec3::UnitZ().dot(rest.col(0)) * rest.col(0)).normalized();
    rest.col(1) = rest.col(2).cross(rest.col(0));
    BeamParams p;
    p.n0 = 2 * e;
    p.n1 = 2 * e + 1;
    p.L0 = chord.norm();
    p.b0 = q0.conjugate() * Quat(rest);
    p.b1 = q1.conjugate() * Quat(rest);
    b.elements.push_back(p);
    b.x.push_back(x0 + 0.01 * scale * random_vec());
    b.x.push_back(x0 + chord + 0.01 * scale * random_vec());
    b.q.push_back(QuatFromRotationVector(scale * random_vec()) * q0);
    b.q.push_back(QuatFromRotationVector(scale * random_vec()) * q1);
    for (int end = 0; end < 2; ++end) {
      b.v.push_back(random_vec());
      b.w.push_back(10.0 * random_vec());
    }
  }
  return b;
}

// Rotations are O(1) quaternion components' functions: their round-off is absolute.
void ExpectSame(const BeamKinematics& a, const BeamKinematics& b, int e) {
  auto near = [&](const Vec3& p, const Vec3& q, double s) {
    EXPECT_LT((p - q).norm(), kRoundOff * s) << "element " << e;
  };
  near(a.e1, b.e1, 1);
  near(a.e2, b.e2, 1);
  near(a.e3, b.e3, 1);
  near(a.theta0, b.theta0, 1);
  near(a.theta1, b.theta1, 1);
  EXPECT_NEAR(a.L, b.L, kRoundOff * a.L) << "element " << e;
  EXPECT_NEAR(a.strain, b.strain, kRoundOff) << "element " << e;
  EXPECT_NEAR(a.strain_rate, b.strain_rate, kRoundOff * 10) << "element " << e;
  EXPECT_NEAR(a.twist_rate, b.twist_rate, kRoundOff * 100) << "element " << e;
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(a.bend_rate[i], b.bend_rate[i], kRoundOff * 100);
}

void CompareWithScalar(const Batch& b) {
  const int n = static_cast<int>(b.elements.size()) / kBeamBatch * kBeamBatch;
  for (int e0 = 0; e0 < n; e0 += kBeamBatch) {
    BeamKinematics batch[kBeamBatch];
    BeamComputeKinematicsBatch(&b.elements[e0], b.x.data(), b.q.data(), b.v.data(), b.w.data(),
                               batch);
    for (int i = 0; i < kBeamBatch; ++i) {
      const BeamParams& p = b.elements[e0 + i];
      BeamKinematics one;
      BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                            b.w[p.n0], b.w[p.n1], one);
      ExpectSame(batch[i], one, e0 + i);
    }
  }
}

// Small deformations: the lanes' common path (taken by some batches at least; the frames'
// random orientations send the others to the scalar path).
TEST(BeamBatch, SmallRotationsMatchScalarKernel) {
  std::mt19937 rng(5);
  const Batch b = MakeBatch(rng, 64 * kBeamBatch, 1e-3);
  CompareWithScalar(b);
#if RUBBLE_SIMD
  int simd = 0;
  for (std::size_t e0 = 0; e0 + kBeamBatch <= b.elements.size(); e0 += kBeamBatch) {
    BeamKinematics k[kBeamBatch];
    const BeamParams* lanes[kBeamBatch];
    for (int i = 0; i < kBeamBatch; ++i) lanes[i] = &b.elements[e0 + i];
    simd +=
        beam_simd::Kinematics<kBeamBatch>(lanes, b.x.data(), b.q.data(), b.v.data(), b.w.data(), k);
  }
  EXPECT_GT(simd, 0);
#endif
}

// Large end rotations and every frame orientation: lanes leave the common path (scalar
// fallback) or stay on it, in any mix.
TEST(BeamBatch, LargeRotationsMatchScalarKernel) {
  std::mt19937 rng(6);
  CompareWithScalar(MakeBatch(rng, 64 * kBeamBatch, 0.5));
}

// Lanes gathered from anywhere, a short batch padded by repeating its last element (what
// Model::ComputeForces does over the intact elements): each lane is its element's result.
TEST(BeamBatch, GatheredAndRepeatedLanesMatchScalarKernel) {
  std::mt19937 rng(8);
  const Batch b = MakeBatch(rng, 16 * kBeamBatch, 1e-3);
  const int n = static_cast<int>(b.elements.size());
  std::uniform_int_distribution<int> pick(0, n - 1);
  for (int round = 0; round < 32; ++round) {
    const int count = 1 + round % kBeamBatch;
    const BeamParams* lanes[kBeamBatch];
    for (int i = 0; i < kBeamBatch; ++i) {
      lanes[i] = i < count ? &b.elements[pick(rng)] : lanes[count - 1];
    }
    BeamKinematics batch[kBeamBatch];
    BeamComputeKinematicsBatch(lanes, b.x.data(), b.q.data(), b.v.data(), b.w.data(), batch);
    for (int i = 0; i < kBeamBatch; ++i) {
      const BeamParams& p = *lanes[i];
      BeamKinematics one;
      BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                            b.w[p.n0], b.w[p.n1], one);
      ExpectSame(batch[i], one, static_cast<int>(lanes[i] - b.elements.data()));
    }
  }
}

// The run-time kernels (beam_batch.cpp: 4 lanes where the CPU has AVX, the build's own width)
// give every lane the scalar kernel's result bit for bit, on the common path and off it: the
// choice of width never changes a trajectory.
bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool SameBits(const Vec3& a, const Vec3& b) {
  return SameBits(a.x(), b.x()) && SameBits(a.y(), b.y()) && SameBits(a.z(), b.z());
}
void ExpectBitwiseSame(const BeamKinematics& a, const BeamKinematics& b, int e, int width) {
  EXPECT_TRUE(SameBits(a.e1, b.e1) && SameBits(a.e2, b.e2) && SameBits(a.e3, b.e3) &&
              SameBits(a.theta0, b.theta0) && SameBits(a.theta1, b.theta1) && SameBits(a.L, b.L) &&
              SameBits(a.strain, b.strain) && SameBits(a.strain_rate, b.strain_rate) &&
              SameBits(a.twist_rate, b.twist_rate) && SameBits(a.bend_rate[0], b.bend_rate[0]) &&
              SameBits(a.bend_rate[1], b.bend_rate[1]) &&
              SameBits(a.bend_rate[2], b.bend_rate[2]) && SameBits(a.bend_rate[3], b.bend_rate[3]))
      << "element " << e << ", width " << width;
}

TEST(BeamBatch, RunTimeKernelsMatchScalarKernelBitForBit) {
  std::vector<BeamBatchChoice> kernels;
  for (int width : {2, 4}) {
    const BeamBatchChoice k = BeamBatchKernelOfWidth(width);
    if (k.fn != nullptr) kernels.push_back(k);
  }
  ASSERT_FALSE(kernels.empty());
  EXPECT_EQ(kernels.front().width, kBeamBatch);  // the build's own width is always there
  const BeamBatchChoice chosen = BeamBatchKernel();
  EXPECT_TRUE(chosen.width == kBeamBatch || chosen.width == 4);
  std::mt19937 rng(9);
  for (double scale : {1e-3, 0.5}) {  // common path; lanes leaving it
    const Batch b = MakeBatch(rng, 64 * kMaxBeamBatch, scale, /*aligned=*/scale < 0.01);
    for (const BeamBatchChoice& kernel : kernels) {
      int simd_batches = 0;
      for (std::size_t e0 = 0; e0 + kernel.width <= b.elements.size(); e0 += kernel.width) {
        const BeamParams* lanes[kMaxBeamBatch];
        for (int i = 0; i < kernel.width; ++i) lanes[i] = &b.elements[e0 + i];
        BeamKinematics batch[kMaxBeamBatch];
        kernel.fn(lanes, b.x.data(), b.q.data(), b.v.data(), b.w.data(), batch);
#if RUBBLE_SIMD
        if (kernel.width == kBeamBatch) {  // 4 lanes run only inside the AVX kernel itself
          BeamKinematics probe[kMaxBeamBatch];
          simd_batches += beam_simd::Kinematics<kBeamBatch>(lanes, b.x.data(), b.q.data(),
                                                            b.v.data(), b.w.data(), probe);
        }
#endif
        for (int i = 0; i < kernel.width; ++i) {
          const BeamParams& p = *lanes[i];
          BeamKinematics one;
          BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                                b.w[p.n0], b.w[p.n1], one);
          ExpectBitwiseSame(batch[i], one, static_cast<int>(e0) + i, kernel.width);
        }
      }
#if RUBBLE_SIMD
      // Aligned small deformations: every batch on the lanes' path (so the 4-lane kernel's
      // lanes are what the comparison above checked).
      if (scale < 0.01 && kernel.width == kBeamBatch) {
        EXPECT_EQ(simd_batches, static_cast<int>(b.elements.size()) / kernel.width);
      }
#endif
    }
  }
}

// Small deformations of elements in every orientation (the chords and body frames at random):
// the frame quaternion takes each of Shepperd's four pivots (the trace, or the largest diagonal
// entry x, y or z of the frame matrix; a column's chord along world z has trace ~0), every
// batch stays in the lanes, and every lane is the scalar kernel's result bit for bit at each
// run-time width.
TEST(BeamBatch, EveryPivotOfTheFrameQuaternionRunsInLanesBitForBit) {
  std::mt19937 rng(12);
  Batch b = MakeBatch(rng, 256 * kMaxBeamBatch, 1e-3);
  // Each element turned as a whole by its own random rotation (nodes, orientations, velocities;
  // its rest frame turns with its nodes, so BeamParams stay), as MakeBatch's rest frames keep
  // e3 near world z.
  std::uniform_real_distribution<double> u(-1, 1);
  for (std::size_t e = 0; e < b.elements.size(); ++e) {
    const Quat r = QuatFromRotationVector(3.0 * Vec3(u(rng), u(rng), u(rng)));
    for (const std::int32_t n : {b.elements[e].n0, b.elements[e].n1}) {
      b.x[n] = r * b.x[n];
      b.q[n] = r * b.q[n];
      b.v[n] = r * b.v[n];
      b.w[n] = r * b.w[n];
    }
  }
  int pivots[4] = {0, 0, 0, 0};  // trace, y, z, x as ScaledFrameQuat tries them
  for (const BeamParams& p : b.elements) {
    BeamKinematics k;
    BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                          b.w[p.n0], b.w[p.n1], k);
    const double m00 = k.e1.x(), m11 = k.e2.y(), m22 = k.e3.z();
    const int pivot = (m00 + m11) + m22 > 0     ? 0
                      : m11 > m00 && m11 >= m22 ? 1
                      : m22 > m00 && m22 > m11  ? 2
                                                : 3;
    ++pivots[pivot];
  }
  for (int pivot = 0; pivot < 4; ++pivot) EXPECT_GT(pivots[pivot], 20) << "pivot " << pivot;
  for (int width : {2, 4}) {
    const BeamBatchChoice kernel = BeamBatchKernelOfWidth(width);
    if (kernel.fn == nullptr) continue;
    for (std::size_t e0 = 0; e0 + width <= b.elements.size(); e0 += width) {
      const BeamParams* lanes[kMaxBeamBatch];
      for (int i = 0; i < width; ++i) lanes[i] = &b.elements[e0 + i];
      BeamKinematics batch[kMaxBeamBatch];
      kernel.fn(lanes, b.x.data(), b.q.data(), b.v.data(), b.w.data(), batch);
#if RUBBLE_SIMD
      if (width == kBeamBatch) {
        BeamKinematics probe[kMaxBeamBatch];
        EXPECT_TRUE(beam_simd::Kinematics<kBeamBatch>(lanes, b.x.data(), b.q.data(), b.v.data(),
                                                      b.w.data(), probe))
            << "batch at element " << e0;
      }
#endif
      for (int i = 0; i < width; ++i) {
        const BeamParams& p = *lanes[i];
        BeamKinematics one;
        BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                              b.w[p.n0], b.w[p.n1], one);
        ExpectBitwiseSame(batch[i], one, static_cast<int>(e0) + i, width);
      }
    }
  }
}

// The element loop's kernel (BeamBatchChoice::loads, kinematics and laws in lanes) against the
// element-by-element laws of Model::ComputeForces (PlasticReturn, BeamElasticForces,
// BeamAddDamping, BeamNodalLoads), bit for bit, elastic and plastic. Plastic data is chosen so
// that one element in four sits at the edge of yielding (its thresholds 0.6-1.6 x its trial
// effective rotation, with psi < 1 against the service sign and the compression bonus in play),
// the rest far from it: the lanes must take exactly the batches where no element yields.
TEST(BeamBatch, LoadsKernelsMatchTheElementLawsBitForBit) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1, 1);
  const int n = 1024 * kMaxBeamBatch;
  Batch b = MakeBatch(rng, n, 1e-3, /*aligned=*/true);
  std::vector<PlasticParams> params(n);
  std::vector<PlasticState> state(n);
  for (int e = 0; e < n; ++e) {
    BeamParams& p = b.elements[e];
    p.EA = 1e9 * (1 + 0.1 * u(rng));
    p.EIy = 1e6 * (1 + 0.1 * u(rng));
    p.EIz = 2e6 * (1 + 0.1 * u(rng));
    p.GJ = 5e5 * (1 + 0.1 * u(rng));
    p.gamma_L = 100;
    p.gamma_T = 1;
    p.gamma_B = 10;
    BeamKinematics k;
    BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                          b.w[p.n0], b.w[p.n1], k);
    PlasticState& h = state[e];
    h.eps_pl = (e % 2 ? 1.0 : -1.0) * 2.0 * std::abs(k.strain) * std::abs(u(rng));  // el < 0 too
    for (double& r : h.rot_pl) r = 1e-4 * u(rng);
    h.service_sign[0] = static_cast<std::int8_t>(e % 3 - 1);
    h.service_sign[1] = static_cast<std::int8_t>(1 - e % 3);
    PlasticParams& pp = params[e];
    pp.enabled = true;
    pp.psi = 0.7;
    pp.beta = 0.2;
    const bool edge = rng() % 4 == 0;
    for (int axis = 0; axis < 2; ++axis) {
      const BendingTrialOf<double> t =
          BendingTrial(k.theta0[axis + 1], k.theta1[axis + 1], h.rot_pl[axis], h.rot_pl[2 + axis]);
      const double f = std::max(std::abs(t.f0), std::abs(t.f1));
      pp.phi_y[axis] = edge ? f * (1.1 + 0.5 * u(rng)) : 1e3 * f + 1.0;
      pp.comp_coef[axis] = edge ? 0.1 * f / (std::abs(k.strain) + 1e-12) : 0.0;
    }
    pp.eps_y = pp.eps_yc = edge && rng() % 4 == 0 ? 0.5 * std::abs(k.strain - h.eps_pl) : 1.0;
  }
  // Mode 2: the beta = 0 failure rule, whose index the lanes evaluate every step (damage);
  // a lane at index >= 1 (by the axial term or the thresholds without the compression bonus,
  // even where it does not yield) sends its batch to the caller.
  std::vector<PlasticParams> params_b0 = params;
  for (PlasticParams& pp : params_b0) pp.beta = 0;
  for (const int mode : {0, 1, 2}) {
    const bool plastic = mode > 0;
    const std::vector<PlasticParams>& pl = mode == 2 ? params_b0 : params;
    for (int width : {2, 4}) {
      const BeamBatchChoice kernel = BeamBatchKernelOfWidth(width);
      if (kernel.loads == nullptr) continue;
      int lanes_taken = 0, yielding_batches = 0, failing_batches = 0;
      std::vector<float> damage(n, -1.0f);
      for (int e0 = 0; e0 + width <= n; e0 += width) {
        const BeamParams* lanes[kMaxBeamBatch];
        BeamLaneLaws laws;
        laws.plastic = plastic;
        laws.failure_index = mode == 2;
        BeamLoads out[kMaxBeamBatch];
        for (int i = 0; i < width; ++i) {
          lanes[i] = &b.elements[e0 + i];
          laws.params[i] = &pl[e0 + i];
          laws.state[i] = &state[e0 + i];
          laws.out[i] = &out[i];
          laws.damage[i] = &damage[e0 + i];
        }
        BeamKinematics batch[kMaxBeamBatch];
        double power[kMaxBeamBatch];
        const bool took = kernel.loads(lanes, &laws, b.x.data(), b.q.data(), b.v.data(), b.w.data(),
                                       batch, power);
        bool any_yield = false, any_fail = false;
        for (int i = 0; i < width; ++i) {
          const BeamParams& p = *lanes[i];
          BeamKinematics k;
          BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                                b.w[p.n0], b.w[p.n1], k);
          if (!took) ExpectBitwiseSame(batch[i], k, e0 + i, width);
          BeamForces f;
          const double twist = k.theta1.x() - k.theta0.x();
          if (plastic) {
            PlasticState h = state[e0 + i];
            const PlasticUpdate r =
                PlasticReturn(p, pl[e0 + i], h, k.strain, k.theta0, k.theta1, false);
            any_yield = any_yield || r.yielded;
            if (mode == 2) {
              FailureCause cause;
              const double index =
                  FailureIndex(pl[e0 + i], h, r.strain_el, r.theta0_el, r.theta1_el, &cause);
              any_fail = any_fail || index >= 1.0;
              if (took) {
                EXPECT_TRUE(SameBits(damage[e0 + i], static_cast<float>(std::min(index, 1.0))))
                    << "element " << e0 + i << ", width " << width;
              }
            }
            BeamElasticForces(p, r.strain_el, r.theta0_el, r.theta1_el, twist, f);
          } else {
            BeamElasticForces(p, k.strain, k.theta0, k.theta1, twist, f);
          }
          const double dissipated = BeamAddDamping(p, k, f);
          BeamLoads one;
          BeamNodalLoads(k, f, one);
          if (took) {
            EXPECT_TRUE(SameBits(out[i].f1, one.f1) && SameBits(out[i].t0, one.t0) &&
                        SameBits(out[i].t1, one.t1) && SameBits(power[i], dissipated))
                << "element " << e0 + i << ", width " << width << ", plastic " << plastic;
          }
        }
        // Aligned small deformations keep the kinematics on the lanes' path, so the lanes
        // decline a batch exactly when one of its elements yields.
        EXPECT_EQ(took, !any_yield && !any_fail)
            << "batch at " << e0 << ", width " << width << ", mode " << mode;
        lanes_taken += took;
        yielding_batches += any_yield;
        failing_batches += any_fail && !any_yield;
      }
#if RUBBLE_SIMD
      EXPECT_GT(lanes_taken, 0) << "width " << width;
      if (plastic) {
        EXPECT_GT(yielding_batches, 0) << "width " << width;
      }
      if (mode == 2) {
        EXPECT_GT(failing_batches, 0) << "width " << width;
      }
#endif
    }
  }
}

// A degenerate element (coincident nodes) in a batch leaves the other lanes intact.
TEST(BeamBatch, DegenerateLaneDoesNotSpoilTheOthers) {
  std::mt19937 rng(7);
  Batch b = MakeBatch(rng, kBeamBatch, 1e-3);
  b.x[1] = b.x[0];  // element 0 has zero length
  BeamKinematics batch[kBeamBatch];
  BeamComputeKinematicsBatch(b.elements.data(), b.x.data(), b.q.data(), b.v.data(), b.w.data(),
                             batch);
  for (int i = 1; i < kBeamBatch; ++i) {
    const BeamParams& p = b.elements[i];
    BeamKinematics one;
    BeamComputeKinematics(p, b.x[p.n0], b.x[p.n1], b.q[p.n0], b.q[p.n1], b.v[p.n0], b.v[p.n1],
                          b.w[p.n0], b.w[p.n1], one);
    ExpectSame(batch[i], one, i);
  }
}

}  // namespace
}  // namespace rubble
