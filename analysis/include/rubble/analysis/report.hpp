// The whole analysis of one run file, as `rubble analyze` prints and writes it
// (docs/analysis.md): fragments, mass distribution, demolition ratio (at a frame and over
// time), failures, collapse classification, mechanisms and energy budget.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "rubble/analysis/components.hpp"
#include "rubble/analysis/debris.hpp"
#include "rubble/analysis/demolition.hpp"
#include "rubble/analysis/energy.hpp"
#include "rubble/analysis/failures.hpp"
#include "rubble/analysis/fragments.hpp"
#include "rubble/analysis/history.hpp"
#include "rubble/analysis/mechanisms.hpp"
#include "rubble/analysis/power_law.hpp"
#include "rubble/analysis/run_data.hpp"

namespace rubble::analysis {

struct AnalyzeOptions {
  std::int64_t frame = -1;  // frame index; negative counts from the end (-1: last)
  FragmentOptions fragments;
  DemolitionOptions demolition;
  PowerLawOptions power_law;
  int bins_per_decade = 5;  // log bins of p(m / M_tot)
  MechanismOptions mechanisms;
  DebrisOptions debris;
  bool history = true;  // scan all frames for DR(t) and the mechanism detectors
  // Leave out nodes whose every element was removed by the damage protocol (the removed
  // column's interior spheres): they are neither structure nor rubble.
  bool exclude_removed_nodes = true;
  // Throws InputError with one sentence when a value is out of range.
  void Validate() const;
};

// The fragments of one frame as `rubble analyze` finds them: components of the elements intact
// at frame.time (FindComponents), the nodes of the removed column left out when
// `exclude_removed_nodes` (RemovedNodes), masses and ground contact (FindFragments). AnalyzeRun
// and `rubble render` both call it, so the count drawn is the count reported.
struct FrameFragments {
  Components components;
  std::vector<char> excluded;  // [N] or empty: nodes left out (RemovedNodes)
  FragmentSet fragments;
};
FrameFragments FindFrameFragments(const RunStatic& run, const Frame& frame,
                                  const FailureData& failures, const FragmentOptions& options,
                                  bool exclude_removed_nodes = true);

// Nodes whose every element was removed by the protocol (and that have at least one), not
// supported: the removed column's interior spheres. Empty when there are none.
std::vector<char> RemovedNodes(const RunStatic& run, const FailureData& failures);

struct AnalysisReport {
  // Run
  std::string path, status;
  std::int64_t frames = 0, frame = 0;  // frame count and the analysed frame's index
  double time = 0;                     // analysed frame's time [s]
  std::size_t nodes = 0, elements = 0;
  bool has_frame = false;
  FrameParams frame_params;
  RunExtras extras;  // optional datasets and attributes
  AnalyzeOptions options;
  double drop_threshold = 0;  // the one used [m]

  // At the analysed frame
  int components = 0, standing_components = 0;
  FragmentSet fragments;
  std::vector<double> normalised_masses;  // m / M_tot of each fragment, as fragments
  LogBinnedDensity mass_density;
  PowerLawFit power_law;
  LineFit log_bin_line;  // the density over every non-empty bin
  // The fit window above the one-sphere masses: bins from twice the heaviest sphere's m / M_tot
  // (kWindowSpheres), where single spheres cannot be; the density and the fraction per
  // logarithmic bin fitted there (docs/analysis.md, "Fragment-mass distribution").
  double window_x_lo = 0;
  LineFit window_density_line, window_fraction_line;
  bool dr_available = false;
  DemolitionState dr;
  std::vector<std::int32_t> dr_storeys;
  std::vector<int> panels_per_storey;
  double panel_area = 0;  // [m^2], NaN without frame parameters
  FailureSummary failures;
  Classification classification;
  DebrisField debris;  // the debris field at the analysed frame

  // Over all frames (when options.history)
  bool has_history = false;
  DemolitionHistory history;
  MechanismReport mechanisms;
  EnergyBudget energy;
};

// Reads and analyses `path`. Throws InputError (one line) for unreadable files or bad options.
AnalysisReport AnalyzeRun(const std::string& path, const AnalyzeOptions& options = {});

// JSON with every number of the report (docs/analysis.md, "JSON report").
void WriteReportJson(const AnalysisReport& report, std::ostream& out);
// One CSV row per fragment (heaviest first) with a header line.
void WriteFragmentsCsv(const AnalysisReport& report, std::ostream& out);
// A short human summary, several lines, ending with a newline.
std::string FormatSummary(const AnalysisReport& report);

}  // namespace rubble::analysis
