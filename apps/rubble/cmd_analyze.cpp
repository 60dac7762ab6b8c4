// `rubble analyze OUT.h5`: fragments, mass distribution, demolition ratio, classification,
// mechanisms and energy budget of a run (docs/analysis.md).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "commands.hpp"
#include "outputs.hpp"
#include "rubble/analysis/report.hpp"
#include "rubble/engine/scene.hpp"
#ifdef RUBBLE_HAVE_RENDER
#include "rubble/render/plot.hpp"
#endif

namespace rubble::app {
namespace {

struct AnalyzeArgs {
  std::string run_file, json, csv, plots;
  std::int64_t frame = -1;
  double drop_threshold = 0;  // 0: default
  double rest_speed = analysis::FragmentOptions{}.rest_speed;
  double ground_tolerance = analysis::FragmentOptions{}.ground_tolerance;
  int bins_per_decade = 5;
  double debris_cell = analysis::DebrisOptions{}.cell;
  bool no_history = false;
};

std::ofstream OpenOutput(const std::string& path, const char* option) {
  std::ofstream out(path);
  if (!out) throw InputError(std::string(option) + ": cannot write '" + path + "'");
  return out;
}

#ifdef RUBBLE_HAVE_RENDER
void WritePlots(const analysis::AnalysisReport& r, const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw InputError("--plots: cannot create directory '" + dir + "': " + ec.message());
  char label[128];

  // Fragment-mass distribution, log-log, with both fitted lines.
  render::PlotSpec mass;
  mass.title = "Fragment-mass distribution (frame " + std::to_string(r.frame) + ")";
  mass.x_label = "m / M_tot";
  mass.y_label = "p(m / M_tot)";
  mass.log_x = mass.log_y = true;
  render::PlotSeries binned{"log-binned density", {}, {}, true};
  double x_lo = 0, x_hi = 0;
  for (std::size_t b = 0; b < r.mass_density.count.size(); ++b) {
    if (r.mass_density.count[b] == 0) continue;
    binned.x.push_back(r.mass_density.centre[b]);
    binned.y.push_back(r.mass_density.density[b]);
    if (x_lo == 0) x_lo = r.mass_density.edges[b];
    x_hi = r.mass_density.edges[b + 1];
  }
  if (!binned.x.empty()) mass.series.push_back(binned);
  if (r.power_law.valid && x_hi > r.power_law.x_min) {
    std::snprintf(label, sizeof label, "ML fit: alpha = %.3g +- %.2g, x_min = %.3g",
                  r.power_law.alpha, r.power_law.sigma, r.power_law.x_min);
    render::PlotSeries ml{label, {}, {}, false};
    for (int i = 0; i <= 40; ++i) {
      const double x = r.power_law.x_min * std::pow(x_hi / r.power_law.x_min, i / 40.0);
      ml.x.push_back(x);
      ml.y.push_back(r.power_law.Density(x));
    }
    mass.series.push_back(ml);
  }
  if (r.log_bin_line.valid && x_hi > x_lo) {
    std::snprintf(label, sizeof label, "log-bin regression: slope = %.3g", r.log_bin_line.slope);
    render::PlotSeries line{label, {}, {}, false};
    for (const double x : {x_lo, x_hi}) {
      line.x.push_back(x);
      line.y.push_back(
          std::pow(10.0, r.log_bin_line.intercept + r.log_bin_line.slope * std::log10(x)));
    }
    mass.series.push_back(line);
  }
  if (!mass.series.empty()) {
    render::WritePlotPng(mass, (fs::path(dir) / "mass_distribution.png").string());
  } else {
    std::fprintf(stderr, "rubble: no fragments at frame %lld: mass_distribution.png skipped\n",
                 static_cast<long long>(r.frame));
  }

  // DR(t), total and per storey.
  if (r.has_history && !r.history.total.empty()) {
    render::PlotSpec dr;
    dr.title = "Demolition ratio";
    dr.x_label = "t [s]";
    dr.y_label = "DR";
    dr.series.push_back({"total", r.history.time, r.history.total, false});
    for (std::size_t s = 0; s < r.history.storeys.size(); ++s) {
      dr.series.push_back({"floor " + std::to_string(r.history.storeys[s]), r.history.time,
                           r.history.per_storey[s], false});
    }
    render::WritePlotPng(dr, (fs::path(dir) / "demolition_ratio.png").string());
  }

  // Energy budget: each component's change since t = 0.
  if (!r.energy.time.empty()) {
    render::PlotSpec en;
    en.title = "Energy budget (change since t = 0)";
    en.x_label = "t [s]";
    en.y_label = "E(t) - E(0) [J]";
    // Every curve starts at 0 and the budget's terms grow away from it, so the upper left
    // corner stays free longest.
    en.legend = render::LegendCorner::kTopLeft;
    for (std::size_t k = 0; k < analysis::kEnergyComponentNames.size(); ++k) {
      render::PlotSeries s{analysis::kEnergyComponentNames[k], r.energy.time, {}, false};
      const double e0 = r.energy.series[k].front();
      for (double e : r.energy.series[k]) s.y.push_back(e - e0);
      en.series.push_back(std::move(s));
    }
    render::WritePlotPng(en, (fs::path(dir) / "energy.png").string());
  }

  // Debris field: mass per square metre in plan over the footprint's outline.
  const analysis::DebrisField& d = r.debris;
  render::HeatMapSpec map;
  std::snprintf(label, sizeof label, "Debris, frame %lld: %.4g kg outside, farthest %.3g m",
                static_cast<long long>(r.frame), d.mass_outside, d.max_distance_outside);
  map.title = label;
  std::snprintf(label, sizeof label, "kg/m^2 (%.3g m cells)", d.grid.cell);
  map.scale_label = label;
  map.origin_x = d.grid.origin_x;
  map.origin_y = d.grid.origin_y;
  map.cell = d.grid.cell;
  map.nx = d.grid.nx;
  map.ny = d.grid.ny;
  map.values = d.grid.mass_per_area;
  const analysis::Footprint& fp = d.footprint;
  map.lines.push_back({{fp.x_min, fp.y_min},
                       {fp.x_max, fp.y_min},
                       {fp.x_max, fp.y_max},
                       {fp.x_min, fp.y_max},
                       {fp.x_min, fp.y_min}});
  render::WriteHeatMapPng(map, (fs::path(dir) / "debris_map.png").string());
}
#endif

int Analyze(const AnalyzeArgs& a) {
#ifndef RUBBLE_HAVE_RENDER
  if (!a.plots.empty()) {
    throw InputError(
        "--plots: this rubble was built without the renderer (RUBBLE_WITH_RENDER=OFF)");
  }
#endif
  // The options before the run file is read, each error naming the option and the value
  // (the library's own checks name neither: "analyze: bins per decade must be ...").
  auto bad = [](const char* option, double value, const char* what) {
    throw InputError(std::string(option) + ": value '" + FormatNumber(value) + "': " + what);
  };
  if (a.bins_per_decade < 1 || a.bins_per_decade > 100)
    bad("--bins-per-decade", a.bins_per_decade, "must be an integer in [1, 100]");
  if (!(std::isfinite(a.rest_speed) && a.rest_speed >= 0))
    bad("--rest-speed", a.rest_speed, "must be finite and >= 0");
  if (!(std::isfinite(a.ground_tolerance) && a.ground_tolerance >= 0))
    bad("--ground-tolerance", a.ground_tolerance, "must be finite and >= 0");
  if (!(std::isfinite(a.debris_cell) && a.debris_cell > 0))
    bad("--debris-cell", a.debris_cell, "must be finite and > 0");
  if (a.drop_threshold != 0 && !(std::isfinite(a.drop_threshold) && a.drop_threshold > 0))
    bad("--drop-threshold", a.drop_threshold, "must be finite and > 0");
  // The outputs before the analysis (minutes on a large run): each one line if unusable.
  if (!a.json.empty()) CheckOutputFile(a.json, "--json", /*force=*/true, a.run_file, "run");
  if (!a.csv.empty()) CheckOutputFile(a.csv, "--csv", /*force=*/true, a.run_file, "run");
  if (!a.plots.empty()) CheckOutputDirectory(a.plots, "--plots");
  analysis::AnalyzeOptions options;
  options.frame = a.frame;
  if (a.drop_threshold != 0) options.demolition.drop_threshold = a.drop_threshold;
  options.fragments.rest_speed = a.rest_speed;
  options.fragments.ground_tolerance = a.ground_tolerance;
  options.bins_per_decade = a.bins_per_decade;
  options.debris.cell = a.debris_cell;
  options.history = !a.no_history;
  const analysis::AnalysisReport report = analysis::AnalyzeRun(a.run_file, options);

  std::fputs(analysis::FormatSummary(report).c_str(), stdout);
  if (!a.json.empty()) {
    std::ofstream out = OpenOutput(a.json, "--json");
    analysis::WriteReportJson(report, out);
    if (!out.flush()) throw InputError("--json: cannot write '" + a.json + "'");
  }
  if (!a.csv.empty()) {
    std::ofstream out = OpenOutput(a.csv, "--csv");
    analysis::WriteFragmentsCsv(report, out);
    if (!out.flush()) throw InputError("--csv: cannot write '" + a.csv + "'");
  }
#ifdef RUBBLE_HAVE_RENDER
  if (!a.plots.empty()) WritePlots(report, a.plots);
#endif
  return 0;
}

}  // namespace

void AddAnalyzeCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<AnalyzeArgs>();
  CLI::App* sub = app.add_subcommand(
      "analyze", "Fragments, demolition ratio, collapse classification and energy of a run file");
  sub->add_option("run", args->run_file, "Run file (HDF5) written by `rubble run`")->required();
  sub->add_option("--frame", args->frame,
                  "Frame to analyse (negative: from the end; default: last)");
  sub->add_option("--json", args->json, "Write the full report as JSON");
  sub->add_option("--csv", args->csv, "Write one CSV row per fragment");
  sub->add_option("--plots", args->plots,
                  "Write mass_distribution.png, demolition_ratio.png, energy.png and "
                  "debris_map.png to DIR");
  sub->add_option("--drop-threshold", args->drop_threshold,
                  "Drop [m] beyond which a slab node counts as lost (default: H/6)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--rest-speed", args->rest_speed,
                  "RMS speed [m/s] below which a fragment is at rest")
      ->capture_default_str();
  sub->add_option("--ground-tolerance", args->ground_tolerance,
                  "Gap to z = 0, as a fraction of the lowest sphere's radius, that counts as "
                  "touching the ground")
      ->capture_default_str();
  sub->add_option("--bins-per-decade", args->bins_per_decade,
                  "Logarithmic bins per decade of the mass distribution")
      ->capture_default_str();
  sub->add_option("--debris-cell", args->debris_cell,
                  "Cell size [m] of the debris map (mass per square metre in plan)")
      ->capture_default_str();
  sub->add_flag("--no-history", args->no_history,
                "Analyse the one frame only (no DR(t), no mechanism detection)");
  sub->callback([args, &exit_code] { exit_code = Analyze(*args); });
}

}  // namespace rubble::app
