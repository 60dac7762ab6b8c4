// The accuracy study: reference problems run over a grid of method choices (integrator, dt,
// rotational inertia, mesh, ...); each choice's error against a closed form or against the
// spread of a reference ensemble, its cost, the Pareto front and the default
// (docs/ACCURACY.md). The runs are sweep points (sweep.cpp): DIR/PROBLEM/choices and
// DIR/PROBLEM/reference are sweep directories, so a study resumes.
#include "rubble/studies/accuracy.hpp"

#include <toml++/toml.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>

#include "rubble/engine/csv.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/render/plot.hpp"
#include "sweep_internal.hpp"

namespace rubble::studies {
namespace {

namespace fs = std::filesystem;

// What a measure reads from the last frame of a run file (`quantity`): a node's displacement
// (final minus initial position) or velocity, or the total momentum sum m v of all nodes.
enum class Quantity { kDisplacement, kVelocity, kMomentum };

// A measure of a problem: a table column ("failed", "dr", ...) or a final-state quantity.
struct Measure {
  std::string name, column;
  Quantity quantity = Quantity::kDisplacement;
  int node = -1;
  int component = 2;            // x, y, z
  std::optional<double> exact;  // closed form; otherwise the reference ensemble
  bool FromRunFile() const { return node >= 0 || quantity == Quantity::kMomentum; }
};

struct Problem {
  std::string name, what, base;
  bool contacts = false;
  std::vector<Setting> set, reference, defaults;
  std::vector<std::pair<std::string, std::vector<std::string>>> choices;
  std::vector<std::int64_t> seeds;  // reference ensemble (protocol.seed)
  // Ensemble of every choice (protocol.seed); empty: one run per choice, at seeds[0].
  std::vector<std::int64_t> choice_seeds;
  std::vector<Measure> measures;
};

[[noreturn]] void Fail(const std::string& file, const std::string& key, const std::string& value,
                       const std::string& what) {
  throw InputError(InputErrorMessage(file, key, value, what));
}

std::vector<Setting> Settings(const toml::node* n, const std::string& file,
                              const std::string& key) {
  std::vector<Setting> out;
  if (!n) return out;
  const toml::table* t = n->as_table();
  if (!t) Fail(file, key, TomlText(*n), "expected a table of dotted scene keys");
  for (const auto& [k, v] : *t) out.push_back({std::string(k.str()), TomlText(v)});
  return out;
}

std::vector<Problem> LoadStudy(const std::string& path, bool quick) {
  const toml::table root = ParseTomlFile(path);
  for (const auto& [k, v] : root) {
    if (k.str() != "problem")
      Fail(path, std::string(k.str()), TomlText(v), "unknown key (allowed here: problem)");
  }
  const toml::array* list = root["problem"].as_array();
  if (!list || list->empty()) Fail(path, "problem", "", "expected [[problem]] tables");
  std::vector<Problem> problems;
  for (std::size_t i = 0; i < list->size(); ++i) {
    const toml::table* t = (*list)[i].as_table();
    const std::string at = "problem[" + std::to_string(i) + "]";
    if (!t) Fail(path, at, "", "expected a table");
    for (const auto& [k, v] : *t) {
      static const char* known[] = {"name",        "what",    "base",      "contacts",    "set",
                                    "reference",   "default", "choices",   "quick",       "seeds",
                                    "quick_seeds", "measure", "full_only", "choice_seeds"};
      if (std::find_if(std::begin(known), std::end(known),
                       [&](const char* n) { return k.str() == n; }) == std::end(known))
        Fail(path, at + "." + std::string(k.str()), "", "unknown key");
    }
    if (quick && t->get("full_only") && t->get("full_only")->value_or(false)) continue;
    Problem p;
    p.name = t->get("name") ? t->get("name")->value_or(std::string()) : "";
    if (p.name.empty() || p.name.find_first_of("/ .") != std::string::npos)
      Fail(path, at + ".name", p.name, "expected a name without '/', ' ' or '.'");
    for (std::size_t j = 0; j < problems.size(); ++j) {
      if (problems[j].name == p.name)  // they would share a directory and a row of the table
        Fail(path, at + ".name", "\"" + p.name + "\"", "duplicate problem name");
    }
    p.what = t->get("what") ? t->get("what")->value_or(std::string()) : "";
    const std::string base = t->get("base") ? t->get("base")->value_or(std::string()) : "";
    fs::path bp(base);
    if (bp.is_relative()) bp = fs::path(path).parent_path() / bp;
    p.base = bp.lexically_normal().string();
    if (base.empty() || !fs::is_regular_file(p.base))
      Fail(path, at + ".base", base, "no such scene file");
    p.contacts = t->get("contacts") && t->get("contacts")->value_or(false);
    p.set = Settings(t->get("set"), path, at + ".set");
    p.reference = Settings(t->get("reference"), path, at + ".reference");
    p.defaults = Settings(t->get("default"), path, at + ".default");
    const toml::node* choices = t->get(quick && t->get("quick") ? "quick" : "choices");
    if (!choices || !choices->is_table())
      Fail(path, at + ".choices", "", "expected a table: scene key = [values]");
    for (const auto& [k, v] : *choices->as_table()) {
      const toml::array* a = v.as_array();
      if (!a || a->empty())
        Fail(path, at + ".choices." + std::string(k.str()), TomlText(v), "expected an array");
      std::vector<std::string> values;
      for (const toml::node& x : *a) values.push_back(TomlText(x));
      p.choices.emplace_back(std::string(k.str()), values);
    }
    auto read_seeds = [&](const char* key, std::vector<std::int64_t>& out) {
      const toml::node* seeds = t->get(key);
      if (!seeds) return;
      const std::string where = at + "." + key;
      const toml::array* a = seeds->as_array();
      if (!a || a->empty()) Fail(path, where, TomlText(*seeds), "expected an array of integers");
      for (const toml::node& x : *a) {
        const auto s = x.value<std::int64_t>();
        if (!s) Fail(path, where, TomlText(x), "expected an integer");
        out.push_back(*s);
      }
    };
    read_seeds(quick && t->get("quick_seeds") ? "quick_seeds" : "seeds", p.seeds);
    read_seeds("choice_seeds", p.choice_seeds);
    const toml::array* ms = t->get("measure") ? t->get("measure")->as_array() : nullptr;
    if (!ms || ms->empty()) Fail(path, at + ".measure", "", "expected [[problem.measure]] tables");
    const std::vector<std::string> columns = TableColumns(SweepSpec{});
    for (const toml::node& mn : *ms) {
      const toml::table* m = mn.as_table();
      if (!m) Fail(path, at + ".measure", TomlText(mn), "expected a table");
      for (const auto& [k, v] : *m) {
        if (k.str() != "name" && k.str() != "column" && k.str() != "node" &&
            k.str() != "component" && k.str() != "quantity" && k.str() != "exact")
          Fail(path, at + ".measure." + std::string(k.str()), TomlText(v),
               "unknown key (allowed here: name, column, node, component, quantity, exact)");
      }
      Measure me;
      me.name = m && m->get("name") ? m->get("name")->value_or(std::string()) : "";
      if (me.name.empty()) Fail(path, at + ".measure.name", "", "missing");
      me.column = m->get("column") ? m->get("column")->value_or(std::string()) : "";
      if (!me.column.empty() &&
          std::find(columns.begin(), columns.end(), me.column) == columns.end())
        Fail(path, at + ".measure.column", "\"" + me.column + "\"",
             "not a column of the sweep table (docs/sweeps.md)");
      if (const toml::node* n = m->get("node")) {
        const auto node = n->value<std::int64_t>();
        if (!node || *node < 0 || *node > std::numeric_limits<int>::max())
          Fail(path, at + ".measure.node", TomlText(*n), "expected a node index >= 0");
        me.node = static_cast<int>(*node);
      }
      if (const toml::node* c = m->get("component")) {
        const std::string comp = c->value_or(std::string());
        if (comp != "x" && comp != "y" && comp != "z")
          Fail(path, at + ".measure.component", TomlText(*c), "expected x, y or z");
        me.component = comp[0] - 'x';
      }
      if (const toml::node* q = m->get("quantity")) {
        const std::string quantity = q->value_or(std::string());
        if (quantity == "displacement") {
          me.quantity = Quantity::kDisplacement;
        } else if (quantity == "velocity") {
          me.quantity = Quantity::kVelocity;
        } else if (quantity == "momentum") {
          me.quantity = Quantity::kMomentum;
        } else {
          Fail(path, at + ".measure.quantity", TomlText(*q),
               "expected \"displacement\", \"velocity\" (of `node`) or \"momentum\" (all "
               "nodes)");
        }
        if (!me.column.empty())
          Fail(path, at + ".measure.quantity", TomlText(*q),
               "a final-state quantity, not for a `column` measure");
        if (me.quantity == Quantity::kMomentum && me.node >= 0)
          Fail(path, at + ".measure.node", std::to_string(me.node),
               "\"momentum\" is the total over all nodes: give no node");
        if (me.quantity != Quantity::kMomentum && me.node < 0)
          Fail(path, at + ".measure.node", "(missing)",
               "quantity " + TomlText(*q) + " needs node = N");
      }
      if (const toml::node* e = m->get("exact")) {
        me.exact = e->value<double>();
        if (!me.exact || !std::isfinite(*me.exact))
          Fail(path, at + ".measure.exact", TomlText(*e), "expected a finite number");
      }
      if (me.column.empty() && !me.FromRunFile())
        Fail(path, at + ".measure." + me.name, "",
             "needs column = \"...\", node = N or quantity = \"momentum\"");
      if (!me.exact && p.seeds.size() < 2)
        Fail(path, at + ".seeds", "",
             "a measure without `exact` needs a reference ensemble of >= 2 seeds");
      p.measures.push_back(me);
    }
    problems.push_back(std::move(p));
  }
  return problems;
}

// A measure's quantity in the last frame of a run file: a node's final minus initial coordinate
// or its final velocity, or the total momentum.
double FinalState(const std::string& h5, const Measure& m) {
  RunReader reader(h5);
  const RunStatic& st = reader.Static();
  if (m.node >= static_cast<int>(st.NumNodes()))
    throw InputError(h5 + ": node " + std::to_string(m.node) + " out of range");
  Frame frame;
  reader.ReadFrame(reader.NumFrames() - 1, frame);
  const int c = m.component;
  switch (m.quantity) {
    case Quantity::kDisplacement:
      return frame.position[m.node][c] - st.initial_position[m.node][c];
    case Quantity::kVelocity:
      return frame.velocity[m.node][c];
    case Quantity::kMomentum:
      break;
  }
  double p = 0;
  for (std::size_t i = 0; i < st.NumNodes(); ++i) p += st.mass[i] * frame.velocity[i][c];
  return p;
}

bool Finished(const Json& row) {
  return ParseRunStatus(row.value("status", std::string())) == RunStatus::kCompleted;
}

double Value(const Measure& m, const Json& row, const std::string& dir) {
  if (!Finished(row)) return NAN;
  if (m.FromRunFile())
    return FinalState((fs::path(dir) / row["run_file"].get<std::string>()).string(), m);
  if (!row.contains(m.column) || !row[m.column].is_number()) return NAN;
  return row[m.column].get<double>();
}

std::string Cell(double v) {
  if (std::isnan(v)) return "";
  if (std::isinf(v)) return "inf";
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

std::string SettingOf(const Json& row, const std::string& key) {
  if (!row.contains(key)) return "";
  const Json& v = row[key];
  if (v.is_string()) return v.get<std::string>();
  return v.is_number() ? Cell(v.get<double>()) : v.dump();
}

struct Result {
  std::string problem, measure, integrator, label;
  double dt = NAN, dt_fraction = NAN, error = NAN, spread = NAN, wall = NAN, value = NAN;
  double cpu = NAN;   // CPU seconds of the run process (sweep column cpu_s)
  double cost = NAN;  // what the chart and the front weigh: cpu, or wall where cpu is missing
  std::string inertia, elements, output_interval;
  bool contacts = false, is_default = false, pareto = false;
  std::int64_t steps = 0;
  int runs = 1;  // members of the choice's ensemble (value, cost and steps are their means)
};

// The choice's value of a key: from its grid settings, else the problem's fixed settings.
std::string ChoiceValue(const Problem& p, const Json& row, const std::string& key,
                        const std::string& fallback) {
  const std::string v = SettingOf(row, key);
  if (!v.empty()) return v;
  for (const Setting& s : p.set) {
    if (s.key == key) return s.toml;
  }
  return fallback;
}

// Two setting values as equal: strings without their quotes, numbers by value.
bool SameValue(std::string x, std::string y) {
  auto unquote = [](std::string& v) {
    if (v.size() >= 2 && (v.front() == '\'' || v.front() == '"') && v.back() == v.front())
      v = v.substr(1, v.size() - 2);
  };
  unquote(x);
  unquote(y);
  char *ex = nullptr, *ey = nullptr;
  const double a = std::strtod(x.c_str(), &ex), b = std::strtod(y.c_str(), &ey);
  if (!x.empty() && !y.empty() && *ex == '\0' && *ey == '\0')
    return std::abs(a - b) <= 1e-12 * std::abs(b);
  return x == y;
}

void MarkPareto(std::vector<Result*>& rs) {
  for (Result* a : rs) {
    if (!std::isfinite(a->error)) continue;
    a->pareto = true;
    for (const Result* b : rs) {
      if (b == a || !std::isfinite(b->error)) continue;
      if (b->error <= a->error && b->cost <= a->cost &&
          (b->error < a->error || b->cost < a->cost)) {
        a->pareto = false;
        break;
      }
    }
  }
}

void Chart(const std::vector<Result*>& rs, const std::string& title, const std::string& path,
           bool ensemble, const PlotWriter& write) {
  render::PlotSpec spec;
  spec.title = title;
  spec.x_label = "CPU time of the run [s]";
  spec.y_label = "error";
  spec.log_x = spec.log_y = true;
  std::map<std::string, render::PlotSeries> by;
  render::PlotSeries front{"Pareto front", {}, {}, false}, def{"default", {}, {}, true};
  std::vector<const Result*> fr;
  for (const Result* r : rs) {
    if (!std::isfinite(r->error)) continue;
    const double e = std::max(r->error, 1e-16);
    render::PlotSeries& s = by[r->integrator];
    s.label = r->integrator;
    s.points = true;
    s.x.push_back(r->cost);
    s.y.push_back(e);
    if (r->pareto) fr.push_back(r);
    if (r->is_default) {
      def.x.push_back(r->cost);
      def.y.push_back(e);
    }
  }
  std::sort(fr.begin(), fr.end(),
            [](const Result* a, const Result* b) { return a->cost < b->cost; });
  for (const Result* r : fr) {
    front.x.push_back(r->cost);
    front.y.push_back(std::max(r->error, 1e-16));
  }
  for (auto& [k, s] : by) spec.series.push_back(s);
  if (front.x.size() >= 2) spec.series.push_back(front);
  if (ensemble) {
    // One ensemble spread: a method below this line is inside the reference's own scatter.
    double lo = INFINITY, hi = 0;
    for (const Result* r : rs) {
      if (std::isfinite(r->cost)) lo = std::min(lo, r->cost), hi = std::max(hi, r->cost);
    }
    if (hi > lo)
      spec.series.push_back({"reference spread (error = 1)", {lo, hi}, {1.0, 1.0}, false});
  }
  if (!def.x.empty()) spec.series.push_back(def);
  if (spec.series.empty()) return;
  write(spec, path);
}

// The sweeps of one problem: its choices and its reference ensemble.
struct Plan {
  const Problem* p;
  SweepSpec choices, reference;
};

// Every problem's sweeps, all checked before anything runs.
std::vector<Plan> PlanStudy(const std::string& file, const std::vector<Problem>& problems) {
  std::vector<Plan> plans;
  for (const Problem& p : problems) {
    Plan plan{&p, {}, {}};
    plan.choices.path = file;
    plan.choices.base = p.base;
    plan.choices.grid = p.choices;
    plan.choices.set = p.set;
    if (!p.choice_seeds.empty()) {
      // Every choice is an ensemble: its outcome is the members' mean (chaotic problems).
      std::vector<std::string> seeds;
      for (std::int64_t s : p.choice_seeds) seeds.push_back(std::to_string(s));
      plan.choices.grid.push_back({"protocol.seed", seeds});
    } else if (!p.seeds.empty()) {
      plan.choices.set.push_back({"protocol.seed", std::to_string(p.seeds[0])});
    }
    const std::size_t nodes = ValidatePoints(plan.choices);
    for (std::size_t m = 0; m < p.measures.size(); ++m) {
      const Measure& me = p.measures[m];
      if (me.node >= 0 && static_cast<std::size_t>(me.node) >= nodes) {
        throw InputError(file + ": problem '" + p.name + "', measure '" + me.name +
                         "': node: value '" + std::to_string(me.node) +
                         "': no such node (the scene has " + std::to_string(nodes) + ")");
      }
    }
    if (!p.seeds.empty()) {
      plan.reference.path = file;
      plan.reference.base = p.base;
      plan.reference.set = p.set;
      for (const Setting& s : p.reference) plan.reference.set.push_back(s);
      std::vector<std::string> seeds;
      for (std::int64_t s : p.seeds) seeds.push_back(std::to_string(s));
      plan.reference.grid = {{"protocol.seed", seeds}};
      ValidatePoints(plan.reference);
    }
    plans.push_back(std::move(plan));
  }
  return plans;
}

// The reference value of measure m and the spread it is judged by: its closed form, or the
// reference ensemble's mean and sample standard deviation. False, with a line in `summary`,
// when fewer than two reference runs finished.
bool Reference(const Problem& p, const Measure& m, const std::vector<Json>& ref_rows,
               const std::string& ref_dir, double& mean, double& spread, std::ostream& summary) {
  mean = spread = NAN;
  if (m.exact) {
    mean = *m.exact;
  } else {
    std::vector<double> v;
    for (const Json& r : ref_rows) {
      const double x = Value(m, r, ref_dir);
      if (std::isfinite(x)) v.push_back(x);
    }
    if (v.size() < 2) {
      summary << p.name << " " << m.name << ": no reference: " << v.size() << " of "
              << ref_rows.size() << " reference runs finished (see " << ref_dir << "/table.csv)\n";
      return false;
    }
    double s = 0, ss = 0;
    for (double x : v) s += x;
    mean = s / v.size();
    for (double x : v) ss += (x - mean) * (x - mean);
    spread = std::sqrt(ss / (v.size() - 1));
  }
  return true;
}

// The choices' rows grouped by choice (one row each, or an ensemble by protocol.seed).
std::vector<std::vector<const Json*>> GroupByChoice(const Problem& p,
                                                    const std::vector<Json>& choice_rows) {
  std::vector<std::vector<const Json*>> groups;
  std::map<std::string, std::size_t> index;
  for (const Json& r : choice_rows) {
    std::string key;
    for (const auto& choice : p.choices)
      key += choice.first + "=" + SettingOf(r, choice.first) + " ";
    const auto [it, added] = index.emplace(key, groups.size());
    if (added) groups.emplace_back();
    groups[it->second].push_back(&r);
  }
  return groups;
}

// One choice's result for measure m: the mean outcome and cost of its runs (an ensemble's
// members), its error against the reference, whether it is the default.
Result ChoiceResult(const Problem& p, const Measure& m, const std::vector<const Json*>& group,
                    const std::string& choice_dir, double mean, double spread) {
  const Json& r = *group.front();
  // The ensemble's mean outcome and mean cost of one run; a member that failed (blew up)
  // leaves the choice without an answer.
  auto mean_of = [&](const char* column) {
    double sum = 0;
    for (const Json* g : group) {
      if (!g->contains(column) || !(*g)[column].is_number()) return double{NAN};
      sum += (*g)[column].get<double>();
    }
    return sum / static_cast<double>(group.size());
  };
  Result res;
  res.runs = static_cast<int>(group.size());
  res.problem = p.name;
  res.measure = m.name;
  res.integrator = r["integrator"].is_string() ? r["integrator"].get<std::string>() : "?";
  res.dt = r["dt"].is_number() ? r["dt"].get<double>() : NAN;
  const double est = r["dt_estimate"].is_number() ? r["dt_estimate"].get<double>() : NAN;
  // omega_max dt: the estimate is dt_safety / omega_max at the scene's dt_safety.
  const std::string safety = ChoiceValue(p, r, "simulation.dt_safety", "");
  res.dt_fraction =
      std::isfinite(est) && !safety.empty() && est > 0 ? std::stod(safety) * res.dt / est : NAN;
  res.inertia = ChoiceValue(p, r, "simulation.inertia_scale", "1");
  if (SameValue(res.inertia, "auto") && r.contains("inertia_scale") &&
      r["inertia_scale"].is_number()) {  // the factor "auto" chose
    char applied[32];
    std::snprintf(applied, sizeof applied, "auto:%.3g", r["inertia_scale"].get<double>());
    res.inertia = applied;
  }
  res.elements = ChoiceValue(p, r, "frame.n_column", "h/L~1");
  if (res.elements == "0") res.elements = "h/L~1";  // 0: the generator's h/L ~ 1 rule
  res.output_interval = ChoiceValue(p, r, "simulation.output_interval", "scene");
  res.contacts = p.contacts;
  res.wall = mean_of("wall_s");
  res.cpu = mean_of("cpu_s");
  res.cost = std::isfinite(res.cpu) ? res.cpu : res.wall;
  const double steps = mean_of("steps");
  res.steps = std::isfinite(steps) ? std::llround(steps) : 0;
  res.value = 0;
  for (const Json* g : group) res.value += Value(m, *g, choice_dir) / group.size();
  if (!std::isfinite(res.value)) {
    res.error = INFINITY;  // the run failed (blow-up): no answer at any cost
  } else if (m.exact) {
    // Relative to the closed form; absolute where it is 0 (an energy balance).
    res.error = std::abs(res.value - mean) / (mean != 0 ? std::abs(mean) : 1.0);
  } else {
    res.spread = spread;
    res.error = std::abs(res.value - mean) / std::max({spread, 0.01 * std::abs(mean), 1e-12});
  }
  res.is_default = !p.defaults.empty();
  for (const Setting& d : p.defaults) {
    // A default on a key this grid does not vary is the base scene's own value.
    const std::string v = ChoiceValue(p, r, d.key, "");
    if (!v.empty() && !SameValue(v, d.toml)) res.is_default = false;
  }
  for (const auto& choice : p.choices) {
    res.label += (res.label.empty() ? "" : " ") + choice.first + "=" + SettingOf(r, choice.first);
  }
  return res;
}

// One summary line per default choice: does any choice beat it on both error and cost?
void SummariseDefaults(const Problem& p, const Measure& m, const std::vector<Result>& results,
                       std::ostream& summary) {
  // Does any choice beat the default on both error and cost (CPU time), beyond the noise:
  // cost and error lower by more than 10 %, the cost also by more than kCostNoise (what
  // starting a process costs varies by that much: the head-on pair's short runs, 12-453
  // steps, took 0.21-0.33 CPU s), and for an ensemble measure the error lower by more than
  // half a reference spread (a 5-member ensemble tells no finer)?
  constexpr double kCostNoise = 0.15;  // [CPU s]
  for (const Result& d : results) {
    if (!d.is_default) continue;
    std::string by;
    for (const Result& r : results) {
      const bool better = r.error < 0.9 * d.error && (m.exact || d.error - r.error > 0.5);
      const bool cheaper = r.cost < 0.9 * d.cost && d.cost - r.cost > kCostNoise;
      if (&r != &d && better && cheaper) by += " [" + r.label + "]";
    }
    summary << p.name << " " << m.name << ": default error " << Cell(d.error) << ", "
            << Cell(d.cost) << " CPU s: "
            << (by.empty() ? "no choice beats it on both error and time" : "beaten on both by" + by)
            << "\n";
  }
}

// accuracy.csv's row of one result.
void WriteAccuracyRows(const std::vector<Result>& results, double mean, std::ostream& text) {
  for (const Result& r : results) {
    auto flag = [](bool b) { return std::string(b ? "true" : "false"); };
    text << csv::Line(
        {csv::Text(r.problem),  csv::Text(r.measure),       csv::Text(r.integrator),
         csv::Number(r.dt),     csv::Number(r.dt_fraction), csv::Text(r.inertia),
         csv::Text(r.elements), flag(r.contacts),           csv::Text(r.output_interval),
         csv::Number(r.value),  csv::Number(mean),          csv::Number(r.error),
         csv::Number(r.spread), csv::Number(r.wall),        csv::Number(r.cpu),
         csv::Integer(r.steps), csv::Integer(r.runs),       flag(r.is_default),
         flag(r.pareto),        csv::Text(r.label)});
  }
}

}  // namespace

std::vector<std::string> DescribeAccuracyStudy(const std::string& file, bool quick) {
  if (!fs::is_regular_file(file)) throw InputError("STUDY: value '" + file + "': no such file");
  const std::vector<Problem> problems = LoadStudy(file, quick);
  std::vector<std::string> lines;
  for (const Plan& plan : PlanStudy(file, problems)) {
    char line[512];
    std::snprintf(line, sizeof line,
                  "%s: %zu choice(s) x %zu measure(s), reference ensemble of %zu",
                  plan.p->name.c_str(), DescribePoints(plan.choices).size(),
                  plan.p->measures.size(), plan.p->seeds.size());
    lines.push_back(line);
  }
  return lines;
}

AccuracyResult RunAccuracyStudy(const std::string& file, const AccuracyOptions& options) {
  if (!fs::is_regular_file(file)) throw InputError("STUDY: value '" + file + "': no such file");
  if (options.rubble_exe.empty())
    throw InputError("rubble_exe: value '': the rubble executable to run the points is not set");
  const std::vector<Problem> problems = LoadStudy(file, options.quick);
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int jobs = options.jobs > 0 ? options.jobs : cores;
  const std::vector<Plan> plans = PlanStudy(file, problems);
  std::error_code ec;
  fs::create_directories(options.dir, ec);
  if (ec) {
    throw InputError("-o: value '" + options.dir + "': cannot create directory (" + ec.message() +
                     ")");
  }

  std::ostringstream text;  // accuracy.csv
  text << "problem,measure,integrator,dt,dt_fraction,inertia_scale,elements_per_member,contacts,"
          "output_interval,value,reference,error,spread,wall_s,cpu_s,steps,runs,is_default,pareto,"
          "choice\n";
  std::ostringstream summary;
  int exit_code = 0;
  for (const Plan& plan : plans) {
    const Problem& p = *plan.p;
    auto run = [&](const SweepSpec& spec, const std::string& sub) {
      const std::string dir = (fs::path(options.dir) / p.name / sub).string();
      const int lock = LockDirectory(dir);
      Outcome out;
      try {
        CheckManifest(spec, dir);
        RunOptions opt;
        opt.dir = dir;
        opt.rubble_exe = options.rubble_exe;
        opt.jobs = jobs;
        opt.progress = options.progress;
        opt.stop = options.stop;
        if (options.progress) options.progress("study: " + p.name + ": " + sub);
        out = RunChains(spec, opt);
        WriteTables(spec, dir, out.rows, {});
      } catch (...) {
        close(lock);
        throw;
      }
      close(lock);
      if (out.interrupted) exit_code = 1;
      std::sort(out.rows.begin(), out.rows.end(),
                [](const Json& x, const Json& y) { return x["id"] < y["id"]; });
      return std::make_pair(dir, out.rows);
    };
    const auto [choice_dir, choice_rows] = run(plan.choices, "choices");
    std::vector<Json> ref_rows;
    std::string ref_dir;
    if (!p.seeds.empty()) std::tie(ref_dir, ref_rows) = run(plan.reference, "reference");
    if (exit_code) break;

    for (const Measure& m : p.measures) {
      double mean = NAN, spread = NAN;
      if (!Reference(p, m, ref_rows, ref_dir, mean, spread, summary)) exit_code = 1;
      std::vector<Result> results;
      for (const std::vector<const Json*>& group : GroupByChoice(p, choice_rows))
        results.push_back(ChoiceResult(p, m, group, choice_dir, mean, spread));
      std::vector<Result*> ptrs;
      for (Result& r : results) ptrs.push_back(&r);
      MarkPareto(ptrs);
      SummariseDefaults(p, m, results, summary);
      WriteAccuracyRows(results, mean, text);
      if (options.plots)
        Chart(ptrs,
              p.name + ": " + m.name +
                  (m.exact ? " (relative error to the closed form)"
                           : " (|x - mean| / ensemble spread)"),
              (fs::path(options.dir) / (p.name + "_" + m.name + ".png")).string(), !m.exact,
              options.plots);
    }
  }
  AccuracyResult result;
  result.table = (fs::path(options.dir) / "accuracy.csv").string();
  std::ofstream f(result.table);
  f << text.str();
  if (!f) throw InputError("-o: value '" + options.dir + "': cannot write accuracy.csv");
  std::ofstream sf(fs::path(options.dir) / "summary.txt");
  sf << summary.str();
  result.summary = summary.str();
  result.exit_status = exit_code;
  return result;
}

}  // namespace rubble::studies
