// Material scatter: per-element random multipliers of the strengths f_y, f_c and eps_us
// (the scene's [scatter] table, ScatterOptions in scene.hpp). Construction and the correlation
// it gives: docs/model.md, "Material scatter".
//
// Reproducible bit for bit from the seed: the random bits come from std::mt19937_64 (whose
// output the C++ standard fixes) and SplitMix64 (below); the transforms to normal variates
// (Box-Muller) and to multipliers are this file's own code, not std::normal_distribution, whose
// algorithm the standard leaves to the library. What remains platform-dependent is the C
// library's exp, log and cos (glibc's on Debian).
//
// Each strength has its own stream (property index 0 = f_y, 1 = f_c, 2 = eps_us), so that
// giving one a scatter never changes the draws of the others.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "rubble/engine/scene.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

enum ScatterProperty : int { kScatterFy = 0, kScatterFc = 1, kScatterEpsUs = 2 };

// The per-element multipliers (mean 1), in element order; 1 exactly where a strength's
// coefficient of variation is 0.
struct StrengthFactors {
  std::vector<double> f_y, f_c, eps_us;
};

// SplitMix64's output function of the state x (Steele, Lea, Flood 2014): a bijection of the
// 64-bit integers that mixes every input bit into every output bit.
std::uint64_t SplitMix64(std::uint64_t x);
// The seed of property `property`'s stream: SplitMix64(4 seed + property).
std::uint64_t ScatterStreamSeed(std::int64_t seed, int property);

// Standard normal variates, one per point, for `property` of `seed`:
//  * correlation_length = 0: independent, drawn in point order from std::mt19937_64 seeded
//    with ScatterStreamSeed (two raw outputs per variate, Box-Muller's cosine branch);
//  * correlation_length = l > 0: a Gaussian random field sampled at the points: independent
//    standard normals g_n on the cubic lattice n h (h = l / 2, from the world origin; g_n a
//    function of the stream seed and n alone), smoothed by the kernel
//    K(r) = exp(-r^2 / (2 s^2)), s = l / sqrt(2), cut at 3 s per axis:
//    z(x) = sum_n K(x - n h) g_n / sqrt(sum_n K(x - n h)^2), exactly unit variance, with
//    correlation exp(-r^2 / (2 l^2)) between points r apart (the continuum limit; tested).
//    The field does not depend on the mesh: the same seed gives the same field whatever
//    elements sample it.
// The lattice values are cached over the points' bounding box when it holds at most
// `max_cached_lattice` lattice points, else computed per point (the same numbers).
std::vector<double> ScatterNormals(std::int64_t seed, int property, double correlation_length,
                                   const std::vector<Vec3>& points,
                                   std::size_t max_cached_lattice = std::size_t{1} << 22);

// Multipliers with mean 1 and coefficient of variation `cv` at the points:
//  * lognormal: exp(mu + sigma z), sigma^2 = ln(1 + cv^2), mu = -sigma^2 / 2;
//  * normal: 1 + cv z truncated at > 0, by redrawing z from the stream (independent points
//    only: correlation_length must be 0; the scene reader refuses the other case).
// cv = 0 gives 1 at every point and draws nothing.
std::vector<double> ScatterFactors(ScatterDistribution distribution, double cv, std::int64_t seed,
                                   int property, double correlation_length,
                                   const std::vector<Vec3>& points);

// The multipliers of every element of `scene` (its [scatter] options; the field is sampled at
// the element midpoints at rest). All ones when scatter is off.
StrengthFactors DrawStrengthFactors(const Scene& scene);

}  // namespace rubble
