// The records of a run in memory: its energy accounts (Energies), its static part (RunStatic),
// the state at one output time (Frame) and the complete dynamic state for checkpoint and resume
// (Checkpoint). The physics fills them (Model, Simulation), the run file stores them and reads
// them back (run_file.hpp: RunWriter, RunReader); these records need neither.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "rubble/engine/scene.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

// Energies at one instant [J]. Accumulated quantities (damping, plastic, contact_dissipated,
// removed) are integrals from t = 0. Conserved sum: see Total().
struct Energies {
  double kinetic = 0;             // translational + rotational
  double elastic = 0;             // strain energy of intact elements
  double gravitational = 0;       // sum m g.z relative to z = 0 (= -m gravity . x)
  double external = 0;            // potential of constant nodal loads, -sum F.(x - x0)
  double damping = 0;             // dissipated by element internal and global damping
  double plastic = 0;             // dissipated by plastic flow
  double contact_elastic = 0;     // stored in contact overlaps
  double contact_dissipated = 0;  // dissipated by contact damping and friction
  double removed = 0;             // carried off by removed (failed or deleted) elements
  // Sum that stays constant up to integrator error: every account of kEnergyFields, in its
  // order (below).
  double Total() const;
  // The energy set in motion since `start`: stored (kinetic, elastic, contact) plus the work
  // of gravity and of the loads. The scale of budget errors (analysis, blow-up detection).
  double MovedSince(const Energies& start) const {
    return kinetic + elastic + contact_elastic + std::abs(gravitational - start.gravitational) +
           std::abs(external - start.external);
  }
};

// The energy accounts by name, in the order of the run file's /energy group: the one list that
// Total(), writers, readers, checkpoints, `rubble info`, analysis and the Python module iterate
// (a new account is a member of Energies and a row here).
struct EnergyField {
  const char* name;
  double Energies::*member;
  // An account added after run-file format 1, a row after every required one: absent from the
  // files and checkpoints of an older rubble, it reads there as 0 (the reader, the run loop's
  // run/energy_start), and a run resumed in such a file goes on without it (the writer).
  bool optional = false;
};
inline constexpr auto kEnergyFields = std::to_array<EnergyField>({
    {"kinetic", &Energies::kinetic},
    {"elastic", &Energies::elastic},
    {"gravitational", &Energies::gravitational},
    {"external", &Energies::external},
    {"damping", &Energies::damping},
    {"plastic", &Energies::plastic},
    {"contact_elastic", &Energies::contact_elastic},
    {"contact_dissipated", &Energies::contact_dissipated},
    {"removed", &Energies::removed},
});
// The accounts every run file has (those of run-file format 1): the rows before the optional.
inline constexpr std::size_t kRequiredEnergyFields = [] {
  std::size_t n = 0;
  while (n < kEnergyFields.size() && !kEnergyFields[n].optional) ++n;
  return n;
}();
static_assert(
    [] {
      for (std::size_t k = kRequiredEnergyFields; k < kEnergyFields.size(); ++k) {
        if (!kEnergyFields[k].optional) return false;
      }
      return true;
    }(),
    "kEnergyFields: an optional account goes after every required one");

inline double Energies::Total() const {
  double total = this->*kEnergyFields[0].member;
  for (std::size_t k = 1; k < kEnergyFields.size(); ++k) total += this->*kEnergyFields[k].member;
  return total;
}

// Everything about a run that does not change with time.
struct RunStatic {
  std::string scene_text;  // the input TOML
  std::string scene_path;
  std::string integrator;  // "gear5" | "verlet"
  double dt = 0;           // [s]
  double dt_estimate = 0;  // [s] stability estimate the engine computed
  // Nodes [N]
  std::vector<std::int64_t> node_id;
  std::vector<double> mass, radius, inertia;
  std::vector<std::int8_t> support;  // Support as int
  std::vector<Vec3> initial_position;
  // Elements [E]
  std::vector<std::int32_t> connectivity;  // 2 per element, node indices (0-based)
  std::vector<double> rest_length;
  // Frame generator classification (empty vectors when the scene is explicit)
  bool has_plasticity = false;  // frames carry failure_cause, damage, plastic
  // [scatter]: each element's f_y [Pa], f_c [Pa] and eps_us [-] (/elements/f_y, ...); empty
  // vectors without it.
  std::vector<double> strength_f_y, strength_f_c, strength_eps_us;
  bool has_frame = false;
  FrameParams frame;
  std::vector<std::int8_t> node_kind;  // MemberKind as int
  std::vector<std::int32_t> node_storey, node_panel;
  std::vector<std::int8_t> element_kind;
  std::vector<std::int32_t> element_storey;

  std::size_t NumNodes() const { return mass.size(); }
  std::size_t NumElements() const { return rest_length.size(); }
};

// The state at one output time. Buffers are reused from frame to frame.
struct Frame {
  double time = 0;
  std::int64_t step = 0;
  std::vector<Vec3> position, velocity, angular_velocity;
  std::vector<Quat> orientation;
  std::vector<double> failure_time;  // [E], +inf while the element is intact
  // With the plastic law (RunStatic::has_plasticity), else empty:
  std::vector<std::int8_t> failure_cause;  // [E] FailureCause as int (0 intact)
  std::vector<double> damage;              // [E] failure-rule index, clamped to [0, 1]
  std::vector<double> plastic;             // [E] normalised plastic deformation (plastic.hpp)
  Energies energies;
};

// The plastic law's per-frame element series, /elements/NAME [F, E] f64, in the order the
// writer appends them: the one list that the writer (series, per-frame views), the reader
// (crash recovery, ReadFrame) and the XDMF sidecar iterate (a new per-frame element field is
// a member of Frame, a row here and a row of docs/hdf5-schema.md).
struct ElementSeriesField {
  const char* name;
  std::vector<double> Frame::*member;
};
inline constexpr std::array<ElementSeriesField, 2> kElementSeriesFields{{
    {"damage", &Frame::damage},
    {"plastic", &Frame::plastic},
}};

// The complete dynamic state of a run, for checkpoint and resume (docs/hdf5-schema.md,
// "Checkpoint"): named arrays that the engine fills (Simulation::SaveState and the run loop)
// and restores, and that RunWriter stores in the run file's /checkpoint group and RunReader
// reads back, bit for bit. Names are paths inside a checkpoint slot ("model/x"); an array has
// `rows` rows of `cols` elements (cols = 1: a plain vector; a scalar is one row).
enum class StateType : std::uint8_t { kF64, kI64, kI32, kI8, kU8 };

struct StateArray {
  std::string name;
  StateType type = StateType::kF64;
  std::uint64_t rows = 0, cols = 1;
  std::vector<std::uint8_t> bytes;  // rows * cols elements in native (little-endian) layout
};

// Element type and columns of the vector element types the state uses.
template <typename T>
struct StateTraits;
template <>
struct StateTraits<double> {
  static constexpr StateType type = StateType::kF64;
  static constexpr std::uint64_t cols = 1;
};
template <>
struct StateTraits<std::int64_t> {
  static constexpr StateType type = StateType::kI64;
  static constexpr std::uint64_t cols = 1;
};
template <>
struct StateTraits<std::int32_t> {
  static constexpr StateType type = StateType::kI32;
  static constexpr std::uint64_t cols = 1;
};
template <>
struct StateTraits<std::int8_t> {
  static constexpr StateType type = StateType::kI8;
  static constexpr std::uint64_t cols = 1;
};
template <>
struct StateTraits<std::uint8_t> {
  static constexpr StateType type = StateType::kU8;
  static constexpr std::uint64_t cols = 1;
};
template <>
struct StateTraits<Vec3> {  // (x, y, z)
  static constexpr StateType type = StateType::kF64;
  static constexpr std::uint64_t cols = 3;
};
template <>
struct StateTraits<Quat> {  // Eigen's storage order (x, y, z, w)
  static constexpr StateType type = StateType::kF64;
  static constexpr std::uint64_t cols = 4;
};
std::size_t StateTypeSize(StateType type);
const char* ToString(StateType type);  // "float64", "int64", ...

class Checkpoint {
 public:
  // The run file's frames this state belongs to: frames [0, frames) are kept on resume, later
  // ones (written after the checkpoint, or the extra frame of an interruption) are dropped.
  std::int64_t frames = 0;
  std::int64_t step = 0;  // the step count of the state
  double time = 0;        // [s]
  // Set by RunReader: which slot of /checkpoint it came from and its sequence number (the
  // writer of a resumed run writes the other slot next, with the next number).
  int slot = -1;
  std::int64_t sequence = 0;
  std::vector<StateArray> arrays;

  // Adds `name`, or replaces its contents (reusing the buffer).
  void PutBytes(const std::string& name, StateType type, std::uint64_t rows, std::uint64_t cols,
                const void* data);
  template <typename T>
  void Put(const std::string& name, const std::vector<T>& v) {
    PutBytes(name, StateTraits<T>::type, v.size(), StateTraits<T>::cols, v.data());
  }
  template <typename T>
  void PutScalar(const std::string& name, T value) {
    PutBytes(name, StateTraits<T>::type, 1, StateTraits<T>::cols, &value);
  }
  // nullptr when absent.
  const StateArray* Find(const std::string& name) const;
  // Copies `name` into `out`. Throws InputError ("checkpoint array 'NAME': ...") when it is
  // missing, of another type or shape, or (rows >= 0) not of `rows` rows. Into `out`, or into
  // `fixed` (rows * cols elements; rows must be given).
  void GetBytes(const std::string& name, StateType type, std::uint64_t cols, std::int64_t rows,
                std::vector<std::uint8_t>* out, void* fixed) const;
  template <typename T>
  void Get(const std::string& name, std::vector<T>& out, std::int64_t rows = -1) const {
    std::vector<std::uint8_t> bytes;
    GetBytes(name, StateTraits<T>::type, StateTraits<T>::cols, rows, &bytes, nullptr);
    out.resize(bytes.size() / sizeof(T));
    if (!bytes.empty()) std::memcpy(static_cast<void*>(out.data()), bytes.data(), bytes.size());
  }
  template <typename T>
  T GetScalar(const std::string& name) const {
    T value{};
    GetBytes(name, StateTraits<T>::type, StateTraits<T>::cols, 1, nullptr, &value);
    return value;
  }
};

}  // namespace rubble
