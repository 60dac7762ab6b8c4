// Scene files (TOML): strict reading and validation. Reference: docs/scene-format.md.
#include "rubble/engine/scene_io.hpp"

// The instrumented build compiles toml++ header-only with its internal assertions off, as
// Debian's library is built (engine/CMakeLists.txt, docs/RELIABILITY.md 7).
#ifdef RUBBLE_TOML_NO_ASSERT
#define TOML_ASSERT(expr) static_cast<void>(0)
#endif
#include <toml++/toml.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <limits>
#include <map>
#include <span>
#include <sstream>
#include <string>
#include <tuple>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "rubble/engine/frame.hpp"

namespace rubble {
namespace {

// Rendered values longer than this are cut and end in "...".
constexpr std::size_t kMaxRenderedValue = 80;
// Sphere radius default as a fraction of the shortest connected element (diameter 90 %).
constexpr double kRadiusFraction = 0.45;
constexpr const char* kMissing = "(missing)";

// ---- Rendering TOML values on one line ---------------------------------------------------

void AppendEscaped(std::string& out, std::string_view s) {
  out += '"';
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      case '\r':
        out += "\\r";
        break;
      default:
        out += c;
    }
  }
  out += '"';
}

void AppendNode(std::string& out, const toml::node& node) {
  if (out.size() > kMaxRenderedValue) return;
  switch (node.type()) {
    case toml::node_type::string:
      AppendEscaped(out, node.as_string()->get());
      break;
    case toml::node_type::integer:
      out += std::to_string(node.as_integer()->get());
      break;
    case toml::node_type::floating_point: {
      // Keep floats recognisable as floats: 4.0 renders "4.0", not "4".
      const std::string x = FormatNumber(node.as_floating_point()->get());
      out += x;
      if (x.find_first_of(".eni") == std::string::npos) out += ".0";
      break;
    }
    case toml::node_type::boolean:
      out += node.as_boolean()->get() ? "true" : "false";
      break;
    case toml::node_type::date: {
      std::ostringstream os;
      os << *node.as_date();
      out += os.str();
      break;
    }
    case toml::node_type::time: {
      std::ostringstream os;
      os << *node.as_time();
      out += os.str();
      break;
    }
    case toml::node_type::date_time: {
      std::ostringstream os;
      os << *node.as_date_time();
      out += os.str();
      break;
    }
    case toml::node_type::array: {
      out += '[';
      bool first = true;
      for (const toml::node& item : *node.as_array()) {
        if (!first) out += ", ";
        first = false;
        AppendNode(out, item);
        if (out.size() > kMaxRenderedValue) return;
      }
      out += ']';
      break;
    }
    case toml::node_type::table: {
      out += '{';
      bool first = true;
      for (auto&& [key, value] : *node.as_table()) {
        out += first ? " " : ", ";
        first = false;
        out += key.str();
        out += " = ";
        AppendNode(out, value);
        if (out.size() > kMaxRenderedValue) return;
      }
      out += first ? "}" : " }";
      break;
    }
    default:
      out += "?";
  }
}

std::string Render(const toml::node& node) {
  std::string out;
  AppendNode(out, node);
  if (out.size() > kMaxRenderedValue) {
    out.resize(kMaxRenderedValue - 3);
    out += "...";
  }
  return out;
}

std::string Join(std::string_view path, std::string_view key) {
  std::string out(path);
  if (!out.empty()) out += '.';
  out += key;
  return out;
}

std::string Item(std::string_view path, std::size_t index) {
  return std::string(path) + "[" + std::to_string(index) + "]";
}

std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                        std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (same ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// "; did you mean 'X'?" when one of `candidates` is near `name` (the nearest), else "".
template <typename Names>
std::string NearMiss(std::string_view name, const Names& candidates) {
  std::string_view best;
  std::size_t best_distance = std::numeric_limits<std::size_t>::max();
  for (std::string_view candidate : candidates) {
    const std::size_t d = EditDistance(name, candidate);
    if (d < best_distance) {
      best_distance = d;
      best = candidate;
    }
  }
  if (best_distance > std::max<std::size_t>(2, best.size() / 3)) return "";
  return "; did you mean '" + std::string(best) + "'?";
}

// Allowed ranges of numbers. Every number must also be finite.
enum class Range {
  kAny,
  kPositive,     // > 0
  kNonNegative,  // >= 0
  kUnit,         // (0, 1]
  kRatio,        // [0, 1)
  kFraction,     // [0, 1]
};

const char* Violation(Range range, double x) {
  switch (range) {
    case Range::kAny:
      return nullptr;
    case Range::kPositive:
      return x > 0.0 ? nullptr : "must be > 0";
    case Range::kNonNegative:
      return x >= 0.0 ? nullptr : "must be >= 0";
    case Range::kUnit:
      return x > 0.0 && x <= 1.0 ? nullptr : "must be in (0, 1]";
    case Range::kRatio:
      return x >= 0.0 && x < 1.0 ? nullptr : "must be in [0, 1)";
    case Range::kFraction:
      return x >= 0.0 && x <= 1.0 ? nullptr : "must be in [0, 1]";
  }
  return nullptr;
}

// The names of E's values as the reader's message of a name it does not know: `expected "x" or
// "y"`, `expected "x", "y" or "z"`.
template <NamedEnum E>
std::string ExpectedNames() {
  const auto& names = EnumNames<E>::names;
  std::string what = "expected ";
  for (std::size_t k = 0; k < std::size(names); ++k) {
    if (k > 0) what += k + 1 < std::size(names) ? ", " : " or ";
    what.append("\"").append(names[k]).append("\"");
  }
  return what;
}

// ---- Typed, strict access to the document ----------------------------------------------

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  const std::string& file() const { return file_; }

  [[noreturn]] void Fail(std::string_view key, std::string_view value,
                         std::string_view what) const {
    throw InputError(InputErrorMessage(file_, key, value, what));
  }
  [[noreturn]] void Fail(std::string_view key, const toml::node& value,
                         std::string_view what) const {
    Fail(key, Render(value), what);
  }

  // Every key of `table` must be one of `allowed`.
  void CheckKeys(const toml::table& table, std::string_view path,
                 std::initializer_list<std::string_view> allowed) const {
    CheckKeys(table, path, std::span<const std::string_view>(allowed.begin(), allowed.size()));
  }
  void CheckKeys(const toml::table& table, std::string_view path,
                 std::span<const std::string_view> allowed) const {
    for (auto&& [key, value] : table) {
      const std::string_view name = key.str();
      if (std::find(allowed.begin(), allowed.end(), name) != allowed.end()) continue;
      std::string what = "unknown key" + NearMiss(name, allowed);
      what += " (allowed here:";
      bool first = true;
      for (std::string_view candidate : allowed) {
        what += first ? " " : ", ";
        first = false;
        what += candidate;
      }
      what += ")";
      Fail(Join(path, name), value, what);
    }
  }

  std::optional<double> Number(const toml::table& t, std::string_view path, std::string_view key,
                               Range range) const {
    const toml::node* node = t.get(key);
    if (!node) return std::nullopt;
    const std::string full = Join(path, key);
    double x = 0.0;
    if (const auto* i = node->as_integer()) {
      x = static_cast<double>(i->get());
    } else if (const auto* f = node->as_floating_point()) {
      x = f->get();
    } else {
      Fail(full, *node, std::string("expected a number, got ") + TypeName(*node));
    }
    if (!std::isfinite(x)) Fail(full, *node, "must be finite");
    if (const char* what = Violation(range, x)) Fail(full, *node, what);
    return x;
  }

  double RequiredNumber(const toml::table& t, std::string_view path, std::string_view key,
                        Range range) const {
    const auto x = Number(t, path, key, range);
    if (!x) Fail(Join(path, key), kMissing, "missing required key");
    return *x;
  }

  void ReadNumber(const toml::table& t, std::string_view path, std::string_view key, Range range,
                  double& target) const {
    if (const auto x = Number(t, path, key, range)) target = *x;
  }

  // The first violation of an options struct read from the table `t` at `path` (its
  // FirstViolation, the one owner of the ranges): the message names the value as written, or
  // the struct's value where the key was not written.
  void Refuse(const toml::table& t, std::string_view path,
              const std::optional<OptionViolation>& v) const {
    if (!v) return;
    if (const toml::node* n = t.at_path(v->key).node()) Fail(Join(path, v->key), *n, v->what);
    Fail(Join(path, v->key), v->value, v->what);
  }

  // The value of an enum by its name (EnumNames); the names expected (ExpectedNames) otherwise.
  template <NamedEnum E>
  std::optional<E> Enum(const toml::table& t, std::string_view path, std::string_view key) const {
    const auto name = String(t, path, key);
    if (!name) return std::nullopt;
    const auto value = ParseName<E>(*name);
    if (!value) Fail(Join(path, key), *t.get(key), ExpectedNames<E>());
    return value;
  }

  std::optional<std::int64_t> Integer(const toml::table& t, std::string_view path,
                                      std::string_view key) const {
    const toml::node* node = t.get(key);
    if (!node) return std::nullopt;
    return IntegerValue(*node, Join(path, key));
  }

  std::int64_t IntegerValue(const toml::node& node, const std::string& key) const {
    const auto* i = node.as_integer();
    if (!i) Fail(key, node, std::string("expected an integer, got ") + TypeName(node));
    return i->get();
  }

  int IntValue(const toml::node& node, const std::string& key) const {
    const std::int64_t v = IntegerValue(node, key);
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
      Fail(key, node, "integer out of range");
    }
    return static_cast<int>(v);
  }

  std::optional<bool> Bool(const toml::table& t, std::string_view path,
                           std::string_view key) const {
    const toml::node* node = t.get(key);
    if (!node) return std::nullopt;
    const auto* b = node->as_boolean();
    if (!b)
      Fail(Join(path, key), *node, std::string("expected true or false, got ") + TypeName(*node));
    return b->get();
  }

  std::optional<std::string> String(const toml::table& t, std::string_view path,
                                    std::string_view key) const {
    const toml::node* node = t.get(key);
    if (!node) return std::nullopt;
    const auto* s = node->as_string();
    if (!s) Fail(Join(path, key), *node, std::string("expected a string, got ") + TypeName(*node));
    return s->get();
  }

  std::string RequiredString(const toml::table& t, std::string_view path,
                             std::string_view key) const {
    auto s = String(t, path, key);
    if (!s) Fail(Join(path, key), kMissing, "missing required key");
    if (s->empty()) Fail(Join(path, key), "\"\"", "must not be empty");
    return *s;
  }

  // An array of three finite numbers.
  std::optional<Vec3> Vector(const toml::table& t, std::string_view path,
                             std::string_view key) const {
    const toml::node* node = t.get(key);
    if (!node) return std::nullopt;
    const std::string full = Join(path, key);
    const auto* array = node->as_array();
    if (!array || array->size() != 3) {
      Fail(full, *node, "expected an array of 3 numbers [x, y, z]");
    }
    Vec3 v;
    for (int k = 0; k < 3; ++k) {
      const toml::node& item = *array->get(static_cast<std::size_t>(k));
      if (const auto* i = item.as_integer()) {
        v[k] = static_cast<double>(i->get());
      } else if (const auto* f = item.as_floating_point()) {
        v[k] = f->get();
      } else {
        Fail(full, *node, "expected an array of 3 numbers [x, y, z]");
      }
      if (!std::isfinite(v[k])) Fail(full, *node, "every component must be finite");
    }
    return v;
  }

  // A sub-table (a [table] or an inline table); nullptr when absent.
  const toml::table* Table(const toml::table& t, std::string_view path,
                           std::string_view key) const {
    const toml::node* node = t.get(key);
    if (!node) return nullptr;
    const auto* table = node->as_table();
    if (!table) {
      Fail(Join(path, key), *node,
           "expected a table [" + Join(path, key) + "], got " + TypeName(*node));
    }
    return table;
  }

  // An array of tables [[key]]; nullptr when absent.
  const toml::array* TableArray(const toml::table& t, std::string_view key) const {
    const toml::node* node = t.get(key);
    if (!node) return nullptr;
    const auto* array = node->as_array();
    if (!array || !array->is_array_of_tables()) {
      if (array && array->empty()) return array;
      Fail(key, *node, "expected an array of tables [[" + std::string(key) + "]]");
    }
    return array;
  }

  static const char* TypeName(const toml::node& node) {
    switch (node.type()) {
      case toml::node_type::string:
        return "a string";
      case toml::node_type::integer:
        return "an integer";
      case toml::node_type::floating_point:
        return "a float";
      case toml::node_type::boolean:
        return "a boolean";
      case toml::node_type::array:
        return "an array";
      case toml::node_type::table:
        return "a table";
      default:
        return "a date or time";
    }
  }

 private:
  std::string file_;
};

// ---- Sections of the document ----------------------------------------------------------

SimulationOptions ReadSimulation(const Reader& r, const toml::table& root) {
  const toml::table* t = r.Table(root, "", "simulation");
  if (!t) r.Fail("simulation", kMissing, "missing required table [simulation]");
  const std::string path = "simulation";
  r.CheckKeys(*t, path,
              {"t_end", "dt", "dt_safety", "integrator", "output_interval", "gravity",
               "global_damping", "inertia_scale", "energy_tolerance", "orient_loose_spheres"});
  SimulationOptions s;
  // The ranges: SimulationOptions::FirstViolation, below.
  s.t_end = r.RequiredNumber(*t, path, "t_end", Range::kAny);
  s.dt = r.Number(*t, path, "dt", Range::kAny);
  if (const auto f = r.Number(*t, path, "dt_safety", Range::kAny)) {
    // The file's rule: 0 in the struct is "not given" (the integrator's default).
    if (*f == 0.0) r.Fail(Join(path, "dt_safety"), *t->get("dt_safety"), "must be > 0");
    s.dt_safety = *f;
  }
  if (const auto kind = r.Enum<IntegratorKind>(*t, path, "integrator")) s.integrator = *kind;
  r.ReadNumber(*t, path, "output_interval", Range::kAny, s.output_interval);
  if (const auto g = r.Vector(*t, path, "gravity")) s.gravity = *g;
  r.ReadNumber(*t, path, "global_damping", Range::kAny, s.global_damping);
  r.ReadNumber(*t, path, "energy_tolerance", Range::kAny, s.energy_tolerance);
  if (const toml::node* v = t->get("inertia_scale"); v && v->is_string()) {
    if (v->as_string()->get() != "auto") {
      r.Fail(Join(path, "inertia_scale"), *v, "expected a number >= 1 or \"auto\"");
    }
    s.inertia_scale_auto = true;
  } else {
    r.ReadNumber(*t, path, "inertia_scale", Range::kAny, s.inertia_scale);
  }
  if (const auto b = r.Bool(*t, path, "orient_loose_spheres")) s.orient_loose_spheres = *b;
  r.Refuse(*t, path, s.FirstViolation());
  return s;
}

PlasticityOptions ReadPlasticity(const Reader& r, const toml::table& t,
                                 const std::optional<FrameParams>& frame) {
  const std::string path = "plasticity";
  r.CheckKeys(t, path, {"beta", "psi", "failure", "failure_rotation", "rotation_threshold"});
  PlasticityOptions p;
  p.enabled = true;
  if (frame) p.beta = frame->beta;
  const std::optional<double> beta = r.Number(t, path, "beta", Range::kAny);
  if (beta) p.beta = *beta;
  r.ReadNumber(t, path, "psi", Range::kAny, p.psi);
  r.Refuse(t, path, p.FirstViolation());  // the ranges
  // Two tables' rule: the plastic capacity is given once.
  if (beta && frame && frame->beta != *beta) {
    r.Fail(Join(path, "beta"), *t.get("beta"),
           "differs from [frame] beta = " + FormatNumber(frame->beta) + "; give it once");
  }
  if (const auto f = r.Bool(t, path, "failure")) p.failure = *f;
  if (const auto name = r.String(t, path, "failure_rotation")) {
    if (*name != "max" && *name != "resultant") {
      r.Fail(Join(path, "failure_rotation"), *t.get("failure_rotation"),
             "expected \"max\" or \"resultant\"");
    }
    p.rotation_resultant = *name == "resultant";
  }
  if (const auto name = r.String(t, path, "rotation_threshold")) {
    if (*name != "exact" && *name != "table") {
      r.Fail(Join(path, "rotation_threshold"), *t.get("rotation_threshold"),
             "expected \"exact\" or \"table\"");
    }
    p.rotation_threshold = *name == "table" ? RotationThreshold::kTable : RotationThreshold::kExact;
  }
  return p;
}

// A named column-removal scenario of the US alternate-path guidelines (GSA 2016,
// UFC 4-023-03), resolved on the frame's nx x ny bays (docs/scene-format.md, "Removal
// scenarios"). The long side is the x side (the y = 0 facade) when nx >= ny, else the y side
// (the x = 0 facade); the short side is the other one. A side of n bays has its middle column
// at index n / 2 (integer division: the middle for even n, the one just before the middle for
// odd n); a side of 1 bay has no column other than its two corners.
//   corner            (0, 0)
//   long-side-middle  (nx / 2, 0) when nx >= ny, else (0, ny / 2)
//   short-side-middle (0, ny / 2) when nx >= ny, else (nx / 2, 0)
//   interior          (nx / 2, ny / 2): of the interior columns (1 <= i <= nx - 1,
//                     1 <= j <= ny - 1) the one nearest the plan centre (nx L / 2, ny L / 2),
//                     ties to the smaller index; needs nx >= 2 and ny >= 2
// by bay index, on an irregular frame too. Above a setback, nx x ny are the storey's block of
// bays and the indices count from its first column lines (i0, j0).
// The storey (1 = ground storey) must be in [1, storeys]. `refusal` says why a name cannot be
// resolved (empty when it was).
struct RemovalScenario {
  ColumnRef column;
  std::string refusal;
};

RemovalScenario ResolveRemovalScenario(const FrameParams& f, std::string_view name, int storey) {
  static constexpr std::string_view kNames[] = {"corner", "long-side-middle", "short-side-middle",
                                                "interior"};
  RemovalScenario out;
  if (std::find(std::begin(kNames), std::end(kNames), name) == std::end(kNames)) {
    out.refusal = "unknown removal scenario" + NearMiss(name, kNames) +
                  " (expected \"corner\", \"long-side-middle\", \"short-side-middle\" or "
                  "\"interior\")";
    return out;
  }
  if (storey < 1 || storey > f.storeys) {
    out.refusal = "storey " + std::to_string(storey) +
                  " outside the frame (1 <= storey <= " + std::to_string(f.storeys) + ")";
    return out;
  }
  const FrameBlock b = ComputeFrameGeometry(f).block[static_cast<std::size_t>(storey) - 1];
  const int nx = b.i1 - b.i0, ny = b.j1 - b.j0, i0 = b.i0, j0 = b.j0;
  const bool x_long = nx >= ny;
  const auto side = [&](bool along_x, const char* which) {
    const int n = along_x ? nx : ny;
    if (n < 2) {
      out.refusal = std::string(which) + " side (" + (along_x ? "x" : "y") + ", " +
                    std::to_string(n) + " bay) has no column other than its corners";
      return;
    }
    out.column = along_x ? ColumnRef{i0 + nx / 2, j0, storey} : ColumnRef{i0, j0 + ny / 2, storey};
  };
  if (name == "corner") {
    out.column = ColumnRef{i0, j0, storey};
  } else if (name == "long-side-middle") {
    side(x_long, "the long");
  } else if (name == "short-side-middle") {
    side(!x_long, "the short");
  } else if (nx < 2 || ny < 2) {
    out.refusal = "no interior column on a frame of " + std::to_string(nx) + " x " +
                  std::to_string(ny) + " bays (needs 2 or more in x and y)";
  } else {
    out.column = ColumnRef{i0 + nx / 2, j0 + ny / 2, storey};
  }
  return out;
}

// A column of `remove` or of a group's `columns`: [i, j, storey], a scenario name ("corner",
// the ground storey) or { scenario = "corner", storey = 2 }, inside the frame.
ColumnRef ReadColumnItem(const Reader& r, const toml::node& item, const std::string& ikey,
                         const FrameParams& frame) {
  ColumnRef c;
  if (const auto* triple = item.as_array()) {
    if (triple->size() != 3) r.Fail(ikey, item, "expected [i, j, storey]");
    c = ColumnRef{r.IntValue(*triple->get(0), ikey), r.IntValue(*triple->get(1), ikey),
                  r.IntValue(*triple->get(2), ikey)};
  } else if (item.is_string() || item.is_table()) {
    std::string name;
    int storey = 1;
    if (const auto* s = item.as_string()) {
      name = s->get();
    } else {
      const toml::table& spec = *item.as_table();
      r.CheckKeys(spec, ikey, {"scenario", "storey"});
      name = r.RequiredString(spec, ikey, "scenario");
      if (const toml::node* n = spec.get("storey")) storey = r.IntValue(*n, Join(ikey, "storey"));
    }
    const RemovalScenario resolved = ResolveRemovalScenario(frame, name, storey);
    if (!resolved.refusal.empty()) r.Fail(ikey, item, resolved.refusal);
    c = resolved.column;
  } else {
    r.Fail(ikey, item,
           "expected [i, j, storey], a scenario name (\"corner\", \"long-side-middle\", "
           "\"short-side-middle\", \"interior\") or { scenario = NAME, storey = S }");
  }
  if (c.i < 0 || c.i > frame.cells_x || c.j < 0 || c.j > frame.cells_y || c.storey < 1 ||
      c.storey > frame.storeys) {
    r.Fail(ikey, item,
           "outside the frame (0 <= i <= " + std::to_string(frame.cells_x) +
               ", 0 <= j <= " + std::to_string(frame.cells_y) +
               ", 1 <= storey <= " + std::to_string(frame.storeys) + ")");
  }
  const FrameBlock b = ComputeFrameGeometry(frame).block[static_cast<std::size_t>(c.storey) - 1];
  if (c.i < b.i0 || c.i > b.i1 || c.j < b.j0 || c.j > b.j1) {
    r.Fail(ikey, item,
           "no column there: storey " + std::to_string(c.storey) + " is set back to column lines " +
               std::to_string(b.i0) + " <= i <= " + std::to_string(b.i1) + ", " +
               std::to_string(b.j0) + " <= j <= " + std::to_string(b.j1));
  }
  return c;
}

// A beam span { axis = "x" | "y", i, j, storey } or a slab panel { i, j, storey } of a group,
// inside the frame (a span along x ends at column line i + 1, one along y at j + 1).
template <typename Ref>
Ref ReadFloorItem(const Reader& r, const toml::node& item, const std::string& ikey,
                  const FrameParams& frame) {
  constexpr bool kBeam = std::is_same_v<Ref, BeamRef>;
  const auto* spec = item.as_table();
  if (!spec) {
    r.Fail(ikey, item,
           kBeam ? "expected { axis = \"x\" or \"y\", i = I, j = J, storey = S }"
                 : "expected { i = I, j = J, storey = S }");
  }
  if constexpr (kBeam) {
    r.CheckKeys(*spec, ikey, {"axis", "i", "j", "storey"});
  } else {
    r.CheckKeys(*spec, ikey, {"i", "j", "storey"});
  }
  Ref ref;
  int ni = frame.cells_x, nj = frame.cells_y;
  if constexpr (kBeam) {
    const std::string axis = r.RequiredString(*spec, ikey, "axis");
    if (axis != "x" && axis != "y")
      r.Fail(Join(ikey, "axis"), *spec->get("axis"), "expected \"x\" or \"y\"");
    ref.axis = axis == "x" ? BeamRef::Axis::kX : BeamRef::Axis::kY;
    (axis == "x" ? nj : ni) += 1;
  }
  for (const auto& [key, target] :
       {std::pair<const char*, int*>{"i", &ref.i}, {"j", &ref.j}, {"storey", &ref.storey}}) {
    const toml::node* n = spec->get(key);
    if (!n) r.Fail(Join(ikey, key), kMissing, "missing required key");
    *target = r.IntValue(*n, Join(ikey, key));
  }
  if (ref.i < 0 || ref.i >= ni || ref.j < 0 || ref.j >= nj || ref.storey < 1 ||
      ref.storey > frame.storeys) {
    r.Fail(ikey, item,
           "outside the frame (0 <= i <= " + std::to_string(ni - 1) + ", 0 <= j <= " +
               std::to_string(nj - 1) + ", 1 <= storey <= " + std::to_string(frame.storeys) + ")");
  }
  // Above a setback: inside the storey's block (a span along x ends at i + 1 <= i1, ...).
  const FrameBlock b = ComputeFrameGeometry(frame).block[static_cast<std::size_t>(ref.storey) - 1];
  int i1 = b.i1 - 1, j1 = b.j1 - 1;
  if constexpr (kBeam) (ref.axis == BeamRef::Axis::kX ? j1 : i1) += 1;
  if (ref.i < b.i0 || ref.i > i1 || ref.j < b.j0 || ref.j > j1) {
    r.Fail(ikey, item,
           std::string(kBeam ? "no beam span there" : "no slab panel there") + ": storey " +
               std::to_string(ref.storey) + " is set back to " + std::to_string(b.i0) +
               " <= i <= " + std::to_string(i1) + ", " + std::to_string(b.j0) +
               " <= j <= " + std::to_string(j1));
  }
  return ref;
}

// [[protocol.sequence]]: removal groups by strictly increasing time, each with at least one
// item, each item matching at least one element and no element in two items (of any group).
std::vector<RemovalGroup> ReadSequence(const Reader& r, const toml::node& node,
                                       const Scene& scene) {
  const std::string key = "protocol.sequence";
  const auto* list = node.as_array();
  if (!list || list->empty() || !list->is_array_of_tables()) {
    r.Fail(key, node,
           "expected one or more [[protocol.sequence]] tables (time = T and columns, beams, "
           "slabs, elements or tags)");
  }
  const std::optional<FrameParams>& frame = scene.frame;
  std::vector<RemovalGroup> groups;
  std::unordered_map<int, std::string> removed_by;  // element -> the item that removes it
  for (std::size_t k = 0; k < list->size(); ++k) {
    const toml::table& t = *list->get(k)->as_table();
    const std::string gkey = Item(key, k);
    r.CheckKeys(t, gkey, {"time", "columns", "beams", "slabs", "elements", "tags"});
    RemovalGroup g;
    // The time's range and order, the owner's rule, before the group's items.
    g.time = r.RequiredNumber(t, gkey, "time", Range::kAny);
    if (const auto v = ProtocolOptions::SequenceTimeViolation(groups, g.time)) {
      r.Fail(Join("protocol", v->key), *t.get("time"), v->what);
    }
    // The list `name` of the group: an array, of frame items only in a [frame] scene.
    const auto items = [&](const char* name, bool frame_only) -> const toml::array* {
      const toml::node* n = t.get(name);
      if (!n) return nullptr;
      const auto* a = n->as_array();
      if (!a) {
        r.Fail(Join(gkey, name), *n,
               std::string("expected an array, e.g. ") + name + " = [" + Render(*n) + "]");
      }
      if (frame_only && !frame) {
        r.Fail(Join(gkey, name), *n,
               std::string(name) + " need a [frame] scene (explicit scenes: elements or tags)");
      }
      return a;
    };
    if (const toml::array* a = items("columns", true)) {
      for (std::size_t m = 0; m < a->size(); ++m) {
        g.columns.push_back(ReadColumnItem(r, *a->get(m), Item(Join(gkey, "columns"), m), *frame));
      }
    }
    if (const toml::array* a = items("beams", true)) {
      for (std::size_t m = 0; m < a->size(); ++m) {
        g.beams.push_back(
            ReadFloorItem<BeamRef>(r, *a->get(m), Item(Join(gkey, "beams"), m), *frame));
      }
    }
    if (const toml::array* a = items("slabs", true)) {
      for (std::size_t m = 0; m < a->size(); ++m) {
        g.slabs.push_back(
            ReadFloorItem<PanelRef>(r, *a->get(m), Item(Join(gkey, "slabs"), m), *frame));
      }
    }
    if (const toml::array* a = items("elements", false)) {
      for (std::size_t m = 0; m < a->size(); ++m) {
        const std::string ikey = Item(Join(gkey, "elements"), m);
        const std::int64_t e = r.IntegerValue(*a->get(m), ikey);
        if (e < 0 || e >= static_cast<std::int64_t>(scene.elements.size())) {
          r.Fail(ikey, *a->get(m),
                 "no such element (the scene has " + std::to_string(scene.elements.size()) +
                     ", indices 0 to " + std::to_string(scene.elements.size()) +
                     " - 1 in the order of [[element]])");
        }
        g.elements.push_back(e);
      }
    }
    if (const toml::array* a = items("tags", false)) {
      for (std::size_t m = 0; m < a->size(); ++m) {
        const std::string ikey = Item(Join(gkey, "tags"), m);
        const auto* s = a->get(m)->as_string();
        if (!s || s->get().empty()) r.Fail(ikey, *a->get(m), "expected a tag name (a string)");
        g.tags.push_back(s->get());
      }
    }
    if (g.columns.empty() && g.beams.empty() && g.slabs.empty() && g.elements.empty() &&
        g.tags.empty()) {
      r.Fail(gkey, t, "removes nothing: give columns, beams, slabs, elements or tags");
    }
    ForEachRemovalItem(
        scene, g, [&](std::string_view name, std::size_t m, const std::vector<int>& found) {
          const std::string ikey = Item(Join(gkey, name), m);
          const toml::node& value = *t.get(name)->as_array()->get(m);
          if (found.empty()) {
            r.Fail(ikey, value,
                   name == "tags" ? (frame ? "no element has this tag (a [frame] scene has "
                                             "no tags)"
                                           : "no [[element]] has this tag")
                                  : "no element there");
          }
          for (int e : found) {
            const auto [it, first] = removed_by.emplace(e, ikey);
            if (!first) {
              r.Fail(ikey, value,
                     "element " + std::to_string(e) + " is also removed by " + it->second +
                         " (each element in one group, once)");
            }
          }
        });
    groups.push_back(std::move(g));
  }
  return groups;
}

ProtocolOptions ReadProtocol(const Reader& r, const toml::table& t, const Scene& scene) {
  const std::string path = "protocol";
  const std::optional<FrameParams>& frame = scene.frame;
  r.CheckKeys(t, path,
              {"equilibrate", "equilibrium", "relax_damping", "relax_t_max", "rest_kinetic_energy",
               "rest_duration", "remove", "removal_delay", "sequence", "stop_at_rest",
               "rest_relative", "perturbation", "seed", "static_fallback", "stop_at_equilibrium",
               "stop_at_failure", "quiet_duration", "quiet_margin", "static_stop_at_yield"});
  ProtocolOptions p;
  p.enabled = true;
  if (const auto b = r.Bool(t, path, "equilibrate")) p.equilibrate = *b;
  if (const auto method = r.Enum<EquilibriumMethod>(t, path, "equilibrium")) {
    p.equilibrium = *method;
  }
  // The ranges: ProtocolOptions::FirstViolation (the sequence's times: ReadSequence).
  r.ReadNumber(t, path, "relax_damping", Range::kAny, p.relax_damping);
  r.ReadNumber(t, path, "relax_t_max", Range::kAny, p.relax_t_max);
  r.ReadNumber(t, path, "rest_kinetic_energy", Range::kAny, p.rest_kinetic_energy);
  r.ReadNumber(t, path, "rest_duration", Range::kAny, p.rest_duration);
  r.ReadNumber(t, path, "rest_relative", Range::kAny, p.rest_relative);
  r.ReadNumber(t, path, "quiet_duration", Range::kAny, p.quiet_duration);
  r.ReadNumber(t, path, "quiet_margin", Range::kAny, p.quiet_margin);
  r.ReadNumber(t, path, "perturbation", Range::kAny, p.perturbation);
  if (const auto seed = r.Integer(t, path, "seed")) p.seed = *seed;
  r.ReadNumber(t, path, "removal_delay", Range::kAny, p.removal_delay);
  r.Refuse(t, path, p.FirstViolation());
  if (const auto b = r.Bool(t, path, "stop_at_rest")) p.stop_at_rest = *b;
  if (const auto b = r.Bool(t, path, "static_fallback")) p.static_fallback = *b;
  if (const auto b = r.Bool(t, path, "static_stop_at_yield")) p.static_stop_at_yield = *b;
  if (const auto b = r.Bool(t, path, "stop_at_equilibrium")) p.stop_at_equilibrium = *b;
  if (const auto b = r.Bool(t, path, "stop_at_failure")) p.stop_at_failure = *b;
  if (const toml::node* sequence = t.get("sequence")) {
    for (const char* single : {"remove", "removal_delay"}) {
      if (const toml::node* n = t.get(single)) {
        r.Fail(Join(path, single), *n,
               "[[protocol.sequence]] replaces remove and removal_delay: give one or the other");
      }
    }
    p.sequence = ReadSequence(r, *sequence, scene);  // checks each group's time
  } else if (const toml::node* node = t.get("remove")) {
    const std::string key = Join(path, "remove");
    const auto* list = node->as_array();
    if (!list && node->is_string()) {
      r.Fail(key, *node, "expected an array, e.g. remove = [" + Render(*node) + "]");
    }
    if (!list) {
      r.Fail(key, *node, "expected an array of [i, j, storey] triples or scenario names");
    }
    if (!frame) {
      r.Fail(key, *node, "column removal (by [i, j, storey] or scenario) needs a [frame] scene");
    }
    for (std::size_t k = 0; k < list->size(); ++k) {
      const toml::node& item = *list->get(k);
      const std::string ikey = Item(key, k);
      const ColumnRef c = ReadColumnItem(r, item, ikey, *frame);
      for (std::size_t m = 0; m < p.remove.size(); ++m) {
        const ColumnRef& o = p.remove[m];
        if (o.i == c.i && o.j == c.j && o.storey == c.storey) {
          r.Fail(ikey, item,
                 "the same column as " + Item(key, m) + " ([" + std::to_string(c.i) + ", " +
                     std::to_string(c.j) + ", " + std::to_string(c.storey) + "])");
        }
      }
      p.remove.push_back(c);
    }
  } else if (frame) {
    p.remove.push_back(ColumnRef{frame->cells_x / 2, 0, 1});  // the paper's scenario
  }
  return p;
}

// [contact]: on when the table is present (unless enabled = false) or, without the table,
// when the scene has loose spheres (nodes without elements); off otherwise.
ContactOptions ReadContact(const Reader& r, const toml::table* t, const Scene& scene) {
  ContactOptions c;
  std::vector<bool> connected(scene.nodes.size(), false);
  for (const ElementRecord& e : scene.elements) connected[e.n0] = connected[e.n1] = true;
  c.enabled =
      t != nullptr || std::find(connected.begin(), connected.end(), false) != connected.end();
  if (!t) return c;
  const std::string path = "contact";
  // The keys, their members and ranges: kContactKeys (scene.hpp), read unchecked here.
  std::vector<std::string> names;
  ForEachContactKey(
      c, [&names](const std::string& key, OptionRule, auto&...) { names.push_back(key); });
  const std::vector<std::string_view> allowed(names.begin(), names.end());
  r.CheckKeys(*t, path, allowed);
  ForEachContactKey(c, [&](const std::string& key, OptionRule, auto& value, auto&... others) {
    using T = std::remove_reference_t<decltype(value)>;
    std::optional<T> x;
    if constexpr (std::is_same_v<T, bool>) {
      x = r.Bool(*t, path, key);
    } else if constexpr (std::is_same_v<T, double>) {
      x = r.Number(*t, path, key, Range::kAny);
    } else {
      x = r.Enum<T>(*t, path, key);
    }
    if (x) {
      value = *x;
      ((others = *x), ...);
    }
  });
  r.Refuse(*t, path, c.FirstViolation());  // the ranges: ContactOptions owns them
  // Two tables' rule, the reader's: a sleeping sphere is frozen by zero inverse masses, which
  // Verlet's kicks and drift honour exactly; Gear's history of higher derivatives would move it on.
  if (c.sleep_velocity > 0.0 && scene.simulation.integrator != IntegratorKind::kVerlet) {
    r.Fail(Join(path, "sleep_velocity"), *t->get("sleep_velocity"),
           "sleeping needs simulation.integrator = \"verlet\"");
  }
  return c;
}

// Material fields (all but the name), each optional over the defaults already in `m`.
// [scatter]: per-element random strengths (scatter.hpp). Read after [protocol]: its seed is
// the default.
ScatterOptions ReadScatter(const Reader& r, const toml::table& t, const Scene& scene) {
  const std::string path = "scatter";
  r.CheckKeys(t, path, {"seed", "distribution", "f_y", "f_c", "eps_us", "correlation_length"});
  ScatterOptions o;
  o.enabled = true;
  o.seed = scene.protocol.seed;
  if (const auto seed = r.Integer(t, path, "seed")) o.seed = *seed;
  if (const auto name = r.String(t, path, "distribution")) {
    if (*name != "lognormal" && *name != "normal") {
      r.Fail(Join(path, "distribution"), *t.get("distribution"),
             "expected \"lognormal\" or \"normal\"");
    }
    o.distribution =
        *name == "normal" ? ScatterDistribution::kNormal : ScatterDistribution::kLognormal;
  }
  r.ReadNumber(t, path, "f_y", Range::kAny, o.cv_f_y);
  r.ReadNumber(t, path, "f_c", Range::kAny, o.cv_f_c);
  r.ReadNumber(t, path, "eps_us", Range::kAny, o.cv_eps_us);
  r.ReadNumber(t, path, "correlation_length", Range::kAny, o.correlation_length);
  r.Refuse(t, path, o.FirstViolation());  // the ranges and the correlated field's distribution
  // Rules that need the structure and [plasticity], the reader's.
  if (o.correlation_length > 0) {
    // The field's lattice (spacing correlation_length / 2) indexed from the world origin: its
    // indices must stay integers far from overflow.
    double extent = 0;
    for (const NodeRecord& n : scene.nodes) extent = std::max(extent, n.x.cwiseAbs().maxCoeff());
    if (!(extent / o.correlation_length < 1e12)) {
      r.Fail(Join(path, "correlation_length"), *t.get("correlation_length"),
             "must be 0 or at least 1e-12 of the structure's distance from the origin (" +
                 FormatNumber(extent) + " m)");
    }
  }
  if (!scene.plasticity.enabled) {
    r.Fail(path, t, "the scattered strengths act through the plastic law: add [plasticity]");
  }
  return o;
}

void ReadMaterialFields(const Reader& r, const toml::table& t, std::string_view path, Material& m) {
  r.ReadNumber(t, path, "E", Range::kPositive, m.E);
  r.ReadNumber(t, path, "G", Range::kPositive, m.G);
  r.ReadNumber(t, path, "density", Range::kPositive, m.density);
  r.ReadNumber(t, path, "gamma_L", Range::kNonNegative, m.gamma_L);
  r.ReadNumber(t, path, "gamma_T", Range::kNonNegative, m.gamma_T);
  r.ReadNumber(t, path, "gamma_B", Range::kNonNegative, m.gamma_B);
  r.ReadNumber(t, path, "f_c", Range::kPositive, m.f_c);
  r.ReadNumber(t, path, "eps_uc", Range::kPositive, m.eps_uc);
  r.ReadNumber(t, path, "E_s", Range::kPositive, m.E_s);
  r.ReadNumber(t, path, "f_y", Range::kPositive, m.f_y);
  r.ReadNumber(t, path, "eps_us", Range::kPositive, m.eps_us);
}

#define RUBBLE_MATERIAL_KEYS \
  "E", "G", "density", "gamma_L", "gamma_T", "gamma_B", "f_c", "eps_uc", "E_s", "f_y", "eps_us"

FrameParams ReadFrame(const Reader& r, const toml::table& t) {
  const std::string path = "frame";
  r.CheckKeys(t, path, {"cells",     "L",        "H",      "bays_x",   "bays_y",   "storeys",
                        "setback",   "alpha",    "beta",   "lambda_c", "lambda_b", "lambda_s",
                        "delta_c",   "delta_b",  "rho_c",  "rho_b",    "rho_s",    "dead_load",
                        "live_load", "n_column", "n_beam", "concrete", "slab_mass"});
  FrameParams p;
  if (const toml::node* cells = t.get("cells")) {
    const auto* array = cells->as_array();
    if (!array || array->size() != 3) {
      r.Fail("frame.cells", *cells, "expected an array of 3 integers [nx, ny, nz]");
    }
    int n[3];
    for (int k = 0; k < 3; ++k) {
      const toml::node& item = *array->get(static_cast<std::size_t>(k));
      if (!item.is_integer()) {
        r.Fail("frame.cells", *cells, "expected an array of 3 integers [nx, ny, nz]");
      }
      n[k] = r.IntValue(item, "frame.cells");
      if (n[k] < 1) r.Fail("frame.cells", *cells, "every cell count must be >= 1");
    }
    p.cells_x = n[0];
    p.cells_y = n[1];
    p.storeys = n[2];
  }
  // Irregular frames: a list of widths (heights) replaces the axis' cell count and L (H).
  const struct {
    const char* key;
    std::vector<double>& list;
    int& count;
    int cells_index;
  } lists[] = {{"bays_x", p.bays_x, p.cells_x, 0},
               {"bays_y", p.bays_y, p.cells_y, 1},
               {"storeys", p.storey_heights, p.storeys, 2}};
  for (const auto& l : lists) {
    const toml::node* node = t.get(l.key);
    if (!node) continue;
    const std::string key = Join(path, l.key);
    const auto* array = node->as_array();
    if (!array || array->empty()) r.Fail(key, *node, "expected a non-empty array of numbers [m]");
    for (std::size_t k = 0; k < array->size(); ++k) {
      const toml::node& item = *array->get(k);
      if (!item.is_number()) r.Fail(Item(key, k), item, "expected a number [m]");
      l.list.push_back(item.is_integer() ? static_cast<double>(*item.value<std::int64_t>())
                                         : *item.value<double>());
    }
    const int n = static_cast<int>(std::min<std::size_t>(array->size(), 1'000'000'000));
    if (const toml::node* cells = t.get("cells"); cells && n != l.count) {
      r.Fail("frame.cells", *cells,
             std::string("conflicts with ") + key + " (" + std::to_string(n) +
                 (l.cells_index == 2 ? " storeys)" : " bays)"));
    }
    l.count = n;
  }
  if (const toml::node* L = t.get("L"); L && !p.bays_x.empty() && !p.bays_y.empty()) {
    r.Fail("frame.L", *L, "conflicts with bays_x and bays_y (every bay has its width)");
  }
  if (const toml::node* H = t.get("H"); H && !p.storey_heights.empty()) {
    r.Fail("frame.H", *H, "conflicts with storeys (every storey has its height)");
  }
  // Ranges are checked once, by ValidateFrameParams (called by GenerateFrame).
  r.ReadNumber(t, path, "L", Range::kAny, p.L);
  r.ReadNumber(t, path, "H", Range::kAny, p.H);
  // Setbacks: [[frame.setback]] from_storey = S, lines_x = [i0, i1], lines_y = [j0, j1] (each
  // line pair defaulting to the storey below's); ranges and nesting by ValidateFrameParams.
  if (const toml::node* node = t.get("setback")) {
    const std::string key = Join(path, "setback");
    const auto* list = node->as_array();
    if (!list || list->empty() || !list->is_array_of_tables()) {
      r.Fail(key, *node,
             "expected one or more [[frame.setback]] tables (from_storey = S, lines_x = [i0, "
             "i1], lines_y = [j0, j1])");
    }
    FrameBlock below{0, p.cells_x, 0, p.cells_y};
    for (std::size_t k = 0; k < list->size(); ++k) {
      const std::string ikey = Item(key, k);
      const toml::table& spec = *list->get(k)->as_table();
      r.CheckKeys(spec, ikey, {"from_storey", "lines_x", "lines_y"});
      FrameSetback sb;
      const toml::node* from = spec.get("from_storey");
      if (!from) r.Fail(Join(ikey, "from_storey"), kMissing, "missing required key");
      sb.from_storey = r.IntValue(*from, Join(ikey, "from_storey"));
      sb.block = below;
      for (const auto& [name, lo, hi] :
           {std::tuple<const char*, int*, int*>{"lines_x", &sb.block.i0, &sb.block.i1},
            {"lines_y", &sb.block.j0, &sb.block.j1}}) {
        const toml::node* pair = spec.get(name);
        if (!pair) continue;
        const std::string pkey = Join(ikey, name);
        const auto* a = pair->as_array();
        if (!a || a->size() != 2 || !a->get(0)->is_integer() || !a->get(1)->is_integer()) {
          r.Fail(pkey, *pair, "expected [first, last] column line indices (integers)");
        }
        *lo = r.IntValue(*a->get(0), pkey);
        *hi = r.IntValue(*a->get(1), pkey);
      }
      below = sb.block;
      p.setbacks.push_back(sb);
    }
  }
  r.ReadNumber(t, path, "alpha", Range::kAny, p.alpha);
  r.ReadNumber(t, path, "beta", Range::kAny, p.beta);
  r.ReadNumber(t, path, "lambda_c", Range::kAny, p.lambda_c);
  r.ReadNumber(t, path, "lambda_b", Range::kAny, p.lambda_b);
  r.ReadNumber(t, path, "lambda_s", Range::kAny, p.lambda_s);
  r.ReadNumber(t, path, "delta_c", Range::kAny, p.delta_c);
  r.ReadNumber(t, path, "delta_b", Range::kAny, p.delta_b);
  r.ReadNumber(t, path, "rho_c", Range::kAny, p.rho_c);
  r.ReadNumber(t, path, "rho_b", Range::kAny, p.rho_b);
  r.ReadNumber(t, path, "rho_s", Range::kAny, p.rho_s);
  r.ReadNumber(t, path, "dead_load", Range::kAny, p.dead_load);
  r.ReadNumber(t, path, "live_load", Range::kAny, p.live_load);
  for (const char* key : {"n_column", "n_beam"}) {
    if (const toml::node* node = t.get(key)) {
      const int n = r.IntValue(*node, Join(path, key));
      if (n < 0) r.Fail(Join(path, key), *node, "must be >= 1 (or 0 = automatic)");
      (std::string_view(key) == "n_column" ? p.n_column : p.n_beam) = n;
    }
  }
  if (const auto name = r.String(t, path, "slab_mass")) {
    if (*name != "portions" && *name != "elements") {
      r.Fail(Join(path, "slab_mass"), *t.get("slab_mass"), "expected \"portions\" or \"elements\"");
    }
    p.slab_mass = *name == "elements" ? SlabMass::kElements : SlabMass::kPortions;
  }
  if (const toml::table* concrete = r.Table(t, path, "concrete")) {
    r.CheckKeys(*concrete, "frame.concrete", {RUBBLE_MATERIAL_KEYS});
    ReadMaterialFields(r, *concrete, "frame.concrete", p.concrete);
  }
  p.concrete.name = "concrete";
  return p;
}

std::vector<Material> ReadMaterials(const Reader& r, const toml::array& list) {
  std::vector<Material> materials;
  std::map<std::string, std::size_t> first;
  for (std::size_t k = 0; k < list.size(); ++k) {
    const toml::table& t = *list.get(k)->as_table();
    const std::string path = Item("material", k);
    r.CheckKeys(t, path, {"name", RUBBLE_MATERIAL_KEYS});
    Material m;
    m.name = r.RequiredString(t, path, "name");
    if (const auto it = first.find(m.name); it != first.end()) {
      r.Fail(Join(path, "name"), *t.get("name"),
             "duplicate material name (first at " + Item("material", it->second) + ")");
    }
    first.emplace(m.name, k);
    ReadMaterialFields(r, t, path, m);
    materials.push_back(std::move(m));
  }
  return materials;
}

std::vector<Section> ReadSections(const Reader& r, const toml::array& list) {
  std::vector<Section> sections;
  std::map<std::string, std::size_t> first;
  for (std::size_t k = 0; k < list.size(); ++k) {
    const toml::table& t = *list.get(k)->as_table();
    const std::string path = Item("section", k);
    r.CheckKeys(t, path, {"name", "b", "h", "A", "Iy", "Iz", "J", "rho_s", "t_s"});
    const std::string name = r.RequiredString(t, path, "name");
    if (const auto it = first.find(name); it != first.end()) {
      r.Fail(Join(path, "name"), *t.get("name"),
             "duplicate section name (first at " + Item("section", it->second) + ")");
    }
    first.emplace(name, k);
    const bool rectangle = t.contains("b") || t.contains("h");
    Section s;
    if (rectangle) {
      for (const char* key : {"A", "Iy", "Iz", "J"}) {
        if (const toml::node* node = t.get(key)) {
          r.Fail(Join(path, key), *node,
                 "give either b and h (a rectangle) or all of A, Iy, Iz, J, not both");
        }
      }
      const double b = r.RequiredNumber(t, path, "b", Range::kPositive);
      const double h = r.RequiredNumber(t, path, "h", Range::kPositive);
      s = RectangleSection(name, b, h);
    } else {
      if (!t.contains("A") && !t.contains("Iy") && !t.contains("Iz") && !t.contains("J")) {
        r.Fail(Join(path, "b"), kMissing,
               "missing section size: give b and h (a rectangle) or all of A, Iy, Iz, J");
      }
      s.name = name;
      s.A = r.RequiredNumber(t, path, "A", Range::kPositive);
      s.Iy = r.RequiredNumber(t, path, "Iy", Range::kPositive);
      s.Iz = r.RequiredNumber(t, path, "Iz", Range::kPositive);
      s.J = r.RequiredNumber(t, path, "J", Range::kPositive);
    }
    r.ReadNumber(t, path, "rho_s", Range::kRatio, s.rho_s);
    r.ReadNumber(t, path, "t_s", Range::kFraction, s.t_s);
    sections.push_back(std::move(s));
  }
  return sections;
}

void ReadNodes(const Reader& r, const toml::array& list, Scene& scene,
               std::unordered_map<std::int64_t, std::int32_t>& index) {
  std::vector<std::size_t> item_of;  // node index -> position in the [[node]] list
  for (std::size_t k = 0; k < list.size(); ++k) {
    const toml::table& t = *list.get(k)->as_table();
    const std::string path = Item("node", k);
    r.CheckKeys(t, path, {"id", "x", "v", "w", "radius", "mass", "fixed"});
    NodeRecord n;
    const auto id = r.Integer(t, path, "id");
    if (!id) r.Fail(Join(path, "id"), kMissing, "missing required key");
    n.id = *id;
    if (const auto it = index.find(n.id); it != index.end()) {
      r.Fail(Join(path, "id"), *t.get("id"),
             "duplicate node id (first at " + Item("node", item_of[it->second]) + ")");
    }
    const auto x = r.Vector(t, path, "x");
    if (!x) r.Fail(Join(path, "x"), kMissing, "missing required key");
    n.x = *x;
    if (const auto v = r.Vector(t, path, "v")) n.v = *v;
    if (const auto w = r.Vector(t, path, "w")) n.w = *w;
    n.radius = r.Number(t, path, "radius", Range::kPositive);
    n.mass = r.Number(t, path, "mass", Range::kPositive);
    if (const auto fixed = r.String(t, path, "fixed")) {
      const auto support = ParseSupport(*fixed);
      if (!support) {
        r.Fail(Join(path, "fixed"), *t.get("fixed"),
               "expected \"clamped\", \"pinned\" or \"free\"");
      }
      n.support = *support;
    }
    index.emplace(n.id, static_cast<std::int32_t>(scene.nodes.size()));
    item_of.push_back(k);
    scene.nodes.push_back(n);
  }
}

template <typename Named>
std::int32_t FindByName(const Reader& r, const std::vector<Named>& list, const toml::table& t,
                        const std::string& path, const char* key, const char* what) {
  const std::string name = r.RequiredString(t, path, key);
  for (std::size_t k = 0; k < list.size(); ++k) {
    if (list[k].name == name) return static_cast<std::int32_t>(k);
  }
  std::string defined;
  for (const Named& item : list) defined += (defined.empty() ? "" : ", ") + item.name;
  r.Fail(
      Join(path, key), *t.get(key),
      std::string("unknown ") + what + " (defined: " + (defined.empty() ? "none" : defined) + ")");
}

std::int32_t FindNode(const Reader& r, const std::unordered_map<std::int64_t, std::int32_t>& index,
                      std::int64_t id, const std::string& key, const toml::node& value) {
  const auto it = index.find(id);
  if (it == index.end()) r.Fail(key, value, "unknown node id " + std::to_string(id));
  return it->second;
}

void ReadElements(const Reader& r, const toml::array& list,
                  const std::unordered_map<std::int64_t, std::int32_t>& index, Scene& scene) {
  for (std::size_t k = 0; k < list.size(); ++k) {
    const toml::table& t = *list.get(k)->as_table();
    const std::string path = Item("element", k);
    r.CheckKeys(t, path, {"nodes", "material", "section", "kind", "tag"});
    ElementRecord e;
    const std::string nodes_key = Join(path, "nodes");
    const toml::node* nodes = t.get("nodes");
    if (!nodes) r.Fail(nodes_key, kMissing, "missing required key");
    const auto* pair = nodes->as_array();
    if (!pair || pair->size() != 2 || !pair->get(0)->is_integer() || !pair->get(1)->is_integer()) {
      r.Fail(nodes_key, *nodes, "expected an array of 2 node ids [id_i, id_j]");
    }
    const std::int64_t id0 = pair->get(0)->as_integer()->get();
    const std::int64_t id1 = pair->get(1)->as_integer()->get();
    e.n0 = FindNode(r, index, id0, nodes_key, *nodes);
    e.n1 = FindNode(r, index, id1, nodes_key, *nodes);
    if (e.n0 == e.n1) r.Fail(nodes_key, *nodes, "both ends are the same node");
    if ((scene.nodes[e.n1].x - scene.nodes[e.n0].x).norm() <= 0.0) {
      r.Fail(nodes_key, *nodes, "zero length: the two nodes are at the same position");
    }
    e.material = FindByName(r, scene.materials, t, path, "material", "material");
    e.section = FindByName(r, scene.sections, t, path, "section", "section");
    if (const auto kind = r.String(t, path, "kind")) {
      const auto member = ParseMemberKind(*kind);
      if (!member || *member == MemberKind::kNone) {
        r.Fail(Join(path, "kind"), *t.get("kind"), "expected \"column\", \"beam\" or \"slab\"");
      }
      e.kind = *member;
    }
    if (const auto tag = r.String(t, path, "tag")) {
      if (tag->empty()) r.Fail(Join(path, "tag"), "\"\"", "must not be empty");
      e.tag = *tag;
    }
    scene.elements.push_back(e);
  }
}

void ReadLoads(const Reader& r, const toml::array& list,
               const std::unordered_map<std::int64_t, std::int32_t>& index, Scene& scene) {
  for (std::size_t k = 0; k < list.size(); ++k) {
    const toml::table& t = *list.get(k)->as_table();
    const std::string path = Item("load", k);
    r.CheckKeys(t, path, {"node", "force", "moment"});
    LoadRecord load;
    const auto id = r.Integer(t, path, "node");
    if (!id) r.Fail(Join(path, "node"), kMissing, "missing required key");
    load.node = FindNode(r, index, *id, Join(path, "node"), *t.get("node"));
    if (const auto f = r.Vector(t, path, "force")) load.force = *f;
    if (const auto m = r.Vector(t, path, "moment")) load.moment = *m;
    scene.loads.push_back(load);
  }
}

// Radius and mass defaults of explicit nodes: 0.45 x the shortest connected element, and
// Eq. (1), half the mass of every connected element.
void FillNodeDefaults(const Reader& r, Scene& scene) {
  const std::size_t n = scene.nodes.size();
  std::vector<double> shortest(n, kInf), mass(n, 0.0);
  std::vector<bool> connected(n, false);
  for (const ElementRecord& e : scene.elements) {
    const double length = (scene.nodes[e.n1].x - scene.nodes[e.n0].x).norm();
    const double element_mass =
        scene.materials[e.material].density * scene.sections[e.section].A * length;
    for (std::int32_t k : {e.n0, e.n1}) {
      shortest[k] = std::min(shortest[k], length);
      mass[k] += 0.5 * element_mass;
      connected[k] = true;
    }
  }
  for (std::size_t k = 0; k < n; ++k) {
    NodeRecord& node = scene.nodes[k];
    if (!connected[k]) {
      for (const char* key : {"radius", "mass"}) {
        const bool missing = key[0] == 'r' ? !node.radius : !node.mass;
        if (missing) {
          r.Fail(Join(Item("node", k), key), kMissing,
                 "node " + std::to_string(node.id) +
                     " has no element, so radius and mass are required");
        }
      }
      continue;
    }
    if (!node.radius) node.radius = kRadiusFraction * shortest[k];
    if (!node.mass) node.mass = mass[k];
  }
}

std::string OneLine(std::string s) {
  std::replace(s.begin(), s.end(), '\n', ' ');
  std::replace(s.begin(), s.end(), '\r', ' ');
  return s;
}

toml::table ParseToml(std::string_view text, const std::string& path) {
  CheckTomlText(text, path);
  const std::string file = path.empty() ? std::string("<scene>") : path;
#if TOML_EXCEPTIONS
  try {
    return toml::parse(text, path);
  } catch (const toml::parse_error& error) {
    const auto& begin = error.source().begin;
    throw InputError(OneLine(file + ":" + std::to_string(begin.line) + ":" +
                             std::to_string(begin.column) +
                             ": TOML syntax error: " + std::string(error.description())));
  }
#else
  toml::parse_result result = toml::parse(text, path);
  if (!result) {
    const auto& begin = result.error().source().begin;
    throw InputError(OneLine(file + ":" + std::to_string(begin.line) + ":" +
                             std::to_string(begin.column) +
                             ": TOML syntax error: " + std::string(result.error().description())));
  }
  return std::move(result).table();
#endif
}

}  // namespace

Scene ParseScene(std::string_view toml_text, const std::string& path) {
  const toml::table root = ParseToml(toml_text, path);
  const Reader r(path);
  r.CheckKeys(root, "",
              {"simulation", "frame", "material", "section", "node", "element", "load",
               "plasticity", "protocol", "contact", "scatter"});

  Scene scene;
  scene.source_path = path;
  scene.source_text = std::string(toml_text);
  scene.simulation = ReadSimulation(r, root);

  const toml::table* frame = r.Table(root, "", "frame");
  const toml::array* materials = r.TableArray(root, "material");
  const toml::array* sections = r.TableArray(root, "section");
  const toml::array* nodes = r.TableArray(root, "node");
  const toml::array* elements = r.TableArray(root, "element");
  const toml::array* loads = r.TableArray(root, "load");

  std::unordered_map<std::int64_t, std::int32_t> index;  // node id -> index
  if (frame) {
    for (const char* key : {"material", "section", "node", "element"}) {
      if (const toml::node* node = root.get(key)) {
        r.Fail(key, *node,
               std::string("[frame] builds the structure; a scene with [frame] must not also "
                           "list [[") +
                   key + "]]");
      }
    }
    GenerateFrame(ReadFrame(r, *frame), scene);
    for (std::size_t k = 0; k < scene.nodes.size(); ++k) {
      index.emplace(scene.nodes[k].id, static_cast<std::int32_t>(k));
    }
  } else {
    if (materials) scene.materials = ReadMaterials(r, *materials);
    if (sections) scene.sections = ReadSections(r, *sections);
    if (nodes) ReadNodes(r, *nodes, scene, index);
    if (scene.nodes.empty()) {
      r.Fail("node", kMissing,
             "the scene has no structure: give a [frame] table or [[node]] entries");
    }
    if (elements) ReadElements(r, *elements, index, scene);
    FillNodeDefaults(r, scene);
  }
  if (loads) ReadLoads(r, *loads, index, scene);
  if (const toml::table* t = r.Table(root, "", "plasticity")) {
    scene.plasticity = ReadPlasticity(r, *t, scene.frame);
  }
  if (const toml::table* t = r.Table(root, "", "protocol")) {
    scene.protocol = ReadProtocol(r, *t, scene);
  }
  if (const toml::table* t = r.Table(root, "", "scatter")) {
    scene.scatter = ReadScatter(r, *t, scene);
  }
  scene.contact = ReadContact(r, r.Table(root, "", "contact"), scene);
  return scene;
}

void CheckTomlText(std::string_view text, const std::string& path) {
  enum class State { kNormal, kComment, kBasic, kLiteral, kMlBasic, kMlLiteral };
  State state = State::kNormal;
  bool escaped = false;  // the character after a backslash in a basic string
  bool trim = false;     // after a line-ending backslash in a multi-line basic string
  // Outside strings: the open arrays ('[') and inline tables ('{', with whether their current
  // key's '=' was seen), whether the top level's was, and whether we are in a bare value
  // (a number, a date, a boolean: toml++ reads it on up to whitespace, ']', '}', ',' or '#').
  std::vector<std::pair<char, bool>> nest;
  bool after_eq = false, bare_value = false;
  auto in_value = [&] {
    return nest.empty() ? after_eq : (nest.back().first == '[' || nest.back().second);
  };
  std::size_t line = 1, column = 1, skip = 0;
  auto fail = [&](const std::string& what) {
    throw InputError((path.empty() ? std::string("<scene>") : path) + ":" + std::to_string(line) +
                     ":" + std::to_string(column) + ": TOML syntax error: " + what);
  };
  auto three = [&](std::size_t i, char q) {
    return i + 2 < text.size() && text[i] == q && text[i + 1] == q && text[i + 2] == q;
  };
  // A UTF-8 byte order mark is allowed (and skipped by toml++).
  const std::size_t start = text.substr(0, 3) == "\xEF\xBB\xBF" ? 3 : 0;
  for (std::size_t i = start; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (skip > 0) {
      --skip;
    } else if (escaped) {
      escaped = false;
    } else {
      switch (state) {
        case State::kNormal:
          if (c >= 0x80) {
            fail(
                "a non-ASCII character outside a string or comment (keys are ASCII; quote a "
                "name with other characters)");
          }
          if (bare_value) {
            if (c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == ']' || c == '}' ||
                c == ',' || c == '#') {
              bare_value = false;
            } else if (c == '"' || c == '\'') {
              fail("a quote inside a bare value");
            } else {
              break;
            }
          }
          if (c == '#') {
            state = State::kComment;
          } else if (c == '"') {
            state = three(i, '"') ? State::kMlBasic : State::kBasic;
            skip = state == State::kMlBasic ? 2 : 0;
          } else if (c == '\'') {
            state = three(i, '\'') ? State::kMlLiteral : State::kLiteral;
            skip = state == State::kMlLiteral ? 2 : 0;
          } else if (c == '\n') {
            if (nest.empty()) after_eq = false;
          } else if (c == '=' && !in_value()) {
            (nest.empty() ? after_eq : nest.back().second) = true;
          } else if ((c == '[' || c == '{') && in_value()) {
            nest.emplace_back(static_cast<char>(c), false);
          } else if (c == ']' || c == '}') {
            if (!nest.empty()) nest.pop_back();
          } else if (c == ',') {
            if (!nest.empty() && nest.back().first == '{') nest.back().second = false;
          } else if (c != ' ' && c != '\t' && c != '\r' && in_value()) {
            bare_value = true;
          }
          break;
        case State::kComment:
          if (c == '\n') state = State::kNormal;
          break;
        case State::kBasic:
          if (c == '\\') {
            escaped = true;
          } else if (c == '"' || c == '\n') {
            state = State::kNormal;
          }
          break;
        case State::kLiteral:
          if (c == '\'' || c == '\n') state = State::kNormal;
          break;
        case State::kMlBasic:
          if (trim) {
            if (c == ' ' || c == '\t' || c == '\n' || c == '\r') break;
            trim = false;
            if (c >= 0x80) {
              fail(
                  "a non-ASCII character first after a line-ending backslash in a multi-line "
                  "string (write it as an escape, e.g. \\u00e9)");
            }
          }
          if (c == '\\') {
            std::size_t j = i + 1;
            while (j < text.size() && (text[j] == ' ' || text[j] == '\t' || text[j] == '\r')) ++j;
            if (j < text.size() && text[j] == '\n') {
              trim = true;
            } else {
              escaped = true;
            }
          } else if (three(i, '"')) {
            state = State::kNormal;
            skip = 2;
          }
          break;
        case State::kMlLiteral:
          if (three(i, '\'')) {
            state = State::kNormal;
            skip = 2;
          }
          break;
      }
    }
    if (c == '\n') {
      ++line;
      column = 1;
    } else if ((c & 0xC0) != 0x80) {
      ++column;  // columns count code points, as toml++'s do
    }
  }
}

namespace {

std::string ReadSceneText(const std::string& path) {
  // A FIFO would block the read, /dev/zero never end it.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(status) && !std::filesystem::is_regular_file(status)) {
    throw InputError((path.empty() ? std::string("<scene>") : path) +
                     ": cannot open the scene file (not a regular file)");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw InputError((path.empty() ? std::string("<scene>") : path) +
                     ": cannot open the scene file (" + std::strerror(errno) + ")");
  }
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) {
    throw InputError(path + ": cannot read the scene file (" + std::strerror(errno) + ")");
  }
  return text.str();
}

}  // namespace

Scene LoadScene(const std::string& path) { return ParseScene(ReadSceneText(path), path); }

namespace {

// toml++ 3.3.0's formatter estimates the width of each value in an array or inline table with
// static_cast<size_t>(log10(|v|)): undefined for a non-finite number, and its integer branch
// negates INT64_MIN (found by the sanitized tests, docs/RELIABILITY.md 7). Such values are
// refused before ApplySceneOverrides writes the scene back as text; the scene reader refuses
// every non-finite number anyway ("must be finite").
void CheckFormattable(const toml::node& node, const std::string& key, const std::string& file) {
  if (const auto* f = node.as_floating_point(); f && !std::isfinite(f->get())) {
    std::ostringstream value;
    value << f->get();
    throw InputError(InputErrorMessage(file, key, value.str(), "must be finite"));
  }
  if (const auto* i = node.as_integer();
      i && i->get() == std::numeric_limits<std::int64_t>::min()) {
    throw InputError(InputErrorMessage(file, key, std::to_string(i->get()),
                                       "must be above -2^63 (the TOML writer cannot hold it)"));
  }
  if (const auto* a = node.as_array()) {
    for (std::size_t k = 0; k < a->size(); ++k) {
      CheckFormattable(*a->get(k), key + "[" + std::to_string(k) + "]", file);
    }
  } else if (const auto* t = node.as_table()) {
    for (const auto& [name, child] : *t) {
      CheckFormattable(
          child, key.empty() ? std::string(name.str()) : key + "." + std::string(name.str()), file);
    }
  }
}

}  // namespace

std::string ApplySceneOverrides(std::string_view toml_text, const std::string& path,
                                const std::vector<std::string>& overrides,
                                std::string_view origin) {
  if (overrides.empty()) return std::string(toml_text);
  toml::table root = ParseToml(toml_text, path);
  for (const std::string& item : overrides) {
    const std::size_t eq = item.find('=');
    const std::string key = eq == std::string::npos ? item : item.substr(0, eq);
    auto fail = [&](const std::string& what) {
      throw InputError(
          InputErrorMessage(origin, key, eq == std::string::npos ? "" : item.substr(eq + 1), what));
    };
    if (eq == std::string::npos || eq == 0) fail("expected KEY=VALUE, e.g. frame.alpha=0.7");
    // The value as TOML: parse "v = VALUE" so numbers, strings, arrays and inline tables work.
    toml::table holder;
    try {
      CheckTomlText(item.substr(eq + 1), std::string(origin));
    } catch (const InputError&) {
      fail("not a TOML value (strings need quotes: key=\"text\")");
    }
#if TOML_EXCEPTIONS
    try {
      holder = toml::parse("v = " + item.substr(eq + 1));
    } catch (const toml::parse_error&) {
      fail("not a TOML value (strings need quotes: key=\"text\")");
    }
#else
    toml::parse_result parsed = toml::parse("v = " + item.substr(eq + 1));
    if (!parsed) fail("not a TOML value (strings need quotes: key=\"text\")");
    holder = std::move(parsed).table();
#endif
    toml::table* t = &root;
    std::size_t start = 0;
    for (;;) {
      const std::size_t dot = key.find('.', start);
      const std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
      if (part.empty()) fail("empty component in the dotted key");
      if (dot == std::string::npos) {
        t->insert_or_assign(part, std::move(*holder.get("v")));
        break;
      }
      toml::node* next = t->get(part);
      if (!next) next = &t->insert_or_assign(part, toml::table{}).first->second;
      t = next->as_table();
      if (!t) fail("'" + part + "' is not a table in " + (path.empty() ? "the scene" : path));
      start = dot + 1;
    }
  }
  CheckFormattable(root, "", path);
  std::ostringstream out;
  out << toml::toml_formatter(root) << '\n';
  return out.str();
}

bool SameSceneContent(std::string_view a, std::string_view b) {
  if (a == b) return true;
  try {
    return ParseToml(a, "") == ParseToml(b, "");
  } catch (const InputError&) {
    return false;  // a text that does not parse is equal to its own copy only
  }
}

Scene LoadScene(const std::string& path, const std::vector<std::string>& overrides,
                std::string_view origin) {
  const std::string text = ReadSceneText(path);
  return ParseScene(ApplySceneOverrides(text, path, overrides, origin), path);
}

}  // namespace rubble
