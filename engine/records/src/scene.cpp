// Scene records: names of the enums and helpers shared by the scene readers.
#include "rubble/engine/scene.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <utility>

#include "rubble/engine/frame.hpp"

namespace rubble {

const char* ToString(IntegratorKind k) {
  switch (k) {
    case IntegratorKind::kGear5:
      return "gear5";
    case IntegratorKind::kVerlet:
      return "verlet";
  }
  return "unknown";
}

const char* ToString(EquilibriumMethod m) {
  switch (m) {
    case EquilibriumMethod::kStatic:
      return "static";
    case EquilibriumMethod::kDynamic:
      return "dynamic";
  }
  return "unknown";
}

const char* ToString(FrictionLaw f) {
  switch (f) {
    case FrictionLaw::kViscous:
      return "viscous";
    case FrictionLaw::kSpring:
      return "spring";
  }
  return "unknown";
}

const char* ToString(Support s) {
  switch (s) {
    case Support::kFree:
      return "free";
    case Support::kPinned:
      return "pinned";
    case Support::kClamped:
      return "clamped";
  }
  return "unknown";
}

std::optional<IntegratorKind> ParseIntegratorKind(std::string_view s) {
  for (IntegratorKind k : {IntegratorKind::kGear5, IntegratorKind::kVerlet}) {
    if (s == ToString(k)) return k;
  }
  return std::nullopt;
}

std::optional<EquilibriumMethod> ParseEquilibriumMethod(std::string_view s) {
  for (EquilibriumMethod m : {EquilibriumMethod::kStatic, EquilibriumMethod::kDynamic}) {
    if (s == ToString(m)) return m;
  }
  return std::nullopt;
}

std::optional<FrictionLaw> ParseFrictionLaw(std::string_view s) {
  for (FrictionLaw f : {FrictionLaw::kViscous, FrictionLaw::kSpring}) {
    if (s == ToString(f)) return f;
  }
  return std::nullopt;
}

std::optional<Support> ParseSupport(std::string_view s) {
  for (Support k : {Support::kFree, Support::kPinned, Support::kClamped}) {
    if (s == ToString(k)) return k;
  }
  return std::nullopt;
}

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

std::optional<ContactOptions::Violation> ContactOptions::FirstViolation() const {
  enum class Rule { kPositive, kNonNegative, kUnit };
  std::optional<Violation> first;
  auto check = [&](double x, Rule rule, const std::string& key) {
    if (first) return;
    const bool ok = std::isfinite(x) && (rule == Rule::kPositive      ? x > 0.0
                                         : rule == Rule::kNonNegative ? x >= 0.0
                                                                      : x > 0.0 && x <= 1.0);
    if (ok) return;
    first = Violation{key, x,
                      !std::isfinite(x)            ? "must be finite"
                      : rule == Rule::kPositive    ? "must be > 0"
                      : rule == Rule::kNonNegative ? "must be >= 0"
                                                   : "must be in (0, 1]"};
  };
  for (const auto& [c, suffix] :
       {std::pair<const ContactCoefficients*, std::string>{&sphere_sphere, ""},
        {&sphere_ground, "_ground"}}) {
    check(c->Y, Rule::kPositive, "Y" + suffix);
    check(c->gamma_n, Rule::kNonNegative, "gamma_n" + suffix);
    check(c->mu, Rule::kNonNegative, "mu" + suffix);
    check(c->gamma_t, Rule::kNonNegative, "gamma_t" + suffix);
    check(c->gamma_w, Rule::kNonNegative, "gamma_w" + suffix);
    check(c->mu_static, Rule::kNonNegative, "mu_static" + suffix);
  }
  check(tangential_stiffness, Rule::kPositive, "tangential_stiffness");
  check(skin, Rule::kNonNegative, "skin");  // 0: automatic
  check(max_overlap, Rule::kUnit, "max_overlap");
  check(sleep_velocity, Rule::kNonNegative, "sleep_velocity");  // 0: off
  check(sleep_time, Rule::kPositive, "sleep_time");
  return first;
}

void ContactOptions::Validate(std::string_view source) const {
  if (const std::optional<Violation> v = FirstViolation()) {
    throw InputError(
        InputErrorMessage(source, "contact." + v->key, FormatNumber(v->value), v->what));
  }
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
