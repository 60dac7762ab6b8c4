// AnalyzeRun and the report writers (see report.hpp).
#include "rubble/analysis/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <type_traits>
#include <utility>

#include "rubble/analysis/run_data.hpp"
#include "rubble/engine/csv.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Fmt(double x, int digits = 4) {
  if (!std::isfinite(x)) return std::isnan(x) ? "n/a" : (x > 0 ? "inf" : "-inf");
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
}

}  // namespace

void AnalyzeOptions::Validate() const {
  std::string error;
  if (!fragments.IsValid(&error) || !demolition.IsValid(&error) || !power_law.IsValid(&error) ||
      !mechanisms.IsValid(&error) || !debris.IsValid(&error)) {
    throw InputError("analyze: " + error);
  }
  if (bins_per_decade < 1 || bins_per_decade > 100) {
    throw InputError("analyze: bins per decade must be in [1, 100], got " +
                     std::to_string(bins_per_decade));
  }
}

std::vector<char> RemovedNodes(const RunStatic& run, const FailureData& failures) {
  const std::size_t n = run.NumNodes(), m = run.NumElements();
  std::vector<int> degree(n, 0), removed(n, 0);
  for (std::size_t e = 0; e < m; ++e) {
    const bool gone = failures.IsRemoved(e);
    for (int end = 0; end < 2; ++end) {
      const auto i =
          static_cast<std::size_t>(run.connectivity[2 * e + static_cast<std::size_t>(end)]);
      ++degree[i];
      removed[i] += gone ? 1 : 0;
    }
  }
  std::vector<char> out(n, 0);
  bool any = false;
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = degree[i] > 0 && removed[i] == degree[i] && run.support[i] == 0;
    any = any || out[i];
  }
  if (!any) out.clear();
  return out;
}

FrameFragments FindFrameFragments(const RunStatic& run, const Frame& frame,
                                  const FailureData& failures, const FragmentOptions& options,
                                  bool exclude_removed_nodes) {
  FrameFragments out;
  out.components = FindComponents(run, frame.failure_time, frame.time);
  if (exclude_removed_nodes) out.excluded = RemovedNodes(run, failures);
  out.fragments = FindFragments(run.mass, run.radius, out.components, frame.position,
                                frame.velocity, options, out.excluded);
  return out;
}

AnalysisReport AnalyzeRun(const std::string& path, const AnalyzeOptions& options) {
  options.Validate();
  AnalysisReport r;
  r.options = options;
  r.path = path;
  const RunReader reader(path);
  const RunStatic& run = reader.Static();
  r.status = reader.StatusText();
  r.frames = reader.NumFrames();
  r.nodes = run.NumNodes();
  r.elements = run.NumElements();
  r.has_frame = run.has_frame;
  r.frame_params = run.frame;
  if (r.frames == 0) throw InputError(path + ": the run file has no complete frame");
  const std::int64_t k = options.frame < 0 ? r.frames + options.frame : options.frame;
  if (k < 0 || k >= r.frames) {
    throw InputError(path + ": frame " + std::to_string(options.frame) + " out of range [0, " +
                     std::to_string(r.frames) + ")");
  }
  r.frame = k;
  r.extras = ReadRunExtras(reader);

  Frame frame;
  reader.ReadFrame(k, frame);
  r.time = frame.time;
  // A non-finite position or velocity (a damaged or edited file: the blow-up check ends a run
  // at 1000 m/s, long before) would make every fragment, DR and rest test silently wrong.
  for (std::size_t i = 0; i < frame.position.size(); ++i) {
    if (!frame.position[i].allFinite() || !frame.velocity[i].allFinite()) {
      throw InputError(path + ": frame " + std::to_string(k) + ": node " + std::to_string(i) +
                       ": position or velocity not finite (damaged run file?)");
    }
  }
  for (std::size_t i = 0; i < run.mass.size(); ++i) {
    if (!(std::isfinite(run.mass[i]) && run.mass[i] >= 0 && std::isfinite(run.radius[i]) &&
          run.radius[i] >= 0)) {
      throw InputError(path + ": node " + std::to_string(i) + ": mass " +
                       FormatNumber(run.mass[i]) + ", radius " + FormatNumber(run.radius[i]) +
                       ": not finite and >= 0 (damaged run file?)");
    }
  }
  FailureData failures{frame.failure_time, r.extras.failure_cause, r.extras.removal_time};

  // Fragments and mass distribution.
  FrameFragments found =
      FindFrameFragments(run, frame, failures, options.fragments, options.exclude_removed_nodes);
  const Components& components = found.components;
  r.components = components.count;
  r.standing_components = static_cast<int>(components.standing.size());
  r.fragments = std::move(found.fragments);
  r.normalised_masses = r.fragments.NormalisedMasses();
  r.mass_density = LogBinDensity(r.normalised_masses, options.bins_per_decade);
  r.power_law = FitPowerLaw(r.normalised_masses, options.power_law);
  r.log_bin_line = FitLogLogLine(r.mass_density);
  {
    constexpr double kWindowSpheres = 2.0;  // the window starts at twice the heaviest sphere
    double heaviest = 0.0;
    for (double m : run.mass) heaviest = std::max(heaviest, m);
    const double total = r.fragments.total_mass;
    r.window_x_lo = total > 0 ? kWindowSpheres * heaviest / total : kNaN;
    if (total > 0) {
      r.window_density_line = FitLogLogLine(r.mass_density, {r.window_x_lo, BinMeasure::kDensity});
      r.window_fraction_line =
          FitLogLogLine(r.mass_density, {r.window_x_lo, BinMeasure::kFractionPerLogBin});
    }
  }

  // Demolition ratio at the frame.
  DemolitionCalculator demolition(run, options.demolition);
  r.drop_threshold = demolition.DropThreshold();
  r.dr_available = demolition.Available();
  r.dr_storeys = demolition.Storeys();
  r.panels_per_storey = demolition.PanelsPerStorey();
  r.panel_area = demolition.PanelArea();
  if (r.dr_available) demolition.Evaluate(components, frame.position, r.dr);

  // Failures and classification.
  r.failures = SummariseFailures(run, failures, frame.time);
  r.classification = Classify(r.failures, r.dr_available ? r.dr.total : kNaN,
                              r.extras.service_status, r.extras.end_phase, r.extras.removal_time);

  // Where the rubble lies.
  r.debris = ComputeDebrisField(run, frame.position, r.fragments, options.debris);

  // Over time.
  r.energy = ComputeEnergyBudget(reader.Times(), reader.ReadEnergies());
  if (options.history) {
    MechanismDetector detector(run, failures, r.drop_threshold, options.fragments.ground_tolerance,
                               options.mechanisms);
    r.history = ScanFrames(reader, frame.failure_time, &demolition, &detector);
    r.mechanisms = detector.Finish();
    r.has_history = true;
  }
  return r;
}

// ---------------------------------------------------------------------------------------------
// Writers

namespace {

using Json = nlohmann::ordered_json;

// JSON has no NaN or infinity: non-finite numbers are written as null.
Json Number(double x) { return std::isfinite(x) ? Json(x) : Json(nullptr); }
Json Numbers(const std::vector<double>& xs) {
  Json a = Json::array();
  for (const double x : xs) a.push_back(Number(x));
  return a;
}
template <typename T>
Json Optional(const std::optional<T>& x) {
  if (!x) return nullptr;
  if constexpr (std::is_floating_point_v<T>) {
    return Number(*x);
  } else {
    return *x;
  }
}
// The names of the codes FailureSummary counts by: -1 (no kinds, no causes) and unknown codes
// are "none" / "unknown".
const char* KindName(int code) {
  const std::optional<MemberKind> k = MemberKindFromCode(code);
  return k ? ToString(*k) : ToString(MemberKind::kNone);
}
const char* CauseName(int code) {
  const std::optional<FailureCause> c = FailureCauseFromCode(code);
  return c ? ToString(*c) : "unknown";
}

// The run file: its path, size, how it ended, the frame parameters.
Json RunJson(const AnalysisReport& r) {
  Json run = {
      {"path", r.path},
      {"status", r.status},
      {"frames", r.frames},
      {"nodes", r.nodes},
      {"elements", r.elements},
      {"end_phase", Optional(r.extras.end_phase)},
      {"service_status", Optional(r.extras.service_status)},
      {"removal_time", Optional(r.extras.removal_time)},
      {"has_failure_cause", !r.extras.failure_cause.empty()},
  };
  if (r.has_frame) {
    const FrameParams& p = r.frame_params;
    run["frame_params"] = {
        {"cells_x", p.cells_x},   {"cells_y", p.cells_y}, {"storeys", p.storeys},
        {"L", Number(p.L)},       {"H", Number(p.H)},     {"alpha", Number(p.alpha)},
        {"beta", Number(p.beta)},
    };
  } else {
    run["frame_params"] = nullptr;
  }
  return run;
}

// The options the analysis ran with.
Json OptionsJson(const AnalysisReport& r) {
  const Json options = {
      {"drop_threshold", Number(r.drop_threshold)},
      {"lost_fraction", Number(r.options.demolition.lost_fraction)},
      {"ground_tolerance", Number(r.options.fragments.ground_tolerance)},
      {"rest_speed", Number(r.options.fragments.rest_speed)},
      {"bins_per_decade", r.options.bins_per_decade},
      {"power_law_min_tail", r.options.power_law.min_tail},
      {"power_law_max_candidates", r.options.power_law.max_candidates},
      {"contact_tolerance", Number(r.options.mechanisms.contact_tolerance)},
      {"hammer_window", Number(r.options.mechanisms.hammer_window)},
      {"hammer_wave_min_failures", r.options.mechanisms.hammer_wave_min_failures},
      {"hammer_wave_correlation", Number(r.options.mechanisms.hammer_wave_correlation)},
      {"hammer_wave_reach", Number(r.options.mechanisms.hammer_wave_reach)},
      {"primary_window", Number(r.options.mechanisms.primary_window)},
      {"point_radius", Number(r.options.mechanisms.point_radius)},
      {"wave_window", Number(r.options.mechanisms.wave_window)},
      {"wave_panel_fraction", Number(r.options.mechanisms.wave_panel_fraction)},
      {"wave_min_panels", r.options.mechanisms.wave_min_panels},
      {"wave_min_storeys", r.options.mechanisms.wave_min_storeys},
      {"punch_radius", Number(r.options.mechanisms.punch_radius)},
      {"punch_joint_fraction", Number(r.options.mechanisms.punch_joint_fraction)},
      {"punch_min_storeys", r.options.mechanisms.punch_min_storeys},
      {"tilt_max_drop", Number(r.options.mechanisms.tilt_max_drop)},
      {"tilt_angle", Number(r.options.mechanisms.tilt_angle)},
      {"exclude_removed_nodes", r.options.exclude_removed_nodes},
      {"debris_cell", Number(r.options.debris.cell)},
  };
  return options;
}

// The analysed frame.
Json FrameJson(const AnalysisReport& r) {
  const Json frame = {
      {"index", r.frame},
      {"time", Number(r.time)},
      {"components", r.components},
      {"standing_components", r.standing_components},
  };
  return frame;
}

// Fragment counts and masses.
Json FragmentsJson(const AnalysisReport& r) {
  const FragmentSet& f = r.fragments;
  int resting = 0, single = 0;
  for (const Fragment& fr : f.fragments) {
    resting += fr.Resting() ? 1 : 0;
    single += fr.node_count == 1 ? 1 : 0;
  }
  const Json fragments = {
      {"count", f.fragments.size()},
      {"single_sphere_count", single},
      {"resting_count", resting},
      {"total_mass", Number(f.total_mass)},
      {"fragment_mass", Number(f.fragment_mass)},
      {"single_sphere_mass", Number(f.single_sphere_mass)},
      {"standing_mass", Number(f.standing_mass)},
      {"standing_nodes", f.standing_node_count},
      {"excluded_nodes", f.excluded_node_count},
      {"M1_over_MF", Number(f.SingleSphereShare())},
      {"MF_over_Mtot", Number(f.total_mass > 0 ? f.fragment_mass / f.total_mass : kNaN)},
      {"largest_mass_fraction", Number(f.fragments.empty() || !(f.total_mass > 0)
                                           ? kNaN
                                           : f.fragments.front().mass / f.total_mass)},
  };
  return fragments;
}

// The fragment mass distribution and its fits.
Json MassDistributionJson(const AnalysisReport& r) {
  const PowerLawFit& pl = r.power_law;
  const Json mass_distribution = {
      {"variable", "m / M_tot"},
      {"bins_per_decade", r.mass_density.bins_per_decade},
      {"edges", Numbers(r.mass_density.edges)},
      {"centres", Numbers(r.mass_density.centre)},
      {"counts", r.mass_density.count},
      {"density", Numbers(r.mass_density.density)},
      {"ml_fit",
       {
           {"valid", pl.valid},
           {"alpha", Number(pl.valid ? pl.alpha : kNaN)},
           {"sigma", Number(pl.valid ? pl.sigma : kNaN)},
           {"x_min", Number(pl.valid ? pl.x_min : kNaN)},
           {"ks_distance", Number(pl.valid ? pl.ks_distance : kNaN)},
           {"n_tail", pl.n_tail},
           {"n_total", pl.n_total},
       }},
      {"log_bin_regression",
       {
           {"valid", r.log_bin_line.valid},
           {"slope", Number(r.log_bin_line.valid ? r.log_bin_line.slope : kNaN)},
           {"intercept", Number(r.log_bin_line.valid ? r.log_bin_line.intercept : kNaN)},
           {"points", r.log_bin_line.points},
       }},
      {"window",
       {
           {"x_lo", Number(r.window_x_lo)},
           {"density_slope",
            Number(r.window_density_line.valid ? r.window_density_line.slope : kNaN)},
           {"fraction_slope",
            Number(r.window_fraction_line.valid ? r.window_fraction_line.slope : kNaN)},
           {"points", r.window_density_line.points},
       }},
  };
  return mass_distribution;
}

// The demolition ratio (lost floor area).
Json DemolitionJson(const AnalysisReport& r) {
  const Json demolition = {
      {"available", r.dr_available},
      {"drop_threshold", Number(r.drop_threshold)},
      {"panel_area", Number(r.panel_area)},
      {"dr", Number(r.dr_available ? r.dr.total : kNaN)},
      {"panels", r.dr.panel_lost.size()},
      {"lost_panels", r.dr.lost_panels},
      {"lost_area", Number(r.dr_available ? r.dr.lost_area : r.dr.lost_panels * r.panel_area)},
      {"storeys", std::vector<int>(r.dr_storeys.begin(), r.dr_storeys.end())},
      {"panels_per_storey", r.panels_per_storey},
      {"lost_per_storey", r.dr.lost_per_storey},
      {"dr_per_storey", Numbers(r.dr.per_storey)},
  };
  return demolition;
}

// Where the rubble lies: footprint, distances, the mass-per-area grid.
Json DebrisJson(const AnalysisReport& r) {
  const DebrisField& d = r.debris;
  const auto node_or_null = [](int node) { return node < 0 ? Json(nullptr) : Json(node); };
  Json beyond = Json::array();
  for (std::size_t k = 0; k < kNumDebrisMargins; ++k) {
    beyond.push_back(
        {{"margin_m", kDebrisMargins[k]},
         {"mass_kg", Number(d.mass_beyond[k])},
         {"fraction_of_total", Number(d.total_mass > 0 ? d.mass_beyond[k] / d.total_mass : kNaN)}});
  }
  const Json debris = {
      {"spheres", d.spheres},
      {"mass_kg", Number(d.mass)},
      {"total_mass_kg", Number(d.total_mass)},
      {"footprint",
       {{"basis", d.footprint.basis},
        {"x_min_m", Number(d.footprint.x_min)},
        {"y_min_m", Number(d.footprint.y_min)},
        {"x_max_m", Number(d.footprint.x_max)},
        {"y_max_m", Number(d.footprint.y_max)}}},
      {"spheres_outside", d.spheres_outside},
      {"mass_outside_kg", Number(d.mass_outside)},
      {"mass_outside_fraction_of_total",
       Number(d.total_mass > 0 ? d.mass_outside / d.total_mass : kNaN)},
      {"mass_outside_fraction_of_debris", Number(d.mass > 0 ? d.mass_outside / d.mass : kNaN)},
      {"max_distance_outside_m", Number(d.max_distance_outside)},
      {"farthest_node", node_or_null(d.farthest_node)},
      {"mass_beyond", beyond},
      {"pile_height_m", Number(d.pile_height)},
      {"pile_top_node", node_or_null(d.pile_top_node)},
      {"rest_pile_height_m", Number(d.rest_pile_height)},
      {"rest_pile_top_node", node_or_null(d.rest_pile_top_node)},
      {"moving_fragments", d.moving_fragments},
      {"moving_mass_kg", Number(d.moving_mass)},
      {"grid",
       {{"origin_x_m", Number(d.grid.origin_x)},
        {"origin_y_m", Number(d.grid.origin_y)},
        {"cell_m", Number(d.grid.cell)},
        {"requested_cell_m", Number(d.requested_cell)},
        {"nx", d.grid.nx},
        {"ny", d.grid.ny},
        {"layout", "row-major: value of cell (i, j) at index j * nx + i, j along y"},
        {"max_mass_per_m2", Number(d.grid.MaxValue())},
        {"mass_per_m2", Numbers(d.grid.mass_per_area)}}},
  };
  return debris;
}

// Failed elements by kind, storey and cause.
Json FailuresJson(const AnalysisReport& r) {
  const FailureSummary& s = r.failures;
  Json by_kind = Json::object();
  for (int kind = -1; kind <= 2; ++kind) {
    by_kind[KindName(kind)] = s.failed_by_kind[static_cast<std::size_t>(kind + 1)];
  }
  Json by_cause = Json::object();
  for (int cause = -1; cause <= 3; ++cause) {
    if (cause == 0) continue;
    by_cause[CauseName(cause)] = s.failed_by_cause[static_cast<std::size_t>(cause + 1)];
  }
  Json by_kind_storey_cause = Json::array();
  for (const FailureCount& c : s.counts) {
    by_kind_storey_cause.push_back({{"kind", KindName(c.kind)},
                                    {"storey", c.storey},
                                    {"cause", CauseName(c.cause)},
                                    {"count", c.count}});
  }
  const Json failures = {
      {"up_to", Number(s.up_to)},
      {"removed", s.removed},
      {"failed", s.failed},
      {"failed_before_removal", s.failed_before_removal},
      {"failed_after_removal", s.failed_after_removal},
      {"first_failure_after_removal", Number(s.first_failure_after_removal)},
      {"last_failure_after_removal", Number(s.last_failure_after_removal)},
      {"by_kind", by_kind},
      {"by_cause", by_cause},
      {"by_kind_storey_cause", by_kind_storey_cause},
  };
  return failures;
}

// Service state and collapse class.
Json ClassificationJson(const AnalysisReport& r) {
  const FailureSummary& s = r.failures;
  const Classification& c = r.classification;
  const Json classification = {
      {"intact_under_service", Optional(c.intact_under_service)},
      {"service_basis", c.service_basis},
      {"collapse", ToString(c.extent)},
      {"robust", c.robust},
      {"first_failure_after_removal", Number(s.first_failure_after_removal)},
  };
  return classification;
}

// The local primary collapse: where and when the first failures began, local or global.
Json PrimaryCollapseJson(const AnalysisReport& r) {
  const auto placed = [](const PlacedFailure& pf) {
    const Json j = {
        {"element", pf.element},        {"kind", ToString(static_cast<MemberKind>(pf.kind))},
        {"storey", pf.storey},          {"time", Number(pf.time)},
        {"x", Number(pf.position.x())}, {"y", Number(pf.position.y())},
        {"z", Number(pf.position.z())},
    };
    return j;
  };
  const PrimaryCollapse& pc = r.mechanisms.primary;
  Json removed_columns = Json::array();
  for (const RemovedColumn& rc : pc.removed) {
    removed_columns.push_back({{"i", rc.i}, {"j", rc.j}, {"storey", rc.storey}});
  }
  Json first_failures = Json::array();
  for (const FirstFailure& ff : pc.first) {
    Json j = placed(ff.failure);
    j["point"] = ToString(ff.point);
    j["point_distance"] = Number(ff.point_distance);
    j["span"] = ff.point == CollapsePoint::kOther ? Json(nullptr)
                                                  : Json(ff.facade_span ? "facade" : "interior");
    first_failures.push_back(j);
  }
  const bool primary_known = r.has_history && pc.available && pc.started;
  const Json primary = {
      {"available", r.has_history && pc.available},
      {"removed_columns", removed_columns},
      {"started", pc.started},
      {"time", Number(pc.started ? pc.time : kNaN)},
      {"point", primary_known ? Json(pc.point) : Json(nullptr)},
      {"first_failures", first_failures},
      {"extent", primary_known ? Json(pc.local ? "local" : "global") : Json(nullptr)},
      {"window_failures", pc.window_failures},
      {"outside_failures", pc.outside_failures},
      {"first_outside", pc.first_outside ? placed(*pc.first_outside) : Json(nullptr)},
  };
  return primary;
}

// The catastrophic wave and its panels (null without one).
Json CatastrophicWaveJson(const AnalysisReport& r) {
  Json wave = nullptr;
  if (r.mechanisms.wave) {
    const CatastrophicWave& w = *r.mechanisms.wave;
    Json panels = Json::array();
    for (const WavePanel& p : w.panels) {
      panels.push_back({{"panel", p.panel},
                        {"floor", p.floor},
                        {"cell_x", p.cell_x},
                        {"cell_y", p.cell_y},
                        {"failures", p.failures},
                        {"elements", p.elements},
                        {"first_time", Number(p.first_time)}});
    }
    wave = {{"start", Number(w.start)},
            {"end", Number(w.end)},
            {"floors", w.floors},
            {"failures", w.failures},
            {"panels", panels}};
  }
  return wave;
}

// The mechanisms found in the frame history, with their events.
Json MechanismsJson(const AnalysisReport& r) {
  Json base_cutting = Json::array();
  for (const BaseCuttingEvent& e : r.mechanisms.base_cutting) {
    base_cutting.push_back({{"element", e.element},
                            {"time", Number(e.time)},
                            {"frame_time", Number(e.frame_time)},
                            {"rubble_node", e.rubble_node},
                            {"rubble_fragment_nodes", e.rubble_fragment_nodes},
                            {"contact_height", Number(e.contact_height)}});
  }
  Json hammer = Json::array();
  for (const HammerEvent& e : r.mechanisms.hammer) {
    hammer.push_back({{"floor_from", e.floor_from},
                      {"floor_hit", e.floor_hit},
                      {"time", Number(e.time)},
                      {"falling_node", e.falling_node},
                      {"hit_node", e.hit_node},
                      {"floor_failures_after", e.floor_failures_after},
                      {"hit_nodes", e.hit_nodes},
                      {"elastic_wave", e.wave},
                      {"wave_correlation", Number(e.wave_correlation)},
                      {"wave_reach", Number(e.wave_reach)},
                      {"wave_reach_time", Number(e.wave_reach_time)}});
  }
  const Json primary = PrimaryCollapseJson(r);
  const Json wave = CatastrophicWaveJson(r);
  Json punched = Json::array();
  for (const PunchedFloor& pf : r.mechanisms.punched_floors) {
    punched.push_back({{"floor", pf.floor},
                       {"time", Number(pf.time)},
                       {"joints_punched", pf.joints_punched},
                       {"joints", pf.joints}});
  }
  Json drag = Json::array();
  for (const DragEvent& d : r.mechanisms.drag) {
    drag.push_back({{"element", d.element},
                    {"floor", d.floor},
                    {"time", Number(d.time)},
                    {"frame_time", Number(d.frame_time)},
                    {"panel", d.panel},
                    {"debris_node", d.debris_node},
                    {"debris_fragment_nodes", d.debris_fragment_nodes}});
  }
  Json falling = Json::array();
  for (const FallingPanel& fp : r.mechanisms.falling_panels) {
    falling.push_back({{"panel", fp.panel},
                       {"floor", fp.floor},
                       {"cell_x", fp.cell_x},
                       {"cell_y", fp.cell_y},
                       {"first_time", Number(fp.first_time)},
                       {"frames", fp.frames},
                       {"tilt_deg", Number(fp.tilt_deg)},
                       {"time", Number(fp.time)},
                       {"drop", Number(fp.drop)},
                       {"tilted", fp.tilted}});
  }
  const Json mechanisms = {
      {"scanned", r.has_history},
      {"available", r.has_history && r.mechanisms.available},
      {"base_cutting", r.mechanisms.BaseCutting()},
      {"base_cut_columns", r.mechanisms.base_cut_columns},
      {"ground_column_failures", r.mechanisms.ground_column_failures},
      {"base_cutting_events", base_cutting},
      {"hammer", r.mechanisms.Hammer()},
      {"hammer_events", hammer},
      {"drag", r.mechanisms.Drag()},
      {"dragged_panels", r.mechanisms.dragged_panels},
      {"standing_perimeter_failures", r.mechanisms.standing_perimeter_failures},
      {"drag_events", drag},
      {"primary_collapse", primary},
      {"catastrophic_wave", r.mechanisms.Wave()},
      {"catastrophic_wave_event", wave},
      {"distant_separation_failures", r.mechanisms.distant_separation_failures},
      {"progressive_punching", r.mechanisms.Punching()},
      {"punched_floors", punched},
      {"punching_direction", r.mechanisms.punching_direction.empty()
                                 ? Json(nullptr)
                                 : Json(r.mechanisms.punching_direction)},
      {"slab_tilt",
       {{"falling_panels", r.mechanisms.falling_panels.size()},
        {"tilted_panels", r.mechanisms.tilted_panels},
        {"median_tilt_deg", Number(r.mechanisms.median_tilt_deg)},
        {"panels", falling}}},
  };
  return mechanisms;
}

// DR over time, in total and per storey.
Json DrHistoryJson(const AnalysisReport& r) {
  Json dr_per_storey = Json::array();
  for (const auto& series : r.history.per_storey) dr_per_storey.push_back(Numbers(series));
  const Json dr_history = {
      {"available", r.has_history && !r.history.total.empty()},
      {"time", Numbers(r.has_history ? r.history.time : std::vector<double>{})},
      {"dr", Numbers(r.history.total)},
      {"storeys", std::vector<int>(r.history.storeys.begin(), r.history.storeys.end())},
      {"dr_per_storey", dr_per_storey},
  };
  return dr_history;
}

// The energy budget over time.
Json EnergyJson(const AnalysisReport& r) {
  const EnergyBudget& e = r.energy;
  Json energy = {
      {"scale", Number(e.scale)},
      {"max_closure_error", Number(e.max_closure_error)},
      {"max_relative_closure_error", Number(e.max_relative_closure_error)},
      {"final_relative_closure_error", Number(e.final_relative_closure_error)},
      {"time", Numbers(e.time)},
  };
  for (std::size_t i = 0; i < kEnergyComponentNames.size(); ++i) {
    energy[kEnergyComponentNames[i]] = Numbers(e.series[i]);
  }
  energy["closure_error"] = Numbers(e.closure_error);
  return energy;
}

}  // namespace

void WriteReportJson(const AnalysisReport& r, std::ostream& out) {
  const Json report = {
      {"format", "rubble-analysis"},
      {"format_version", 1},
      {"run", RunJson(r)},
      {"options", OptionsJson(r)},
      {"frame", FrameJson(r)},
      {"fragments", FragmentsJson(r)},
      {"mass_distribution", MassDistributionJson(r)},
      {"demolition", DemolitionJson(r)},
      {"debris", DebrisJson(r)},
      {"failures", FailuresJson(r)},
      {"classification", ClassificationJson(r)},
      {"mechanisms", MechanismsJson(r)},
      {"dr_history", DrHistoryJson(r)},
      {"energy", EnergyJson(r)},
  };
  // Invalid UTF-8 (a path) is replaced, not a reason to lose the report.
  out << report.dump(2, ' ', false, Json::error_handler_t::replace) << '\n';
}

void WriteFragmentsCsv(const AnalysisReport& r, std::ostream& out) {
  out << "fragment,component,nodes,mass,mass_fraction,centroid_x,centroid_y,centroid_z,"
         "lowest_gap,rms_speed,touches_ground,at_rest,resting\n";
  const double total = r.fragments.total_mass;
  for (std::size_t k = 0; k < r.fragments.fragments.size(); ++k) {
    const Fragment& f = r.fragments.fragments[k];
    auto flag = [](bool b) { return csv::Integer(b ? 1 : 0); };
    out << csv::Line({csv::Integer(static_cast<std::int64_t>(k)), csv::Integer(f.component),
                      csv::Integer(static_cast<std::int64_t>(f.node_count)), csv::Number(f.mass),
                      csv::Number(total > 0 ? f.mass / total : kNaN), csv::Number(f.centroid.x()),
                      csv::Number(f.centroid.y()), csv::Number(f.centroid.z()),
                      csv::Number(f.lowest_gap), csv::Number(f.rms_speed), flag(f.touches_ground),
                      flag(f.at_rest), flag(f.Resting())});
  }
}

std::string FormatSummary(const AnalysisReport& r) {
  std::ostringstream s;
  const FragmentSet& f = r.fragments;
  s << r.path << ": frame " << r.frame << " of " << r.frames << " at t = " << Fmt(r.time)
    << " s (status: " << (r.status.empty() ? "?" : r.status) << ")\n";
  s << "  structure: " << r.nodes << " nodes, " << r.elements << " elements; " << r.components
    << " components, " << r.standing_components << " standing\n";
  int resting = 0;
  for (const Fragment& fr : f.fragments) resting += fr.Resting() ? 1 : 0;
  s << "  fragments: " << f.fragments.size()
    << " (M_F/M_tot = " << Fmt(f.total_mass > 0 ? f.fragment_mass / f.total_mass : kNaN, 3)
    << ", M_1/M_F = " << Fmt(f.SingleSphereShare(), 3) << "), " << resting
    << " resting on the ground\n";
  s << "  mass distribution: ";
  if (r.power_law.valid) {
    s << "ML alpha = " << Fmt(r.power_law.alpha, 3) << " +- " << Fmt(r.power_law.sigma, 2)
      << " (x_min = " << Fmt(r.power_law.x_min, 3) << ", n = " << r.power_law.n_tail
      << ", KS = " << Fmt(r.power_law.ks_distance, 2) << ")";
  } else {
    s << "ML fit not possible (" << r.power_law.n_total << " fragments)";
  }
  s << "; log-bin slope = " << (r.log_bin_line.valid ? Fmt(r.log_bin_line.slope, 3) : "n/a")
    << '\n';
  s << "  demolition ratio: ";
  if (r.dr_available) {
    s << "DR = " << Fmt(r.dr.total) << " (" << r.dr.lost_panels << "/" << r.dr.panel_lost.size()
      << " panels; per storey";
    for (double d : r.dr.per_storey) s << ' ' << Fmt(d, 3);
    s << "), drop threshold " << Fmt(r.drop_threshold, 3) << " m\n";
  } else {
    s << "n/a (the run has no slab panels)\n";
  }
  const DebrisField& d = r.debris;
  s << "  debris: " << d.spheres << " spheres, " << Fmt(d.mass) << " kg";
  if (d.spheres > 0) {
    s << "; outside the footprint " << Fmt(d.mass_outside) << " kg ("
      << Fmt(d.total_mass > 0 ? 100 * d.mass_outside / d.total_mass : kNaN, 3)
      << " % of M_tot), farthest " << Fmt(d.max_distance_outside, 3) << " m; pile height "
      << Fmt(d.pile_height, 3) << " m";
    if (d.moving_fragments > 0) {
      s << "; " << d.moving_fragments << " fragments not at rest (" << Fmt(d.moving_mass)
        << " kg; pile height at rest " << Fmt(d.rest_pile_height, 3) << " m)";
    }
  }
  s << '\n';
  const Classification& c = r.classification;
  s << "  collapse: " << ToString(c.extent) << (c.robust ? " (no failure after removal)" : "")
    << "; intact under service: "
    << (c.intact_under_service ? (*c.intact_under_service ? "yes" : "no") : "unknown") << " ("
    << c.service_basis << ")";
  if (c.end_phase) s << "; end phase: " << *c.end_phase;
  s << '\n';
  const FailureSummary& fs = r.failures;
  s << "  failures: " << fs.failed << " by t = " << Fmt(fs.up_to) << " s (column "
    << fs.Failed(MemberKind::kColumn) << ", beam " << fs.Failed(MemberKind::kBeam) << ", slab "
    << fs.Failed(MemberKind::kSlab);
  if (!r.extras.failure_cause.empty()) {
    s << "; tension " << fs.Failed(FailureCause::kTension) << ", compression "
      << fs.Failed(FailureCause::kCompression) << ", rotation "
      << fs.Failed(FailureCause::kRotation);
  }
  s << "), " << fs.removed << " removed; ";
  const char* after = r.extras.removal_time ? " after the removal" : "";
  if (std::isnan(fs.first_failure_after_removal)) {
    s << "no failure" << after << '\n';
  } else {
    s << "failures" << after << " from t = " << Fmt(fs.first_failure_after_removal) << " to "
      << Fmt(fs.last_failure_after_removal) << " s\n";
  }
  if (r.has_history) {
    const MechanismReport& m = r.mechanisms;
    s << "  mechanisms: ";
    if (!m.available) {
      s << "n/a (no frame classification)\n";
    } else {
      s << "base-cutting " << (m.BaseCutting() ? "yes" : "no") << " (" << m.base_cut_columns
        << " columns, " << m.base_cutting.size() << " of " << m.ground_column_failures
        << " ground-column element failures); hammer " << (m.Hammer() ? "yes" : "no");
      for (const HammerEvent& h : m.hammer) {
        s << " [floor " << h.floor_from << "->" << h.floor_hit << " at " << Fmt(h.time) << " s, "
          << h.floor_failures_after << " failures after"
          << (h.wave ? ", elastic wave to " + Fmt(h.wave_reach, 3) + " m" : std::string()) << "]";
      }
      const PrimaryCollapse& p = m.primary;
      if (p.available && p.started) {
        s << "; primary " << (p.local ? "local" : "global") << ", started at point " << p.point
          << " (t = " << Fmt(p.time) << " s)";
      }
      s << "; catastrophic wave " << (m.Wave() ? "yes" : "no");
      if (m.wave) {
        s << " [" << m.wave->panels.size() << " panels on " << m.wave->floors.size() << " floors, "
          << Fmt(m.wave->start) << "-" << Fmt(m.wave->end) << " s]";
      }
      s << "; progressive punching " << (m.Punching() ? "yes" : "no");
      if (!m.punched_floors.empty()) {
        s << " [floors";
        for (const PunchedFloor& pf : m.punched_floors) {
          s << " " << pf.floor << " at " << Fmt(pf.time) << " s";
        }
        s << "]";
      }
      s << "; drag " << (m.Drag() ? "yes" : "no") << " (" << m.dragged_panels << " panels, "
        << m.drag.size() << " of " << m.standing_perimeter_failures
        << " beam failures beside standing panels)";
      if (!m.falling_panels.empty()) {
        s << "; slabs falling " << m.falling_panels.size() << ", tilted " << m.tilted_panels
          << " (median tilt " << Fmt(m.median_tilt_deg, 3) << " deg)";
      }
      s << '\n';
    }
  }
  s << "  energy: closure error max " << Fmt(100 * r.energy.max_relative_closure_error, 3)
    << " % of the energy moved (" << Fmt(r.energy.max_closure_error, 3) << " J of "
    << Fmt(r.energy.scale, 3) << " J)\n";
  return s.str();
}

}  // namespace rubble::analysis
