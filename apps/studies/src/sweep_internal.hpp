// Inside the studies library: the TOML and JSON helpers its files share, and the points and
// chains of a sweep (sweep.cpp), which the public API (rubble/studies/sweep.hpp) runs but does
// not show.
#pragma once

#include <toml++/toml.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rubble/engine/outcomes.hpp"
#include "rubble/studies/sweep.hpp"

namespace rubble::studies {

// A TOML value as the text `--set KEY=VALUE` takes (floats in their shortest exact form).
std::string TomlText(const toml::node& value);
// A TOML file, or InputError "FILE:LINE: what is wrong".
toml::table ParseTomlFile(const std::string& path);
// A JSON file; null when it is missing or not JSON.
Json ReadJson(const std::string& path);

// A table row's `end_phase`, `service_status` and `collapse_class` as types; std::nullopt when
// absent, not a string, or not a word the engine and analysis write.
std::optional<EndPhase> RowEndPhase(const Json& row);
std::optional<ServiceStatus> RowServiceStatus(const Json& row);
std::optional<CollapseClass> RowCollapseClass(const Json& row);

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

}  // namespace rubble::studies
