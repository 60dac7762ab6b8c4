// Scene records: what a scene file (TOML) says, as plain data.
//
// The parser (scene_io.hpp) and the frame generator (frame.hpp) produce a Scene; the Model
// (model.hpp) is built from it. Nothing here knows about TOML, HDF5 or the time loop.
// All quantities are SI: m, kg, s, N, Pa, rad.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <iterator>
#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

// An error in user input: one line naming the file, the key and the value.
// CLI front ends print what() and exit with code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The names of an enum's values in scene files, run files and messages: EnumNames<E>::names,
// in the order of the values (0, 1, ...). ToString, ParseName and the scene reader's "expected
// \"a\" or \"b\"" come from it; a new enum of a scene option is its names here.
template <class E>
struct EnumNames {};
template <class E>
concept NamedEnum = std::is_enum_v<E> && requires {
  EnumNames<E>::names;
};

enum class IntegratorKind { kGear5, kVerlet };
template <>
struct EnumNames<IntegratorKind> {
  static constexpr const char* names[] = {"gear5", "verlet"};
};
// How the [protocol] equilibrates the intact structure: Newton on the static equations
// (static_solver.hpp) or damped dynamic relaxation.
enum class EquilibriumMethod { kStatic, kDynamic };
template <>
struct EnumNames<EquilibriumMethod> {
  static constexpr const char* names[] = {"static", "dynamic"};
};
enum class Support : std::int8_t { kFree = 0, kPinned = 1, kClamped = 2 };
template <>
struct EnumNames<Support> {
  static constexpr const char* names[] = {"free", "pinned", "clamped"};
};
// Tangential law of the contacts ([contact] friction): the paper's history-free viscous
// friction, or a tangential spring capped by static (Coulomb) friction (contact.hpp).
enum class FrictionLaw { kViscous, kSpring };
template <>
struct EnumNames<FrictionLaw> {
  static constexpr const char* names[] = {"viscous", "spring"};
};

// The value's name; "unknown" for a value without one.
template <NamedEnum E>
constexpr const char* ToString(E e) {
  const auto k = static_cast<std::size_t>(e);
  return k < std::size(EnumNames<E>::names) ? EnumNames<E>::names[k] : "unknown";
}
// The value of that name (exactly, case included); std::nullopt for anything else.
template <NamedEnum E>
constexpr std::optional<E> ParseName(std::string_view s) {
  for (std::size_t k = 0; k < std::size(EnumNames<E>::names); ++k) {
    if (s == EnumNames<E>::names[k]) return static_cast<E>(k);
  }
  return std::nullopt;
}

// The range of an option's number (FirstViolation); every number must also be finite.
enum class OptionRule {
  kAny,          // finite
  kPositive,     // > 0
  kNonNegative,  // >= 0
  kUnit,         // (0, 1]
  kRatio,        // [0, 1)
};

// A value of an options struct out of its range: its key in the struct's table ("dt_safety",
// "Y_ground"), the value as FormatNumber writes it and what it must be. Each options struct's
// FirstViolation is the one owner of its ranges: the scene reader reads the values and reports
// the first violation naming the value as written in the file; Simulation (ValidateOptions)
// refuses a Scene built in code with the same one-line message.
struct OptionViolation {
  std::string key;
  std::string value;
  std::string what;
};

struct SimulationOptions {
  double t_end = 1.0;        // [s]
  std::optional<double> dt;  // [s]; derived from the stiffest element when absent
  double dt_safety = 0.0;    // fraction of the stability limit; 0 = integrator default
  IntegratorKind integrator = IntegratorKind::kGear5;
  double output_interval = 0.01;  // [s] between frames written to the run file
  Vec3 gravity{0.0, 0.0, -9.81};  // [m/s^2]
  double global_damping = 0.0;    // [1/s] mass-proportional damping: F = -c m v, T = -c I w
  // Rotational-inertia scaling (docs/model.md, "Rotational-inertia scaling"): every free
  // sphere's inertia 2/5 m r^2 is multiplied by this factor (>= 1), which lowers the
  // rotational eigenfrequencies that bound dt; 1 = the paper's uniform spheres.
  double inertia_scale = 1.0;
  // inertia_scale = "auto": the model picks the smallest factor in [1, kAutoInertiaScaleMax]
  // at which the rotational rows of its stability estimate no longer exceed the translational
  // (and contact) ones, i.e. it scales only as far as the rotational modes bound dt; 1 on a
  // mesh whose top mode is translational (docs/model.md).
  bool inertia_scale_auto = false;
  // Integrate the orientation of spheres that no element joins (loose spheres). Nothing in
  // the model reads it (contacts use w, not q), so by default it stays at its initial value
  // and only the angular velocity is integrated (docs/model.md, "Orientations of loose
  // spheres"); true for run files whose loose spheres' orientations follow their spin.
  bool orient_loose_spheres = false;
  // Blow-up detection by the energy budget, checked at every frame: the run fails when the
  // total energy has grown by more than this fraction of the energy moved so far (a slowly
  // growing instability never reaches the speed limit); 0 = off.
  double energy_tolerance = 0.01;
  // Where t_end and dt were given, for messages: the scene's keys, or the options of the
  // command line that replaced them ("--t-end", "--dt").
  std::string t_end_key = "simulation.t_end", dt_key = "simulation.dt";

  // The one owner of the values' ranges (OptionViolation): t_end, dt, output_interval > 0,
  // dt_safety 0 (the integrator's default) or in (0, 2], gravity finite, global_damping,
  // energy_tolerance >= 0, inertia_scale >= 1 unless inertia_scale_auto.
  std::optional<OptionViolation> FirstViolation() const;
  // Throws InputError naming `source`, simulation.KEY and the value of the first violation.
  void Validate(std::string_view source) const;
};

// Concrete (or any isotropic material) of an element. Damping coefficients are the paper's
// Table "tabY-th-damp" defaults.
struct Material {
  std::string name;
  double E = 30e9;        // Young's modulus [Pa]
  double G = 15e9;        // shear modulus [Pa]
  double density = 2500;  // [kg/m^3]
  double gamma_L = 100;   // axial damping [N s/m]
  double gamma_T = 1;     // torsional damping [N m s]
  double gamma_B = 10;    // bending damping [N m s]
  // Plasticity and failure (used once the plastic law is enabled; see docs/scene-format.md).
  double f_c = 20e6;       // compressive yield stress of concrete [Pa]
  double eps_uc = 0.0035;  // ultimate shortening of concrete [-]
  double E_s = 200e9;      // steel Young's modulus [Pa]
  double f_y = 440e6;      // steel yield stress [Pa]
  double eps_us = 0.05;    // ultimate strain of steel [-]
};

// Cross section. Local axes: x along the element, bending about y uses Iy, about z uses Iz.
// For a rectangle, h is measured along local z and b along local y (Iy = b h^3 / 12).
struct Section {
  std::string name;
  double A = 0, Iy = 0, Iz = 0, J = 0;  // [m^2], [m^4]
  double b = 0, h = 0;                  // rectangle edges [m], 0 when given by A, Iy, Iz, J
  double rho_s = 0;                     // reinforcement ratio A_s / A [-]
  double t_s = 0.5;                     // fraction of reinforcement in tension in bending [-]
};

struct NodeRecord {
  std::int64_t id = 0;  // the scene's id (frame generator: 0..N-1)
  Vec3 x = Vec3::Zero();
  Vec3 v = Vec3::Zero();
  Vec3 w = Vec3::Zero();         // initial angular velocity [rad/s]
  std::optional<double> radius;  // default: 0.45 x shortest connected element
  std::optional<double> mass;    // default: Eq. (1), half of each connected element's mass
  Support support = Support::kFree;
  // Frame classification (frame generator only).
  MemberKind kind = MemberKind::kNone;
  std::int32_t storey = -1;  // floor level 1..n for floor nodes, column storey for columns
  std::int32_t panel = -1;   // slab panel id for interior slab nodes, else -1
};

struct ElementRecord {
  std::int32_t n0 = 0, n1 = 0;  // indices into Scene::nodes (not ids)
  std::int32_t material = 0;    // index into Scene::materials
  std::int32_t section = 0;     // index into Scene::sections
  MemberKind kind = MemberKind::kNone;
  std::int32_t storey = -1;
  std::string tag;  // [[element]] tag: a name for removal groups ([[protocol.sequence]] tags)
};

struct LoadRecord {
  std::int32_t node = 0;       // index into Scene::nodes
  Vec3 force = Vec3::Zero();   // [N], constant, world frame
  Vec3 moment = Vec3::Zero();  // [N m]
};

// The two readings of the slab's mass in the paper's Eq. (1) (FrameParams::slab_mass):
// kPortions lumps each L_s x L_s x h_s slab portion once, a quarter on each corner (the slab's
// true mass); kElements takes Eq. (1) literally, half of the mass of every EB element joined to
// the node, slab elements (section L_s x h_s, length L_s) included, so both grid directions
// count the slab (x 2 (n_b - 1) / n_b of its mass).
enum class SlabMass { kPortions, kElements };

// A block of bays of a frame's plan: the bays between column lines i0 < i1 along x and
// j0 < j1 along y (x in [x_i0, x_i1], y in [y_j0, y_j1]).
struct FrameBlock {
  int i0 = 0, i1 = 0, j0 = 0, j1 = 0;
};

// A setback ([[frame.setback]]): the storeys from `from_storey` up (up to the next setback) have
// only the bays of `block`, which lies within the block of the storey below.
struct FrameSetback {
  int from_storey = 2;
  FrameBlock block;
};

// Parameters of the paper's frame (Sec. "Construction of the framed structures"): cells_x x
// cells_y bays of width L and storeys of height H, or, for an irregular frame, per-bay widths,
// per-storey heights and setbacks (docs/frame.md).
struct FrameParams {
  int cells_x = 4, cells_y = 4, storeys = 4;
  double L = 4.0, H = 3.0;
  // Irregular frames: when not empty, the width of each bay along x (cells_x entries), along y
  // (cells_y) and the height of each storey (storeys), replacing L and H on that axis [m].
  std::vector<double> bays_x, bays_y, storey_heights;
  std::vector<FrameSetback> setbacks;  // by increasing from_storey, each within the one below

  double alpha = 1.0;                                      // cross-sectional scale factor
  double beta = 0.0;                                       // plastic capacity (plastic law)
  double lambda_c = 0.1, lambda_b = 0.1, lambda_s = 0.02;  // h = lambda * length * alpha
  double delta_c = 1.0, delta_b = 2.0 / 3.0;               // b = delta * h
  double rho_c = 0.0178, rho_b = 0.0058, rho_s = 0.0126;   // reinforcement ratios
  double dead_load = 285.0;                                // G_d [kg/m^2], extra mass on the floors
  double live_load = 667.0;  // Q [N/m^2], downward force on the floors
  int n_column = 0;          // elements per column; 0 = from h^e/L^e ~ 1
  int n_beam = 0;            // elements per beam (= slab grid n_b); 0 = from h^e/L^e ~ 1
  SlabMass slab_mass = SlabMass::kPortions;  // Eq. (1)'s slab term (slab_mass)
  Material concrete;                         // the paper's Table "tabMecPar" by default
};

// The two readings of the paper's ultimate rotation phi^th (PlasticityOptions).
enum class RotationThreshold { kExact, kTable };

// The plastic law and failure rule (paper Secs. "Plastic regime", "Element failure").
struct PlasticityOptions {
  bool enabled = false;  // true when the scene has a [plasticity] table
  double beta = 0.0;     // plastic capacity (frames: [frame] beta by default)
  double psi = 1.0;      // asymmetric reinforcement: psi A_s on the side not in tension
                         // under service load (beams and slabs, vertical bending)
  bool failure = true;   // remove elements that meet the failure rule
  // The rule's rotation term (failure_rotation): false = "max" (the paper's max over the ends
  // and both bending axes), true = "resultant" (per end, the root-sum-square of the two axes)
  bool rotation_resultant = false;
  // The ultimate rotation phi^th of Eqs. Tbreak/Cbreak (rotation_threshold). The paper's Table
  // "tabY-th-damp" gives phi^th = 2 eps_u,s L^e / h^e "~ 2 eps_u,s = 0.1" (its mesh rule makes
  // h^e / L^e ~ 1) and Fig. figPhases one beta phi^th per beta: kTable (the default) gives
  // every element the table's 2 eps_u,s; kExact evaluates 2 eps_u,s L^e / h^e per element (a
  // slab element, L/h ~ 5, gets ~0.5 rad). docs/model.md, "Readings of the paper".
  RotationThreshold rotation_threshold = RotationThreshold::kTable;

  // The ranges (OptionViolation): beta >= 0, psi in (0, 1]. Whether [plasticity] beta agrees
  // with [frame] beta is the scene reader's check (two tables).
  std::optional<OptionViolation> FirstViolation() const;
  // Throws InputError naming `source`, plasticity.KEY and the value of the first violation.
  void Validate(std::string_view source) const;
};

// A column segment by grid index (x = i L, y = j L) and storey (1 = ground storey).
struct ColumnRef {
  int i = 0, j = 0, storey = 1;
};

// A principal beam span of a frame's floor `storey` (z = storey H): from column line (i, j) to
// (i + 1, j) along x, or to (i, j + 1) along y.
struct BeamRef {
  enum class Axis { kX, kY } axis = Axis::kX;
  int i = 0, j = 0, storey = 1;
};

// A slab panel of a frame's floor `storey`: the slab elements of the bay x in (i L, (i + 1) L),
// y in (j L, (j + 1) L).
struct PanelRef {
  int i = 0, j = 0, storey = 1;
};

// One group of a timed removal sequence ([[protocol.sequence]]): elements removed together,
// `time` after the service equilibrium (after t = 0 without equilibration). Its items resolve
// to element indices with ForEachRemovalItem.
struct RemovalGroup {
  double time = 0.0;                   // [s]
  std::vector<ColumnRef> columns;      // frame column segments
  std::vector<BeamRef> beams;          // frame beam spans
  std::vector<PanelRef> slabs;         // frame slab panels
  std::vector<std::int64_t> elements;  // element indices (the order of [[element]], from 0)
  std::vector<std::string> tags;       // every element of each [[element]] tag
};

// The simulation protocol (paper Sec. "Simulating Progressive Collapse"): (i) equilibrate the
// intact structure under its service load (a static solve, or damped dynamic relaxation),
// (ii) remove columns, (iii) run until at rest or t_end.
struct ProtocolOptions {
  bool enabled = false;  // true when the scene has a [protocol] table
  bool equilibrate = true;
  // Dynamic by default: the static solve does not converge on the paper's plasticised frame
  // (461 s spent before giving up at load factor 0.61; docs/model.md).
  EquilibriumMethod equilibrium = EquilibriumMethod::kDynamic;
  // A static solve that does not reach the full load hands its last converged state to damped
  // dynamic relaxation (true) or stops the run with end_phase "no-equilibrium" (false).
  bool static_fallback = true;
  // The static solve ends at the first load step at which an element yields: the service
  // status is then "plasticised" and the run ends (end_phase "yield"). `rubble sweep`'s
  // alpha_y_I boundary sets it.
  bool static_stop_at_yield = false;
  double relax_damping = 20.0;       // [1/s] global damping during the dynamic equilibration
  double relax_t_max = 1.0;          // [s] longest dynamic equilibration
  double rest_kinetic_energy = 1.0;  // [J] "at rest" threshold
  double rest_duration = 0.05;       // [s] kinetic energy below the threshold this long
  // Collapse phase: "at rest" also when the kinetic energy stays below this fraction of its
  // peak since the removal (a creeping heap never reaches an absolute threshold); 0 = off.
  double rest_relative = 0.0;
  // Collapse phase: end the run ("quiet") once, for this long [s], no element has failed or
  // yielded, the largest failure index has stayed below quiet_margin, and neither it nor the
  // kinetic energy has grown (their peaks over the last half of that time at most those over
  // the half before): a frame that holds and vibrates on, far enough from failing, which never
  // reaches the rest threshold. 0 = off. docs/model.md, "Protocol".
  double quiet_duration = 0.0;
  double quiet_margin = 0.8;
  // Ensembles of a chaotic collapse: at the removal every free node gets a random velocity of
  // this magnitude [m/s] in a random direction, drawn from `seed` (0 = no perturbation).
  double perturbation = 0.0;
  std::int64_t seed = 1;
  std::vector<ColumnRef> remove;  // default: central column of the y = 0 facade, storey 1
  double removal_delay = 0.0;     // [s] after the equilibrium
  // A timed removal sequence instead of `remove` at `removal_delay` (the scene reader refuses
  // both at once): groups by increasing time, each element in one group at most.
  std::vector<RemovalGroup> sequence;
  bool stop_at_rest = true;  // end the collapse phase once at rest
  // Runs that decide a boundary (`rubble sweep`): end once the service equilibrium is reached
  // (end_phase "equilibrium"), or at the first element failure after the removal
  // (end_phase "failure").
  bool stop_at_equilibrium = false;
  bool stop_at_failure = false;

  // The ranges (OptionViolation): relax_damping, relax_t_max, rest_kinetic_energy,
  // rest_duration > 0; rest_relative, quiet_margin in [0, 1); quiet_duration, perturbation,
  // removal_delay >= 0; seed an int; the sequence's times >= 0 and increasing. The scene reader
  // checks what needs the structure (the removals' columns and elements) and that `sequence`
  // and `remove` are not both given.
  std::optional<OptionViolation> FirstViolation() const;
  // Throws InputError naming `source`, protocol.KEY and the value of the first violation.
  void Validate(std::string_view source) const;
  // FirstViolation's rule of one group's time, after the groups `earlier`: sequence[k].time
  // (k = earlier.size()) >= 0 and later than sequence[k - 1]'s. The scene reader checks each
  // group's time with it before the group's items.
  static std::optional<OptionViolation> SequenceTimeViolation(std::span<const RemovalGroup> earlier,
                                                              double time);
};

// Material scatter ([scatter] table; docs/scene-format.md, construction in docs/model.md,
// "Material scatter"): per-element random multipliers of the strengths f_y, f_c and eps_us,
// drawn from `seed` (scatter.hpp). Acts through the plastic law only.
enum class ScatterDistribution { kLognormal, kNormal };
struct ScatterOptions {
  bool enabled = false;  // true when the scene has a [scatter] table
  ScatterDistribution distribution = ScatterDistribution::kLognormal;
  std::int64_t seed = 1;  // [scatter] seed, else [protocol] seed (ensemble members vary it)
  // Coefficients of variation of the multipliers (mean 1) [-]; 0 = that strength is exact.
  double cv_f_y = 0.0, cv_f_c = 0.0, cv_eps_us = 0.0;
  double correlation_length = 0.0;  // [m]; 0 = independent per element

  // The ranges (OptionViolation), keyed by the table's names: f_y, f_c, eps_us (the cv_*) and
  // correlation_length >= 0; a correlated field (correlation_length > 0) is lognormal. The
  // scene reader checks what needs other tables (the structure's extent, [plasticity]).
  std::optional<OptionViolation> FirstViolation() const;
  // Throws InputError naming `source`, scatter.KEY and the value of the first violation.
  void Validate(std::string_view source) const;
};

// Coefficients of one kind of contact (paper Table "tabMDimpacts"; law in contact.hpp and
// docs/contacts.md).
struct ContactCoefficients {
  double Y = 1e7;        // overlap stiffness [N/m^3]: elastic force Y x overlap volume
  double gamma_n = 5e4;  // normal damping [N s/m]
  double mu = 5e3;       // Coulomb cap of the tangential force, mu x normal force [-]
  double gamma_t = 5e3;  // dynamic (viscous) sliding friction [N s/m]
  double gamma_w = 50;   // rolling friction [N m s]
  // Static friction coefficient of the spring law (friction = "spring") [-]: the tangential
  // force stays below mu_static x normal force. Not in the paper (its law is viscous).
  double mu_static = 0.6;
};

// Contacts between spheres and with the ground plane z = 0 ([contact] table).
struct ContactOptions {
  bool enabled = false;  // the parser turns it on for a [contact] table or loose spheres
  bool ground = true;    // spheres touch the ground plane z = 0
  ContactCoefficients sphere_sphere;
  ContactCoefficients sphere_ground{5e7, 1e5, 1e4, 1e4, 100};  // the paper's superscript g
  double skin = 0;           // [m] Verlet-list skin; 0 = automatic (0.25 x mean radius)
  double max_overlap = 0.1;  // overlap / radius assumed by the time-step estimate [-]
  FrictionLaw friction = FrictionLaw::kViscous;  // the paper's law by default
  // Spring law: tangential stiffness k_t = tangential_stiffness x Y pi a^2 (the normal contact
  // stiffness; Mindlin's ratio 2 (1 - nu) / (2 - nu) is 1 for the paper's E = 2 G) [-].
  double tangential_stiffness = 1.0;
  // Sleeping (docs/contacts.md, "Sleeping spheres"; not in the paper): a sphere without intact
  // elements and supports that moves slower than sleep_velocity (|v| and |w| r) for sleep_time
  // is frozen until a listed neighbour moves faster than sleep_velocity. 0 = off.
  double sleep_velocity = 0.0;  // [m/s]
  double sleep_time = 0.1;      // [s]

  // The one owner of the values' ranges (OptionViolation): the rules of kContactKeys (below),
  // keyed by the table's names (Y, gamma_n_ground, ...); nullopt when all are valid. Sleeping's
  // need of the Verlet integrator is the scene reader's check (two tables).
  using Violation = OptionViolation;
  std::optional<Violation> FirstViolation() const;
  // Throws InputError naming `source` (a file, or "<scene>"), contact.KEY and the value of the
  // first violation (ContactModel::Initialize; the scene reader names the value as written).
  void Validate(std::string_view source) const;
};

// A key of the [contact] table: the member it sets, of ContactOptions or of ContactCoefficients
// (NAME sets sphere_sphere's, NAME_ground sphere_ground's; with one_key NAME sets both), and a
// number's range. kContactKeys is the one list of the keys: the scene reader reads them
// (ReadContact), ContactOptions::FirstViolation checks them and the reader's allowed-keys
// message lists them, all in the table's order, a run of ContactCoefficients rows giving its
// NAMEs, then its NAME_grounds. A new key is a row; a value of a new type (an enum with its
// EnumNames) is also a member type of `member`.
struct ContactKey {
  const char* name;
  std::variant<bool ContactOptions::*, double ContactOptions::*, FrictionLaw ContactOptions::*,
               double ContactCoefficients::*>
      member;
  OptionRule rule = OptionRule::kAny;
  bool one_key = false;
};
inline constexpr ContactKey kContactKeys[] = {
    {"enabled", &ContactOptions::enabled},
    {"ground", &ContactOptions::ground},
    {"Y", &ContactCoefficients::Y, OptionRule::kPositive},
    {"gamma_n", &ContactCoefficients::gamma_n, OptionRule::kNonNegative},
    {"mu", &ContactCoefficients::mu, OptionRule::kNonNegative},
    {"gamma_t", &ContactCoefficients::gamma_t, OptionRule::kNonNegative},
    {"gamma_w", &ContactCoefficients::gamma_w, OptionRule::kNonNegative},
    {"skin", &ContactOptions::skin, OptionRule::kNonNegative},  // 0: automatic
    {"max_overlap", &ContactOptions::max_overlap, OptionRule::kUnit},
    {"friction", &ContactOptions::friction},
    {"mu_static", &ContactCoefficients::mu_static, OptionRule::kNonNegative},
    {"tangential_stiffness", &ContactOptions::tangential_stiffness, OptionRule::kPositive},
    {"sleep_velocity", &ContactOptions::sleep_velocity, OptionRule::kNonNegative},  // 0: off
    {"sleep_time", &ContactOptions::sleep_time, OptionRule::kPositive},
};

namespace detail {
template <class M>
inline constexpr bool kCoefficientMember = false;
template <class T>
inline constexpr bool kCoefficientMember<T ContactCoefficients::*> = true;
}  // namespace detail

// Calls f(key, rule, value, others...) for each key of kContactKeys in the table's order, `value`
// the member of `o` (a ContactOptions, const or not) that the key sets and `others` the
// sphere-ground one of a one_key row.
template <class Options, class F>
void ForEachContactKey(Options& o, F&& f) {
  const auto call = [&](const ContactKey& row, const std::string& key, bool ground) {
    std::visit(
        [&](auto m) {
          if constexpr (!detail::kCoefficientMember<decltype(m)>) {
            f(key, row.rule, o.*m);
          } else if (row.one_key) {
            f(key, row.rule, o.sphere_sphere.*m, o.sphere_ground.*m);
          } else {
            // Not (ground ? ... : ...).*m, of which GCC 12 makes a copy.
            auto& coefficients = ground ? o.sphere_ground : o.sphere_sphere;
            f(key, row.rule, coefficients.*m);
          }
        },
        row.member);
  };
  const auto per_surface = [](const ContactKey& row) {
    return !row.one_key &&
           std::visit([](auto m) { return detail::kCoefficientMember<decltype(m)>; }, row.member);
  };
  const std::size_t n = std::size(kContactKeys);
  for (std::size_t k = 0; k < n;) {
    std::size_t end = k;
    while (end < n && per_surface(kContactKeys[end])) ++end;
    if (end == k) {
      call(kContactKeys[k], kContactKeys[k].name, false);
      ++k;
      continue;
    }
    for (std::size_t i = k; i < end; ++i) call(kContactKeys[i], kContactKeys[i].name, false);
    for (std::size_t i = k; i < end; ++i) {
      call(kContactKeys[i], std::string(kContactKeys[i].name) + "_ground", true);
    }
    k = end;
  }
}

struct Scene {
  std::string source_path;  // file it came from ("" when built in code)
  std::string source_text;  // the TOML text, stored in the run file
  SimulationOptions simulation;
  PlasticityOptions plasticity;
  ProtocolOptions protocol;
  ContactOptions contact;
  ScatterOptions scatter;
  std::optional<FrameParams> frame;  // set when the frame generator made the structure
  std::vector<Material> materials;
  std::vector<Section> sections;
  std::vector<NodeRecord> nodes;
  std::vector<ElementRecord> elements;
  std::vector<LoadRecord> loads;
};

// Validate of every options struct of `scene` ([simulation], [plasticity], [protocol],
// [contact], [scatter]), naming scene.source_path ("<scene>" when empty): the Simulation
// constructor's first check, so that a Scene built in code meets the scene reader's ranges.
void ValidateOptions(const Scene& scene);

// The items of a removal group and their elements, in the group's order: columns (each bottom
// to top), beams (along their axis), slab panels, element indices, tags (the last three by
// element index): item(list, k, elements) for item k of list "columns", "beams", "slabs",
// "elements" or "tags". An item that matches nothing gives no elements; an item outside the
// frame or the element range throws InputError (the scene reader refuses both with the
// item's key). The one resolution of removals: the reader's checks and Simulation's lists.
void ForEachRemovalItem(
    const Scene& scene, const RemovalGroup& group,
    const std::function<void(std::string_view list, std::size_t k, const std::vector<int>&)>& item);

// ---- Helpers shared by the scene parser, the frame generator and other input readers ----

// The one-line message of an InputError: "FILE: key 'KEY': value 'VALUE': WHAT".
// `file` is printed as given; "<scene>" when empty.
std::string InputErrorMessage(std::string_view file, std::string_view key, std::string_view value,
                              std::string_view what);
// Shortest decimal that reads back to x exactly ("0.1", "3e+10", "1e-04", "nan", "-inf").
std::string FormatNumber(double x);
// "[x, y, z]" with FormatNumber components.
std::string FormatVec3(const Vec3& v);

// Inverses of ToString (ParseName): the lower-case names "gear5" | "verlet", "free" | "pinned" |
// "clamped" (MemberKind: outcomes.hpp). std::nullopt for anything else.
inline std::optional<IntegratorKind> ParseIntegratorKind(std::string_view s) {
  return ParseName<IntegratorKind>(s);
}
inline std::optional<EquilibriumMethod> ParseEquilibriumMethod(std::string_view s) {
  return ParseName<EquilibriumMethod>(s);
}
inline std::optional<FrictionLaw> ParseFrictionLaw(std::string_view s) {
  return ParseName<FrictionLaw>(s);
}
inline std::optional<Support> ParseSupport(std::string_view s) { return ParseName<Support>(s); }

// Saint-Venant torsion constant of a solid b x h rectangle, with a = max(b, h), c = min(b, h):
//   J = a c^3 (1/3 - 0.21 (c/a) (1 - c^4 / (12 a^4)))
// (Roark's approximation, within 0.5 % of the series solution for every aspect ratio) [m^4].
double RectangleTorsionConstant(double b, double h);
// A b x h rectangle (h along local z): A = b h, Iy = b h^3 / 12, Iz = h b^3 / 12,
// J = RectangleTorsionConstant(b, h); rho_s and t_s keep their defaults.
Section RectangleSection(std::string name, double b, double h);

// Throws InputError unless every field of `m` is finite and in range (moduli, density, strengths,
// strains > 0; damping coefficients >= 0). Keys in the message are `key_prefix` + "." + field.
void ValidateMaterial(const Material& m, std::string_view file, std::string_view key_prefix);

}  // namespace rubble
