// BeamComputeKinematicsBatch (SIMD lanes) against BeamComputeKinematics, element by element.
#include "rubble/engine/beam_batch.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "rubble/engine/math.hpp"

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
