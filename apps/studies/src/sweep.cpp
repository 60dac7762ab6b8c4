// Sweeps: the sweep file, its points and chains, the local job pool and the tables.
#include "rubble/studies/sweep.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <thread>
#include <tuple>

#include "rubble/analysis/report.hpp"
#include "rubble/engine/csv.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "rubble/studies/plots.hpp"
#include "sweep_internal.hpp"

namespace rubble::studies {

namespace fs = std::filesystem;

namespace {

std::atomic<bool> g_stop{false};

[[noreturn]] void Fail(const std::string& file, const std::string& key, const std::string& value,
                       const std::string& what) {
  throw InputError(InputErrorMessage(file, key, value, what));
}

}  // namespace

std::string TomlText(const toml::node& value) {
  if (const auto* f = value.as_floating_point()) {
    // Shortest text that reads back exactly (0.6, not 0.59999999999999998), still a float.
    std::string s = FormatNumber(f->get());
    if (s.find_first_of(".eni") == std::string::npos) s += ".0";
    return s;
  }
  toml::table holder;
  holder.insert("v", value);
  std::ostringstream os;
  os << toml::toml_formatter(holder);
  const std::string s = os.str();
  const std::size_t eq = s.find('=');
  std::string v = s.substr(eq + 1);
  const auto first = v.find_first_not_of(" \t\n");
  const auto last = v.find_last_not_of(" \t\n");
  return first == std::string::npos ? "" : v.substr(first, last - first + 1);
}

Json ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return nullptr;
  try {
    return Json::parse(in);
  } catch (const Json::exception&) {
    return nullptr;
  }
}

toml::table ParseTomlFile(const std::string& path) {
  std::error_code ec;
  if (fs::exists(path, ec) && !fs::is_regular_file(path, ec)) {
    // A directory, a FIFO (the read would block) or a device (/dev/zero: it would never end).
    throw InputError(path + ": not a regular file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open (" + std::strerror(errno) + ")");
  std::ostringstream text;
  text << in.rdbuf();
  // What toml++ 3.3.0 reads with undefined behaviour is refused first (scene_io.hpp).
  CheckTomlText(text.str(), path);
  try {
    return toml::parse(text.str(), path);
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << path << ":" << e.source().begin.line << ": " << e.description();
    throw InputError(os.str());
  }
}

namespace {

// The value for a table cell: strings without their quotes.
std::string Display(const std::string& toml_text) {
  if (toml_text.size() >= 2 && (toml_text.front() == '\'' || toml_text.front() == '"') &&
      toml_text.back() == toml_text.front()) {
    return toml_text.substr(1, toml_text.size() - 2);
  }
  return toml_text;
}

// A number cell of the JSON row: the value when it is a number, else the text.
Json SettingJson(const std::string& toml_text) {
  char* end = nullptr;
  const double v = std::strtod(toml_text.c_str(), &end);
  if (end && *end == '\0' && !toml_text.empty()) return v;
  return Display(toml_text);
}

std::string FormatValue(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string Describe(const std::vector<Setting>& settings) {
  std::string s;
  for (const Setting& k : settings) s += (s.empty() ? "" : " ") + k.key + "=" + Display(k.toml);
  return s;
}

// Most grid points a sweep (or a study's choices) may have: each is a run, and the points are
// listed and their scenes loaded before anything runs. A grid of 1000 x 1000 x 1000 values
// went on allocating until it ran out of memory.
constexpr std::size_t kMaxGridPoints = 100000;

// Every combination of the grid's values, the first key varying slowest.
std::vector<std::vector<Setting>> GridPoints(const SweepSpec& spec) {
  std::size_t count = 1;
  std::string shape;
  for (const auto& [key, values] : spec.grid) {
    shape += (shape.empty() ? "" : " x ") + std::to_string(values.size());
    count = values.size() == 0 || count <= kMaxGridPoints / values.size() ? count * values.size()
                                                                          : kMaxGridPoints + 1;
  }
  if (count > kMaxGridPoints) {
    Fail(spec.path, "grid", shape,
         "more than " + std::to_string(kMaxGridPoints) + " points (a run each)");
  }
  // The last axis varies fastest, except an ensemble's protocol.seed (the last axis too), which
  // varies slowest: member m of every point comes before member m + 1 of any, so the ids of the
  // members run so far stay the same when [ensemble] members grows and the sweep is resumed.
  const bool ensemble =
      spec.members > 0 && !spec.grid.empty() && spec.grid.back().first == "protocol.seed";
  const std::size_t axes = spec.grid.size() - (ensemble ? 1 : 0);
  std::vector<std::vector<Setting>> points(1);
  for (std::size_t a = 0; a < axes; ++a) {
    const auto& [key, values] = spec.grid[a];
    std::vector<std::vector<Setting>> next;
    for (const auto& p : points) {
      for (const std::string& v : values) {
        next.push_back(p);
        next.back().push_back({key, v});
      }
    }
    points = std::move(next);
  }
  if (!ensemble) return points;
  std::vector<std::vector<Setting>> members;
  for (const std::string& seed : spec.grid.back().second) {
    for (const auto& p : points) {
      members.push_back(p);
      members.back().push_back({"protocol.seed", seed});
    }
  }
  return members;
}

std::vector<Setting> BoundaryExtra(BoundaryKind kind) {
  if (kind == BoundaryKind::kUltimateIntact) return {{"protocol.stop_at_equilibrium", "true"}};
  // The paper's "static application of the service load": the static solve (it converges on a
  // frame that stays elastic; a frame that yields on the way is decided by that yield).
  if (kind == BoundaryKind::kYieldIntact) {
    return {{"protocol.stop_at_equilibrium", "true"},
            {"protocol.equilibrium", "\"static\""},
            {"protocol.static_stop_at_yield", "true"}};
  }
  if (kind == BoundaryKind::kStable) return {};  // the scene as it is, to its t_end
  return {{"protocol.stop_at_failure", "true"}, {"protocol.stop_at_rest", "true"}};
}

// --- chains ------------------------------------------------------------------------------

class GridChain : public Chain {
 public:
  explicit GridChain(Point p) : point_(std::move(p)) {}
  std::vector<Point> Next() override {
    if (issued_) return {};
    issued_ = true;
    return {point_};
  }
  void Done(const Point&, const Json&) override { done_ = true; }
  bool Finished() const override { return done_; }

 private:
  Point point_;
  bool issued_ = false, done_ = false;
};

// Bisection of `spec.boundary->key` at one grid point: the low end is on one side of the
// boundary (alpha_u_I, alpha_c_D: it fails; stable: it runs clean), the high end on the other.
// "low side" below: the side of the low end.
class BisectionChain : public Chain {
 public:
  BisectionChain(std::size_t index, std::size_t over_index, std::vector<Setting> over,
                 BoundaryKind kind, const BoundarySpec& b)
      : index_(index), over_index_(over_index), over_(std::move(over)), kind_(kind), b_(b) {
    std::tie(b_.low, b_.high) = b.Bracket(kind);
    low_ = b_.low;
    high_ = b_.high;
  }

  std::vector<Point> Next() override {
    if (!retries_.empty()) {
      std::vector<Point> again = std::move(retries_);
      retries_.clear();
      return again;
    }
    if (finished_ || in_flight_ > 0) return {};
    if (step_ == 0) {
      step_ = 2;
      in_flight_ = 2;
      return {MakePoint(0, b_.low), MakePoint(1, b_.high)};
    }
    if (high_ - low_ <= b_.tolerance * (1 + 1e-9)) {
      finished_ = true;
      note_ = "bracketed";
      return {};
    }
    ++in_flight_;
    return {MakePoint(step_++, 0.5 * (low_ + high_))};
  }

  void Done(const Point& p, const Json& row) override {
    --in_flight_;
    const double value = std::strtod(p.grid.back().toml.c_str(), nullptr);
    ++runs_;
    const std::optional<bool> fails = Fails(row);
    const auto converged = row.find("equilibrium_converged");
    const bool unrelaxed =
        converged != row.end() && converged->is_boolean() && !converged->get<bool>();
    if (!fails && unrelaxed && p.retry < static_cast<int>(b_.relax_retries.size())) {
      // Not at rest by relax_t_max: the same value again, relaxed longer.
      Point again = MakePoint(p.step, value, p.retry + 1);
      ++in_flight_;
      retries_.push_back(std::move(again));
      return;
    }
    if (!fails) {
      finished_ = true;
      note_ = unrelaxed ? "undecided: point " + p.id +
                              " did not reach its service equilibrium by protocol.relax_t_max"
                        : "undecided: point " + p.id + " " + row.value("status", std::string("?"));
      return;
    }
    if (p.step == 0) {
      low_fails_ = *fails;
    } else if (p.step == 1) {
      high_holds_ = !*fails;
    } else if (*fails) {
      low_ = value;
    } else {
      high_ = value;
    }
    if (in_flight_ == 0 && step_ == 2 && !finished_) {  // an end undecided says so first
      const bool stable = kind_ == BoundaryKind::kStable;
      if (!low_fails_) {
        finished_ = true;
        note_ =
            "not bracketed: the low end " + FormatValue(b_.low) + (stable ? " blows up" : " holds");
      } else if (!high_holds_) {
        finished_ = true;
        note_ = "not bracketed: the high end " + FormatValue(b_.high) +
                (stable ? " runs clean" : " fails");
      }
    }
  }

  bool Finished() const override { return finished_ && in_flight_ == 0; }

  Json Result() const override {
    Json r;
    for (const Setting& s : over_) r[s.key] = SettingJson(s.toml);
    r["boundary"] = ToString(kind_);
    // An interrupted bisection reports the bracket it has reached, once both ends agree with
    // it ("in progress"); a finished one its last bracket ("bracketed") or why not.
    const bool ends_done = step_ > 2 || (step_ == 2 && in_flight_ == 0);
    const bool in_progress = !finished_ && ends_done && low_fails_ && high_holds_;
    const bool ok = note_ == "bracketed" || in_progress;
    if (in_progress) r["note"] = "in progress";
    // The estimate only once the bracket is within the tolerance; the bracket so far always.
    r["estimate"] = ok && !in_progress ? Json(0.5 * (low_ + high_)) : Json(nullptr);
    r["low"] = ok ? Json(low_) : Json(nullptr);
    r["high"] = ok ? Json(high_) : Json(nullptr);
    r["runs"] = runs_;
    if (!in_progress) r["note"] = note_.empty() ? "in progress" : note_;
    return r;
  }

 private:
  // Whether the run at a point is on the low end's side; nullopt when it cannot tell.
  std::optional<bool> Fails(const Json& row) const {
    const std::optional<EndPhase> end = RowEndPhase(row);
    if (kind_ == BoundaryKind::kStable) {
      // Only a blow-up (speed or energy watch) is instability; any other end of a run that
      // completed (a service failure included) is a clean integration.
      if (end == EndPhase::kBlowUp) return false;
      if (!end || end == EndPhase::kInterrupted || end == EndPhase::kWriteError) {
        return std::nullopt;
      }
      return row.value("exit_code", -1) == 0 ? std::optional<bool>(true) : std::nullopt;
    }
    if (RowServiceStatus(row) == ServiceStatus::kFailed) return true;
    if (kind_ == BoundaryKind::kYieldIntact) {
      // Yielded on the way to the service load: below alpha_y_I. Intact only counts where the
      // equilibrium converged.
      const ServiceStatus s = RowServiceStatus(row).value_or(ServiceStatus::kNone);
      if (s == ServiceStatus::kPlasticised) return true;
      const auto converged = row.find("equilibrium_converged");
      const bool ok = converged != row.end() && converged->is_boolean() && converged->get<bool>();
      if (s == ServiceStatus::kIntact && ok) return false;
      return std::nullopt;
    }
    if (kind_ == BoundaryKind::kUltimateIntact) {
      // The service load is carried only where the equilibration converged (at rest, or the
      // static solve): a relaxation that reached relax_t_max still moving decides nothing.
      const auto converged = row.find("equilibrium_converged");
      if (converged != row.end() && converged->is_boolean() && !converged->get<bool>()) {
        return std::nullopt;
      }
      if (end == EndPhase::kEquilibrium || end == EndPhase::kRest || end == EndPhase::kQuiet ||
          end == EndPhase::kTEnd || end == EndPhase::kFailure) {
        return false;
      }
      return std::nullopt;
    }
    if (end == EndPhase::kFailure) return true;
    const Json& after = row["failed_after_removal"];
    if (after.is_number() && after.get<double>() > 0) return true;
    if (end == EndPhase::kRest || end == EndPhase::kQuiet || end == EndPhase::kTEnd) return false;
    return std::nullopt;
  }

  // The run at `value`, bisection step `step`; retry k > 0 relaxes for relax_retries[k - 1].
  Point MakePoint(int step, double value, int retry = 0) const {
    Point p;
    char id[64];
    std::snprintf(id, sizeof id, "%s-o%02zu-s%02d", ToString(kind_), over_index_, step);
    p.id = id;
    if (retry > 0) p.id += "-r" + std::to_string(retry);
    p.chain = index_;
    p.grid = over_;
    p.grid.push_back({b_.key, FormatValue(value)});
    p.extra = BoundaryExtra(kind_);
    if (retry > 0) {
      p.extra.push_back({"protocol.relax_t_max", FormatValue(b_.relax_retries[retry - 1])});
    }
    p.boundary = ToString(kind_);
    p.step = step;
    p.retry = retry;
    return p;
  }

  std::size_t index_, over_index_;
  std::vector<Setting> over_;
  BoundaryKind kind_;
  BoundarySpec b_;
  double low_ = 0, high_ = 0;
  int step_ = 0, in_flight_ = 0, runs_ = 0;
  bool low_fails_ = false, high_holds_ = false, finished_ = false;
  std::string note_;
  std::vector<Point> retries_;  // issued by the next Next()
};

// --- child processes ---------------------------------------------------------------------

pid_t Launch(const std::string& exe, const std::vector<std::string>& args, const std::string& log,
             const std::string& env = "") {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(exe.c_str()));
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  // The child's environment, made before the fork: this process's, with `env` ("NAME=value")
  // in place of its own NAME.
  std::vector<char*> envp;
  const std::string name = env.substr(0, env.find('=') + 1);
  for (char** e = environ; *e != nullptr; ++e) {
    if (name.empty() || std::strncmp(*e, name.c_str(), name.size()) != 0) envp.push_back(*e);
  }
  if (!env.empty()) envp.push_back(const_cast<char*>(env.c_str()));
  envp.push_back(nullptr);
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("cannot start a run: ") + std::strerror(errno));
  if (pid == 0) {
    // A run dies with its sweep (a killed sweep must not leave runs writing into DIR).
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(127);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, STDOUT_FILENO);
      dup2(fd, STDERR_FILENO);
      close(fd);
    }
    const int in = open("/dev/null", O_RDONLY);
    if (in >= 0) dup2(in, STDIN_FILENO);
    execve(exe.c_str(), argv.data(), envp.data());
    _exit(127);
  }
  return pid;
}

std::string LastLine(const std::string& path) {
  std::ifstream in(path);
  std::string line, last;
  while (std::getline(in, line)) {
    if (!line.empty()) last = line;
  }
  return last;
}

void WriteAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw std::runtime_error("cannot write '" + tmp + "'");
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw std::runtime_error("cannot write '" + path + "': " + ec.message());
}

Json NumberOrNull(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

// The analysis columns of a row, from the run file's last frame.
void AddAnalysis(const std::string& h5, Json& row) {
  analysis::AnalyzeOptions opt;
  opt.history = false;
  const analysis::AnalysisReport r = analysis::AnalyzeRun(h5, opt);
  row["collapse_class"] = ToString(r.classification.extent);
  row["robust"] = r.classification.robust;
  row["dr"] = r.dr_available ? NumberOrNull(r.dr.total) : Json(nullptr);
  const analysis::FailureSummary& f = r.failures;
  row["failed"] = f.failed;
  row["failed_before_removal"] = f.failed_before_removal;
  row["failed_after_removal"] = f.failed_after_removal;
  row["failed_column"] = f.Failed(MemberKind::kColumn);
  row["failed_beam"] = f.Failed(MemberKind::kBeam);
  row["failed_slab"] = f.Failed(MemberKind::kSlab);
  row["failed_tension"] = f.Failed(FailureCause::kTension);
  row["failed_compression"] = f.Failed(FailureCause::kCompression);
  row["failed_rotation"] = f.Failed(FailureCause::kRotation);
  row["first_failure_after_removal"] = NumberOrNull(f.first_failure_after_removal);
  row["fragments"] = r.fragments.fragments.size();
  row["ml_exponent"] = r.power_law.valid ? Json(r.power_law.alpha) : Json(nullptr);
  row["ml_sigma"] = r.power_law.valid ? Json(r.power_law.sigma) : Json(nullptr);
  row["ml_x_min"] = r.power_law.valid ? Json(r.power_law.x_min) : Json(nullptr);
  row["regression_slope"] = r.log_bin_line.valid ? Json(r.log_bin_line.slope) : Json(nullptr);
  row["window_density_slope"] =
      r.window_density_line.valid ? Json(r.window_density_line.slope) : Json(nullptr);
  row["window_fraction_slope"] =
      r.window_fraction_line.valid ? Json(r.window_fraction_line.slope) : Json(nullptr);
  row["energy_closure"] = NumberOrNull(r.energy.max_relative_closure_error);
  row["m1_over_mf"] =
      r.fragments.fragment_mass > 0 ? NumberOrNull(r.fragments.SingleSphereShare()) : Json(nullptr);
  // Where the debris lies (docs/analysis.md, "Debris field"): its share of the structure's mass
  // outside the footprint, the farthest sphere from it, the pile of the fragments at rest.
  const analysis::DebrisField& d = r.debris;
  row["debris_outside_fraction"] =
      d.total_mass > 0 ? NumberOrNull(d.mass_outside / d.total_mass) : Json(nullptr);
  row["debris_max_distance"] = NumberOrNull(d.max_distance_outside);
  row["debris_pile_height"] = NumberOrNull(d.rest_pile_height);
  // p(m / M_tot), for the fragment-mass figure and the ensembles' pooled fits (table.json only).
  Json centre = Json::array(), density = Json::array(), count = Json::array();
  for (std::size_t b = 0; b < r.mass_density.count.size(); ++b) {
    if (r.mass_density.count[b] == 0) continue;
    centre.push_back(r.mass_density.centre[b]);
    density.push_back(r.mass_density.density[b]);
    count.push_back(r.mass_density.count[b]);
  }
  row["window_x_lo"] = NumberOrNull(r.window_x_lo);
  row["mass_density"] = Json{{"centre", centre},
                             {"density", density},
                             {"count", count},
                             {"bins_per_decade", r.mass_density.bins_per_decade}};
}

const std::vector<std::string> kResultColumns = {
    "status",
    "exit_code",
    "service_status",
    "end_phase",
    "equilibrium_converged",
    "collapse_class",
    "robust",
    "dr",
    "failed",
    "failed_before_removal",
    "failed_after_removal",
    "failed_column",
    "failed_beam",
    "failed_slab",
    "failed_tension",
    "failed_compression",
    "failed_rotation",
    "first_failure_after_removal",
    "fragments",
    "ml_exponent",
    "ml_sigma",
    "ml_x_min",
    "regression_slope",
    "window_density_slope",
    "window_fraction_slope",
    "m1_over_mf",
    "debris_outside_fraction",
    "debris_max_distance",
    "debris_pile_height",
    "energy_closure",
    "integrator",
    "dt",
    "dt_estimate",
    "inertia_scale",
    "time",
    "steps",
    "threads",
    "wall_s",
    "cpu_s",
    "node_steps_per_s",
    "run_file",
    "error",
};

// A table cell of a JSON value, through the one CSV writer (rubble/engine/csv.hpp).
std::string CsvCell(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_boolean()) return v.get<bool>() ? "true" : "false";
  if (v.is_number_integer()) return csv::Integer(v.get<std::int64_t>());
  if (v.is_number_unsigned()) return v.dump();
  if (v.is_number()) return csv::Number(v.get<double>());
  return csv::Text(v.is_string() ? v.get<std::string>() : v.dump());
}

std::string ShortName(const std::string& key) {
  const std::size_t dot = key.rfind('.');
  return dot == std::string::npos ? key : key.substr(dot + 1);
}

}  // namespace

namespace {

const std::string* RowString(const Json& row, const char* key) {
  if (!row.is_object()) return nullptr;
  const auto it = row.find(key);
  return it != row.end() && it->is_string() ? it->get_ptr<const std::string*>() : nullptr;
}

}  // namespace

std::optional<EndPhase> RowEndPhase(const Json& row) {
  const std::string* s = RowString(row, "end_phase");
  return s ? ParseEndPhase(*s) : std::nullopt;
}

std::optional<ServiceStatus> RowServiceStatus(const Json& row) {
  const std::string* s = RowString(row, "service_status");
  return s ? ParseServiceStatus(*s) : std::nullopt;
}

std::optional<CollapseClass> RowCollapseClass(const Json& row) {
  const std::string* s = RowString(row, "collapse_class");
  return s ? ParseCollapseClass(*s) : std::nullopt;
}

const char* ToString(BoundaryKind k) {
  switch (k) {
    case BoundaryKind::kUltimateIntact:
      return "alpha_u_I";
    case BoundaryKind::kCollapseDamage:
      return "alpha_c_D";
    case BoundaryKind::kStable:
      return "stable";
    case BoundaryKind::kYieldIntact:
      return "alpha_y_I";
  }
  return "?";
}

namespace {
constexpr std::array kBoundaryKinds{BoundaryKind::kUltimateIntact, BoundaryKind::kCollapseDamage,
                                    BoundaryKind::kStable, BoundaryKind::kYieldIntact};
}  // namespace

std::optional<BoundaryKind> ParseBoundaryKind(const std::string& name) {
  for (BoundaryKind k : kBoundaryKinds)
    if (name == ToString(k)) return k;
  return std::nullopt;
}

std::string BoundaryKindNames(const char* last_join) {
  std::string s;
  for (std::size_t i = 0; i < kBoundaryKinds.size(); ++i) {
    if (i > 0) s += i + 1 == kBoundaryKinds.size() ? last_join : ", ";
    s += ToString(kBoundaryKinds[i]);
  }
  return s;
}

void RequestStop() { g_stop.store(true); }

std::vector<std::string> Point::Overrides(const SweepSpec& spec) const {
  std::vector<std::string> out;
  for (const Setting& s : spec.set) out.push_back(s.key + "=" + s.toml);
  for (const Setting& s : grid) out.push_back(s.key + "=" + s.toml);
  for (const Setting& s : extra) out.push_back(s.key + "=" + s.toml);
  return out;
}

// FNV-1a, 64 bit, of a file's bytes as 16 hex digits; empty when it cannot be read. A change
// detector for the manifest (not a cryptographic hash).
std::string FileDigest(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return "";
  std::uint64_t h = 14695981039346656037ull;
  char buf[1 << 14];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buf[i]);
      h *= 1099511628211ull;
    }
    if (!in) break;
  }
  if (in.bad()) return "";
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

SweepSpec LoadSweep(const std::string& path, const std::string& boundary_option) {
  SweepSpec spec;
  spec.path = path;
  const toml::table root = ParseTomlFile(path);
  for (const auto& [k, v] : root) {
    const std::string key(k.str());
    if (key != "base" && key != "threads" && key != "grid" && key != "set" && key != "boundary" &&
        key != "ensemble")
      Fail(path, key, "",
           "unknown key (expected base, threads, [grid], [set], [boundary], [ensemble])");
  }
  const auto base = root["base"].value<std::string>();
  if (!base || base->empty()) Fail(path, "base", "", "missing: the base scene file (a string)");
  fs::path bp(*base);
  if (bp.is_relative()) bp = fs::path(path).parent_path() / bp;
  spec.base = bp.lexically_normal().string();
  if (!fs::is_regular_file(spec.base)) Fail(path, "base", *base, "no such file: " + spec.base);
  spec.base_digest = FileDigest(spec.base);
  if (spec.base_digest.empty()) Fail(path, "base", *base, "cannot read " + spec.base);
  if (const toml::node* t = root.get("threads")) {
    const auto n = t->value<std::int64_t>();
    const auto word = t->value<std::string>();
    if (word && *word == "auto") {
      spec.threads = kAutoThreads;
    } else if (!n || *n < 1 || *n > 4096) {
      Fail(path, "threads", TomlText(*t), "expected an integer >= 1 or \"auto\"");
    } else {
      spec.threads = static_cast<int>(*n);
    }
  }
  auto table = [&](const char* name) -> const toml::table* {
    const toml::node* n = root.get(name);
    if (n && !n->is_table()) Fail(path, name, TomlText(*n), "expected a table");
    return n ? n->as_table() : nullptr;
  };
  if (const toml::table* g = table("grid")) {
    for (const auto& [k, v] : *g) {
      const std::string key = "grid." + std::string(k.str());
      const toml::array* a = v.as_array();
      if (!a || a->empty()) Fail(path, key, TomlText(v), "expected a non-empty array of values");
      std::vector<std::string> values;
      for (const toml::node& x : *a) values.push_back(TomlText(x));
      spec.grid.emplace_back(std::string(k.str()), std::move(values));
    }
  }
  if (const toml::table* s = table("set")) {
    for (const auto& [k, v] : *s) spec.set.push_back({std::string(k.str()), TomlText(v)});
  }
  if (const toml::table* e = table("ensemble")) {
    std::optional<std::string> perturbation;
    for (const auto& [k, v] : *e) {
      const std::string key(k.str());
      const std::string full = "ensemble." + key;
      if (key == "members") {
        const auto n = v.value<std::int64_t>();
        if (!v.is_integer() || !n || *n < 1 || *n > 1000)
          Fail(path, full, TomlText(v), "expected an integer in [1, 1000]");
        spec.members = static_cast<int>(*n);
      } else if (key == "perturbation") {
        const auto x = v.value<double>();
        if (!x || !std::isfinite(*x) || !(*x > 0))
          Fail(path, full, TomlText(v), "expected a speed > 0 [m/s]");
        perturbation = TomlText(v);
      } else {
        Fail(path, full, TomlText(v), "unknown key (expected members, perturbation)");
      }
    }
    if (spec.members == 0) Fail(path, "ensemble.members", "", "missing: members per point");
    if (!perturbation) {
      Fail(path, "ensemble.perturbation", "",
           "missing: the members' random initial speed [m/s] (protocol.perturbation)");
    }
    for (const char* k : {"protocol.seed", "protocol.perturbation"}) {
      for (const auto& axis : spec.grid)
        if (axis.first == k) Fail(path, "grid." + axis.first, "", "is set by [ensemble]");
      for (const Setting& st : spec.set)
        if (st.key == k) Fail(path, "set." + st.key, st.toml, "is set by [ensemble]");
    }
    std::vector<std::string> seeds;
    for (int m = 1; m <= spec.members; ++m) seeds.push_back(std::to_string(m));
    spec.grid.emplace_back("protocol.seed", std::move(seeds));  // the last axis: fastest
    spec.set.push_back({"protocol.perturbation", *perturbation});
  }
  std::vector<std::string> kinds;
  if (const toml::table* b = table("boundary")) {
    BoundarySpec bs;
    for (const auto& [k, v] : *b) {
      const std::string key(k.str());
      const std::string full = "boundary." + key;
      if (key == "key") {
        const auto s = v.value<std::string>();
        if (!s || s->empty()) Fail(path, full, TomlText(v), "expected a dotted scene key");
        bs.key = *s;
      } else if (key == "low" || key == "high" || key == "tolerance") {
        const auto x = v.value<double>();
        if (!x || !std::isfinite(*x)) Fail(path, full, TomlText(v), "expected a number");
        (key == "low" ? bs.low : key == "high" ? bs.high : bs.tolerance) = *x;
      } else if (key == "bracket") {
        const toml::table* bt = v.as_table();
        if (!bt)
          Fail(path, full, TomlText(v),
               "expected a table: " + BoundaryKindNames(", ") + " = [low, high]");
        for (const auto& [bk, bv] : *bt) {
          const std::string name(bk.str());
          const auto kind = ParseBoundaryKind(name);
          const toml::array* a = bv.as_array();
          const double lo = a && a->size() == 2 ? (*a)[0].value<double>().value_or(NAN) : NAN;
          const double hi = a && a->size() == 2 ? (*a)[1].value<double>().value_or(NAN) : NAN;
          if (!kind) Fail(path, full + "." + name, TomlText(bv), "expected " + BoundaryKindNames());
          if (!(lo < hi))  // false for NaN too
            Fail(path, full + "." + name, TomlText(bv), "expected [low, high] with low < high");
          bs.bracket[*kind] = {lo, hi};
        }
      } else if (key == "relax_retries") {
        const toml::array* a = v.as_array();
        if (!a || a->empty())
          Fail(path, full, TomlText(v), "expected an array of increasing times > 0 [s]");
        for (const toml::node& x : *a) {
          const double t = x.value<double>().value_or(NAN);
          if (!(t > 0) || !std::isfinite(t) ||
              (!bs.relax_retries.empty() && !(t > bs.relax_retries.back())))
            Fail(path, full, TomlText(v), "expected an array of increasing times > 0 [s]");
          bs.relax_retries.push_back(t);
        }
      } else if (key == "find") {
        const toml::array* a = v.as_array();
        if (!a) Fail(path, full, TomlText(v), "expected an array of " + BoundaryKindNames(", "));
        for (const toml::node& x : *a) kinds.push_back(x.value<std::string>().value_or("?"));
      } else {
        Fail(path, full, TomlText(v),
             "unknown key (expected key, low, high, tolerance, find, relax_retries, "
             "[boundary.bracket])");
      }
    }
    if (!(bs.tolerance > 0))
      Fail(path, "boundary.tolerance", FormatValue(bs.tolerance), "must be > 0");
    if (!(bs.low < bs.high))
      Fail(path, "boundary.low", FormatValue(bs.low), "must be below boundary.high");
    spec.boundary = bs;
  }
  if (!boundary_option.empty()) {
    kinds.clear();
    std::stringstream ss(boundary_option);
    std::string item;
    while (std::getline(ss, item, ',')) kinds.push_back(item);
    if (!spec.boundary) spec.boundary = BoundarySpec{};
  }
  if (spec.boundary) {
    const std::string origin = boundary_option.empty() ? path : std::string("--boundary");
    const std::string key = boundary_option.empty() ? "boundary.find" : "";
    for (const std::string& k : kinds) {
      const auto kind = ParseBoundaryKind(k);
      if (!kind) Fail(origin, key, k, "expected " + BoundaryKindNames());
      if (std::find(spec.boundary->find.begin(), spec.boundary->find.end(), *kind) ==
          spec.boundary->find.end())
        spec.boundary->find.push_back(*kind);
    }
    std::sort(spec.boundary->find.begin(), spec.boundary->find.end());
    if (spec.boundary->find.empty())
      Fail(path, "boundary.find", "[]", "name at least one of " + BoundaryKindNames(", "));
    if (spec.members > 0)
      Fail(path, "ensemble", "", "[ensemble] with [boundary] is not supported: use a grid");
    for (const auto& axis : spec.grid) {
      if (axis.first == spec.boundary->key)
        Fail(path, "grid." + axis.first, "",
             "is the bisected key of [boundary]: not also a grid axis");
    }
  }
  return spec;
}

std::vector<std::unique_ptr<Chain>> MakeChains(const SweepSpec& spec) {
  std::vector<std::unique_ptr<Chain>> chains;
  const auto points = GridPoints(spec);
  if (!spec.boundary) {
    for (std::size_t i = 0; i < points.size(); ++i) {
      Point p;
      char id[32];
      std::snprintf(id, sizeof id, "p%03zu", i);
      p.id = id;
      p.chain = chains.size();
      p.grid = points[i];
      chains.push_back(std::make_unique<GridChain>(std::move(p)));
    }
    return chains;
  }
  for (BoundaryKind kind : spec.boundary->find) {
    for (std::size_t i = 0; i < points.size(); ++i) {
      chains.push_back(
          std::make_unique<BisectionChain>(chains.size(), i, points[i], kind, *spec.boundary));
    }
  }
  return chains;
}

std::size_t ValidatePoints(const SweepSpec& spec) {
  std::size_t nodes = std::numeric_limits<std::size_t>::max();
  for (auto& chain : MakeChains(spec)) {
    for (const Point& p : chain->Next()) {
      try {
        const Scene scene = LoadScene(spec.base, p.Overrides(spec), spec.path);
        // The run-level checks as well (at most kMaxSteps steps, a positive stability
        // estimate: docs/RELIABILITY.md), so a point that cannot run fails here, before any
        // run starts, not when it runs.
        const Simulation check(scene, 1);
        nodes = std::min(nodes, check.model().NumNodes());
      } catch (const InputError& e) {
        throw InputError(spec.path + ": point " + p.id + " (" + Describe(p.grid) +
                         "): " + e.what());
      }
    }
  }
  return nodes;
}

std::vector<std::string> DescribePoints(const SweepSpec& spec) {
  std::vector<std::string> lines;
  for (auto& chain : MakeChains(spec)) {
    for (const Point& p : chain->Next()) lines.push_back(p.id + "  " + Describe(p.grid));
  }
  return lines;
}

Json Manifest(const SweepSpec& spec) {
  Json m;
  m["base"] = fs::absolute(spec.base).lexically_normal().string();
  m["base_digest"] = spec.base_digest;
  if (spec.threads == kAutoThreads) {
    m["threads"] = "auto";
  } else {
    m["threads"] = spec.threads;
  }
  Json grid = Json::object();
  for (const auto& [k, v] : spec.grid) grid[k] = v;
  m["grid"] = grid;
  Json set = Json::object();
  for (const Setting& s : spec.set) set[s.key] = s.toml;
  m["set"] = set;
  if (spec.boundary) {
    Json b;
    b["key"] = spec.boundary->key;
    b["low"] = spec.boundary->low;
    b["high"] = spec.boundary->high;
    b["tolerance"] = spec.boundary->tolerance;
    Json brackets = Json::object();
    for (const auto& [k, lh] : spec.boundary->bracket)
      brackets[ToString(k)] = {lh.first, lh.second};
    b["bracket"] = brackets;
    Json find = Json::array();
    for (BoundaryKind k : spec.boundary->find) find.push_back(ToString(k));
    b["find"] = find;
    m["boundary"] = b;
  } else {
    m["boundary"] = nullptr;
  }
  return m;
}

std::vector<std::string> TableColumns(const SweepSpec& spec) {
  std::vector<std::string> cols = {"id"};
  for (const auto& g : spec.grid) cols.push_back(g.first);
  if (spec.boundary) {
    cols.push_back("boundary");
    cols.push_back(spec.boundary->key);
  }
  cols.insert(cols.end(), kResultColumns.begin(), kResultColumns.end());
  return cols;
}

namespace {

// A point whose row exists with the same settings is not run again, unless its run ended
// because its file could not be written (a full disk, say): that says nothing about the
// point, so the resume redoes it. Null when the point is to run.
Json StoredRow(const fs::path& runs, const SweepSpec& spec, const Point& p,
               const Progress& progress) {
  const std::string path = (runs / (p.id + ".row.json")).string();
  Json row = ReadJson(path);
  if (row.is_null()) return nullptr;
  if (row.value("overrides", Json::array()) != Json(p.Overrides(spec))) {
    throw InputError(path + ": holds point " + p.id +
                     " of another sweep (other settings): use a new -o directory");
  }
  const Json& end = row.contains("end_phase") ? row["end_phase"] : Json();
  if (end.is_string() && ParseEndPhase(end.get<std::string>()) == EndPhase::kWriteError) {
    if (progress) progress("sweep: " + p.id + " ended by a write error before: run again");
    return nullptr;
  }
  return row;
}

// How a finished point's run went, for the progress line: status, end, failures, DR, time.
std::string DescribeRow(const Json& row) {
  std::string what = row.value("status", std::string("?"));
  if (row.contains("end_phase") && row["end_phase"].is_string())
    what += ", " + row["end_phase"].get<std::string>();
  if (row.contains("failed_after_removal") && row["failed_after_removal"].is_number())
    what += ", " + row["failed_after_removal"].dump() + " failed after removal";
  if (row.contains("dr") && row["dr"].is_number())
    what += ", DR " + FormatValue(row["dr"].get<double>());
  if (row.contains("wall_s") && row["wall_s"].is_number())
    what += ", " + FormatValue(row["wall_s"].get<double>()) + " s";
  return what;
}

// The `rubble run` command line of one point; a pinned thread count is passed as --threads
// (with "auto" the run picks its own, within the OMP_NUM_THREADS it is given).
std::vector<std::string> RunArguments(const SweepSpec& spec, const Point& p,
                                      const std::string& stem) {
  std::vector<std::string> args = {
      "run", spec.base, "-o", stem + ".h5", "--summary-json", stem + ".run.json", "-q"};
  if (spec.threads != kAutoThreads) {
    args.push_back("--threads");
    args.push_back(std::to_string(spec.threads));
  }
  for (const std::string& o : p.Overrides(spec)) {
    args.push_back("--set");
    args.push_back(o);
  }
  return args;
}

// The table row of a finished run: the point, the run's summary (or how it died), the
// analysis of its run file, and what it cost.
Json RowOfRun(const SweepSpec& spec, const Point& p, const std::string& stem, int threads,
              double wall_s, int wstatus, const struct rusage& usage) {
  Json row;
  row["id"] = p.id;
  for (const Setting& s : p.grid) row[s.key] = SettingJson(s.toml);
  if (spec.boundary) row["boundary"] = p.boundary;
  for (const std::string& c : kResultColumns) row[c] = nullptr;
  row["run_file"] = "runs/" + p.id + ".h5";
  row["threads"] = threads;
  row["wall_s"] = wall_s;
  // CPU seconds of the run process (user + system): unlike wall_s, not inflated when other
  // processes share the cores.
  row["cpu_s"] = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                 1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  const Json summary = ReadJson(stem + ".run.json");
  const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : -1;
  row["exit_code"] = code;
  if (!summary.is_null()) {
    for (const char* k :
         {"status", "end_phase", "equilibrium_converged", "service_status", "integrator", "dt",
          "dt_estimate", "inertia_scale", "time", "steps", "threads", "node_steps_per_s"}) {
      if (summary.contains(k)) row[k] = summary[k];
    }
  } else if (WIFSIGNALED(wstatus)) {
    row["status"] = "crashed: signal " + std::to_string(WTERMSIG(wstatus));
    row["error"] = LastLine(stem + ".log");
  } else {
    row["status"] = "error";
    row["error"] = LastLine(stem + ".log");
  }
  if (fs::exists(stem + ".h5") && code != 2) {
    try {
      AddAnalysis(stem + ".h5", row);
    } catch (const std::exception& e) {
      row["error"] = std::string("analysis: ") + e.what();
    }
  }
  row["overrides"] = p.Overrides(spec);
  return row;
}

}  // namespace

Outcome RunChains(const SweepSpec& spec, const RunOptions& options) {
  const fs::path runs = fs::path(options.dir) / "runs";
  std::error_code ec;
  fs::create_directories(runs, ec);
  if (ec)
    throw InputError("-o: value '" + options.dir + "': cannot create directory (" + ec.message() +
                     ")");
  if (options.rubble_exe.empty())
    throw InputError("rubble_exe: value '': the rubble executable to run the points is not set");
  const std::string& exe = options.rubble_exe;
  // Stopped by RequestStop (a signal) or by options.stop; once stopped, stopped for good.
  bool stopped = false;
  auto stopping = [&] {
    if (!stopped) stopped = g_stop.load() || (options.stop && options.stop());
    return stopped;
  };
  auto chains = MakeChains(spec);
  std::vector<std::size_t> mine;
  for (std::size_t i = options.offset; i < chains.size(); i += options.stride) mine.push_back(i);

  struct Running {
    Point point;
    int threads;
    std::chrono::steady_clock::time_point start;
  };
  std::map<pid_t, Running> running;
  std::vector<Point> ready;
  Outcome out;
  int finished = 0;
  const int cores = options.cores > 0
                        ? options.cores
                        : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  int threads_in_use = 0;
  // The next run's threads: the sweep's, or ("auto") the cores the running points leave,
  // shared among the points that can start now, at least one each.
  auto next_threads = [&] {
    if (spec.threads != kAutoThreads) return spec.threads;
    const int starting =
        std::min(static_cast<int>(ready.size()), options.jobs - static_cast<int>(running.size()));
    return std::max(1, (cores - threads_in_use) / std::max(1, starting));
  };

  auto finish = [&](const Point& p, Json row, bool resumed) {
    ++finished;
    if (options.progress) {
      options.progress("sweep: [" + std::to_string(finished) + "] " + p.id + " " +
                       Describe(p.grid) + ": " + DescribeRow(row) +
                       (resumed ? " (done before)" : ""));
    }
    chains[p.chain]->Done(p, row);
    out.rows.push_back(std::move(row));
  };
  auto start_point = [&](const Point& p) {
    const std::string stem = (runs / p.id).string();
    // A point without its row was killed (or never ran): its files are redone.
    for (const char* ext : {".h5", ".xmf", ".run.json", ".log"}) fs::remove(stem + ext, ec);
    // "auto": at most this many threads (rubble run still runs a small model on one).
    const int threads = next_threads();
    const pid_t pid =
        Launch(exe, RunArguments(spec, p, stem), stem + ".log",
               spec.threads == kAutoThreads ? "OMP_NUM_THREADS=" + std::to_string(threads) : "");
    running.emplace(pid, Running{p, threads, std::chrono::steady_clock::now()});
    threads_in_use += threads;
  };
  auto complete = [&](const Running& r, int wstatus, const struct rusage& usage) {
    const Point& p = r.point;
    const std::string stem = (runs / p.id).string();
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - r.start).count();
    Json row = RowOfRun(spec, p, stem, r.threads, wall_s, wstatus, usage);
    WriteAtomically(stem + ".row.json", row.dump(1) + "\n");
    finish(p, std::move(row), false);
    if (options.live_tables && options.stride == 1) {
      std::vector<Json> bounds;
      for (std::size_t i : mine) {
        const Json b = chains[i]->Result();
        if (!b.is_null()) bounds.push_back(b);
      }
      WriteTables(spec, options.dir, out.rows, bounds);
    }
  };

  for (;;) {
    // Refill: ask every unfinished chain of ours for what it can run now.
    if (!stopping()) {
      for (std::size_t i : mine) {
        for (Point& p : chains[i]->Next()) ready.push_back(std::move(p));
      }
    }
    // Resumed points complete at once, and may make their chains ready again.
    bool resumed = false;
    for (auto it = ready.begin(); it != ready.end();) {
      Json row = StoredRow(runs, spec, *it, options.progress);
      if (row.is_null()) {
        ++it;
        continue;
      }
      Point p = *it;
      it = ready.erase(it);
      finish(p, std::move(row), true);
      resumed = true;
    }
    if (resumed) continue;
    while (!stopping() && !ready.empty() && static_cast<int>(running.size()) < options.jobs) {
      start_point(ready.front());
      ready.erase(ready.begin());
    }
    if (running.empty()) break;
    int wstatus = 0;
    struct rusage usage {};
    const pid_t pid = wait4(-1, &wstatus, 0, &usage);
    if (pid < 0) {
      if (errno == EINTR) {
        if (stopping()) {
          for (const auto& [child, r] : running) kill(child, SIGTERM);
        }
        continue;
      }
      throw std::runtime_error(std::string("wait4: ") + std::strerror(errno));
    }
    auto it = running.find(pid);
    if (it == running.end()) continue;
    const Running r = it->second;
    running.erase(it);
    threads_in_use -= r.threads;
    if (stopping()) {
      // Interrupted: the point stays unfinished and is redone; the others are told to stop.
      for (const auto& [child, other] : running) kill(child, SIGTERM);
      continue;
    }
    complete(r, wstatus, usage);
  }
  out.interrupted = stopping();
  // Every boundary chain's state: finished ones with their result, interrupted ones with the
  // bracket reached so far (a resumed sweep goes on from there).
  for (std::size_t i : mine) {
    const Json r = chains[i]->Result();
    if (!r.is_null()) out.boundaries.push_back(r);
  }
  return out;
}

namespace {

// Mean and sample standard deviation of a row field over the rows that have it as a number.
Json MeanSd(const std::vector<const Json*>& rows, const char* key) {
  std::vector<double> x;
  for (const Json* r : rows) {
    const auto it = r->find(key);
    if (it != r->end() && it->is_number()) x.push_back(it->get<double>());
  }
  Json out = {{"n", x.size()}, {"mean", nullptr}, {"sd", nullptr}};
  if (x.empty()) return out;
  double sum = 0;
  for (double v : x) sum += v;
  const double mean = sum / static_cast<double>(x.size());
  out["mean"] = mean;
  if (x.size() > 1) {
    double ss = 0;
    for (double v : x) ss += (v - mean) * (v - mean);
    out["sd"] = std::sqrt(ss / static_cast<double>(x.size() - 1));
  }
  return out;
}

// The members' fragments pooled: counts summed per logarithmic bin (the bins lie on one grid,
// 10^(k / bins_per_decade), so a centre names its bin), density = count / (n width), and the
// least-squares slopes of density and fraction per bin over the members' fit window.
Json PooledFragmentFit(const std::vector<const Json*>& rows) {
  std::map<long, std::pair<double, long>> bins;  // k -> (centre, count)
  long n = 0;
  int bpd = 0;
  double x_lo = 0;
  for (const Json* r : rows) {
    const Json& md = r->value("mass_density", Json());
    if (!md.is_object() || !md.contains("count") || !md["bins_per_decade"].is_number()) continue;
    bpd = md["bins_per_decade"].get<int>();
    const auto w = r->find("window_x_lo");
    if (w != r->end() && w->is_number()) x_lo = std::max(x_lo, w->get<double>());
    for (std::size_t b = 0; b < md["count"].size(); ++b) {
      const double c = md["centre"][b].get<double>();
      const long k = std::lround(std::log10(c) * bpd - 0.5);
      bins[k].first = c;
      bins[k].second += md["count"][b].get<long>();
      n += md["count"][b].get<long>();
    }
  }
  Json out = {{"fragments", n},
              {"window_x_lo", x_lo},
              {"density_slope", nullptr},
              {"fraction_slope", nullptr},
              {"points", 0}};
  if (bpd <= 0 || n == 0) return out;
  analysis::LogBinnedDensity pooled;
  pooled.bins_per_decade = bpd;
  pooled.n = static_cast<int>(n);
  for (const auto& [k, cc] : bins) {
    const double lo = std::pow(10.0, static_cast<double>(k) / bpd);
    const double hi = std::pow(10.0, static_cast<double>(k + 1) / bpd);
    pooled.edges.push_back(lo);
    pooled.centre.push_back(cc.first);
    pooled.count.push_back(static_cast<int>(cc.second));
    pooled.density.push_back(static_cast<double>(cc.second) / (static_cast<double>(n) * (hi - lo)));
  }
  // FitLogLogLine reads edges[b] as bin b's lower edge; the pooled bins need not be adjacent.
  pooled.edges.push_back(std::pow(10.0, static_cast<double>(bins.rbegin()->first + 1) / bpd));
  const analysis::LineFit d =
      analysis::FitLogLogLine(pooled, {x_lo, analysis::BinMeasure::kDensity});
  const analysis::LineFit f =
      analysis::FitLogLogLine(pooled, {x_lo, analysis::BinMeasure::kFractionPerLogBin});
  if (d.valid) out["density_slope"] = d.slope;
  if (f.valid) out["fraction_slope"] = f.slope;
  out["points"] = d.points;
  return out;
}

const char* const kEnsembleFields[] = {"dr",
                                       "failed",
                                       "fragments",
                                       "first_failure_after_removal",
                                       "m1_over_mf",
                                       "window_density_slope",
                                       "window_fraction_slope",
                                       "debris_outside_fraction",
                                       "debris_max_distance",
                                       "debris_pile_height",
                                       "time"};

// DIR/ensemble.csv and .json: per grid point (every axis but protocol.seed), the members that
// ended with a collapse class, P(total), P(partial), P(none), and mean and sd of the measures.
void WriteEnsembleTables(const SweepSpec& spec, const std::string& dir,
                         const std::vector<Json>& rows) {
  std::vector<std::string> keys;
  for (const auto& g : spec.grid)
    if (g.first != "protocol.seed") keys.push_back(g.first);
  std::map<std::string, std::vector<const Json*>> groups;
  std::vector<std::string> order;
  for (const Json& r : rows) {
    std::string k;
    for (const std::string& key : keys) k += r.value(key, Json()).dump() + ",";
    if (!groups.count(k)) order.push_back(k);
    groups[k].push_back(&r);
  }
  Json points = Json::array();
  std::ostringstream text;
  std::vector<std::string> header = keys;
  header.insert(header.end(), {"members", "classified", "p_total", "p_partial", "p_none"});
  for (const char* f : kEnsembleFields) {
    header.push_back(std::string(f) + "_mean");
    header.push_back(std::string(f) + "_sd");
  }
  header.insert(header.end(), {"pooled_density_slope", "pooled_fraction_slope"});
  {
    std::vector<std::string> cells;
    for (const std::string& h : header) cells.push_back(csv::Text(h));
    text << csv::Line(cells);
  }
  for (const std::string& k : order) {
    const std::vector<const Json*>& members = groups[k];
    Json p;
    for (const std::string& key : keys) p[key] = members.front()->value(key, Json());
    int classified = 0, total = 0, partial = 0, none = 0;
    std::vector<const Json*> ended;
    for (const Json* r : members) {
      const std::optional<CollapseClass> c = RowCollapseClass(*r);
      if (!c || *c == CollapseClass::kUnknown) continue;
      ++classified;
      ended.push_back(r);
      total += *c == CollapseClass::kTotal;
      partial += *c == CollapseClass::kPartial;
      none += *c == CollapseClass::kNone;
    }
    p["members"] = members.size();
    p["classified"] = classified;
    auto share = [&](int x) { return classified ? Json(double(x) / classified) : Json(nullptr); };
    p["p_total"] = share(total);
    p["p_partial"] = share(partial);
    p["p_none"] = share(none);
    for (const char* f : kEnsembleFields) p[f] = MeanSd(ended, f);
    p["pooled_fragments"] = PooledFragmentFit(ended);
    std::vector<std::string> cells;
    for (const std::string& key : keys) cells.push_back(CsvCell(p[key]));
    for (const char* f : {"members", "classified", "p_total", "p_partial", "p_none"})
      cells.push_back(CsvCell(p[f]));
    for (const char* f : kEnsembleFields) {
      cells.push_back(CsvCell(p[f]["mean"]));
      cells.push_back(CsvCell(p[f]["sd"]));
    }
    cells.push_back(CsvCell(p["pooled_fragments"]["density_slope"]));
    cells.push_back(CsvCell(p["pooled_fragments"]["fraction_slope"]));
    text << csv::Line(cells);
    points.push_back(p);
  }
  const fs::path d(dir);
  WriteAtomically((d / "ensemble.csv").string(), text.str());
  Json j;
  j["sweep"] = Manifest(spec);
  j["points"] = points;
  WriteAtomically((d / "ensemble.json").string(), j.dump(1) + "\n");
}

}  // namespace

void WriteTables(const SweepSpec& spec, const std::string& dir, std::vector<Json> rows,
                 std::vector<Json> boundaries) {
  std::sort(rows.begin(), rows.end(), [](const Json& a, const Json& b) {
    return a["id"].get<std::string>() < b["id"].get<std::string>();
  });
  const std::vector<std::string> cols = TableColumns(spec);
  std::ostringstream text;
  {
    std::vector<std::string> cells;
    for (const std::string& c : cols) cells.push_back(csv::Text(c));
    text << csv::Line(cells);
  }
  for (const Json& row : rows) {
    std::vector<std::string> cells;
    for (const std::string& c : cols) cells.push_back(row.contains(c) ? CsvCell(row[c]) : "");
    text << csv::Line(cells);
  }
  const fs::path d(dir);
  WriteAtomically((d / "table.csv").string(), text.str());
  Json table;
  table["sweep"] = Manifest(spec);
  table["columns"] = cols;
  table["rows"] = rows;
  WriteAtomically((d / "table.json").string(), table.dump(1) + "\n");
  if (spec.members > 0) WriteEnsembleTables(spec, dir, rows);
  if (!spec.boundary) return;

  // boundaries.csv: one row per grid point, each boundary with its bracket.
  std::vector<std::string> over_keys;
  for (const auto& g : spec.grid) over_keys.push_back(g.first);
  std::map<std::string, std::map<std::string, Json>> by_point;  // over values -> kind -> result
  std::vector<std::string> order;
  for (const Json& b : boundaries) {
    std::string key;
    for (const std::string& k : over_keys) key += b[k].dump() + ",";
    if (!by_point.count(key)) order.push_back(key);
    by_point[key][b["boundary"].get<std::string>()] = b;
  }
  std::sort(order.begin(), order.end(), [&](const std::string& a, const std::string& b) {
    const Json& ja = by_point[a].begin()->second;
    const Json& jb = by_point[b].begin()->second;
    for (const std::string& k : over_keys) {
      if (ja[k] != jb[k]) return ja[k] < jb[k];
    }
    return false;
  });
  std::ostringstream btext;
  std::vector<std::string> header;
  for (const std::string& k : over_keys) header.push_back(ShortName(k));
  for (BoundaryKind kind : spec.boundary->find) {
    const std::string n = ToString(kind);
    header.insert(header.end(), {n, n + "_low", n + "_high"});
  }
  btext << csv::Line(header);
  for (const std::string& key : order) {
    const auto& kinds = by_point[key];
    const Json& any = kinds.begin()->second;
    std::vector<std::string> cells;
    for (const std::string& k : over_keys) cells.push_back(CsvCell(any[k]));
    for (BoundaryKind kind : spec.boundary->find) {
      auto it = kinds.find(ToString(kind));
      for (const char* f : {"estimate", "low", "high"})
        cells.push_back(it == kinds.end() ? "" : CsvCell(it->second[f]));
    }
    btext << csv::Line(cells);
  }
  WriteAtomically((d / "boundaries.csv").string(), btext.str());
  std::sort(boundaries.begin(), boundaries.end(), [&](const Json& a, const Json& b) {
    for (const std::string& k : over_keys) {
      if (a[k] != b[k]) return a[k] < b[k];
    }
    return a["boundary"] < b["boundary"];
  });
  Json bj;
  bj["sweep"] = Manifest(spec);
  bj["boundaries"] = boundaries;
  WriteAtomically((d / "boundaries.json").string(), bj.dump(1) + "\n");
}

// One sweep per directory at a time: an exclusive lock held for the whole sweep.
int LockDirectory(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    throw InputError("-o: value '" + dir + "': cannot create directory (" + ec.message() + ")");
  const std::string path = (fs::path(dir) / "sweep.lock").string();
  const int fd = open(path.c_str(), O_RDWR | O_CREAT, 0644);
  if (fd < 0)
    throw InputError("-o: value '" + dir + "': cannot write (" + std::strerror(errno) + ")");
  if (flock(fd, LOCK_EX | LOCK_NB) != 0) {
    close(fd);
    throw InputError("-o: value '" + dir + "': another sweep is running in this directory");
  }
  return fd;
}

// DIR/sweep.json says what the sweep is; a second sweep into DIR must be the same one.
void CheckManifest(const SweepSpec& spec, const std::string& dir) {
  const fs::path path = fs::path(dir) / "sweep.json";
  const Json want = Manifest(spec);
  if (fs::exists(path)) {
    std::ifstream in(path);
    Json have;
    try {
      have = Json::parse(in);
    } catch (const Json::exception&) {
      throw InputError(path.string() + ": not a sweep manifest: use a new -o directory");
    }
    const bool legacy = have.is_object() && !have.contains("base_digest");  // before digests
    Json have_rest = have, want_rest = want;
    if (have_rest.is_object()) have_rest.erase("base_digest");
    want_rest.erase("base_digest");
    // An ensemble may grow or shrink: its members (the protocol.seed axis, 1..members) are the
    // one difference allowed, and the members already run are kept.
    bool members_changed = false;
    if (spec.members > 0 && have_rest.is_object() && have_rest.contains("grid") &&
        have_rest["grid"].is_object() && have_rest["grid"].contains("protocol.seed")) {
      Json seeds = have_rest["grid"]["protocol.seed"];
      bool counted = seeds.is_array() && !seeds.empty();
      for (std::size_t i = 0; counted && i < seeds.size(); ++i)
        counted = seeds[i] == Json(std::to_string(i + 1));
      if (counted) {
        members_changed = seeds != want_rest["grid"]["protocol.seed"];
        have_rest["grid"].erase("protocol.seed");
        want_rest["grid"].erase("protocol.seed");
      }
    }
    if (have_rest != want_rest) {
      throw InputError("-o: value '" + dir + "': holds another sweep (" + path.string() +
                       " differs from " + spec.path + "): use a new -o directory");
    }
    if (!legacy && have["base_digest"] != want["base_digest"]) {
      throw InputError("-o: value '" + dir + "': its sweep ran another version of the base scene " +
                       spec.base + " (content changed since " + path.string() +
                       " was written): use a new -o directory, or restore the scene");
    }
    if (!legacy && !members_changed) return;
    if (legacy)
      std::fprintf(stderr,
                   "sweep: warning: %s predates base-scene digests: the points already run are "
                   "assumed to have run %s as it is now; its digest is recorded from here on\n",
                   path.string().c_str(), spec.base.c_str());
  }
  std::ofstream out(path);
  out << want.dump(1) << '\n';
  if (!out) throw InputError("-o: value '" + dir + "': cannot write " + path.string());
}

}  // namespace rubble::studies

namespace rubble::studies {

int ExitStatus(const Outcome& outcome) {
  if (outcome.interrupted) return 1;
  for (const Json& r : outcome.rows) {
    if (r["exit_code"].is_number() && r["exit_code"].get<int>() == 2) return 1;
  }
  return 0;
}

Outcome RunSweep(const SweepSpec& spec, const SweepOptions& options) {
  ValidatePoints(spec);
  const int lock = LockDirectory(options.dir);
  Outcome out;
  try {
    CheckManifest(spec, options.dir);
    RunOptions opt;
    opt.dir = options.dir;
    opt.rubble_exe = options.rubble_exe;
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    opt.cores = cores;
    // "auto": as many runs at once as cores, each with the cores left (next_threads).
    opt.jobs = options.jobs > 0               ? options.jobs
               : spec.threads == kAutoThreads ? cores
                                              : std::max(1, cores / spec.threads);
    opt.progress = options.progress;
    opt.live_tables = true;
    opt.stop = options.stop;
    out = RunChains(spec, opt);
    WriteTables(spec, options.dir, out.rows, out.boundaries);
    WritePlots(spec, options.dir, options.plots);
  } catch (...) {
    close(lock);
    throw;
  }
  close(lock);
  std::sort(out.rows.begin(), out.rows.end(), [](const Json& a, const Json& b) {
    return a["id"].get<std::string>() < b["id"].get<std::string>();
  });
  return out;
}

}  // namespace rubble::studies
