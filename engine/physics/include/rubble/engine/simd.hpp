// Lane-generic arithmetic: the one SIMD layer of the force kernels (the element kinematics in
// beam_batch.hpp, the contact law in contact.hpp).
//
// A kernel written once against these names runs for one item (lane type double, vectors
// Vec3: the scalar law, Eigen's own operations) or for several items in the lanes of SIMD
// registers (lane type Pack<W>, vectors V3<Pack<W>>) with GCC's vector extensions. The
// operations and their order are the same in both, so every lane gives the scalar result
// bit for bit with the default x86-64 flags (no FMA contraction). Branches of a kernel are
// written as `mask ? a : b`: one lane takes one side, a pack computes both and selects.
#pragma once

#include <bit>
#include <cmath>
#include <limits>

#include "rubble/engine/types.hpp"

#if defined(__GNUC__) && defined(__SSE2__)
#include <immintrin.h>
#define RUBBLE_SIMD 1
#else
#define RUBBLE_SIMD 0
#endif

// Four lanes chosen at run time: in a GCC build for the default x86-64 target (SSE2), a kernel
// compiles its four-lane instance as one target("avx") function with the lanes inlined into
// it (flatten) and calls it where CpuHasAvx() (beam_batch.cpp, contact.cpp, integrators.cpp).
// clang refuses the lanes' AVX arguments in functions not compiled for AVX even where they are
// inlined, so its builds (the instrumented ones, docs/RELIABILITY.md) run their own width.
#if RUBBLE_SIMD && !defined(__AVX__) && defined(__x86_64__) && !defined(__clang__)
#define RUBBLE_SIMD_AVX_DISPATCH 1
#else
#define RUBBLE_SIMD_AVX_DISPATCH 0
#endif

namespace rubble::simd {

#if RUBBLE_SIMD_AVX_DISPATCH
// Whether this CPU runs AVX instructions (for the run-time choice above).
inline bool CpuHasAvx() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx");
}
#endif

// ---- One lane: the scalar types ----------------------------------------------------------------

template <class L>
inline L Splat(double a);
template <>
inline double Splat<double>(double a) {
  return a;
}
inline double Sqrt(double a) { return std::sqrt(a); }
inline double Dot(const Vec3& a, const Vec3& b) { return a.dot(b); }
inline double SquaredNorm(const Vec3& a) { return a.squaredNorm(); }
inline Vec3 Cross(const Vec3& a, const Vec3& b) { return a.cross(b); }
inline double Abs(double a) { return std::abs(a); }
// A one-lane mask is a bool.
inline bool Any(bool m) { return m; }

#if RUBBLE_SIMD
// ---- Packs of W doubles ------------------------------------------------------------------------

using D2 = double __attribute__((vector_size(16)));
using M2 = long long __attribute__((vector_size(16)));  // lane masks: all ones or zero
template <int W>
struct PackOf;
template <>
struct PackOf<2> {
  using type = D2;
  using mask = M2;
};
// Four lanes: one 256-bit register with AVX. Without AVX at compile time they are still
// defined, for code that runs only in functions compiled for AVX (target("avx"), chosen at run
// time: beam_batch.cpp); elsewhere GCC would split them into pairs of SSE2 registers.
using D4 = double __attribute__((vector_size(32)));
using M4 = long long __attribute__((vector_size(32)));
template <>
struct PackOf<4> {
  using type = D4;
  using mask = M4;
};
template <int W>
using Pack = typename PackOf<W>::type;
template <int W>
using Mask = typename PackOf<W>::mask;
template <class L>
inline constexpr int kWidth = static_cast<int>(sizeof(L) / sizeof(double));

template <>
inline D2 Splat<D2>(double a) {
  return D2{a, a};
}
inline D2 Sqrt(D2 a) { return _mm_sqrt_pd(a); }
// The D4 primitives are always inlined, never called across the ABI (a D4 passed by value
// between functions is AVX's), and have no target of their own: generic vector code (Splat),
// two SSE2 square roots where the translation unit is not compiled for AVX (Sqrt). So they
// inline into the always-inline laws (contact.hpp, beam.hpp) instantiated for four lanes,
// which are compiled for AVX where a function with target("avx") inlines them (the kernels of
// beam_batch.cpp, contact.cpp, integrators.cpp); a primitive with target("avx") would stay a
// call inside those laws, D4 arguments passed in memory.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"  // the D4 return of an always-inline function
#endif
template <>
[[gnu::always_inline]] inline D4 Splat<D4>(double a) {
  return D4{a, a, a, a};
}
[[gnu::always_inline]] inline D4 Sqrt(D4 a) {
#if defined(__AVX__)
  return _mm256_sqrt_pd(a);
#else
  const D2 lo = _mm_sqrt_pd(D2{a[0], a[1]}), hi = _mm_sqrt_pd(D2{a[2], a[3]});
  return D4{lo[0], lo[1], hi[0], hi[1]};
#endif
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

template <class M>
inline bool All(M m) {
  bool all = true;
  for (int i = 0; i < kWidth<M>; ++i) all = all && m[i] != 0;
  return all;
}
template <class M>
inline bool Any(M m) {
  bool any = false;
  for (int i = 0; i < kWidth<M>; ++i) any = any || m[i] != 0;
  return any;
}
// -a where m is set, a elsewhere (exact: flips the sign bit).
template <class L, class M>
inline L NegateWhere(M m, L a) {
  constexpr long long kSignBit = std::numeric_limits<long long>::min();
  return std::bit_cast<L>(std::bit_cast<M>(a) ^ (m & kSignBit));
}

// |a| (exact: clears the sign bit).
template <class L>
inline L Abs(L a) {
  using M = decltype(a < a);
  constexpr long long kSignBit = std::numeric_limits<long long>::min();
  return std::bit_cast<L>(std::bit_cast<M>(a) & ~kSignBit);
}

// ---- Vectors and quaternions of packs ----------------------------------------------------------

template <class L>
struct V3 {
  L x, y, z;
};
template <class L>
struct Q4 {
  L w, x, y, z;
};

template <class L>
inline V3<L> operator+(const V3<L>& a, const V3<L>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class L>
inline V3<L> operator-(const V3<L>& a, const V3<L>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class L>
inline V3<L> operator*(L s, const V3<L>& a) {
  return {s * a.x, s * a.y, s * a.z};
}
template <class L>
inline V3<L>& operator+=(V3<L>& a, const V3<L>& b) {
  return a = a + b;
}
template <class L>
inline V3<L>& operator-=(V3<L>& a, const V3<L>& b) {
  return a = a - b;
}
// Same association as Eigen's dot and cross of Vec3: (x + y) + z.
template <class L>
inline L Dot(const V3<L>& a, const V3<L>& b) {
  return (a.x * b.x + a.y * b.y) + a.z * b.z;
}
template <class L>
inline L SquaredNorm(const V3<L>& a) {
  return Dot(a, a);
}
template <class L>
inline V3<L> Cross(const V3<L>& a, const V3<L>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
// QuatMul, QuatConjMul, QuatAxisY of math.hpp, lane-wise.
template <class L>
inline Q4<L> Mul(const Q4<L>& a, const Q4<L>& b) {
  return {(a.w * b.w - a.x * b.x) - (a.y * b.y + a.z * b.z),
          (a.w * b.x + a.x * b.w) + (a.y * b.z - a.z * b.y),
          (a.w * b.y - a.x * b.z) + (a.y * b.w + a.z * b.x),
          (a.w * b.z + a.x * b.y) - (a.y * b.x - a.z * b.w)};
}
template <class L>
inline Q4<L> ConjMul(const Q4<L>& a, const Q4<L>& b) {
  return {(a.w * b.w + a.x * b.x) + (a.y * b.y + a.z * b.z),
          (a.w * b.x - a.x * b.w) - (a.y * b.z - a.z * b.y),
          (a.w * b.y - a.y * b.w) - (a.z * b.x - a.x * b.z),
          (a.w * b.z - a.z * b.w) - (a.x * b.y - a.y * b.x)};
}
template <class L>
inline V3<L> AxisY(const Q4<L>& q) {
  return {2.0 * (q.x * q.y - q.w * q.z), 1.0 - 2.0 * (q.x * q.x + q.z * q.z),
          2.0 * (q.y * q.z + q.w * q.x)};
}

// ---- Lanes in and out --------------------------------------------------------------------------

// get(i) gives lane i's value (a double, a Vec3, a Quat).
template <class L, class Get>
inline L Gather(Get get) {
  L r;
  for (int i = 0; i < kWidth<L>; ++i) r[i] = get(i);
  return r;
}
template <class L, class Get>
inline V3<L> Gather3(Get get) {
  V3<L> r;
  for (int i = 0; i < kWidth<L>; ++i) {
    const Vec3& a = get(i);
    r.x[i] = a.x();
    r.y[i] = a.y();
    r.z[i] = a.z();
  }
  return r;
}
template <class L, class Get>
inline Q4<L> GatherQ(Get get) {
  Q4<L> r;
  for (int i = 0; i < kWidth<L>; ++i) {
    const Quat& a = get(i);
    r.w[i] = a.w();
    r.x[i] = a.x();
    r.y[i] = a.y();
    r.z[i] = a.z();
  }
  return r;
}
template <class L>
inline Vec3 Lane(const V3<L>& a, int i) {
  return Vec3(a.x[i], a.y[i], a.z[i]);
}
#endif  // RUBBLE_SIMD

}  // namespace rubble::simd
