// The figures of a sweep as the renderer's plot specs (render/plot.hpp, plain data), drawn by
// the caller's PlotWriter.
#include "rubble/studies/plots.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "rubble/engine/scene_io.hpp"
#include "rubble/render/plot.hpp"
#include "sweep_internal.hpp"

namespace rubble::studies {

namespace fs = std::filesystem;

namespace {

Json Load(const fs::path& path) { return ReadJson(path.string()); }

// A boundary's value for a figure: its estimate, or while the bisection is in progress the
// middle of the bracket reached so far (`in_progress` set).
double BoundaryValue(const Json& b, bool* in_progress);

double Number(const Json& row, const std::string& key) {
  if (!row.contains(key) || !row[key].is_number()) return NAN;
  return row[key].get<double>();
}

double BoundaryValue(const Json& b, bool* in_progress) {
  const double e = Number(b, "estimate"), lo = Number(b, "low"), hi = Number(b, "high");
  if (!std::isnan(e)) return e;
  if (std::isnan(lo) || std::isnan(hi)) return NAN;
  *in_progress = true;
  return 0.5 * (lo + hi);
}

// The outcome class of a run, as the phase diagram marks it.
std::string OutcomeClass(const Json& row) {
  const std::optional<EndPhase> end = RowEndPhase(row);
  if (RowServiceStatus(row) == ServiceStatus::kFailed) {
    return "intact structure fails (service load)";
  }
  if (end == EndPhase::kEquilibrium) return "carries the service load";
  if (end == EndPhase::kFailure) return "further failure after the removal";
  const double after = Number(row, "failed_after_removal");
  const std::optional<CollapseClass> cls = RowCollapseClass(row);
  if (after == 0) return "no further failure (robust)";
  if (cls == CollapseClass::kTotal) return "total collapse";
  if (cls == CollapseClass::kPartial) return "partial collapse";
  if (cls == CollapseClass::kNone) return "failures, DR = 0";
  return "other (" + row.value("status", std::string("?")) + ")";
}

// The paper's Sec. "The effect of asymmetric reinforcement": the beam A-B_A fails in A (moment
// q L^2 / 3, yield moment B^y) or, with asymmetric reinforcement, in B_A (q L^2 / 6, Psi B^y);
// q = [Q + (G_d + lambda_s alpha L gamma_c) g] varpi L, B^y = t_s rho_b delta_b lambda_b^3 L^3
// f_y alpha^3 (Eq. BY, t_s = 1/2). DYN / varpi(beta) is calibrated from the symmetric
// alpha_c_D(beta) (Eq. alfac_sym) and the Psi curves follow from Eq. alfac
// (scripts/paper_boundaries.py does the same from the paper's Table DYN_omega).
struct BeamLaw {
  FrameParams f;
  double Load(double a) const {  // [N/m^2]
    return f.live_load + (f.dead_load + f.lambda_s * a * f.L * f.concrete.density) * 9.81;
  }
  double Yield(double a) const {  // B^y / L^3 [N/m^2]
    return 0.5 * f.rho_b * f.delta_b * std::pow(f.lambda_b, 3) * f.concrete.f_y * a * a * a;
  }
  double DynOverVarpi(double alpha_c_sym) const {
    return Load(alpha_c_sym) / 3 / Yield(alpha_c_sym);
  }
  // Root in alpha of Load(alpha) / k = dyn * psi * Yield(alpha), bisected.
  double Root(double dyn, double psi, double k) const {
    double lo = 0.01, hi = 20;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      (dyn * psi * Yield(mid) > Load(mid) / k ? hi : lo) = mid;
    }
    return 0.5 * (lo + hi);
  }
  double AlphaC(double dyn, double psi) const {
    const double a = Root(dyn, 1.0, 3.0);
    return psi >= 1 ? a : std::max(a, Root(dyn, psi, 6.0));
  }
};

// The paper's Table DYN_omega: DYN / varpi at beta = 0, 0.2, 0.4, 0.6, 0.8.
constexpr double kPaperDynOverVarpi[][2] = {
    {0.0, 0.85}, {0.2, 5.0}, {0.4, 6.6}, {0.6, 8.2}, {0.8, 9.8}};

// The base scene's frame with the sweep's fixed settings; nullopt when it has none (or does
// not load: the figures that need it are left out).
std::optional<FrameParams> BaseFrame(const SweepSpec& spec) {
  try {
    std::vector<std::string> set;
    for (const Setting& s : spec.set) set.push_back(s.key + "=" + s.toml);
    return LoadScene(spec.base, set, spec.path).frame;
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

// DR against alpha, one series per beta: (mean, sd) per alpha; sd = 0 draws no error bar.
void WriteDrPlot(const std::string& title,
                 const std::map<double, std::map<double, std::pair<double, double>>>& by_beta,
                 const fs::path& path, const PlotWriter& write) {
  if (by_beta.empty()) return;
  render::PlotSpec dr;
  dr.title = title;
  dr.x_label = "alpha";
  dr.y_label = "DR";
  dr.y_range = std::pair{-0.02, 1.02};  // a fraction: a flat curve is not blown up
  for (const auto& [b, points] : by_beta) {
    char label[32];
    std::snprintf(label, sizeof label, "beta = %g", b);
    render::PlotSeries s{label, {}, {}, points.size() < 2};
    for (const auto& [a, ms] : points) {
      s.x.push_back(a);
      s.y.push_back(ms.first);
      s.y_err.push_back(ms.second);
    }
    dr.series.push_back(s);
  }
  write(dr, path.string());
}

// An ensemble sweep's figures from DIR/ensemble.json: DR against alpha per beta, the members'
// mean with +- one standard deviation (the paper's Fig. figCol-Alp with spreads), and the phase
// diagram with a marker per grid point by the class most members ended with (Fig. figPhases b).
void WriteEnsemblePlots(const fs::path& d, const std::string& alpha, const std::string& beta,
                        const PlotWriter& write) {
  const Json e = Load(d / "ensemble.json");
  if (e.is_null() || !e.contains("points")) return;
  std::map<double, std::map<double, std::pair<double, double>>> dr_by_beta;
  std::map<std::string, render::PlotSeries> by_class;
  for (const Json& p : e["points"]) {
    const double a = Number(p, alpha), b = Number(p, beta);
    if (std::isnan(a) || std::isnan(b) || !p.contains("dr")) continue;
    const double mean = Number(p["dr"], "mean"), sd = Number(p["dr"], "sd");
    if (!std::isnan(mean)) dr_by_beta[b][a] = {mean, std::isnan(sd) ? 0.0 : sd};
    const double shares[] = {Number(p, "p_total"), Number(p, "p_partial"), Number(p, "p_none")};
    const char* names[] = {"total", "partial", "none"};
    int best = -1;
    for (int k = 0; k < 3; ++k) {
      if (!std::isnan(shares[k]) && (best < 0 || shares[k] > shares[best])) best = k;
    }
    if (best < 0) continue;
    const std::string label = std::string("mostly ") + names[best] +
                              (shares[best] < 1 ? " (members differ)" : " (every member)");
    render::PlotSeries& s = by_class[label];
    s.label = label;
    s.points = true;
    s.x.push_back(b);
    s.y.push_back(a);
  }
  WriteDrPlot("Demolition ratio against alpha: members' mean +- sd", dr_by_beta, d / "dr_alpha.png",
              write);
  if (!by_class.empty()) {
    render::PlotSpec phase;
    phase.title = "Final states of the ensembles in the (beta, alpha) plane";
    phase.x_label = "beta";
    phase.y_label = "alpha";
    for (auto& [name, s] : by_class) phase.series.push_back(s);
    write(phase, (d / "phase_ensemble.png").string());
  }
}

// A bisection of alpha_c_D over the reinforcement asymmetry (grid axis plasticity.psi): the
// bisected transition to no collapse against Psi with its brackets, over the paper's analytic
// Eq. alfac at the base scene's beta (its Table DYN_omega), as the paper's Fig. figLoad b.
void WritePsiPlot(const fs::path& d, const std::optional<FrameParams>& fp,
                  const PlotWriter& write) {
  const Json bounds = Load(d / "boundaries.json");
  if (bounds.is_null() || !fp) return;
  render::PlotSeries runs{"rubble: alpha_c,D by bisection (bracket)", {}, {}, true};
  for (const Json& b : bounds["boundaries"]) {
    const double psi = Number(b, "plasticity.psi"), lo = Number(b, "low"), hi = Number(b, "high");
    if (b["boundary"] != "alpha_c_D" || std::isnan(psi) || std::isnan(lo) || std::isnan(hi))
      continue;
    runs.x.push_back(psi);
    runs.y.push_back(0.5 * (lo + hi));
    runs.y_err.push_back(0.5 * (hi - lo));
  }
  if (runs.x.empty()) return;
  double dyn = NAN;
  for (const auto& [b, v] : kPaperDynOverVarpi) {
    if (std::abs(b - fp->beta) < 1e-9) dyn = v;
  }
  render::PlotSpec plot;
  char title[96];
  std::snprintf(title, sizeof title, "Transition to no collapse against Psi, beta = %g", fp->beta);
  plot.title = title;
  plot.x_label = "Psi";
  plot.y_label = "alpha";
  plot.series.push_back(runs);
  if (!std::isnan(dyn)) {
    const BeamLaw law{*fp};
    render::PlotSeries paper{"paper: Eq. alfac with its Table DYN_omega", {}, {}, false};
    for (double psi = 0.2; psi <= 1.0 + 1e-9; psi += 0.01) {
      paper.x.push_back(psi);
      paper.y.push_back(law.AlphaC(dyn, psi));
    }
    plot.series.push_back(paper);
  }
  write(plot, (d / "psi_runs.png").string());
}

// A tick label from a grid value's TOML text: "[ 'corner' ]" -> "corner", "'dynamic'" -> "dynamic".
std::string TickLabel(const std::string& toml) {
  std::string out;
  for (const char c : toml) {
    if (c != '[' && c != ']' && c != '\'' && c != '"') out += c;
  }
  const std::size_t a = out.find_first_not_of(' '), b = out.find_last_not_of(' ');
  return a == std::string::npos ? toml : out.substr(a, b - a + 1);
}

// A grid over one key whose values are not numbers (removal scenarios, an integrator, a
// reading): DR per value, with the members' mean +- sd for an ensemble, one labelled tick per
// value in the grid's order, as DIR/dr_by_KEY.png.
void WriteCategoryPlot(const SweepSpec& spec, const fs::path& d, const Json& table,
                       const PlotWriter& write) {
  std::vector<const std::pair<std::string, std::vector<std::string>>*> axes;
  for (const auto& axis : spec.grid) {
    if (axis.first != "protocol.seed") axes.push_back(&axis);
  }
  if (axes.size() != 1) return;
  const std::string& key = axes[0]->first;
  const bool numeric =
      std::all_of(axes[0]->second.begin(), axes[0]->second.end(), [](const std::string& v) {
        char* end = nullptr;
        std::strtod(v.c_str(), &end);
        return end != v.c_str() && *end == '\0';
      });
  if (numeric) return;
  std::vector<std::string> order;
  std::map<std::string, std::vector<double>> dr;
  for (const Json& r : table["rows"]) {
    if (!r.contains(key) || !r[key].is_string()) continue;
    const double v = Number(r, "dr");
    const std::optional<EndPhase> end = RowEndPhase(r);
    if (std::isnan(v) || end == EndPhase::kFailure || end == EndPhase::kEquilibrium) continue;
    const std::string value = r[key].get<std::string>();
    if (!dr.count(value)) order.push_back(value);
    dr[value].push_back(v);
  }
  if (order.empty()) return;
  render::PlotSpec plot;
  plot.title = "Demolition ratio per " + key + (spec.members > 0 ? ": members' mean +- sd" : "");
  plot.x_label = key;
  plot.y_label = "DR";
  plot.y_range = std::pair{-0.02, 1.02};
  render::PlotSeries s{spec.members > 0 ? "DR, mean +- sd" : "DR", {}, {}, true};
  for (std::size_t i = 0; i < order.size(); ++i) {
    const std::vector<double>& v = dr[order[i]];
    double mean = 0, var = 0;
    for (const double x : v) mean += x / v.size();
    for (const double x : v) var += v.size() > 1 ? (x - mean) * (x - mean) / (v.size() - 1) : 0;
    s.x.push_back(i);
    s.y.push_back(mean);
    s.y_err.push_back(std::sqrt(var));
    plot.x_ticks.push_back({double(i), TickLabel(order[i])});
  }
  plot.series.push_back(s);
  write(plot, (d / ("dr_by_" + key + ".png")).string());
}
}  // namespace

void WritePlots(const SweepSpec& spec, const std::string& dir, const PlotWriter& write) {
  if (!write) return;
  const fs::path d(dir);
  const Json table = Load(d / "table.json");
  if (table.is_null()) return;
  const std::string alpha = spec.boundary ? spec.boundary->key : std::string("frame.alpha");
  const std::string beta = "frame.beta";
  WriteCategoryPlot(spec, d, table, write);
  std::vector<Json> rows;
  for (const Json& r : table["rows"]) {
    if (!std::isnan(Number(r, alpha)) && !std::isnan(Number(r, beta))) rows.push_back(r);
  }
  if (spec.boundary && std::any_of(spec.grid.begin(), spec.grid.end(), [](const auto& axis) {
        return axis.first == "plasticity.psi";
      })) {
    WritePsiPlot(d, BaseFrame(spec), write);
  }
  if (rows.empty()) return;

  // Phase diagram: a marker per run, a curve per boundary.
  render::PlotSpec phase;
  phase.title = "Final states in the (beta, alpha) plane";
  phase.x_label = "beta";
  phase.y_label = "alpha";
  std::map<std::string, render::PlotSeries> by_class;
  for (const Json& r : rows) {
    render::PlotSeries& s = by_class[OutcomeClass(r)];
    s.label = OutcomeClass(r);
    s.points = true;
    s.x.push_back(Number(r, beta));
    s.y.push_back(Number(r, alpha));
  }
  for (auto& [name, s] : by_class) phase.series.push_back(s);
  const Json bounds = Load(d / "boundaries.json");
  if (!bounds.is_null()) {
    std::map<std::string, render::PlotSeries> curves;
    for (const Json& b : bounds["boundaries"]) {
      bool partial = false;
      const double x = Number(b, beta), y = BoundaryValue(b, &partial);
      if (std::isnan(x) || std::isnan(y)) continue;
      render::PlotSeries& s = curves[b["boundary"].get<std::string>()];
      if (s.label.empty() || partial) {
        s.label = b["boundary"].get<std::string>() +
                  (partial ? " (bisection in progress: bracket middles)" : " (bisection)");
      }
      s.x.push_back(x);
      s.y.push_back(y);
    }
    for (auto& [name, s] : curves) {
      if (s.x.size() >= 2) phase.series.push_back(s);
    }
  }
  const std::optional<FrameParams> fp = BaseFrame(spec);
  if (fp) {
    // The paper's alpha_c,D: Eq. alfac_sym solved with its Table DYN_omega.
    const BeamLaw law{*fp};
    render::PlotSeries paper{"paper alpha_c,D (Table DYN_omega)", {}, {}, false};
    for (const auto& [b, dyn] : kPaperDynOverVarpi) {
      paper.x.push_back(b);
      paper.y.push_back(law.AlphaC(dyn, 1.0));
    }
    phase.series.push_back(paper);
  }
  write(phase, (d / "phase_diagram.png").string());

  // The transition to no collapse against the reinforcement asymmetry Psi (Fig. figLoad b),
  // from the bisected symmetric alpha_c_D(beta) of a frame sweep.
  if (!bounds.is_null()) {
    std::map<double, double> ac;  // beta -> alpha_c_D
    for (const Json& b : bounds["boundaries"]) {
      bool partial = false;
      const double v = BoundaryValue(b, &partial);
      if (b["boundary"] == "alpha_c_D" && !std::isnan(v)) ac[Number(b, beta)] = v;
    }
    if (fp && ac.size() >= 2) {
      const BeamLaw law{*fp};
      render::PlotSpec psi;
      psi.title = "Transition to no collapse against Psi (Eq. alfac, DYN/varpi from the bisection)";
      psi.x_label = "beta";
      psi.y_label = "alpha_c,D";
      for (const double p : {1.0, 0.5, 0.4, 0.3, 0.2}) {
        char label[32];
        std::snprintf(label, sizeof label, "Psi = %g", p);
        render::PlotSeries s{label, {}, {}, false};
        for (const auto& [b, a] : ac) {
          s.x.push_back(b);
          s.y.push_back(law.AlphaC(law.DynOverVarpi(a), p));
        }
        psi.series.push_back(s);
      }
      write(psi, (d / "psi_transition.png").string());
    }
  }

  // DR against alpha, one curve per beta (runs to the end only); an ensemble's: its members'
  // mean and spread (WriteEnsemblePlots).
  if (spec.members == 0) {
    std::map<double, std::map<double, std::pair<double, double>>> dr_by_beta;
    for (const Json& r : rows) {
      const double v = Number(r, "dr");
      const std::optional<EndPhase> end = RowEndPhase(r);
      if (std::isnan(v) || end == EndPhase::kFailure || end == EndPhase::kEquilibrium ||
          end == EndPhase::kYield) {
        continue;
      }
      if (RowServiceStatus(r) == ServiceStatus::kFailed) continue;
      dr_by_beta[Number(r, beta)][Number(r, alpha)] = {v, 0.0};
    }
    WriteDrPlot("Demolition ratio against alpha", dr_by_beta, d / "dr_alpha.png", write);
  }
  if (spec.members > 0) WriteEnsemblePlots(d, alpha, beta, write);

  // p(m / M_tot) per beta: every run's log-binned density, and the least-squares line through
  // all of a beta's bins (log-log).
  render::PlotSpec mass;
  mass.title = "Fragment-mass distribution per beta";
  mass.x_label = "m / M_tot";
  mass.y_label = "p(m / M_tot)";
  mass.log_x = mass.log_y = true;
  std::map<double, render::PlotSeries> pts;
  for (const Json& r : rows) {
    if (!r.contains("mass_density") || !r["mass_density"].is_object()) continue;
    if (RowEndPhase(r) == EndPhase::kFailure) continue;
    const Json& md = r["mass_density"];
    const double b = Number(r, beta);
    render::PlotSeries& s = pts[b];
    char label[32];
    std::snprintf(label, sizeof label, "beta = %g", b);
    s.label = label;
    s.points = true;
    for (std::size_t i = 0; i < md["centre"].size(); ++i) {
      s.x.push_back(md["centre"][i].get<double>());
      s.y.push_back(md["density"][i].get<double>());
    }
  }
  for (auto& [b, s] : pts) {
    if (s.x.size() < 2) continue;
    mass.series.push_back(s);
    double sx = 0, sy = 0, sxx = 0, sxy = 0, lo = INFINITY, hi = -INFINITY;
    int n = 0;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!(s.x[i] > 0 && s.y[i] > 0)) continue;
      const double x = std::log10(s.x[i]), y = std::log10(s.y[i]);
      sx += x, sy += y, sxx += x * x, sxy += x * y, ++n;
      lo = std::min(lo, x), hi = std::max(hi, x);
    }
    if (n < 2 || hi <= lo) continue;
    const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
    const double icpt = (sy - slope * sx) / n;
    char label[64];
    std::snprintf(label, sizeof label, "beta = %g: slope %.2f", b, slope);
    render::PlotSeries line{label, {}, {}, false};
    for (const double x : {lo, hi}) {
      line.x.push_back(std::pow(10.0, x));
      line.y.push_back(std::pow(10.0, icpt + slope * x));
    }
    mass.series.push_back(line);
  }
  if (!mass.series.empty()) write(mass, (d / "mass_distribution.png").string());
}

}  // namespace rubble::studies
