// Material scatter ([scatter], scatter.hpp; docs/model.md, "Material scatter"): the same seed
// gives the same strengths bit for bit, different seeds differ with the requested scatter, the
// correlated field has the correlation it states, the element laws use the drawn strengths, and
// a scene without [scatter] is built as before.
#include "rubble/engine/scatter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "rubble/engine/model.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

// Sample statistics are checked within this many standard errors of the expected value.
constexpr double kStandardErrors = 3.0;

bool SameBits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double SampleSd(const std::vector<double>& v) {
  const double m = Mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double ma = Mean(a), mb = Mean(b);
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

// n points scattered over a 10 m cube (their positions do not matter at correlation 0).
std::vector<Vec3> Cloud(std::size_t n) {
  std::vector<Vec3> p(n);
  for (std::size_t i = 0; i < n; ++i) {
    p[i] = Vec3(0.37 * static_cast<double>(i % 27), 0.53 * static_cast<double>((i / 27) % 19),
                0.71 * static_cast<double>(i / 513));
  }
  return p;
}

// The small frame of the collapse system test, with [plasticity] and the given [scatter].
std::string FrameScene(const std::string& scatter, const std::string& protocol = "") {
  return "[simulation]\nt_end = 1.0\n[plasticity]\n" + protocol +
         "[frame]\ncells = [2, 2, 2]\nn_column = 3\nn_beam = 3\nalpha = 0.6\nbeta = 0.2\n" +
         scatter;
}

TEST(Scatter, SameSeedGivesTheSameMultipliersBitForBit) {
  const std::vector<Vec3> points = Cloud(20000);
  for (double l : {0.0, 1.5}) {
    SCOPED_TRACE(l);
    for (ScatterDistribution d : {ScatterDistribution::kLognormal, ScatterDistribution::kNormal}) {
      if (d == ScatterDistribution::kNormal && l > 0) continue;
      const std::vector<double> a = ScatterFactors(d, 0.15, 7, kScatterFy, l, points);
      const std::vector<double> b = ScatterFactors(d, 0.15, 7, kScatterFy, l, points);
      EXPECT_TRUE(SameBits(a, b));
      const std::vector<double> c = ScatterFactors(d, 0.15, 8, kScatterFy, l, points);
      std::size_t same = 0;
      for (std::size_t i = 0; i < a.size(); ++i) same += a[i] == c[i];
      EXPECT_EQ(same, 0u) << "seeds 7 and 8 share multipliers";
      // Another property's stream differs too.
      const std::vector<double> e = ScatterFactors(d, 0.15, 7, kScatterEpsUs, l, points);
      EXPECT_FALSE(SameBits(a, e));
    }
  }
  // A few multipliers pinned: the draws must not change with the compiler or the library
  // (mt19937_64 and SplitMix64 are fixed integer algorithms; the transforms are ours).
  EXPECT_EQ(ScatterStreamSeed(1, 0), SplitMix64(4));
  EXPECT_EQ(SplitMix64(0), 0xe220a8397b1dcdafULL);  // SplitMix64's first output from state 0
}

TEST(Scatter, SceneStrengthsAreReproducibleAndPropertiesIndependent) {
  const Scene a = ParseScene(FrameScene("[scatter]\nseed = 3\nf_y = 0.1\n"), "a.toml");
  const Scene b =
      ParseScene(FrameScene("[scatter]\nseed = 3\nf_y = 0.1\neps_us = 0.2\n"), "b.toml");
  const StrengthFactors fa = DrawStrengthFactors(a), fb = DrawStrengthFactors(b);
  ASSERT_EQ(fa.f_y.size(), a.elements.size());
  EXPECT_TRUE(SameBits(fa.f_y, fb.f_y)) << "adding eps_us changed the f_y draws";
  for (double f : fa.f_c) ASSERT_EQ(f, 1.0);
  for (double f : fa.eps_us) ASSERT_EQ(f, 1.0);
  EXPECT_GT(SampleSd(fb.eps_us), 0.1);
  EXPECT_TRUE(SameBits(DrawStrengthFactors(a).f_y, fa.f_y));
}

TEST(Scatter, LognormalHasMeanOneTheRequestedCvAndLogSigma) {
  const std::size_t n = 50000;
  const std::vector<Vec3> points = Cloud(n);
  for (double cv : {0.05, 0.1, 0.2}) {
    SCOPED_TRACE(cv);
    for (std::int64_t seed : {1, 2, 99}) {
      const std::vector<double> f =
          ScatterFactors(ScatterDistribution::kLognormal, cv, seed, kScatterFy, 0.0, points);
      const double sn = std::sqrt(static_cast<double>(n));
      // Mean: standard error cv / sqrt(n). The sd's standard error is sd sqrt((k - 1) / (4 n))
      // with the kurtosis k of the lognormal (3 + 16 cv^2 + ..., below 4 for cv <= 0.2).
      EXPECT_NEAR(Mean(f), 1.0, kStandardErrors * cv / sn);
      EXPECT_NEAR(SampleSd(f), cv, kStandardErrors * cv * std::sqrt(3.0 / 4.0) / sn);
      std::vector<double> log_f(n);
      for (std::size_t i = 0; i < n; ++i) log_f[i] = std::log(f[i]);
      const double sigma = std::sqrt(std::log1p(cv * cv));
      EXPECT_NEAR(Mean(log_f), -0.5 * sigma * sigma, kStandardErrors * sigma / sn);
      EXPECT_NEAR(SampleSd(log_f), sigma, kStandardErrors * sigma / std::sqrt(2.0 * n));
    }
  }
}

TEST(Scatter, TruncatedNormalHasMeanOneAndTheRequestedCv) {
  const std::size_t n = 50000;
  const std::vector<Vec3> points = Cloud(n);
  const double cv = 0.1;
  const std::vector<double> f =
      ScatterFactors(ScatterDistribution::kNormal, cv, 5, kScatterFc, 0.0, points);
  const double sn = std::sqrt(static_cast<double>(n));
  EXPECT_NEAR(Mean(f), 1.0, kStandardErrors * cv / sn);
  EXPECT_NEAR(SampleSd(f), cv, kStandardErrors * cv / std::sqrt(2.0) / sn);
  // At cv = 1 a sixth of the draws are redrawn: every multiplier stays > 0.
  for (double x : ScatterFactors(ScatterDistribution::kNormal, 1.0, 5, kScatterFc, 0.0, points)) {
    ASSERT_GT(x, 0.0);
  }
}

TEST(Scatter, ZeroCvAndNoScatterGiveExactlyOne) {
  const std::vector<Vec3> points = Cloud(100);
  for (double f :
       ScatterFactors(ScatterDistribution::kLognormal, 0.0, 1, kScatterFy, 2.0, points)) {
    ASSERT_EQ(f, 1.0);
  }
  const Scene s = ParseScene(FrameScene(""), "s.toml");
  EXPECT_FALSE(s.scatter.enabled);
  for (double f : DrawStrengthFactors(s).f_y) ASSERT_EQ(f, 1.0);
}

// Points r apart along lines through the lattice at several offsets: the sample correlation of
// the field against exp(-r^2 / (2 l^2)). A line of 4000 l holds ~1600 independent stretches
// (the correlation's integral over r is sqrt(2 pi) l), so a sample correlation's standard
// error is at most ~1 / sqrt(1600) = 0.025: tolerance kStandardErrors times that.
TEST(Scatter, CorrelatedFieldHasTheStatedCorrelation) {
  const double l = 2.0;
  const std::size_t n = 40000;
  const double step = 0.1 * l;  // 4000 l in all
  const double tolerance = kStandardErrors * 0.025;
  for (const Vec3& offset : {Vec3(0, 0, 0), Vec3(0.3, 0.45, 0.8), Vec3(-7.1, 2.2, 0.5)}) {
    SCOPED_TRACE(offset.transpose());
    std::vector<Vec3> line(n);
    for (std::size_t i = 0; i < n; ++i)
      line[i] = offset + Vec3(step * static_cast<double>(i), 0, 0);
    const std::vector<double> z = ScatterNormals(11, kScatterFy, l, line);
    EXPECT_NEAR(Mean(z), 0.0, kStandardErrors * 0.025);
    EXPECT_NEAR(SampleSd(z), 1.0, tolerance);
    for (int lag : {1, 5, 10, 20, 30}) {
      const double r = step * lag;
      std::vector<double> a(z.begin(), z.end() - lag), b(z.begin() + lag, z.end());
      EXPECT_NEAR(Correlation(a, b), std::exp(-r * r / (2 * l * l)), tolerance) << "r = " << r;
    }
  }
  // Across the line (y): the same law (the lattice is cubic).
  std::vector<Vec3> cross(n);
  for (std::size_t i = 0; i < n; ++i) cross[i] = Vec3(0.3, step * static_cast<double>(i), 1.1);
  const std::vector<double> z = ScatterNormals(12, kScatterFy, l, cross);
  std::vector<double> a(z.begin(), z.end() - 5), b(z.begin() + 5, z.end());
  EXPECT_NEAR(Correlation(a, b), std::exp(-0.5 * 0.25), tolerance);
  // Independent draws: no correlation between neighbours (standard error 1 / sqrt(n)).
  const std::vector<double> w = ScatterNormals(11, kScatterFy, 0.0, cross);
  std::vector<double> c(w.begin(), w.end() - 1), d(w.begin() + 1, w.end());
  EXPECT_NEAR(Correlation(c, d), 0.0, kStandardErrors / std::sqrt(static_cast<double>(n)));
}

// The field at a point is a function of the seed and the point: the other points (the mesh) and
// whether the lattice was cached do not change it.
TEST(Scatter, CorrelatedFieldDoesNotDependOnTheMesh) {
  const std::vector<Vec3> few = {Vec3(1.0, 2.0, 3.0), Vec3(4.5, 0.25, 1.5), Vec3(0, 0, 0)};
  std::vector<Vec3> many = Cloud(3000);
  many.insert(many.begin() + 1000, few.begin(), few.end());
  const std::vector<double> z_few = ScatterNormals(4, kScatterFc, 1.2, few);
  const std::vector<double> z_many = ScatterNormals(4, kScatterFc, 1.2, many);
  const std::vector<double> uncached = ScatterNormals(4, kScatterFc, 1.2, many, 0);
  EXPECT_TRUE(SameBits(z_many, uncached));
  for (std::size_t i = 0; i < few.size(); ++i) EXPECT_EQ(z_few[i], z_many[1000 + i]) << i;
}

TEST(Scatter, SeedDefaultsToTheProtocolSeed) {
  const Scene a =
      ParseScene(FrameScene("[scatter]\nf_y = 0.1\n", "[protocol]\nseed = 17\n"), "a.toml");
  EXPECT_TRUE(a.scatter.enabled);
  EXPECT_EQ(a.scatter.seed, 17);
  const Scene b = ParseScene(FrameScene("[scatter]\nf_y = 0.1\nseed = 17\n"), "b.toml");
  EXPECT_TRUE(SameBits(DrawStrengthFactors(a).f_y, DrawStrengthFactors(b).f_y));
  const Scene c = ParseScene(FrameScene("[scatter]\nf_y = 0.1\n"), "c.toml");
  EXPECT_EQ(c.scatter.seed, 1);  // [protocol]'s default
  EXPECT_EQ(c.scatter.distribution, ScatterDistribution::kLognormal);
  EXPECT_EQ(c.scatter.correlation_length, 0.0);
}

// The plastic law's thresholds are the drawn strengths': eps_y and phi_y scale with f_y,
// eps_yc with f_c, eps_th and phi_th with eps_us; without [scatter] (or at cv 0) every
// threshold is as before, bit for bit.
TEST(Scatter, ModelThresholdsFollowTheDrawnStrengths) {
  const Scene plain = ParseScene(FrameScene(""), "p.toml");
  const Scene zero = ParseScene(FrameScene("[scatter]\nseed = 2\n"), "z.toml");
  const Scene s = ParseScene(
      FrameScene("[scatter]\nseed = 2\nf_y = 0.1\nf_c = 0.15\neps_us = 0.2\n"), "s.toml");
  const Model mp(plain), mz(zero), ms(s);
  const StrengthFactors f = DrawStrengthFactors(s);
  ASSERT_EQ(ms.strength_f_y().size(), s.elements.size());
  EXPECT_TRUE(mp.strength_f_y().empty());
  const Material& c = s.frame->concrete;
  for (std::size_t e = 0; e < s.elements.size(); ++e) {
    const PlasticParams& p = mp.element_plastic_params(e);
    const PlasticParams& z = mz.element_plastic_params(e);
    ASSERT_EQ(std::memcmp(&p.eps_y, &z.eps_y, sizeof(double) * 11), 0) << e;
    const PlasticParams& q = ms.element_plastic_params(e);
    const double tol = 1e-14;
    ASSERT_NEAR(q.eps_y / p.eps_y, f.f_y[e], tol) << e;
    ASSERT_NEAR(q.phi_y[0] / p.phi_y[0], f.f_y[e], tol) << e;
    ASSERT_NEAR(q.phi_y[1] / p.phi_y[1], f.f_y[e], tol) << e;
    ASSERT_NEAR(q.eps_yc / p.eps_yc, f.f_c[e], tol) << e;
    ASSERT_NEAR(q.eps_th / p.eps_th, f.eps_us[e], tol) << e;
    ASSERT_NEAR(q.phi_th / p.phi_th, f.eps_us[e], tol) << e;
    ASSERT_EQ(q.comp_coef[0], p.comp_coef[0]) << e;  // E_s, not a strength
    ASSERT_EQ(ms.strength_f_y()[e], c.f_y * f.f_y[e]);
    ASSERT_EQ(ms.strength_f_c()[e], c.f_c * f.f_c[e]);
    ASSERT_EQ(ms.strength_eps_us()[e], c.eps_us * f.eps_us[e]);
  }
}

// Ten clamped bars of one element, pulled axially: each yields at N^y = rho_s A f_y of its own
// drawn f_y (the force the law returns at twice the nominal yield strain), and not at 0.999 of
// its drawn yield strain.
TEST(Scatter, BarsYieldAtTheLoadTheirDrawnFyPredicts) {
  Scene sc;
  sc.source_path = "<test>";
  sc.simulation.gravity = Vec3::Zero();
  sc.materials.push_back(test::TestMaterial());
  Section sec = test::SquareSection(0.2);
  sec.rho_s = 0.01;
  sc.sections.push_back(sec);
  const int bars = 10;
  for (int k = 0; k < bars; ++k) {
    for (int end = 0; end < 2; ++end) {
      NodeRecord r;
      r.id = 2 * k + end;
      r.x = Vec3(end * 1.0, 2.0 * k, 0);
      r.radius = 0.1;
      r.mass = 50;
      if (end == 0) r.support = Support::kClamped;
      sc.nodes.push_back(r);
    }
    ElementRecord e;
    e.n0 = 2 * k;
    e.n1 = 2 * k + 1;
    sc.elements.push_back(e);
  }
  sc.plasticity.enabled = true;
  sc.plasticity.beta = 0.2;
  sc.plasticity.failure = false;
  sc.scatter.enabled = true;
  sc.scatter.seed = 21;
  sc.scatter.cv_f_y = 0.1;
  const Model model(sc);
  const Material& m = sc.materials[0];
  const double nominal_eps_y = sec.rho_s * m.f_y / m.E;
  std::size_t differ = 0;
  for (int k = 0; k < bars; ++k) {
    const double f_y = model.strength_f_y()[k];
    differ += f_y != m.f_y;
    const double n_y = sec.rho_s * sec.A * f_y;  // the load its drawn f_y predicts
    const Vec3 x0 = sc.nodes[2 * k].x;
    const auto axial_force = [&](double strain) {
      const Vec3 x1 = x0 + Vec3(1.0 + strain, 0, 0);
      return model.ElementLoads(k, x0, Quat::Identity(), x1, Quat::Identity()).f1.x();
    };
    EXPECT_NEAR(-axial_force(2 * nominal_eps_y), n_y, 1e-9 * n_y) << k;
    const double eps_y = model.element_plastic_params(k).eps_y;
    const double elastic = -axial_force(0.999 * eps_y);
    EXPECT_NEAR(elastic, 0.999 * n_y, 1e-6 * n_y) << k;
  }
  EXPECT_EQ(differ, static_cast<std::size_t>(bars));
}

// The run file holds each element's strengths with [scatter] (/elements/f_y, f_c, eps_us),
// and none of them without it.
TEST(Scatter, RunFileHoldsTheStrengths) {
  const std::string dir = ::testing::TempDir();
  for (bool scatter : {false, true}) {
    SCOPED_TRACE(scatter);
    const Scene s =
        ParseScene(FrameScene(scatter ? "[scatter]\nf_y = 0.1\neps_us = 0.2\n" : ""), "s.toml");
    const Simulation sim(s, 1);
    RunStatic st;
    sim.FillRunStatic(st);
    const std::string path = dir + "/rubble_scatter_" + std::to_string(scatter) + ".h5";
    {
      RunWriter writer(path, st);
      writer.Close("completed");
    }
    const RunReader reader(path);
    const RunStatic& got = reader.Static();
    if (!scatter) {
      EXPECT_TRUE(got.strength_f_y.empty());
      EXPECT_TRUE(got.strength_f_c.empty());
      EXPECT_TRUE(got.strength_eps_us.empty());
    } else {
      const StrengthFactors f = DrawStrengthFactors(s);
      const Material& c = s.frame->concrete;
      ASSERT_EQ(got.strength_f_y.size(), s.elements.size());
      for (std::size_t e = 0; e < s.elements.size(); ++e) {
        ASSERT_EQ(got.strength_f_y[e], c.f_y * f.f_y[e]);
        ASSERT_EQ(got.strength_f_c[e], c.f_c);
        ASSERT_EQ(got.strength_eps_us[e], c.eps_us * f.eps_us[e]);
      }
    }
    std::remove(path.c_str());
    std::remove((path.substr(0, path.size() - 3) + ".xmf").c_str());
  }
}

struct BadScatter {
  const char* name;
  std::string text;
  std::string key, value, what;
};

TEST(Scatter, BadInputGivesOneLineNamingFileKeyAndValue) {
  const std::vector<BadScatter> cases = {
      {"negative cv", FrameScene("[scatter]\nf_y = -0.1\n"), "scatter.f_y", "-0.1", "must be >= 0"},
      {"cv not a number", FrameScene("[scatter]\neps_us = \"high\"\n"), "scatter.eps_us",
       "\"high\"", "expected a number"},
      {"unknown distribution", FrameScene("[scatter]\ndistribution = \"weibull\"\n"),
       "scatter.distribution", "\"weibull\"", "expected \"lognormal\" or \"normal\""},
      {"unknown key", FrameScene("[scatter]\nf_u = 0.1\n"), "scatter.f_u", "0.1",
       "unknown key; did you mean 'f_y'?"},
      {"negative length", FrameScene("[scatter]\ncorrelation_length = -1.0\n"),
       "scatter.correlation_length", "-1.0", "must be >= 0"},
      {"seed not an integer", FrameScene("[scatter]\nseed = 1.5\n"), "scatter.seed", "1.5",
       "expected an integer"},
      {"correlated normal",
       FrameScene("[scatter]\ndistribution = \"normal\"\ncorrelation_length = 2.0\n"),
       "scatter.distribution", "\"normal\"", "needs correlation_length = 0"},
      {"tiny length", FrameScene("[scatter]\ncorrelation_length = 1e-300\n"),
       "scatter.correlation_length", "1e-300", "must be 0 or at least 1e-12"},
      {"no plasticity",
       "[simulation]\nt_end = 1.0\n[frame]\ncells = [1, 1, 1]\n[scatter]\nf_y = 0.1\n", "scatter",
       "{ f_y = 0.1 }", "add [plasticity]"},
  };
  for (const BadScatter& c : cases) {
    SCOPED_TRACE(c.name);
    try {
      ParseScene(c.text, "bad.toml");
      ADD_FAILURE() << "no InputError";
    } catch (const InputError& e) {
      const std::string message = e.what();
      const std::string head = "bad.toml: key '" + c.key + "': value '" + c.value + "'";
      EXPECT_EQ(message.rfind(head, 0), 0u) << message;
      EXPECT_NE(message.find(c.what), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    }
  }
}

}  // namespace
}  // namespace rubble
