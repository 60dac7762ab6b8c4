// AnalyzeRun and the report writers (see report.hpp).
#include "rubble/analysis/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>
#include <sstream>

#include "json_writer.hpp"
#include "rubble/analysis/run_data.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Nodes whose every element was removed by the protocol (and that have at least one).
std::vector<char> RemovedNodes(const RunStatic& run, const FailureData& data) {
  const std::size_t n = run.NumNodes(), m = run.NumElements();
  std::vector<int> degree(n, 0), removed(n, 0);
  for (std::size_t e = 0; e < m; ++e) {
    const bool gone = data.IsRemoved(e);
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

std::string Fmt(double x, int digits = 4) {
  if (!std::isfinite(x)) return std::isnan(x) ? "n/a" : (x > 0 ? "inf" : "-inf");
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, x);
  return buf;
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

}  // namespace

void AnalyzeOptions::Validate() const {
  std::string error;
  if (!fragments.IsValid(&error) || !demolition.IsValid(&error) || !power_law.IsValid(&error) ||
      !mechanisms.IsValid(&error)) {
    throw InputError("analyze: " + error);
  }
  if (bins_per_decade < 1 || bins_per_decade > 100) {
    throw InputError("analyze: bins per decade must be in [1, 100], got " +
                     std::to_string(bins_per_decade));
  }
}

AnalysisReport AnalyzeRun(const std::string& path, const AnalyzeOptions& options) {
  options.Validate();
  AnalysisReport r;
  r.options = options;
  r.path = path;
  const RunReader reader(path);
  const RunStatic& run = reader.Static();
  r.status = reader.Status();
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
  FailureData failures{frame.failure_time, r.extras.failure_cause, r.extras.removal_time};

  // Fragments and mass distribution.
  const Components components = FindComponents(run, frame.failure_time, frame.time);
  r.components = components.count;
  r.standing_components = static_cast<int>(components.standing.size());
  const std::vector<char> excluded =
      options.exclude_removed_nodes ? RemovedNodes(run, failures) : std::vector<char>{};
  r.fragments = FindFragments(run.mass, run.radius, components, frame.position, frame.velocity,
                              options.fragments, excluded);
  r.normalised_masses = r.fragments.NormalisedMasses();
  r.mass_density = LogBinDensity(r.normalised_masses, options.bins_per_decade);
  r.power_law = FitPowerLaw(r.normalised_masses, options.power_law);
  r.log_bin_line = FitLogLogLine(r.mass_density);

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

void WriteReportJson(const AnalysisReport& r, std::ostream& out) {
  JsonWriter j(out);
  j.BeginObject();
  j.Key("format").String("rubble-analysis");
  j.Key("format_version").Integer(1);

  j.Key("run").BeginObject();
  j.Key("path").String(r.path);
  j.Key("status").String(r.status);
  j.Key("frames").Integer(r.frames);
  j.Key("nodes").Integer(static_cast<std::int64_t>(r.nodes));
  j.Key("elements").Integer(static_cast<std::int64_t>(r.elements));
  j.Key("end_phase").OptionalString(r.extras.end_phase);
  j.Key("service_status").OptionalString(r.extras.service_status);
  j.Key("removal_time").OptionalNumber(r.extras.removal_time);
  j.Key("has_failure_cause").Bool(!r.extras.failure_cause.empty());
  if (r.has_frame) {
    const FrameParams& p = r.frame_params;
    j.Key("frame_params").BeginObject();
    j.Key("cells_x").Integer(p.cells_x);
    j.Key("cells_y").Integer(p.cells_y);
    j.Key("storeys").Integer(p.storeys);
    j.Key("L").Number(p.L);
    j.Key("H").Number(p.H);
    j.Key("alpha").Number(p.alpha);
    j.Key("beta").Number(p.beta);
    j.EndObject();
  } else {
    j.Key("frame_params").Null();
  }
  j.EndObject();

  j.Key("options").BeginObject();
  j.Key("drop_threshold").Number(r.drop_threshold);
  j.Key("lost_fraction").Number(r.options.demolition.lost_fraction);
  j.Key("ground_tolerance").Number(r.options.fragments.ground_tolerance);
  j.Key("rest_speed").Number(r.options.fragments.rest_speed);
  j.Key("bins_per_decade").Integer(r.options.bins_per_decade);
  j.Key("power_law_min_tail").Integer(r.options.power_law.min_tail);
  j.Key("power_law_max_candidates").Integer(r.options.power_law.max_candidates);
  j.Key("contact_tolerance").Number(r.options.mechanisms.contact_tolerance);
  j.Key("hammer_window").Number(r.options.mechanisms.hammer_window);
  j.Key("exclude_removed_nodes").Bool(r.options.exclude_removed_nodes);
  j.EndObject();

  j.Key("frame").BeginObject();
  j.Key("index").Integer(r.frame);
  j.Key("time").Number(r.time);
  j.Key("components").Integer(r.components);
  j.Key("standing_components").Integer(r.standing_components);
  j.EndObject();

  const FragmentSet& f = r.fragments;
  int resting = 0, single = 0;
  for (const Fragment& fr : f.fragments) {
    resting += fr.Resting() ? 1 : 0;
    single += fr.node_count == 1 ? 1 : 0;
  }
  j.Key("fragments").BeginObject();
  j.Key("count").Integer(static_cast<std::int64_t>(f.fragments.size()));
  j.Key("single_sphere_count").Integer(single);
  j.Key("resting_count").Integer(resting);
  j.Key("total_mass").Number(f.total_mass);
  j.Key("fragment_mass").Number(f.fragment_mass);
  j.Key("single_sphere_mass").Number(f.single_sphere_mass);
  j.Key("standing_mass").Number(f.standing_mass);
  j.Key("standing_nodes").Integer(f.standing_node_count);
  j.Key("excluded_nodes").Integer(f.excluded_node_count);
  j.Key("M1_over_MF").Number(f.SingleSphereShare());
  j.Key("MF_over_Mtot").Number(f.total_mass > 0 ? f.fragment_mass / f.total_mass : kNaN);
  j.Key("largest_mass_fraction")
      .Number(f.fragments.empty() || !(f.total_mass > 0) ? kNaN
                                                         : f.fragments.front().mass / f.total_mass);
  j.EndObject();

  j.Key("mass_distribution").BeginObject();
  j.Key("variable").String("m / M_tot");
  j.Key("bins_per_decade").Integer(r.mass_density.bins_per_decade);
  j.Key("edges").Numbers(r.mass_density.edges);
  j.Key("centres").Numbers(r.mass_density.centre);
  j.Key("counts").Integers(r.mass_density.count);
  j.Key("density").Numbers(r.mass_density.density);
  j.Key("ml_fit").BeginObject();
  j.Key("valid").Bool(r.power_law.valid);
  j.Key("alpha").Number(r.power_law.valid ? r.power_law.alpha : kNaN);
  j.Key("sigma").Number(r.power_law.valid ? r.power_law.sigma : kNaN);
  j.Key("x_min").Number(r.power_law.valid ? r.power_law.x_min : kNaN);
  j.Key("ks_distance").Number(r.power_law.valid ? r.power_law.ks_distance : kNaN);
  j.Key("n_tail").Integer(r.power_law.n_tail);
  j.Key("n_total").Integer(r.power_law.n_total);
  j.EndObject();
  j.Key("log_bin_regression").BeginObject();
  j.Key("valid").Bool(r.log_bin_line.valid);
  j.Key("slope").Number(r.log_bin_line.valid ? r.log_bin_line.slope : kNaN);
  j.Key("intercept").Number(r.log_bin_line.valid ? r.log_bin_line.intercept : kNaN);
  j.Key("points").Integer(r.log_bin_line.points);
  j.EndObject();
  j.EndObject();

  j.Key("demolition").BeginObject();
  j.Key("available").Bool(r.dr_available);
  j.Key("drop_threshold").Number(r.drop_threshold);
  j.Key("panel_area").Number(r.panel_area);
  j.Key("dr").Number(r.dr_available ? r.dr.total : kNaN);
  j.Key("panels").Integer(static_cast<std::int64_t>(r.dr.panel_lost.size()));
  j.Key("lost_panels").Integer(r.dr.lost_panels);
  j.Key("lost_area").Number(r.dr.lost_panels * r.panel_area);
  std::vector<int> storeys(r.dr_storeys.begin(), r.dr_storeys.end());
  j.Key("storeys").Integers(storeys);
  j.Key("panels_per_storey").Integers(r.panels_per_storey);
  j.Key("lost_per_storey").Integers(r.dr.lost_per_storey);
  j.Key("dr_per_storey").Numbers(r.dr.per_storey);
  j.EndObject();

  const FailureSummary& s = r.failures;
  j.Key("failures").BeginObject();
  j.Key("up_to").Number(s.up_to);
  j.Key("removed").Integer(s.removed);
  j.Key("failed").Integer(s.failed);
  j.Key("failed_before_removal").Integer(s.failed_before_removal);
  j.Key("failed_after_removal").Integer(s.failed_after_removal);
  j.Key("first_failure_after_removal").Number(s.first_failure_after_removal);
  j.Key("by_kind").BeginObject();
  for (int kind = -1; kind <= 2; ++kind) {
    j.Key(KindName(kind)).Integer(s.failed_by_kind[static_cast<std::size_t>(kind + 1)]);
  }
  j.EndObject();
  j.Key("by_cause").BeginObject();
  for (int cause = -1; cause <= 3; ++cause) {
    if (cause == 0) continue;
    j.Key(CauseName(cause)).Integer(s.failed_by_cause[static_cast<std::size_t>(cause + 1)]);
  }
  j.EndObject();
  j.Key("by_kind_storey_cause").BeginArray();
  for (const FailureCount& c : s.counts) {
    j.BeginObject();
    j.Key("kind").String(KindName(c.kind));
    j.Key("storey").Integer(c.storey);
    j.Key("cause").String(CauseName(c.cause));
    j.Key("count").Integer(c.count);
    j.EndObject();
  }
  j.EndArray();
  j.EndObject();

  const Classification& c = r.classification;
  j.Key("classification").BeginObject();
  j.Key("intact_under_service").OptionalBool(c.intact_under_service);
  j.Key("service_basis").String(c.service_basis);
  j.Key("collapse").String(ToString(c.extent));
  j.Key("robust").Bool(c.robust);
  j.Key("first_failure_after_removal").Number(s.first_failure_after_removal);
  j.EndObject();

  j.Key("mechanisms").BeginObject();
  j.Key("scanned").Bool(r.has_history);
  j.Key("available").Bool(r.has_history && r.mechanisms.available);
  j.Key("base_cutting").Bool(r.mechanisms.BaseCutting());
  j.Key("base_cut_columns").Integer(r.mechanisms.base_cut_columns);
  j.Key("ground_column_failures").Integer(r.mechanisms.ground_column_failures);
  j.Key("base_cutting_events").BeginArray();
  for (const BaseCuttingEvent& e : r.mechanisms.base_cutting) {
    j.BeginObject();
    j.Key("element").Integer(e.element);
    j.Key("time").Number(e.time);
    j.Key("frame_time").Number(e.frame_time);
    j.Key("rubble_node").Integer(e.rubble_node);
    j.Key("rubble_fragment_nodes").Integer(e.rubble_fragment_nodes);
    j.Key("contact_height").Number(e.contact_height);
    j.EndObject();
  }
  j.EndArray();
  j.Key("hammer").Bool(r.mechanisms.Hammer());
  j.Key("hammer_events").BeginArray();
  for (const HammerEvent& e : r.mechanisms.hammer) {
    j.BeginObject();
    j.Key("floor_from").Integer(e.floor_from);
    j.Key("floor_hit").Integer(e.floor_hit);
    j.Key("time").Number(e.time);
    j.Key("falling_node").Integer(e.falling_node);
    j.Key("hit_node").Integer(e.hit_node);
    j.Key("floor_failures_after").Integer(e.floor_failures_after);
    j.EndObject();
  }
  j.EndArray();
  j.EndObject();

  j.Key("dr_history").BeginObject();
  j.Key("available").Bool(r.has_history && !r.history.total.empty());
  j.Key("time").Numbers(r.has_history ? r.history.time : std::vector<double>{});
  j.Key("dr").Numbers(r.history.total);
  j.Key("storeys").Integers(std::vector<int>(r.history.storeys.begin(), r.history.storeys.end()));
  j.Key("dr_per_storey").BeginArray();
  for (const auto& series : r.history.per_storey) j.Numbers(series);
  j.EndArray();
  j.EndObject();

  const EnergyBudget& e = r.energy;
  j.Key("energy").BeginObject();
  j.Key("scale").Number(e.scale);
  j.Key("max_closure_error").Number(e.max_closure_error);
  j.Key("max_relative_closure_error").Number(e.max_relative_closure_error);
  j.Key("final_relative_closure_error").Number(e.final_relative_closure_error);
  j.Key("time").Numbers(e.time);
  for (std::size_t i = 0; i < kEnergyComponentNames.size(); ++i) {
    j.Key(kEnergyComponentNames[i]).Numbers(e.series[i]);
  }
  j.Key("closure_error").Numbers(e.closure_error);
  j.EndObject();

  j.EndObject();
}

void WriteFragmentsCsv(const AnalysisReport& r, std::ostream& out) {
  out << "fragment,component,nodes,mass,mass_fraction,centroid_x,centroid_y,centroid_z,"
         "lowest_gap,rms_speed,touches_ground,at_rest,resting\n";
  const double total = r.fragments.total_mass;
  for (std::size_t k = 0; k < r.fragments.fragments.size(); ++k) {
    const Fragment& f = r.fragments.fragments[k];
    out << k << ',' << f.component << ',' << f.node_count << ',' << FormatNumber(f.mass) << ','
        << FormatNumber(total > 0 ? f.mass / total : kNaN) << ',' << FormatNumber(f.centroid.x())
        << ',' << FormatNumber(f.centroid.y()) << ',' << FormatNumber(f.centroid.z()) << ','
        << FormatNumber(f.lowest_gap) << ',' << FormatNumber(f.rms_speed) << ','
        << (f.touches_ground ? 1 : 0) << ',' << (f.at_rest ? 1 : 0) << ',' << (f.Resting() ? 1 : 0)
        << '\n';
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
  const Classification& c = r.classification;
  s << "  collapse: " << ToString(c.extent) << (c.robust ? " (no failure after removal)" : "")
    << "; intact under service: "
    << (c.intact_under_service ? (*c.intact_under_service ? "yes" : "no") : "unknown") << " ("
    << c.service_basis << ")";
  if (c.end_phase) s << "; end phase: " << *c.end_phase;
  s << '\n';
  const FailureSummary& fs = r.failures;
  s << "  failures: " << fs.failed << " by t = " << Fmt(fs.up_to) << " s (column "
    << fs.failed_by_kind[1] << ", beam " << fs.failed_by_kind[2] << ", slab "
    << fs.failed_by_kind[3];
  if (!r.extras.failure_cause.empty()) {
    s << "; tension " << fs.failed_by_cause[2] << ", compression " << fs.failed_by_cause[3]
      << ", rotation " << fs.failed_by_cause[4];
  }
  s << "), " << fs.removed << " removed; ";
  const char* after = r.extras.removal_time ? " after the removal" : "";
  if (std::isnan(fs.first_failure_after_removal)) {
    s << "no failure" << after << '\n';
  } else {
    s << "first failure" << after << " at t = " << Fmt(fs.first_failure_after_removal) << " s\n";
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
          << h.floor_failures_after << " failures after]";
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
