// Power-law statistics of fragment masses (docs/analysis.md, "Fragment-mass distribution").
//
// FitPowerLaw is the continuous maximum-likelihood estimator with a fitted lower cut-off of
// Clauset, Shalizi & Newman (SIAM Review 51, 2009): for each candidate x_min,
//   alpha = 1 + n / sum_{x_i >= x_min} ln(x_i / x_min),
// and the x_min kept is the one whose tail has the smallest Kolmogorov-Smirnov distance to the
// fitted law P(X <= x) = 1 - (x / x_min)^(1 - alpha). The standard error is
// (alpha - 1) / sqrt(n). Fragment masses are sums of sphere masses, so they are discrete at the
// small end; the continuous estimator is biased there, which the fitted x_min mostly avoids.
//
// LogBinDensity is the histogram the paper plots (its Fig. "figCol-Alp" b): the density
// p(x) = count / (n * bin width) on logarithmic bins, and FitLogLogLine its regression line
// (the paper's "power law regression lines", slope between -1.2 and -1.4).
#pragma once

#include <string>
#include <vector>

namespace rubble::analysis {

struct PowerLawOptions {
  int min_tail = 10;         // smallest tail (samples >= x_min) a candidate may leave
  int max_candidates = 300;  // at most this many x_min candidates, evenly spread over the
                             // distinct sample values (all of them when there are fewer)
  bool IsValid(std::string* error) const;
};

struct PowerLawFit {
  bool valid = false;  // false with too few samples or a degenerate tail
  double alpha = 0;    // density exponent: p(x) ~ x^-alpha
  double sigma = 0;    // standard error (alpha - 1) / sqrt(n_tail)
  double x_min = 0;
  double ks_distance = 0;  // KS distance of the tail to the fitted law
  int n_tail = 0;          // samples >= x_min
  int n_total = 0;         // positive finite samples
  // Fitted density scaled to the whole sample, comparable to LogBinDensity:
  // (n_tail / n_total) (alpha - 1) / x_min (x / x_min)^-alpha for x >= x_min, else NaN.
  double Density(double x) const;
};

// Non-positive and non-finite samples are ignored.
PowerLawFit FitPowerLaw(std::vector<double> samples, const PowerLawOptions& options = {});

// The estimate for a given x_min (no search); used by FitPowerLaw and by tests.
PowerLawFit FitPowerLawAt(const std::vector<double>& samples, double x_min);

struct LogBinnedDensity {
  int bins_per_decade = 0;
  std::vector<double> edges;   // bins + 1 edges, ascending
  std::vector<double> centre;  // geometric centres
  std::vector<int> count;
  std::vector<double> density;  // count / (n * width)
  int n = 0;                    // samples binned
};

// Bins positive finite samples; edges lie on the grid 10^(k / bins_per_decade).
LogBinnedDensity LogBinDensity(const std::vector<double>& samples, int bins_per_decade = 5);

struct LineFit {
  bool valid = false;  // needs two non-empty bins at different centres
  double slope = 0;    // d log10 p / d log10 x
  double intercept = 0;
  int points = 0;
};

// Least-squares line through (log10 centre, log10 density) of the non-empty bins.
LineFit FitLogLogLine(const LogBinnedDensity& binned);

// What a log-bin regression fits, and over which bins (docs/analysis.md, "Fragment-mass
// distribution"). The paper's p(m) is called both a "probability density" and "the fraction of
// fragments with mass m": per unit mass (kDensity, count / (n width)) the slope is that of the
// density; per logarithmic bin (kFractionPerLogBin, count / n) it is the density's + 1 exactly,
// since the bins' widths grow as their centres.
enum class BinMeasure { kDensity, kFractionPerLogBin };
struct LineWindow {
  double x_lo = 0;  // only bins whose lower edge is >= x_lo
  BinMeasure measure = BinMeasure::kDensity;
};
LineFit FitLogLogLine(const LogBinnedDensity& binned, const LineWindow& window);

}  // namespace rubble::analysis
