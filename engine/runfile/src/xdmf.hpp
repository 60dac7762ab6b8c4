// The XDMF sidecar of a run file (docs/hdf5-schema.md, "The XDMF sidecar and ParaView"): a
// Temporal collection with one Grid per frame, naming the per-frame views /xdmf/frame_K/...
// that RunWriter writes into the run file. The sidecar also carries the writer's lock.
// Internal to rubble::engine; not a public header.
#pragma once

#include <sys/types.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "rubble/engine/run_file.hpp"

namespace rubble::runfile {

// Per-frame views for XDMF readers: /xdmf/frame_NNNNNN/{position, velocity, ...} are virtual
// datasets, each mapped onto one row of its series in this same file (no data are copied).
inline constexpr const char* kXdmfGroup = "/xdmf";

// "frame_000012": the group of frame k's views in kXdmfGroup.
std::string XdmfFrameName(std::int64_t k);
// The sidecar of a run file: path with its extension replaced by .xmf (path + ".xmf" when it
// already ends in .xmf).
std::string XdmfPathFor(const std::string& path);

// The file is laid out as header, grids, footer; a new frame overwrites the footer with
// "grid + footer" in one pwrite, so the sidecar is a complete document between appends and
// grows by O(1) per frame.
class XdmfSidecar {
 public:
  XdmfSidecar() = default;
  ~XdmfSidecar() { Release(); }
  XdmfSidecar(const XdmfSidecar&) = delete;
  XdmfSidecar& operator=(const XdmfSidecar&) = delete;

  // Opens (creates) the sidecar without truncating it and takes an exclusive flock on it: the
  // lock of the whole run file (RunWriter's comment). `h5_path` names the run in messages.
  void Lock(const std::string& xmf_path, const std::string& h5_path);
  // Closes the sidecar and so releases the lock.
  void Release();
  // Removes the sidecar when Lock created it (a run file that could not be written).
  void RemoveIfCreated();

  // Writes the empty collection (the file was locked by Lock).
  void Open(const std::string& h5_path, const RunStatic& run);

  // Adds the grid of frame k (0-based) at `time`; frames 0..k are then in the file.
  void AddFrame(std::int64_t k, double time);

 private:
  static const char* Footer() { return "    </Grid>\n  </Domain>\n</Xdmf>\n"; }
  void WriteAtEnd(const std::string& text, bool advance);
  void Pwrite(const std::string& text);
  // An HDF DataItem naming a whole static dataset.
  void Item(std::string& out, const std::string& dims, const char* number_type, int precision,
            const std::string& dataset) const;
  // Frame k of a series: the whole virtual dataset /xdmf/frame_k/NAME (RunWriter maps it onto
  // row k of the series), so every XDMF reader (Xdmf 3 and 2, meshio) reads just that frame.
  void Frame(std::string& out, const std::string& group, const std::string& dims,
             const char* number_type, int precision, const char* name) const;
  void AppendGrid(std::int64_t k, double time, std::string& out) const;

  std::string path_, h5_, grid_;
  std::size_t n_ = 0, e_ = 0;
  bool has_frame_ = false;
  bool has_plasticity_ = false;
  bool created_ = false;
  int fd_ = -1;
  off_t end_ = 0;  // where the footer starts
};

}  // namespace rubble::runfile
