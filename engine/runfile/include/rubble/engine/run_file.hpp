// Run files: the HDF5 time series of one simulation (schema: docs/hdf5-schema.md).
//
// The engine fills a RunStatic once and a Frame per output time (run_records.hpp); RunWriter
// appends them to the file and flushes after every frame, so a killed run leaves a readable file
// up to its last frame. RunReader opens a run file for analysis, rendering and `rubble info`; it
// checks the schema and throws InputError (one line naming the file and the dataset) on anything
// wrong.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/run_records.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/types.hpp"

namespace rubble {

inline constexpr int kRunFileFormatVersion = 1;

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
  // they do not, nothing of the frame is written. Off only to test the write-error path (the
  // reservation of the frame's blocks stays on).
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
// Write errors (WriteError): when the room check finds too little space, or the frame's blocks
// cannot be reserved past the end of the file (another process filled the device), the writer
// records status "failed: ..." (why) and closes the file cleanly, without the frame. When a
// write fails anyway (an I/O error, a file system that cannot reserve), the HDF5 file is
// abandoned as a SIGKILL would leave it: not flushed or closed again (HDF5 would write metadata
// describing data that never reached the disk), its status says "running", and the writer sets
// the superblock's end-of-file address back to the file's size if the failed flush had written
// a larger one (else no reader opens the file). It then usually holds every frame before the
// failed one, but not always: a flush that failed part-way can leave metadata pointing at
// blocks it never wrote (docs/RELIABILITY.md, section 1).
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
