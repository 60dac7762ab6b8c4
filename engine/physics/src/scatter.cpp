#include "rubble/engine/scatter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace rubble {

namespace {

constexpr double kTwoPi = 6.283185307179586;
// The kernel is cut where it has fallen to exp(-4.5) per axis (its square, the weight of a
// lattice value in the variance, to exp(-9)).
constexpr double kCutSigmas = 3.0;

// A 64-bit integer to a uniform double in (0, 1): the top 53 bits, centred in their interval.
double Uniform(std::uint64_t x) { return (static_cast<double>(x >> 11) + 0.5) * 0x1p-53; }

// Box-Muller's cosine branch from two raw 64-bit draws.
double BoxMuller(std::uint64_t a, std::uint64_t b) {
  return std::sqrt(-2.0 * std::log(Uniform(a))) * std::cos(kTwoPi * Uniform(b));
}

class NormalStream {
 public:
  explicit NormalStream(std::uint64_t seed) : rng_(seed) {}
  double Next() {
    const std::uint64_t a = rng_();
    const std::uint64_t b = rng_();
    return BoxMuller(a, b);
  }

 private:
  std::mt19937_64 rng_;
};

// g_n of the lattice point (i, j, k) of the stream: a function of the stream seed and the
// indices alone.
double LatticeValue(std::uint64_t stream, std::int64_t i, std::int64_t j, std::int64_t k) {
  const std::uint64_t key =
      SplitMix64(stream ^ SplitMix64(static_cast<std::uint64_t>(i) +
                                     SplitMix64(static_cast<std::uint64_t>(j) +
                                                SplitMix64(static_cast<std::uint64_t>(k)))));
  const std::uint64_t a = SplitMix64(key);
  return BoxMuller(a, SplitMix64(a));
}

std::vector<double> FieldNormals(std::uint64_t stream, double l, const std::vector<Vec3>& points,
                                 std::size_t max_cached) {
  const double h = 0.5 * l;
  const double s = l / std::sqrt(2.0);
  const double reach = kCutSigmas * s;
  const double inv_two_s2 = 1.0 / (2.0 * s * s);
  // The lattice indices within reach of a coordinate, per axis.
  const auto first = [&](double x) {
    return static_cast<std::int64_t>(std::ceil((x - reach) / h));
  };
  const auto last = [&](double x) {
    return static_cast<std::int64_t>(std::floor((x + reach) / h));
  };
  std::int64_t lo[3] = {0, 0, 0}, count[3] = {0, 0, 0};
  std::vector<double> cache;
  if (!points.empty()) {
    Vec3 min = points[0], max = points[0];
    for (const Vec3& p : points) {
      min = min.cwiseMin(p);
      max = max.cwiseMax(p);
    }
    double cells = 1.0;
    for (int a = 0; a < 3; ++a) {
      lo[a] = first(min[a]);
      count[a] = last(max[a]) - lo[a] + 1;
      cells *= static_cast<double>(count[a]);
    }
    if (cells <= static_cast<double>(max_cached)) {
      cache.resize(static_cast<std::size_t>(cells));
      std::size_t c = 0;
      for (std::int64_t i = 0; i < count[0]; ++i) {
        for (std::int64_t j = 0; j < count[1]; ++j) {
          for (std::int64_t k = 0; k < count[2]; ++k) {
            cache[c++] = LatticeValue(stream, lo[0] + i, lo[1] + j, lo[2] + k);
          }
        }
      }
    }
  }
  std::vector<double> z(points.size());
  std::vector<double> w[3];
  for (std::size_t p = 0; p < points.size(); ++p) {
    const Vec3& x = points[p];
    std::int64_t begin[3];
    for (int a = 0; a < 3; ++a) {
      begin[a] = first(x[a]);
      const std::int64_t end = last(x[a]);
      w[a].clear();
      for (std::int64_t n = begin[a]; n <= end; ++n) {
        const double d = x[a] - static_cast<double>(n) * h;
        w[a].push_back(std::exp(-d * d * inv_two_s2));
      }
    }
    double sum = 0.0, sum_sq = 0.0;
    for (std::size_t i = 0; i < w[0].size(); ++i) {
      for (std::size_t j = 0; j < w[1].size(); ++j) {
        const double wij = w[0][i] * w[1][j];
        for (std::size_t k = 0; k < w[2].size(); ++k) {
          const double kernel = wij * w[2][k];
          const std::int64_t ni = begin[0] + static_cast<std::int64_t>(i);
          const std::int64_t nj = begin[1] + static_cast<std::int64_t>(j);
          const std::int64_t nk = begin[2] + static_cast<std::int64_t>(k);
          const double g =
              cache.empty()
                  ? LatticeValue(stream, ni, nj, nk)
                  : cache[static_cast<std::size_t>(
                        ((ni - lo[0]) * count[1] + (nj - lo[1])) * count[2] + (nk - lo[2]))];
          sum += kernel * g;
          sum_sq += kernel * kernel;
        }
      }
    }
    z[p] = sum / std::sqrt(sum_sq);
  }
  return z;
}

}  // namespace

std::uint64_t SplitMix64(std::uint64_t x) {
  std::uint64_t z = x + 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::uint64_t ScatterStreamSeed(std::int64_t seed, int property) {
  return SplitMix64(4 * static_cast<std::uint64_t>(seed) + static_cast<std::uint64_t>(property));
}

std::vector<double> ScatterNormals(std::int64_t seed, int property, double correlation_length,
                                   const std::vector<Vec3>& points,
                                   std::size_t max_cached_lattice) {
  const std::uint64_t stream = ScatterStreamSeed(seed, property);
  if (correlation_length > 0.0) {
    return FieldNormals(stream, correlation_length, points, max_cached_lattice);
  }
  NormalStream draws(stream);
  std::vector<double> z(points.size());
  for (double& v : z) v = draws.Next();
  return z;
}

std::vector<double> ScatterFactors(ScatterDistribution distribution, double cv, std::int64_t seed,
                                   int property, double correlation_length,
                                   const std::vector<Vec3>& points) {
  std::vector<double> f(points.size(), 1.0);
  if (cv == 0.0) return f;
  if (distribution == ScatterDistribution::kNormal) {
    if (correlation_length > 0.0) {
      throw std::invalid_argument("ScatterFactors: the truncated normal needs correlation 0");
    }
    NormalStream draws(ScatterStreamSeed(seed, property));
    for (double& v : f) {
      do {
        v = 1.0 + cv * draws.Next();
      } while (!(v > 0.0));
    }
    return f;
  }
  const std::vector<double> z = ScatterNormals(seed, property, correlation_length, points);
  const double sigma2 = std::log1p(cv * cv);
  const double sigma = std::sqrt(sigma2), mu = -0.5 * sigma2;
  for (std::size_t p = 0; p < f.size(); ++p) f[p] = std::exp(mu + sigma * z[p]);
  return f;
}

StrengthFactors DrawStrengthFactors(const Scene& scene) {
  const std::size_t m = scene.elements.size();
  StrengthFactors out;
  const ScatterOptions& o = scene.scatter;
  if (!o.enabled) {
    out.f_y.assign(m, 1.0);
    out.f_c.assign(m, 1.0);
    out.eps_us.assign(m, 1.0);
    return out;
  }
  std::vector<Vec3> midpoints(m);
  for (std::size_t e = 0; e < m; ++e) {
    const ElementRecord& r = scene.elements[e];
    midpoints[e] = 0.5 * (scene.nodes[r.n0].x + scene.nodes[r.n1].x);
  }
  const auto draw = [&](double cv, int property) {
    return ScatterFactors(o.distribution, cv, o.seed, property, o.correlation_length, midpoints);
  };
  out.f_y = draw(o.cv_f_y, kScatterFy);
  out.f_c = draw(o.cv_f_c, kScatterFc);
  out.eps_us = draw(o.cv_eps_us, kScatterEpsUs);
  return out;
}

}  // namespace rubble
