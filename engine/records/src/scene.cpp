// Scene records: the options' ranges (FirstViolation) and helpers shared by the scene readers.
#include "rubble/engine/scene.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>

#include "rubble/engine/frame.hpp"

namespace rubble {

void ForEachRemovalItem(const Scene& scene, const RemovalGroup& group,
                        const std::function<void(std::string_view list, std::size_t k,
                                                 const std::vector<int>&)>& item) {
  for (std::size_t k = 0; k < group.columns.size(); ++k) {
    const ColumnRef& c = group.columns[k];
    item("columns", k, ColumnElements(scene, c.i, c.j, c.storey));
  }
  for (std::size_t k = 0; k < group.beams.size(); ++k) {
    item("beams", k, BeamElements(scene, group.beams[k]));
  }
  for (std::size_t k = 0; k < group.slabs.size(); ++k) {
    item("slabs", k, PanelElements(scene, group.slabs[k]));
  }
  std::vector<int> found;
  for (std::size_t k = 0; k < group.elements.size(); ++k) {
    const std::int64_t e = group.elements[k];
    if (e < 0 || e >= static_cast<std::int64_t>(scene.elements.size())) {
      throw InputError(InputErrorMessage(
          scene.source_path, "protocol.sequence.elements", std::to_string(e),
          "no such element (0 <= index < " + std::to_string(scene.elements.size()) + ")"));
    }
    found.assign(1, static_cast<int>(e));
    item("elements", k, found);
  }
  for (std::size_t k = 0; k < group.tags.size(); ++k) {
    found.clear();
    for (std::size_t e = 0; e < scene.elements.size(); ++e) {
      if (scene.elements[e].tag == group.tags[k]) found.push_back(static_cast<int>(e));
    }
    item("tags", k, found);
  }
}

std::string InputErrorMessage(std::string_view file, std::string_view key, std::string_view value,
                              std::string_view what) {
  std::string line;
  line.reserve(file.size() + key.size() + value.size() + what.size() + 24);
  line.append(file.empty() ? std::string_view("<scene>") : file);
  line.append(": key '").append(key).append("': value '").append(value).append("': ");
  line.append(what);
  // One line, whatever the pieces contain.
  std::replace(line.begin(), line.end(), '\n', ' ');
  std::replace(line.begin(), line.end(), '\r', ' ');
  return line;
}

std::string FormatNumber(double x) {
  if (std::isnan(x)) return "nan";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), x);
  return std::string(buffer, result.ptr);
}

namespace {

using Rule = OptionRule;

// The first violation of a FirstViolation: its checks run in the order of the table's keys
// and the first value out of range is kept.
class FirstOf {
 public:
  // `x` (at `key`) is out of range unless it is finite and `ok`.
  void Require(const std::string& key, double x, bool ok, std::string_view what) {
    if (first_) return;
    if (!std::isfinite(x)) {
      first_ = OptionViolation{key, FormatNumber(x), "must be finite"};
    } else if (!ok) {
      first_ = OptionViolation{key, FormatNumber(x), std::string(what)};
    }
  }
  void Check(const std::string& key, double x, Rule rule) {
    switch (rule) {
      case Rule::kAny:
        return Require(key, x, true, "");
      case Rule::kPositive:
        return Require(key, x, x > 0.0, "must be > 0");
      case Rule::kNonNegative:
        return Require(key, x, x >= 0.0, "must be >= 0");
      case Rule::kUnit:
        return Require(key, x, x > 0.0 && x <= 1.0, "must be in (0, 1]");
      case Rule::kRatio:
        return Require(key, x, x >= 0.0 && x < 1.0, "must be in [0, 1)");
    }
  }
  // A violation of a value that is not one number (a vector, a name, an integer).
  void Add(OptionViolation v) {
    if (!first_) first_ = std::move(v);
  }
  std::optional<OptionViolation> Result() { return std::move(first_); }

 private:
  std::optional<OptionViolation> first_;
};

// The InputError of a struct's first violation, keyed TABLE.KEY.
void ThrowFirst(std::string_view source, std::string_view table,
                const std::optional<OptionViolation>& v) {
  if (!v) return;
  throw InputError(InputErrorMessage(source, std::string(table) + "." + v->key, v->value, v->what));
}

}  // namespace

std::optional<OptionViolation> SimulationOptions::FirstViolation() const {
  FirstOf f;
  f.Check("t_end", t_end, Rule::kPositive);
  if (dt) f.Check("dt", *dt, Rule::kPositive);
  // Fraction of 1/omega_max: Gear-6 is stable to ~0.6, velocity Verlet to 2 (docs/model.md).
  // 0 is the integrator's default (the scene reader refuses a written 0: "must be > 0").
  f.Require("dt_safety", dt_safety, dt_safety == 0.0 || (dt_safety > 0.0 && dt_safety <= 2.0),
            dt_safety < 0.0 ? "must be > 0" : "must be in (0, 2]");
  f.Check("output_interval", output_interval, Rule::kPositive);
  if (!gravity.allFinite()) {
    f.Add(OptionViolation{"gravity", FormatVec3(gravity), "every component must be finite"});
  }
  f.Check("global_damping", global_damping, Rule::kNonNegative);
  f.Check("energy_tolerance", energy_tolerance, Rule::kNonNegative);
  if (!inertia_scale_auto) {  // "auto": the model picks the factor
    f.Check("inertia_scale", inertia_scale, Rule::kPositive);
    f.Require("inertia_scale", inertia_scale, inertia_scale >= 1.0,
              "must be >= 1 (it scales the rotational inertia up, never down)");
  }
  return f.Result();
}

void SimulationOptions::Validate(std::string_view source) const {
  ThrowFirst(source, "simulation", FirstViolation());
}

std::optional<OptionViolation> PlasticityOptions::FirstViolation() const {
  FirstOf f;
  f.Check("beta", beta, Rule::kNonNegative);
  f.Check("psi", psi, Rule::kUnit);
  return f.Result();
}

void PlasticityOptions::Validate(std::string_view source) const {
  ThrowFirst(source, "plasticity", FirstViolation());
}

std::optional<OptionViolation> ProtocolOptions::FirstViolation() const {
  FirstOf f;
  f.Check("relax_damping", relax_damping, Rule::kPositive);
  f.Check("relax_t_max", relax_t_max, Rule::kPositive);
  f.Check("rest_kinetic_energy", rest_kinetic_energy, Rule::kPositive);
  f.Check("rest_duration", rest_duration, Rule::kPositive);
  f.Check("rest_relative", rest_relative, Rule::kRatio);
  f.Check("quiet_duration", quiet_duration, Rule::kNonNegative);
  f.Check("quiet_margin", quiet_margin, Rule::kRatio);
  f.Check("perturbation", perturbation, Rule::kNonNegative);
  if (seed < std::numeric_limits<int>::min() || seed > std::numeric_limits<int>::max()) {
    f.Add(OptionViolation{"seed", std::to_string(seed), "integer out of range"});
  }
  f.Check("removal_delay", removal_delay, Rule::kNonNegative);
  for (std::size_t k = 0; k < sequence.size(); ++k) {
    if (auto v = SequenceTimeViolation({sequence.data(), k}, sequence[k].time)) f.Add(*v);
  }
  return f.Result();
}

void ProtocolOptions::Validate(std::string_view source) const {
  ThrowFirst(source, "protocol", FirstViolation());
}

std::optional<OptionViolation> ProtocolOptions::SequenceTimeViolation(
    std::span<const RemovalGroup> earlier, double time) {
  FirstOf f;
  const std::size_t k = earlier.size();
  const std::string key = "sequence[" + std::to_string(k) + "].time";
  f.Check(key, time, Rule::kNonNegative);
  if (k > 0) {
    const double before = earlier.back().time;
    f.Require(key, time, time > before,
              "must be later than protocol.sequence[" + std::to_string(k - 1) +
                  "].time = " + FormatNumber(before) + " (groups at one time are one group)");
  }
  return f.Result();
}

std::optional<OptionViolation> ScatterOptions::FirstViolation() const {
  FirstOf f;
  f.Check("f_y", cv_f_y, Rule::kNonNegative);
  f.Check("f_c", cv_f_c, Rule::kNonNegative);
  f.Check("eps_us", cv_eps_us, Rule::kNonNegative);
  f.Check("correlation_length", correlation_length, Rule::kNonNegative);
  if (correlation_length > 0 && distribution == ScatterDistribution::kNormal) {
    f.Add(OptionViolation{"distribution", "\"normal\"",
                          "a truncated normal is drawn per element: needs correlation_length = "
                          "0 (use \"lognormal\" for a correlated field)"});
  }
  return f.Result();
}

void ScatterOptions::Validate(std::string_view source) const {
  ThrowFirst(source, "scatter", FirstViolation());
}

std::optional<ContactOptions::Violation> ContactOptions::FirstViolation() const {
  FirstOf f;
  // The numbers' ranges; a name or a switch has none.
  const auto check = [&f](const std::string& key, Rule rule, const auto& value, const auto&...) {
    if constexpr (std::is_same_v<std::decay_t<decltype(value)>, double>) f.Check(key, value, rule);
  };
  ForEachContactKey(*this, check);
  return f.Result();
}

void ContactOptions::Validate(std::string_view source) const {
  ThrowFirst(source, "contact", FirstViolation());
}

void ValidateOptions(const Scene& scene) {
  // The scene reader's order of the tables.
  scene.simulation.Validate(scene.source_path);
  scene.plasticity.Validate(scene.source_path);
  scene.protocol.Validate(scene.source_path);
  scene.scatter.Validate(scene.source_path);
  scene.contact.Validate(scene.source_path);
}

std::string FormatVec3(const Vec3& v) {
  std::string out = "[";
  out += FormatNumber(v.x());
  out += ", ";
  out += FormatNumber(v.y());
  out += ", ";
  out += FormatNumber(v.z());
  out += ']';
  return out;
}

double RectangleTorsionConstant(double b, double h) {
  const double a = std::max(b, h);
  const double c = std::min(b, h);
  if (!(a > 0.0) || !(c > 0.0)) return 0.0;
  const double r = c / a;
  return a * c * c * c * (1.0 / 3.0 - 0.21 * r * (1.0 - r * r * r * r / 12.0));
}

Section RectangleSection(std::string name, double b, double h) {
  Section s;
  s.name = std::move(name);
  s.b = b;
  s.h = h;
  s.A = b * h;
  s.Iy = b * h * h * h / 12.0;
  s.Iz = h * b * b * b / 12.0;
  s.J = RectangleTorsionConstant(b, h);
  return s;
}

void ValidateMaterial(const Material& m, std::string_view file, std::string_view key_prefix) {
  struct Field {
    const char* name;
    double value;
    bool zero_allowed;
  };
  const Field fields[] = {
      {"E", m.E, false},
      {"G", m.G, false},
      {"density", m.density, false},
      {"gamma_L", m.gamma_L, true},
      {"gamma_T", m.gamma_T, true},
      {"gamma_B", m.gamma_B, true},
      {"f_c", m.f_c, false},
      {"eps_uc", m.eps_uc, false},
      {"E_s", m.E_s, false},
      {"f_y", m.f_y, false},
      {"eps_us", m.eps_us, false},
  };
  for (const Field& f : fields) {
    std::string key(key_prefix);
    if (!key.empty()) key += '.';
    key += f.name;
    if (!std::isfinite(f.value)) {
      throw InputError(InputErrorMessage(file, key, FormatNumber(f.value), "must be finite"));
    }
    if (f.zero_allowed ? f.value < 0.0 : f.value <= 0.0) {
      throw InputError(InputErrorMessage(file, key, FormatNumber(f.value),
                                         f.zero_allowed ? "must be >= 0" : "must be > 0"));
    }
  }
}

}  // namespace rubble
