// `rubble sweep`: many runs of one scene over a grid of dotted-key overrides, and collapse
// boundaries by bisection (docs/sweeps.md). A point is one `rubble run` child process with
// its own run file; a sweep directory is resumable: a point whose row file exists is not run
// again. Points are grouped in chains: a grid point is a chain of one; a boundary is a chain
// of bisection steps whose next point depends on the last result. Chains are what local jobs
// and MPI ranks share out.
#pragma once

#include <toml++/toml.h>

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "rubble/engine/outcomes.hpp"

namespace rubble::app::sweep {

using Json = nlohmann::ordered_json;

// A table row's `end_phase`, `service_status` and `collapse_class` as types; std::nullopt when
// absent, not a string, or not a word the engine and analysis write.
std::optional<EndPhase> RowEndPhase(const Json& row);
std::optional<ServiceStatus> RowServiceStatus(const Json& row);
std::optional<CollapseClass> RowCollapseClass(const Json& row);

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

struct SweepSpec {
  std::string path;  // the sweep file
  std::string base;  // the base scene, resolved against the sweep file's directory
  // FNV-1a (64 bit, hex) of the base scene's bytes when the sweep was loaded: the manifest
  // records it, so a sweep resumed after its base scene changed is refused, not mixed.
  std::string base_digest;
  int threads = 1;                                                     // per run
  std::vector<std::pair<std::string, std::vector<std::string>>> grid;  // key -> TOML values
  std::vector<Setting> set;
  std::optional<BoundarySpec> boundary;
  // [ensemble]: `members` perturbed runs per grid point, as the last grid axis protocol.seed =
  // 1..members with protocol.perturbation set; 0 without the table.
  int members = 0;
};

// A TOML value as the text `--set KEY=VALUE` takes (floats in their shortest exact form).
std::string TomlText(const toml::node& value);
// A TOML file, or InputError "FILE:LINE: what is wrong".
toml::table ParseTomlFile(const std::string& path);
// A JSON file; null when it is missing or not JSON.
Json ReadJson(const std::string& path);

// Reads and checks a sweep file (one-line InputError naming file, key and value).
// `boundary_option` (`--boundary alpha_c_D,alpha_u_I`) adds or replaces the [boundary] kinds.
SweepSpec LoadSweep(const std::string& path, const std::string& boundary_option);

// One run of the sweep.
struct Point {
  std::string id;              // file stem under DIR/runs
  std::size_t chain = 0;       // index of its chain
  std::vector<Setting> grid;   // the grid coordinates (and the bisected key for boundaries)
  std::vector<Setting> extra;  // protocol settings a boundary run needs
  std::string boundary;        // "" or ToString(BoundaryKind)
  int step = 0;                // a bisection's run number: 0 and 1 are its low and high ends
  int retry = 0;               // a rerun of that step relaxed longer ([boundary] relax_retries)
  std::vector<std::string> Overrides(const SweepSpec& spec) const;  // set, grid, extra
};

// A sequence of points; Next() gives the points that can run now (none while waiting for a
// result), Done() takes a finished point's row.
class Chain {
 public:
  virtual ~Chain() = default;
  virtual std::vector<Point> Next() = 0;
  virtual void Done(const Point& p, const Json& row) = 0;
  virtual bool Finished() const = 0;
  // A boundary's result (empty for a grid point).
  virtual Json Result() const { return nullptr; }
};

std::vector<std::unique_ptr<Chain>> MakeChains(const SweepSpec& spec);

// Every point the sweep can know before it runs (grid points, bisection ends), loaded as
// scenes and built as simulations: a bad key or value, or a run that would be meaningless
// (Simulation's checks), fails here, before any run starts. Returns the fewest nodes of a
// point's model (for checks of node indices).
std::size_t ValidatePoints(const SweepSpec& spec);
// One line per point known before the runs: "ID  key=value ..." (grid points, bracket ends).
std::vector<std::string> DescribePoints(const SweepSpec& spec);

struct RunOptions {
  std::string dir;
  int jobs = 1;
  bool quiet = false;
  // Chains this process runs: chain index % stride == offset (MPI ranks).
  std::size_t offset = 0, stride = 1;
  // Rewrite DIR's tables after every finished point (a long sweep shows its state as it goes;
  // only where this process runs every chain).
  bool live_tables = false;
};

struct Outcome {
  std::vector<Json> rows;        // this process's points, any order
  std::vector<Json> boundaries;  // this process's boundary chains
  bool interrupted = false;
};

// Runs the chains this process owns and returns their rows. Throws InputError when DIR holds
// another sweep.
Outcome RunChains(const SweepSpec& spec, const RunOptions& options);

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
// (the returned descriptor holds it). InputError when another sweep holds it.
int LockDirectory(const std::string& dir);
// DIR/sweep.json says what the sweep is: written by the first sweep into DIR; a later sweep
// into DIR must be the same one (InputError otherwise).
void CheckManifest(const SweepSpec& spec, const std::string& dir);

// Interrupt flag (SIGINT/SIGTERM): running points are left unfinished, nothing new starts.
void RequestStop();
// SIGINT/SIGTERM call RequestStop (the runs are sent SIGTERM and left unfinished).
void InstallStopSignals();

}  // namespace rubble::app::sweep
