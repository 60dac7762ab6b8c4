// Maximum-likelihood power-law fit with KS-chosen cut-off; log-binned densities.
#include "rubble/analysis/power_law.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rubble::analysis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::vector<double> PositiveFinite(std::vector<double> samples) {
  std::erase_if(samples, [](double x) { return !(std::isfinite(x) && x > 0); });
  return samples;
}

// Alpha and KS distance of the tail sorted[begin, end) above x_min = sorted[begin], given
// log_x[i] = ln(sorted[i]) and the suffix sums of log_x.
PowerLawFit FitTail(const std::vector<double>& log_x, const std::vector<double>& suffix_log,
                    std::size_t begin, double x_min, bool with_ks) {
  PowerLawFit fit;
  const std::size_t n = log_x.size();
  fit.n_total = static_cast<int>(n);
  fit.x_min = x_min;
  fit.n_tail = static_cast<int>(n - begin);
  if (begin >= n) return fit;
  const double log_min = std::log(x_min);
  if (!(log_x[n - 1] > log_min)) return fit;  // the sorted tail is all equal to x_min
  const double sum = suffix_log[begin] - static_cast<double>(n - begin) * log_min;
  if (!(sum > 0)) return fit;
  const double n_tail = static_cast<double>(n - begin);
  fit.alpha = 1.0 + n_tail / sum;
  fit.sigma = (fit.alpha - 1.0) / std::sqrt(n_tail);
  fit.valid = true;
  if (with_ks) {
    double d = 0;
    for (std::size_t i = begin; i < n; ++i) {
      const double model = 1.0 - std::exp((1.0 - fit.alpha) * (log_x[i] - log_min));
      const double below = static_cast<double>(i - begin) / n_tail;
      const double above = static_cast<double>(i - begin + 1) / n_tail;
      d = std::max(d, std::max(std::abs(model - below), std::abs(above - model)));
    }
    fit.ks_distance = d;
  }
  return fit;
}

}  // namespace

bool PowerLawOptions::IsValid(std::string* error) const {
  if (min_tail < 2) {
    if (error) *error = "power-law min_tail must be >= 2, got " + std::to_string(min_tail);
    return false;
  }
  if (max_candidates < 1) {
    if (error) {
      *error = "power-law max_candidates must be >= 1, got " + std::to_string(max_candidates);
    }
    return false;
  }
  return true;
}

double PowerLawFit::Density(double x) const {
  if (!valid || !(x >= x_min) || n_total == 0) return kNaN;
  return (static_cast<double>(n_tail) / n_total) * (alpha - 1.0) / x_min *
         std::pow(x / x_min, -alpha);
}

PowerLawFit FitPowerLawAt(const std::vector<double>& samples, double x_min) {
  std::vector<double> x = PositiveFinite(samples);
  std::sort(x.begin(), x.end());
  std::vector<double> log_x(x.size()), suffix(x.size() + 1, 0.0);
  for (std::size_t i = 0; i < x.size(); ++i) log_x[i] = std::log(x[i]);
  for (std::size_t i = x.size(); i-- > 0;) suffix[i] = suffix[i + 1] + log_x[i];
  const auto begin =
      static_cast<std::size_t>(std::lower_bound(x.begin(), x.end(), x_min) - x.begin());
  return FitTail(log_x, suffix, begin, x_min, true);
}

PowerLawFit FitPowerLaw(std::vector<double> samples, const PowerLawOptions& options) {
  std::string error;
  PowerLawFit best;
  if (!options.IsValid(&error)) return best;
  std::vector<double> x = PositiveFinite(std::move(samples));
  std::sort(x.begin(), x.end());
  const std::size_t n = x.size();
  best.n_total = static_cast<int>(n);
  if (n < static_cast<std::size_t>(options.min_tail)) return best;

  std::vector<double> log_x(n), suffix(n + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) log_x[i] = std::log(x[i]);
  for (std::size_t i = n; i-- > 0;) suffix[i] = suffix[i + 1] + log_x[i];

  // Candidate cut-offs: first index of each distinct value leaving >= min_tail samples.
  std::vector<std::size_t> starts;
  for (std::size_t i = 0; i + static_cast<std::size_t>(options.min_tail) <= n; ++i) {
    if (i == 0 || x[i] != x[i - 1]) starts.push_back(i);
  }
  if (starts.size() > static_cast<std::size_t>(options.max_candidates)) {
    std::vector<std::size_t> thinned;
    const std::size_t m = static_cast<std::size_t>(options.max_candidates);
    for (std::size_t k = 0; k < m; ++k) {
      thinned.push_back(starts[m == 1 ? 0 : k * (starts.size() - 1) / (m - 1)]);
    }
    thinned.erase(std::unique(thinned.begin(), thinned.end()), thinned.end());
    starts = std::move(thinned);
  }
  for (std::size_t begin : starts) {
    const PowerLawFit fit = FitTail(log_x, suffix, begin, x[begin], true);
    if (fit.valid && (!best.valid || fit.ks_distance < best.ks_distance)) best = fit;
  }
  best.n_total = static_cast<int>(n);
  return best;
}

LogBinnedDensity LogBinDensity(const std::vector<double>& samples, int bins_per_decade) {
  LogBinnedDensity out;
  out.bins_per_decade = std::max(1, bins_per_decade);
  const std::vector<double> x = PositiveFinite(samples);
  out.n = static_cast<int>(x.size());
  if (x.empty()) return out;
  const auto [lo_it, hi_it] = std::minmax_element(x.begin(), x.end());
  const double bpd = out.bins_per_decade;
  const auto k_lo = static_cast<long>(std::floor(std::log10(*lo_it) * bpd));
  auto k_hi = static_cast<long>(std::floor(std::log10(*hi_it) * bpd)) + 1;
  if (k_hi <= k_lo) k_hi = k_lo + 1;
  const std::size_t bins = static_cast<std::size_t>(k_hi - k_lo);
  for (long k = k_lo; k <= k_hi; ++k) out.edges.push_back(std::pow(10.0, k / bpd));
  out.count.assign(bins, 0);
  for (double v : x) {
    auto b = static_cast<long>(std::floor(std::log10(v) * bpd)) - k_lo;
    // Guard the rounding of log10 at exact edges.
    b = std::clamp<long>(b, 0, static_cast<long>(bins) - 1);
    while (b > 0 && v < out.edges[static_cast<std::size_t>(b)]) --b;
    while (b + 1 < static_cast<long>(bins) && v >= out.edges[static_cast<std::size_t>(b) + 1]) ++b;
    ++out.count[static_cast<std::size_t>(b)];
  }
  for (std::size_t b = 0; b < bins; ++b) {
    const double width = out.edges[b + 1] - out.edges[b];
    out.centre.push_back(std::sqrt(out.edges[b] * out.edges[b + 1]));
    out.density.push_back(out.count[b] / (static_cast<double>(out.n) * width));
  }
  return out;
}

LineFit FitLogLogLine(const LogBinnedDensity& binned) { return FitLogLogLine(binned, {}); }

LineFit FitLogLogLine(const LogBinnedDensity& binned, const LineWindow& window) {
  LineFit fit;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (std::size_t b = 0; b < binned.count.size(); ++b) {
    if (binned.count[b] <= 0 || binned.edges[b] < window.x_lo) continue;
    const double lx = std::log10(binned.centre[b]);
    const double y = window.measure == BinMeasure::kDensity
                         ? binned.density[b]
                         : static_cast<double>(binned.count[b]) / binned.n;
    const double ly = std::log10(y);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
    ++fit.points;
  }
  if (fit.points < 2) return fit;
  const double np = fit.points;
  const double denom = np * sxx - sx * sx;
  if (!(std::abs(denom) > 1e-12 * np * sxx)) return fit;
  fit.slope = (np * sxy - sx * sy) / denom;
  fit.intercept = (sy - fit.slope * sx) / np;
  fit.valid = true;
  return fit;
}

}  // namespace rubble::analysis
