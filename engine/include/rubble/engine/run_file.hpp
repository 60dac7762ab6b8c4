// Run files: the HDF5 time series of one simulation (schema: docs/hdf5-schema.md).
//
// The engine fills a RunStatic once and a Frame per output time; RunWriter appends them to the
// file and flushes after every frame, so a killed run leaves a readable file up to its last
// frame. RunReader opens a run file for analysis, rendering and `rubble info`; it checks the
// schema and throws InputError (one line naming the file and the dataset) on anything wrong.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

inline constexpr int kRunFileFormatVersion = 1;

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
  // Sum that stays constant up to integrator error.
  double Total() const {
    return kinetic + elastic + gravitational + external + damping + plastic + contact_elastic +
           contact_dissipated + removed;
  }
  // The energy set in motion since `start`: stored (kinetic, elastic, contact) plus the work
  // of gravity and of the loads. The scale of budget errors (analysis, blow-up detection).
  double MovedSince(const Energies& start) const {
    return kinetic + elastic + contact_elastic + std::abs(gravitational - start.gravitational) +
           std::abs(external - start.external);
  }
};

// The energy accounts by name, in the order of the run file's /energy group: the one list that
// writers, readers, `rubble info` and the Python module iterate (a new account is a member of
// Energies, a term of Total(), and a row here).
struct EnergyField {
  const char* name;
  double Energies::*member;
};
inline constexpr std::array<EnergyField, 9> kEnergyFields{{
    {"kinetic", &Energies::kinetic},
    {"elastic", &Energies::elastic},
    {"gravitational", &Energies::gravitational},
    {"external", &Energies::external},
    {"damping", &Energies::damping},
    {"plastic", &Energies::plastic},
    {"contact_elastic", &Energies::contact_elastic},
    {"contact_dissipated", &Energies::contact_dissipated},
    {"removed", &Energies::removed},
}};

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

// A write to a run file or its sidecar failed after the file was created: the device is full,
// the file size limit (ulimit -f) is reached, an I/O error. The run fails (exit code 1), it is
// not bad input. What the writer did about the file is in RunWriter's comment.
class WriteError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RunWriterOptions {
  // Before the static part and each frame, check that the free space of the device and the
  // file size limit leave room for it and for a status that says why not (kRoomMargin). When
  // they do not, nothing of the frame is written. Off only to test the write-error path.
  bool check_room = true;
  // Threads that pack (shuffle and deflate) a frame's compressed rows at once, before HDF5
  // writes them (the run's own threads: `rubble run` passes its --threads). The file is the
  // same at any count.
  int threads = 1;
};

// Room kept free beyond the data of a frame: HDF5 allocates metadata and the scalar series'
// chunks (1024 frames each) as it goes, and the final status needs a little.
inline constexpr std::uint64_t kRoomMargin = 256 * 1024;

// One writer per run file: a RunWriter holds an exclusive flock on the sidecar (path with
// .xmf) from before it truncates `path` until Close, not on the HDF5 file itself, so readers
// (rubble info, h5py with HDF5's own locking) can open the run file while it is written.
//
// Write errors (WriteError): when the room check finds too little space, the writer records
// status "failed: ..." (why) and closes the file cleanly, without the frame. When a write
// fails anyway (another process filled the device, an I/O error), the HDF5 file is abandoned
// as a SIGKILL would leave it: not flushed or closed again (HDF5 would write metadata
// describing data that never reached the disk; its superblock then claims more bytes than the
// file has, and no reader opens it), so it stays as of the last completed frame and its
// status says "running"; the writer then sets the superblock's end-of-file address back to the
// file's size if the failed flush had written a larger one (else no reader opens the file).
// An abandoned file stays open inside this process's HDF5 library: open it again (RunReader)
// from another process, not this one. Either way every later call is a no-op or throws
// WriteError again.
class RunWriter {
 public:
  // Creates (truncates) `path` and writes the static part. Throws InputError when the file
  // cannot be created or another writer holds it, WriteError when writing the static part
  // fails (the files are then removed). Also writes an XDMF sidecar (path with .xmf).
  RunWriter(const std::string& path, const RunStatic& run, const RunWriterOptions& options = {});
  // Opens the existing run file `path` to continue it from `from` (read from it with
  // RunReader::ReadCheckpoint; `rubble run --resume`): takes the lock, checks that `from` is
  // still its newest checkpoint and that its series have the run's node and element counts
  // (else InputError, one line naming the file, and the file is left as it was), then drops
  // the frames after from.frames, sets `status` back to "running" and rewrites the sidecar for
  // the frames kept. Appends continue at frame from.frames.
  RunWriter(const std::string& path, const RunStatic& run, const Checkpoint& from,
            const RunWriterOptions& options = {});
  // Throws InputError when another RunWriter (in any process) holds `path` now.
  static void CheckNotInUse(const std::string& path);
  // The sidecar of a run file: path with its extension replaced by .xmf.
  static std::string XdmfPathFor(const std::string& path);
  ~RunWriter();
  RunWriter(const RunWriter&) = delete;
  RunWriter& operator=(const RunWriter&) = delete;

  // Appends one frame (sizes must match the static part) and flushes the file. Throws
  // WriteError (see above).
  void Append(const Frame& frame);
  // Stores `checkpoint` (checkpoint.frames <= NumFrames()) in the slot of /checkpoint that
  // does not hold the newest one: its mark is removed and flushed, the arrays are written and
  // flushed, then the mark (`sequence`) is written and flushed, so a kill at any point leaves
  // at least the previous checkpoint valid. Throws WriteError like Append.
  void WriteCheckpoint(const Checkpoint& checkpoint);
  // Records the final status ("completed", "failed: ...") as the root attribute `status`,
  // flushes and closes. Called by the destructor with "interrupted" if not called.
  void Close(const std::string& status);
  // Sets (or replaces) a root attribute, e.g. `end_phase`, and flushes. Not for the attributes
  // the schema defines (format_version, scene, status, ...): those throw std::invalid_argument.
  void SetAttribute(const std::string& name, const std::string& value);
  void SetAttribute(const std::string& name, const char* value);
  void SetAttribute(const std::string& name, double value);
  std::int64_t NumFrames() const;
  // A write failed (WriteError was thrown); the file is closed or abandoned.
  bool failed() const;
  const std::string& path() const;
  const std::string& xdmf_path() const;  // the sidecar: path with its extension replaced by .xmf

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Adds (or replaces) the plastic law's element data in an existing run file that no RunWriter
// holds, laid out as RunWriter writes them (docs/hdf5-schema.md): for tests and
// post-processing tools. AddElementSeries: `name` is an element series of
// kElementSeriesFields ("damage", "plastic"), `values` its NumFrames() x E values (row-major,
// RunReader's frame count). AddFailureCause: /elements/failure_cause [E]. The per-frame XDMF
// views and the sidecar are not updated. Throws InputError (one line naming the file).
void AddElementSeries(const std::string& path, const std::string& name,
                      const std::vector<double>& values);
void AddFailureCause(const std::string& path, const std::vector<std::int8_t>& cause);

// A root attribute of a run file as read back: a string or a number (integers as double).
struct RunAttribute {
  std::string name;
  bool is_string = false;
  std::string text;   // when is_string
  double number = 0;  // otherwise
};

class RunReader {
 public:
  // Opens and validates; throws InputError naming the file and the missing/bad dataset.
  explicit RunReader(const std::string& path);
  ~RunReader();
  RunReader(const RunReader&) = delete;
  RunReader& operator=(const RunReader&) = delete;

  const RunStatic& Static() const;
  std::int64_t NumFrames() const;
  std::vector<double> Times() const;
  std::string StatusText() const;           // root attribute `status`: "failed: WHY", ...
  std::optional<RunStatus> Status() const;  // its kind; std::nullopt for an unknown text
  // Reads frame k (0 <= k < NumFrames()) into `frame`, reusing its buffers: with the plastic
  // law's failure_cause, damage and plastic when the file has them (else they are cleared).
  // failure_time and failure_cause are the final ones (the datasets are kept current at every
  // frame); compare failure_time with frame.time to know which elements were intact at that
  // frame.
  void ReadFrame(std::int64_t k, Frame& frame) const;
  // Only /nodes/position of frame k (resized to N): a quarter of ReadFrame's reading, for
  // passes over every frame.
  void ReadPositions(std::int64_t k, std::vector<Vec3>& position) const;
  // The plastic law's element data (docs/hdf5-schema.md), each present or not: files of the
  // elastic law have none of them (Static().has_plasticity: all three are present). A dataset
  // that is present but of the wrong type or shape is an InputError of the constructor.
  bool HasFailureCause() const;
  bool HasDamage() const;
  bool HasPlastic() const;
  // /elements/failure_cause [E] (FailureCause as int; the final one); empty when absent.
  std::vector<std::int8_t> ReadFailureCause() const;
  // Row k of /elements/damage or /elements/plastic into `out` ([E]). Throws InputError when
  // the file has no such dataset, std::out_of_range when k is not a frame.
  void ReadDamage(std::int64_t k, std::vector<double>& out) const;
  void ReadPlastic(std::int64_t k, std::vector<double>& out) const;
  // The newest complete checkpoint (/checkpoint), or nullopt when there is none (a run file
  // of a rubble without checkpoints, a run killed before its first one, a damaged slot).
  std::optional<Checkpoint> ReadCheckpoint() const;
  // Energies of every frame, in one read.
  std::vector<Energies> ReadEnergies() const;
  // Every root attribute, sorted by name (the schema's and any added with SetAttribute).
  std::vector<RunAttribute> Attributes() const;
  // One root attribute; std::nullopt when absent or of the other kind.
  std::optional<std::string> StringAttribute(const std::string& name) const;
  std::optional<double> NumberAttribute(const std::string& name) const;
  const std::string& path() const;

 private:
  // Row k of kElementSeriesFields[i].
  void ReadElementSeries(std::size_t i, std::int64_t k, std::vector<double>& out) const;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rubble
