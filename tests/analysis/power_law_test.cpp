// The maximum-likelihood power-law fit and the log-binned density.
#include "rubble/analysis/power_law.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace rubble::analysis {
namespace {

constexpr double kSigmas = 3.0;  // the fit must land within this many standard errors

// Uniform in (0, 1) from the raw 64-bit stream (portable across standard libraries).
double Uniform(std::mt19937_64& gen) {
  return (static_cast<double>(gen() >> 11) + 0.5) * 0x1.0p-53;
}

// Pareto samples with density ~ x^-alpha above x_min (inverse transform).
std::vector<double> Pareto(std::mt19937_64& gen, int n, double alpha, double x_min) {
  std::vector<double> x(n);
  for (double& v : x) v = x_min * std::pow(Uniform(gen), -1.0 / (alpha - 1.0));
  return x;
}

class FitRecoversExponent : public ::testing::TestWithParam<double> {};

TEST_P(FitRecoversExponent, WithinThreeSigmaOfPureSample) {
  const double alpha = GetParam();
  std::mt19937_64 gen(20240611);
  const PowerLawFit fit = FitPowerLaw(Pareto(gen, 4000, alpha, 1e-4));
  ASSERT_TRUE(fit.valid);
  EXPECT_NEAR(fit.alpha, alpha, kSigmas * fit.sigma);
  EXPECT_NEAR(fit.sigma, (fit.alpha - 1.0) / std::sqrt(fit.n_tail), 1e-12);
  EXPECT_GT(fit.n_tail, 1000);  // the cut-off does not throw most of a pure sample away
}

INSTANTIATE_TEST_SUITE_P(PaperRangeAndSteeper, FitRecoversExponent,
                         ::testing::Values(1.3, 1.6, 2.5));

TEST(FitPowerLaw, FindsCutOffAboveNonPowerLawBody) {
  // Body: 3000 samples uniform in [0.01, 1); tail: 2000 Pareto(alpha = 2) samples above 1.
  std::mt19937_64 gen(7);
  std::vector<double> x = Pareto(gen, 2000, 2.0, 1.0);
  for (int i = 0; i < 3000; ++i) x.push_back(0.01 + 0.99 * Uniform(gen));
  const PowerLawFit fit = FitPowerLaw(x);
  ASSERT_TRUE(fit.valid);
  EXPECT_GT(fit.x_min, 0.7);
  EXPECT_LT(fit.x_min, 2.0);
  EXPECT_NEAR(fit.alpha, 2.0, kSigmas * fit.sigma);
}

TEST(FitPowerLaw, ClosedFormAtGivenCutOff) {
  // alpha = 1 + n / sum ln(x / x_min) for {1, e, e^2}: sum = 3 -> alpha = 2.
  const std::vector<double> x{1.0, std::exp(1.0), std::exp(2.0)};
  const PowerLawFit fit = FitPowerLawAt(x, 1.0);
  ASSERT_TRUE(fit.valid);
  EXPECT_DOUBLE_EQ(fit.alpha, 2.0);
  EXPECT_EQ(fit.n_tail, 3);
}

TEST(FitPowerLaw, TooFewOrDegenerateSamplesAreInvalid) {
  EXPECT_FALSE(FitPowerLaw({1.0, 2.0, 3.0}).valid);
  EXPECT_FALSE(FitPowerLaw(std::vector<double>(50, 0.25)).valid);
  EXPECT_FALSE(FitPowerLaw({}).valid);
}

TEST(LogBinDensity, IntegratesToOneAndCountsEverySample) {
  std::mt19937_64 gen(3);
  const std::vector<double> x = Pareto(gen, 1000, 1.5, 1e-3);
  const LogBinnedDensity b = LogBinDensity(x, 5);
  int total = 0;
  double integral = 0;
  for (std::size_t k = 0; k < b.count.size(); ++k) {
    total += b.count[k];
    integral += b.density[k] * (b.edges[k + 1] - b.edges[k]);
    EXPECT_LT(b.edges[k], b.edges[k + 1]);
  }
  EXPECT_EQ(total, 1000);
  EXPECT_NEAR(integral, 1.0, 1e-12);
}

TEST(LogBinDensity, ExactEdgesGoToTheUpperBin) {
  const LogBinnedDensity b = LogBinDensity({0.1, 1.0, 10.0}, 1);
  ASSERT_EQ(b.count.size(), 3u);
  EXPECT_EQ(b.count[0], 1);
  EXPECT_EQ(b.count[1], 1);
  EXPECT_EQ(b.count[2], 1);
}

TEST(FitLogLogLine, SlopeOfBinnedParetoIsMinusAlpha) {
  std::mt19937_64 gen(11);
  const LogBinnedDensity b = LogBinDensity(Pareto(gen, 200000, 1.5, 1.0), 4);
  // Use only well-populated bins: the sparse far tail is noisy.
  LogBinnedDensity dense = b;
  for (std::size_t k = 0; k < dense.count.size(); ++k) {
    if (dense.count[k] < 100) dense.count[k] = 0;
  }
  const LineFit line = FitLogLogLine(dense);
  ASSERT_TRUE(line.valid);
  EXPECT_NEAR(line.slope, -1.5, 0.05);
}

// The paper's two readings of p(m) (docs/analysis.md): per unit mass the binned Pareto's slope
// is -alpha, as the fraction of fragments per logarithmic bin it is 1 - alpha; a window's lower
// edge leaves out a pile of equal small masses (the one-sphere fragments) that would flatten
// the line.
TEST(FitLogLogLine, WindowAndMeasure) {
  std::mt19937_64 gen(12);
  std::vector<double> x = Pareto(gen, 200000, 2.2, 1e-3);
  x.insert(x.end(), 100000, 2e-4);  // single spheres below the window
  LogBinnedDensity b = LogBinDensity(x, 5);
  for (std::size_t k = 0; k < b.count.size(); ++k) {
    if (b.count[k] < 100) b.count[k] = 0;  // the sparse far tail is noisy
  }
  const LineFit all = FitLogLogLine(b);
  const LineFit density = FitLogLogLine(b, {1e-3, BinMeasure::kDensity});
  const LineFit fraction = FitLogLogLine(b, {1e-3, BinMeasure::kFractionPerLogBin});
  ASSERT_TRUE(all.valid && density.valid && fraction.valid);
  EXPECT_NEAR(density.slope, -2.2, 0.05);
  EXPECT_NEAR(fraction.slope, density.slope + 1.0, 1e-9);  // exactly, on the same bins
  EXPECT_EQ(density.points, fraction.points);
  EXPECT_LT(density.points, all.points);
  EXPECT_GT(std::abs(all.slope - density.slope), 0.1);  // the pile moves the full fit
}

}  // namespace
}  // namespace rubble::analysis
