// Sweeps (docs/sweeps.md): many runs of one scene over a grid of dotted-key overrides, collapse
// boundaries by bisection and perturbed ensembles, with their tables. A point is one
// `rubble run` child process (the executable named in the options) with its own run file; a
// sweep directory is resumable: a point whose row file exists is not run again. Points are
// grouped in chains: a grid point is a chain of one; a boundary is a chain of bisection steps
// whose next point depends on the last result. Chains are what local jobs and MPI ranks share
// out. The CLI (`rubble sweep`) and the Python module (`rubble.sweep`) both run sweeps through
// here: RunSweep for the whole of it, or LoadSweep, RunChains and WriteTables apart where the
// chains are shared out over MPI ranks.
#pragma once

#include <cstddef>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace rubble::render {
struct PlotSpec;  // rubble/render/plot.hpp
}

namespace rubble::studies {

// Writes one figure to a PNG file: the renderer's render::WritePlotPng, which the CLI passes.
// The studies build their figures' specs and leave the drawing to it, so the library (and the
// Python module over it) does not load the renderer.
using PlotWriter = std::function<void(const render::PlotSpec& spec, const std::string& path)>;

using Json = nlohmann::ordered_json;

// Where progress lines go ("sweep: [3] p002 frame.alpha=1.2: completed, ..."), one call per
// line, without its newline; an empty function prints nothing.
using Progress = std::function<void(const std::string& line)>;

// One key = value of a grid axis or of [set], the value as TOML text ("0.6", "'dynamic'").
struct Setting {
  std::string key, toml;
};

// The boundaries the sweep can bisect for (paper, Sec. "Phase diagram of final states").
enum class BoundaryKind {
  kUltimateIntact,  // alpha_u_I: below it the intact structure fails under the service load
  kCollapseDamage,  // alpha_c_D: above it the removal causes no further failure
  kStable,          // stable: the largest value of the key (e.g. simulation.dt_safety) at
                    // which the run does not blow up; low must run clean, high blow up
  kYieldIntact,     // alpha_y_I: below it the intact structure yields under the service load
                    // applied statically; above it no element yields
};
const char* ToString(BoundaryKind k);  // "alpha_u_I", "alpha_c_D", "stable", "alpha_y_I"
std::optional<BoundaryKind> ParseBoundaryKind(const std::string& name);
// Every kind's name, for messages: "alpha_u_I, alpha_c_D, stable or alpha_y_I".
std::string BoundaryKindNames(const char* last_join = " or ");

struct BoundarySpec {
  std::string key = "frame.alpha";  // the bisected scene key
  // Initial bracket: for alpha_u_I and alpha_c_D low must fail, high must hold; for stable
  // low must run clean, high must blow up.
  double low = 0.2, high = 2.0;
  double tolerance = 0.01;  // bisection ends when high - low <= tolerance
  std::vector<BoundaryKind> find;
  // Per-boundary brackets ([boundary.bracket] alpha_u_I = [low, high]) replacing low, high.
  std::map<BoundaryKind, std::pair<double, double>> bracket;
  // relax_retries = [3.0, 6.0]: a point whose service relaxation did not reach rest by
  // protocol.relax_t_max (undecided) runs again at the same value with each longer
  // relax_t_max in turn [s]; undecided only after the last.
  std::vector<double> relax_retries;
  std::pair<double, double> Bracket(BoundaryKind k) const {
    const auto it = bracket.find(k);
    return it == bracket.end() ? std::pair{low, high} : it->second;
  }
};

// What a sweep is: a sweep file read by LoadSweep, or one put together in code (the accuracy
// study's choices and reference ensembles).
inline constexpr int kAutoThreads = 0;

struct SweepSpec {
  std::string path;  // the sweep file
  std::string base;  // the base scene, resolved against the sweep file's directory
  // FNV-1a (64 bit, hex) of the base scene's bytes when the sweep was loaded: the manifest
  // records it, so a sweep resumed after its base scene changed is refused, not mixed.
  std::string base_digest;
  // OpenMP threads per run (default 1); kAutoThreads (`threads = "auto"`): each run may use the
  // cores that the runs going on leave, shared among the points ready to start (a lone
  // bisection chain gets every core, a grid one each). It ignores other processes: beside
  // other jobs it is slower than 1 (docs/PERFORMANCE.md, "Sweeps").
  int threads = 1;
  std::vector<std::pair<std::string, std::vector<std::string>>> grid;  // key -> TOML values
  std::vector<Setting> set;
  std::optional<BoundarySpec> boundary;
  // [ensemble]: `members` perturbed runs per grid point, as the last grid axis protocol.seed =
  // 1..members with protocol.perturbation set; 0 without the table.
  int members = 0;
};

// Reads and checks a sweep file (one-line InputError naming file, key and value).
// `boundary_option` (`--boundary alpha_c_D,alpha_u_I`) adds or replaces the [boundary] kinds.
SweepSpec LoadSweep(const std::string& path, const std::string& boundary_option = "");

// Every point the sweep can know before it runs (grid points, bisection ends), loaded as
// scenes and built as simulations: a bad key or value, or a run that would be meaningless
// (Simulation's checks), fails here, before any run starts. Returns the fewest nodes of a
// point's model (for checks of node indices).
std::size_t ValidatePoints(const SweepSpec& spec);
// One line per point known before the runs: "ID  key=value ..." (grid points, bracket ends).
std::vector<std::string> DescribePoints(const SweepSpec& spec);

// How RunChains runs the points.
struct RunOptions {
  std::string dir;  // the sweep directory (DIR/runs holds the points' files)
  // The `rubble` executable each point runs as `rubble run` (an absolute path, or one relative
  // to the working directory; no PATH look-up). Required: the library has no default.
  std::string rubble_exe;
  int jobs = 1;  // runs at once
  // The cores the runs share when the spec's threads are kAutoThreads (0: this machine's).
  int cores = 0;
  Progress progress;
  // Chains this process runs: chain index % stride == offset (MPI ranks).
  std::size_t offset = 0, stride = 1;
  // Rewrite DIR's tables after every finished point (a long sweep shows its state as it goes;
  // only where this process runs every chain).
  bool live_tables = false;
  // Asked while the runs go on (after each finished run and when a wait is interrupted by a
  // signal); true stops the sweep as RequestStop does. Empty: only RequestStop stops it.
  std::function<bool()> stop;
};

struct Outcome {
  std::vector<Json> rows;        // this process's points, any order
  std::vector<Json> boundaries;  // this process's boundary chains
  bool interrupted = false;      // stopped (RequestStop, options.stop): run again to finish
};

// Runs the chains this process owns and returns their rows. Throws InputError when DIR holds
// another sweep or options.rubble_exe is empty.
Outcome RunChains(const SweepSpec& spec, const RunOptions& options);

// The process exit status a sweep's outcome calls for: 1 when interrupted or when a point's
// run refused its input (exit code 2), else 0 (points that failed or blew up are results).
int ExitStatus(const Outcome& outcome);

// Writes DIR/table.csv, DIR/table.json, (with boundaries) DIR/boundaries.csv/.json and (with
// [ensemble]) DIR/ensemble.csv/.json from all rows; sorted by point id. Atomic (written
// beside, then renamed).
void WriteTables(const SweepSpec& spec, const std::string& dir, std::vector<Json> rows,
                 std::vector<Json> boundaries);

// The columns of table.csv, in order.
std::vector<std::string> TableColumns(const SweepSpec& spec);

// The manifest DIR/sweep.json: what the sweep is; a resume must match it.
Json Manifest(const SweepSpec& spec);

// One sweep per directory at a time: creates DIR and takes an exclusive lock on DIR/sweep.lock
// (the returned descriptor holds it; close it when done). InputError when another sweep holds
// it.
int LockDirectory(const std::string& dir);
// DIR/sweep.json says what the sweep is: written by the first sweep into DIR; a later sweep
// into DIR must be the same one (InputError otherwise).
void CheckManifest(const SweepSpec& spec, const std::string& dir);

// A whole sweep in this process, as `rubble sweep` runs it without MPI.
struct SweepOptions {
  std::string dir;         // the output directory (resumable)
  std::string rubble_exe;  // as RunOptions::rubble_exe (required)
  int jobs = 0;      // runs at once; 0: the cores / the sweep's threads per run ("auto": the cores)
  PlotWriter plots;  // writes the figures of WritePlots (plots.hpp); empty: none
  Progress progress;
  std::function<bool()> stop;  // as RunOptions::stop
};

// Checks every point (ValidatePoints), locks DIR and checks its manifest, runs every chain
// with DIR's tables rewritten as points finish, then writes the tables (WriteTables) and the
// figures (with options.plots). The outcome's rows are sorted by point id (as in table.json).
Outcome RunSweep(const SweepSpec& spec, const SweepOptions& options);

// Stops the sweeps of this process: running points are sent SIGTERM and left unfinished,
// nothing new starts (RunChains then returns with `interrupted`). Async-signal-safe: the CLI
// calls it from its SIGINT/SIGTERM handler. It stays set for the rest of the process.
void RequestStop();

}  // namespace rubble::studies
