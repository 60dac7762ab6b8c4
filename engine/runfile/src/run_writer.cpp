// RunWriter: creates, appends to, checkpoints and resumes run files (run_file.hpp; schema:
// docs/hdf5-schema.md; the crash-safety rules are in run_layout.hpp).
#include <fcntl.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>

#include "hdf5_util.hpp"
#include "row_packer.hpp"
#include "rubble/engine/run_file.hpp"
#include "run_layout.hpp"
#include "xdmf.hpp"

#ifndef RUBBLE_VERSION
#define RUBBLE_VERSION "unknown"
#endif

namespace rubble {
namespace {

using h5::Id;
using h5::Kind;
using namespace runfile;  // NOLINT(build/namespaces): the layout this file writes

constexpr unsigned kGzipLevel = 1;            // deflate level of per-frame node/element data
constexpr int kPackLevel = 1;                 // libdeflate's level for the rows it packs
constexpr hsize_t kScalarChunkFrames = 1024;  // frames per chunk of the scalar series
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr hsize_t kCheckpointChunkBytes = 1 << 20;  // at most this much per chunk

// Root attributes the schema defines; SetAttribute refuses them.
constexpr std::array<const char*, 8> kSchemaAttributes{
    "scene",      "scene_path", "format_version", "rubble_version",
    "integrator", "dt",         "dt_estimate",    "status"};

// A dataset extendible along its first (frame) axis, with the memory space of one frame.
struct Series {
  Id dset;
  Id mem;                    // [1, row...]
  std::vector<hsize_t> row;  // dims after the frame axis
  hid_t mem_type = H5T_NATIVE_DOUBLE;
  hsize_t row_elements = 1;
  // A compressed series whose frames this writer packs itself (row_packer.hpp); null when
  // HDF5's pipeline does it (uncompressed series, or a layout CanPackRows does not know).
  std::unique_ptr<h5::RowPacker> packer;
};

// Gives `s` a packer where its dataset's layout is the one the packer writes.
void EnablePacking(Series& s) {
  if (s.row_elements == 0 || !h5::CanPackRows(s.dset.get(), s.mem_type, s.row)) return;
  s.packer = std::make_unique<h5::RowPacker>(H5Tget_size(s.mem_type), s.row_elements, kPackLevel);
}
Series CreateSeries(hid_t loc, const char* name, Kind kind, std::vector<hsize_t> row, bool compress,
                    const void* fill) {
  Series s;
  s.row = std::move(row);
  s.mem_type = h5::MemoryType(kind);
  std::vector<hsize_t> dims{0}, max_dims{H5S_UNLIMITED}, chunk{compress ? 1 : kScalarChunkFrames};
  std::vector<hsize_t> one{1};
  for (hsize_t r : s.row) {
    dims.push_back(r);
    // A zero-length axis (a run without elements) cannot be chunked with a fixed maximum.
    max_dims.push_back(r == 0 ? H5S_UNLIMITED : r);
    chunk.push_back(std::max<hsize_t>(r, 1));
    one.push_back(r);
    s.row_elements *= r;
  }
  const int rank = static_cast<int>(dims.size());
  Id space = h5::Space(H5Screate_simple(rank, dims.data(), max_dims.data()));
  Id dcpl = h5::Plist(H5Pcreate(H5P_DATASET_CREATE));
  H5Pset_chunk(dcpl.get(), rank, chunk.data());
  if (fill != nullptr) H5Pset_fill_value(dcpl.get(), s.mem_type, fill);
  H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_IFSET);
  if (compress) {
    H5Pset_shuffle(dcpl.get());
    H5Pset_deflate(dcpl.get(), kGzipLevel);
  }
  s.dset = h5::Dataset(
      H5Dcreate2(loc, name, h5::FileType(kind), space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT));
  s.mem = h5::Space(H5Screate_simple(rank, one.data(), nullptr));
  if (!s.dset || !s.mem) {
    h5::Throw(std::string("cannot create dataset '") + name + "'");
  }
  if (compress) EnablePacking(s);
  return s;
}

// Writes `data` (one frame) as frame k, extending the dataset to k + 1 frames, through HDF5's
// pipeline; where its packer holds `data` packed (PackRows), only the extent: the chunk
// follows with WritePackedRow.
bool AppendRow(Series& s, hsize_t k, const void* data) {
  std::vector<hsize_t> dims{k + 1};
  dims.insert(dims.end(), s.row.begin(), s.row.end());
  if (H5Dset_extent(s.dset.get(), dims.data()) < 0) return false;
  if (s.row_elements == 0) return true;
  if (s.packer && s.packer->source() == data) return true;
  Id file_space = h5::Space(H5Dget_space(s.dset.get()));
  std::vector<hsize_t> start(dims.size(), 0), count(dims);
  start[0] = k;
  count[0] = 1;
  if (!file_space || H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr,
                                         count.data(), nullptr) < 0) {
    return false;
  }
  return H5Dwrite(s.dset.get(), s.mem_type, s.mem.get(), file_space.get(), H5P_DEFAULT, data) >= 0;
}

// A virtual dataset `name` in `group` of the shape of one row of `s`, mapped onto row k of the
// series `source` (its path in this file). Readers of the view see exactly that frame.
bool CreateRowView(hid_t group, const char* name, Kind kind, const Series& s, hsize_t k,
                   const char* source, const void* fill) {
  const int rank = static_cast<int>(s.row.size()) + 1;
  std::vector<hsize_t> dims{k + 1}, start(rank, 0), count{1};
  dims.insert(dims.end(), s.row.begin(), s.row.end());
  count.insert(count.end(), s.row.begin(), s.row.end());
  start[0] = k;
  Id view_space = h5::Space(H5Screate_simple(rank - 1, s.row.data(), nullptr));
  Id source_space = h5::Space(H5Screate_simple(rank, dims.data(), nullptr));
  Id dcpl = h5::Plist(H5Pcreate(H5P_DATASET_CREATE));
  if (!view_space || !source_space || !dcpl ||
      H5Sselect_hyperslab(source_space.get(), H5S_SELECT_SET, start.data(), nullptr, count.data(),
                          nullptr) < 0 ||
      (fill != nullptr && H5Pset_fill_value(dcpl.get(), s.mem_type, fill) < 0) ||
      H5Pset_virtual(dcpl.get(), view_space.get(), ".", source, source_space.get()) < 0) {
    return false;
  }
  Id view = h5::Dataset(H5Dcreate2(group, name, h5::FileType(kind), view_space.get(), H5P_DEFAULT,
                                   dcpl.get(), H5P_DEFAULT));
  return static_cast<bool>(view);
}

// An existing series of a run file (a resumed run), checked to have rows of shape `row`.
Series OpenSeries(hid_t loc, const std::string& name, Kind kind, std::vector<hsize_t> row,
                  const std::string& file) {
  const auto info = h5::Describe(loc, name);
  std::vector<hsize_t> want{0};
  want.insert(want.end(), row.begin(), row.end());
  if (!info || info->type != h5::ToString(kind) || info->dims.size() != want.size() ||
      !std::equal(info->dims.begin() + 1, info->dims.end(), want.begin() + 1)) {
    want[0] = info && !info->dims.empty() ? info->dims[0] : 0;
    throw InputError(file + ": cannot resume: dataset '" + name + "' is " +
                     (info ? info->type + " " + Dims(info->dims) : std::string("missing")) +
                     ", expected " + h5::ToString(kind) + " " + Dims(want) +
                     " (a run of another model)");
  }
  Series s;
  s.row = std::move(row);
  s.mem_type = h5::MemoryType(kind);
  std::vector<hsize_t> one{1};
  for (hsize_t r : s.row) {
    one.push_back(r);
    s.row_elements *= r;
  }
  s.dset = h5::Dataset(H5Dopen2(loc, name.c_str(), H5P_DEFAULT));
  s.mem = h5::Space(H5Screate_simple(static_cast<int>(one.size()), one.data(), nullptr));
  if (!s.dset || !s.mem) {
    throw InputError(file + ": cannot resume: cannot open dataset '" + name +
                     "': " + h5::ErrorText());
  }
  EnablePacking(s);  // a file of an older writer with another layout: HDF5's pipeline
  return s;
}

// Frame k's chunk of `s` as its packer holds it (nothing when it holds none). H5Dwrite_chunk
// writes the data at once and enters the chunk in the dataset's index (metadata, on disk at the
// next flush); Append calls it just before its H5Fflush, where HDF5 writes the chunks it caches.
// A kill during that flush can still leave the index on disk ahead of the file's recorded end,
// with this writer as with HDF5's pipeline: readers drop such a frame (docs/hdf5-schema.md).
bool WritePackedRow(Series& s, hsize_t k) {
  if (!s.packer || s.packer->source() == nullptr) return true;
  std::vector<hsize_t> offset(s.row.size() + 1, 0);
  offset[0] = k;
  s.packer->Clear();
  return H5Dwrite_chunk(s.dset.get(), H5P_DEFAULT, /*filters: all applied*/ 0, offset.data(),
                        s.packer->size(), s.packer->data()) >= 0;
}

// The rows of a frame that have packers, packed at once on `threads` threads, handed out in
// the order given as threads get free (the caller lists the largest first; a frame of the
// paper's frame: ~2.8 MB in 7 rows, ~20 ms of one core). Each packer is its row's own;
// nothing here calls HDF5, which is not thread-safe.
void PackRows(const std::pair<Series*, const void*>* rows, int count, int threads) {
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) if (threads > 1)
  for (int i = 0; i < count; ++i) {
    if (rows[i].first->packer) rows[i].first->packer->Pack(rows[i].second);
  }
}

// Cuts a series to its first `frames` frames.
bool TruncateSeries(Series& s, hsize_t frames) {
  std::vector<hsize_t> dims{frames};
  dims.insert(dims.end(), s.row.begin(), s.row.end());
  return H5Dset_extent(s.dset.get(), dims.data()) >= 0;
}

// A fixed-size contiguous dataset written in full.
Id WriteArray(hid_t loc, const char* name, Kind kind, const std::vector<hsize_t>& dims,
              const void* data) {
  Id space = h5::Space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr));
  Id dset = h5::Dataset(H5Dcreate2(loc, name, h5::FileType(kind), space.get(), H5P_DEFAULT,
                                   H5P_DEFAULT, H5P_DEFAULT));
  hsize_t elements = 1;
  for (hsize_t d : dims) elements *= d;
  if (!dset || (elements > 0 && H5Dwrite(dset.get(), h5::MemoryType(kind), H5S_ALL, H5S_ALL,
                                         H5P_DEFAULT, data) < 0)) {
    h5::Throw(std::string("cannot write dataset '") + name + "'");
  }
  return dset;
}

template <typename T>
void CheckSize(const std::vector<T>& v, std::size_t expected, const char* what) {
  if (v.size() != expected) {
    throw std::invalid_argument(std::string("RunStatic::") + what + " has " +
                                std::to_string(v.size()) + " entries, expected " +
                                std::to_string(expected));
  }
}

// Writes one state array as a dataset of a checkpoint slot: rank 1 [rows] or rank 2 [rows,
// cols], chunked (equal chunks of at most kCheckpointChunkBytes, so little is allocated beyond
// its size) and uncompressed, so that the next write of the slot overwrites it in place. One of
// another type or shape (the contact list and the failures change their length) is deleted and
// created again: the old one belonged to this slot, which is not valid while it is written, so
// its space may be reused at once.
bool WriteStateArray(hid_t slot, const StateArray& a) {
  const Kind kind = KindOf(a.type);
  const int rank = a.cols == 1 ? 1 : 2;
  const hsize_t dims[2] = {a.rows, a.cols};
  Id dset;
  if (const auto info = h5::Describe(slot, a.name)) {
    const bool same = info->type == h5::ToString(kind) &&
                      info->dims.size() == static_cast<std::size_t>(rank) &&
                      info->dims[0] == a.rows && (rank == 1 || info->dims[1] == a.cols);
    if (same) {
      dset = h5::Dataset(H5Dopen2(slot, a.name.c_str(), H5P_DEFAULT));
      if (!dset) return false;
    } else if (H5Ldelete(slot, a.name.c_str(), H5P_DEFAULT) < 0) {
      return false;
    }
  }
  if (!dset) {
    const hsize_t row_bytes = a.cols * StateTypeSize(a.type);
    // Equal chunks of at most kCheckpointChunkBytes (at least one row).
    const hsize_t rows_per_chunk = std::max<hsize_t>(1, kCheckpointChunkBytes / row_bytes);
    const hsize_t chunks = std::max<hsize_t>(1, (a.rows + rows_per_chunk - 1) / rows_per_chunk);
    const hsize_t chunk_rows = std::max<hsize_t>(1, (a.rows + chunks - 1) / chunks);
    const hsize_t max_dims[2] = {H5S_UNLIMITED, a.cols};
    const hsize_t chunk[2] = {chunk_rows, a.cols};
    Id space = h5::Space(H5Screate_simple(rank, dims, max_dims));
    Id dcpl = h5::Plist(H5Pcreate(H5P_DATASET_CREATE));
    Id lcpl = h5::Plist(H5Pcreate(H5P_LINK_CREATE));
    if (!space || !dcpl || !lcpl || H5Pset_chunk(dcpl.get(), rank, chunk) < 0 ||
        H5Pset_create_intermediate_group(lcpl.get(), 1) < 0) {
      return false;
    }
    dset = h5::Dataset(H5Dcreate2(slot, a.name.c_str(), h5::FileType(kind), space.get(), lcpl.get(),
                                  dcpl.get(), H5P_DEFAULT));
    if (!dset) return false;
  }
  if (a.rows == 0) return true;
  return H5Dwrite(dset.get(), h5::MemoryType(kind), H5S_ALL, H5S_ALL, H5P_DEFAULT,
                  a.bytes.data()) >= 0;
}

}  // namespace

// =============================================================================================
// RunWriter

struct RunWriter::Impl {
  std::string path, xmf_path;
  RunWriterOptions options;
  std::size_t num_nodes = 0, num_elements = 0;
  std::int64_t frames = 0;
  bool closed = false;
  bool failed = false;
  std::string failure;            // the WriteError's message
  std::uint64_t frame_bytes = 0;  // one frame's data, uncompressed
  Id file;
  Series time, step, position, orientation, velocity, angular_velocity, intact;
  std::array<Series, kEnergyFields.size()> energy;
  Series energy_total;
  Id failure_time;
  Id xdmf;  // the per-frame views of the XDMF sidecar
  bool has_plasticity = false;
  std::array<Series, kElementSeriesFields.size()> element_series;  // [F, E], plastic law
  Id failure_cause;                         // [E] int8, overwritten at every frame
  std::vector<double> quat_buffer;          // [N, 4] as (w, x, y, z)
  std::vector<std::uint8_t> intact_buffer;  // [E]
  XdmfSidecar sidecar;
  int next_slot = 0;               // checkpoint slot written next
  std::int64_t next_sequence = 1;  // its `sequence`
  // The space reserved past the end of the file (Reserve): a second descriptor of the file,
  // -1 before the first reservation or where the file system cannot reserve.
  int reserve_fd = -1;
  bool can_reserve = true;

  ~Impl() { ReleaseReserve(); }
  [[noreturn]] void Fail(const std::string& what) const { h5::Throw(path + ": " + what); }
  void Flush() const {
    if (H5Fflush(file.get(), H5F_SCOPE_LOCAL) < 0) Fail("cannot flush");
  }
  // The members both constructors set from their arguments (sizes checked), and the buffers.
  void Setup(const std::string& file_path, const RunStatic& run,
             const RunWriterOptions& writer_options);
  void WriteStatic(const RunStatic& run);
  void CloseHandles();
  // `detail`: the error text when an exception already took it off HDF5's stack.
  [[noreturn]] void Abandon(const std::string& what, const std::string& detail = "");
  [[noreturn]] void FailCleanly(const std::string& what);
  // Before the static part, each frame and each checkpoint: the free space of the device and
  // the file size limit (options.check_room), then the reservation; FailCleanly when either
  // leaves too little.
  void CheckRoom(std::uint64_t bytes, const std::string& what);
  void CheckFreeSpace(std::uint64_t bytes, const std::string& what);
  // Allocates the disk blocks of `bytes` + kRoomMargin past HDF5's end of the file without
  // changing its size, so that HDF5's writes of the frame, its metadata and a failure status
  // cannot meet a full device. "" when reserved (or the file system cannot reserve: then
  // nothing is promised), else why not.
  std::string Reserve(std::uint64_t bytes);
  // Gives the reserved blocks back (the file keeps its size).
  void ReleaseReserve();
  void OpenForResume(const RunStatic& run, const Checkpoint& from);
  bool WriteCheckpointSlot(const Checkpoint& cp);
  bool CreateFrameViews(hsize_t k);
  // OpenForResume: /xdmf made anew with the views of frames 0 .. kept - 1.
  bool RebuildViews(hsize_t kept);
  // RunWriter::SetAttribute (a string or a double).
  template <typename T>
  void SetRootAttribute(const std::string& name, const T& value);
};

namespace {

// "error message = 'No space left on device'" out of HDF5's long write-error text, else all.
std::string ShortIoError(const std::string& text) {
  const std::string key = "error message = '";
  const std::size_t at = text.find(key);
  if (at == std::string::npos) return text;
  const std::size_t end = text.find('\'', at + key.size());
  return text.substr(at + key.size(), end == std::string::npos ? end : end - at - key.size());
}

std::string Bytes(std::uint64_t b) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f kB", static_cast<double>(b) / 1e3);
  return buf;
}

// After a failed flush HDF5 may have written the superblock already, its end-of-file address
// then counting space that was never written: no reader opens such a file ("truncated file:
// eof = ..., stored_eof = ..."), and every frame is lost. This sets the address back to the
// file's size, in place (superblock versions 0 and 1 of the earliest format, which this writer
// uses; HDF5 file format specification, "Superblock": the end-of-file address follows the base
// and free-space addresses, at byte 40, or 44 in version 1). What lies past the end, parts of
// the failed frame, is then missing, and readers drop an incomplete last frame.
void RepairEndOfFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) return;
  unsigned char sb[64];
  static constexpr unsigned char kSignature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  struct stat st {};
  if (::pread(fd, sb, sizeof sb, 0) == static_cast<ssize_t>(sizeof sb) &&
      std::memcmp(sb, kSignature, sizeof kSignature) == 0 && sb[13] == 8 && sb[8] <= 1 &&
      ::fstat(fd, &st) == 0) {
    const std::size_t at = sb[8] == 0 ? 40 : 44;
    std::uint64_t stored = 0, base = 0;
    for (int i = 7; i >= 0; --i) {
      stored = (stored << 8) | sb[at + i];
      base = (base << 8) | sb[at - 16 + i];
    }
    const auto size = static_cast<std::uint64_t>(st.st_size);
    if (base == 0 && stored > size) {
      unsigned char le[8];
      for (int i = 0; i < 8; ++i) le[i] = static_cast<unsigned char>(size >> (8 * i));
      (void)!::pwrite(fd, le, sizeof le, static_cast<off_t>(at));
    }
  }
  ::close(fd);
}

}  // namespace

// Datasets first, the file last.
void RunWriter::Impl::CloseHandles() {
  time = {};
  step = {};
  position = {};
  orientation = {};
  velocity = {};
  angular_velocity = {};
  intact = {};
  for (auto& s : energy) s = {};
  energy_total = {};
  failure_time.Reset();
  xdmf.Reset();
  for (auto& s : element_series) s = {};
  failure_cause.Reset();
}

void RunWriter::Impl::Abandon(const std::string& what, const std::string& detail) {
  const std::string why = ShortIoError(detail.empty() ? h5::ErrorText() : detail);
  failure = path + ": " + what + (why.empty() ? "" : ": " + why);
  failed = closed = true;
  // Forget the file's handles without closing them (HDF5 would flush on close); the process'
  // exit closes the descriptor, and HDF5's exit-time clean-up is off (h5::SilenceErrors).
  for (Series* s : {&time, &step, &position, &orientation, &velocity, &angular_velocity, &intact,
                    &energy_total}) {
    s->dset.Release();
  }
  for (auto& s : energy) s.dset.Release();
  for (auto& s : element_series) s.dset.Release();
  failure_time.Release();
  failure_cause.Release();
  xdmf.Release();
  file.Release();
  RepairEndOfFile(path);
  ReleaseReserve();
  sidecar.Release();
  throw WriteError(failure);
}

void RunWriter::Impl::FailCleanly(const std::string& what) {
  failure = what.rfind(path, 0) == 0 || what.rfind(xmf_path, 0) == 0 ? what : path + ": " + what;
  failed = closed = true;
  try {
    h5::WriteAttribute(file.get(), "status", "failed: " + what);
    Flush();
  } catch (const std::runtime_error& err) {
    Abandon("cannot record the failure (" + what + ")", err.what());
  }
  CloseHandles();
  if (!file.Reset()) Abandon("cannot close after: " + what);
  ReleaseReserve();
  sidecar.Release();
  throw WriteError(failure);
}

void RunWriter::Impl::CheckFreeSpace(std::uint64_t bytes, const std::string& what) {
  if (!options.check_room) return;
  const std::uint64_t need = bytes + kRoomMargin;
  struct statvfs vfs {};
  // f_blocks = 0: a file system that does not say its size (some FUSE mounts): not checked.
  if (::statvfs(path.c_str(), &vfs) == 0 && vfs.f_blocks > 0) {
    const std::uint64_t free_bytes =
        static_cast<std::uint64_t>(vfs.f_bavail) * static_cast<std::uint64_t>(vfs.f_frsize);
    if (free_bytes < need) {
      FailCleanly(what + " would not fit: No space left on device (" + Bytes(free_bytes) +
                  " free, ~" + Bytes(need) + " needed)");
    }
  }
  struct rlimit limit {};
  if (::getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    hsize_t size = 0;
    if (H5Fget_filesize(file.get(), &size) < 0) size = 0;
    const std::uint64_t cap = static_cast<std::uint64_t>(limit.rlim_cur);
    const std::uint64_t left = cap > size ? cap - size : 0;
    if (left < need) {
      FailCleanly(what + " would not fit: File too large (the file size limit leaves " +
                  Bytes(left) + ", ~" + Bytes(need) + " needed)");
    }
  }
}

void RunWriter::Impl::CheckRoom(std::uint64_t bytes, const std::string& what) {
  CheckFreeSpace(bytes, what);
  // The check above can pass and another process fill the device before HDF5 writes. A write
  // failing in the middle of HDF5's flush can leave metadata that points at blocks it never
  // wrote, and then no frame of the file reads (WriteErrors.FullDeviceFailsCleanly...): so
  // the frame's blocks are taken now, and a device that has not got them fails the run
  // cleanly, before anything of the frame is written.
  const std::string why = Reserve(bytes);
  if (!why.empty()) {
    FailCleanly(what + " would not fit: " + why + " (~" + Bytes(bytes + kRoomMargin) +
                " could not be reserved)");
  }
}

std::string RunWriter::Impl::Reserve(std::uint64_t bytes) {
  if (!can_reserve) return "";
  haddr_t eoa = 0;
  if (H5Fget_eoa(file.get(), &eoa) < 0) return "";  // no address: nothing to reserve against
  if (reserve_fd < 0) {
    reserve_fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (reserve_fd < 0) {
      can_reserve = false;
      return "";
    }
  }
  const off_t len = static_cast<off_t>(bytes + kRoomMargin);
  if (::fallocate(reserve_fd, FALLOC_FL_KEEP_SIZE, static_cast<off_t>(eoa), len) == 0) return "";
  const int err = errno;
  if (err == EOPNOTSUPP || err == ENOSYS || err == EINVAL) {  // this file system cannot
    can_reserve = false;
    return "";
  }
  return std::strerror(err);
}

void RunWriter::Impl::ReleaseReserve() {
  if (reserve_fd < 0) return;
  struct stat st {};
  // Truncating to its own size frees the blocks allocated past the end (ext4, xfs, tmpfs).
  if (::fstat(reserve_fd, &st) == 0) (void)!::ftruncate(reserve_fd, st.st_size);
  ::close(reserve_fd);
  reserve_fd = -1;
}

void RunWriter::Impl::WriteStatic(const RunStatic& run) {
  const hid_t root = file.get();
  h5::WriteAttribute(root, "format_version", static_cast<std::int64_t>(kRunFileFormatVersion));
  h5::WriteAttribute(root, "rubble_version", std::string(RUBBLE_VERSION));
  h5::WriteAttribute(root, "scene", run.scene_text);
  h5::WriteAttribute(root, "scene_path", run.scene_path);
  h5::WriteAttribute(root, "integrator", run.integrator);
  h5::WriteAttribute(root, "dt", run.dt);
  h5::WriteAttribute(root, "dt_estimate", run.dt_estimate);
  h5::WriteAttribute(root, "status", std::string("running"));

  const hsize_t n = num_nodes, e = num_elements;
  Id nodes = h5::Group(H5Gcreate2(root, "nodes", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  Id elements = h5::Group(H5Gcreate2(root, "elements", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  Id energies = h5::Group(H5Gcreate2(root, "energy", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  xdmf = h5::Group(H5Gcreate2(root, kXdmfGroup, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!nodes || !elements || !energies || !xdmf) Fail("cannot create groups");

  WriteArray(nodes.get(), "id", Kind::kI64, {n}, run.node_id.data());
  WriteArray(nodes.get(), "mass", Kind::kF64, {n}, run.mass.data());
  WriteArray(nodes.get(), "radius", Kind::kF64, {n}, run.radius.data());
  WriteArray(nodes.get(), "inertia", Kind::kF64, {n}, run.inertia.data());
  WriteArray(nodes.get(), "support", Kind::kI8, {n}, run.support.data());
  WriteArray(nodes.get(), "initial_position", Kind::kF64, {n, 3}, run.initial_position.data());
  WriteArray(elements.get(), "connectivity", Kind::kI32, {e, 2}, run.connectivity.data());
  WriteArray(elements.get(), "rest_length", Kind::kF64, {e}, run.rest_length.data());
  const std::vector<double> never(e, kInf);
  failure_time = WriteArray(elements.get(), "failure_time", Kind::kF64, {e}, never.data());
  for (const auto& f : kElementStrengthFields) {
    if (!(run.*f.member).empty()) {
      WriteArray(elements.get(), f.name, Kind::kF64, {e}, (run.*f.member).data());
    }
  }
  if (run.has_frame) {
    WriteArray(nodes.get(), "member_kind", Kind::kI8, {n}, run.node_kind.data());
    WriteArray(nodes.get(), "storey", Kind::kI32, {n}, run.node_storey.data());
    WriteArray(nodes.get(), "panel", Kind::kI32, {n}, run.node_panel.data());
    WriteArray(elements.get(), "member_kind", Kind::kI8, {e}, run.element_kind.data());
    WriteArray(elements.get(), "storey", Kind::kI32, {e}, run.element_storey.data());
    Id frame = h5::Group(H5Gcreate2(root, "frame", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
    if (!frame) Fail("cannot create group '/frame'");
    for (const auto& f : kFrameIntFields) {
      h5::WriteAttribute(frame.get(), f.name, static_cast<std::int64_t>(run.frame.*f.member));
    }
    for (const auto& f : kFrameDoubleFields) {
      h5::WriteAttribute(frame.get(), f.name, run.frame.*f.member);
    }
    h5::WriteAttribute(frame.get(), "concrete_name", run.frame.concrete.name);
    for (const auto& f : kConcreteFields) {
      h5::WriteAttribute(frame.get(), f.name, run.frame.concrete.*f.member);
    }
    // An irregular frame's lists (docs/frame.md), each only when given.
    for (const auto& f : kFrameListFields) {
      const std::vector<double>& list = run.frame.*f.member;
      if (!list.empty()) WriteArray(frame.get(), f.name, Kind::kF64, {list.size()}, list.data());
    }
    if (!run.frame.setbacks.empty()) {
      const std::vector<std::int32_t> rows = SetbackRows(run.frame.setbacks);
      WriteArray(frame.get(), "setbacks", Kind::kI32, {run.frame.setbacks.size(), 5}, rows.data());
    }
  }

  const std::int64_t no_step = -1;
  time = CreateSeries(root, "time", Kind::kF64, {}, false, &kNaN);
  step = CreateSeries(root, "step", Kind::kI64, {}, false, &no_step);
  position = CreateSeries(nodes.get(), "position", Kind::kF64, {n, 3}, true, &kNaN);
  orientation = CreateSeries(nodes.get(), "orientation", Kind::kF64, {n, 4}, true, &kNaN);
  velocity = CreateSeries(nodes.get(), "velocity", Kind::kF64, {n, 3}, true, &kNaN);
  angular_velocity = CreateSeries(nodes.get(), "angular_velocity", Kind::kF64, {n, 3}, true, &kNaN);
  intact = CreateSeries(elements.get(), "intact", Kind::kU8, {e}, true, nullptr);
  if (has_plasticity) {
    const std::vector<std::int8_t> none(e, 0);
    failure_cause = WriteArray(elements.get(), "failure_cause", Kind::kI8, {e}, none.data());
    for (std::size_t i = 0; i < kElementSeriesFields.size(); ++i) {
      element_series[i] =
          CreateSeries(elements.get(), kElementSeriesFields[i].name, Kind::kF64, {e}, true, &kNaN);
    }
  }
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    energy[i] = CreateSeries(energies.get(), kEnergyFields[i].name, Kind::kF64, {}, false, &kNaN);
  }
  energy_total = CreateSeries(energies.get(), "total", Kind::kF64, {}, false, &kNaN);
  // The checkpoint slots exist from the start, so that writing a checkpoint never changes the
  // root group (a kill during that flush could then damage the whole file).
  Id checkpoint = h5::Group(H5Gcreate2(root, "checkpoint", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  if (!checkpoint) Fail("cannot create group '/checkpoint'");
  for (const char* slot : kCheckpointSlots) {
    if (!h5::Group(H5Gcreate2(checkpoint.get(), slot, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT))) {
      Fail(std::string("cannot create group '/checkpoint/") + slot + "'");
    }
  }
}

void RunWriter::Impl::Setup(const std::string& file_path, const RunStatic& run,
                            const RunWriterOptions& writer_options) {
  path = file_path;
  xmf_path = runfile::XdmfPathFor(file_path);
  options = writer_options;
  num_nodes = run.NumNodes();
  num_elements = run.NumElements();
  has_plasticity = run.has_plasticity;
  const std::size_t n = num_nodes, e = num_elements;
  CheckSize(run.node_id, n, "node_id");
  CheckSize(run.radius, n, "radius");
  CheckSize(run.inertia, n, "inertia");
  CheckSize(run.support, n, "support");
  CheckSize(run.initial_position, n, "initial_position");
  CheckSize(run.connectivity, 2 * e, "connectivity");
  for (const auto& f : kElementStrengthFields) {
    if (!(run.*f.member).empty()) CheckSize(run.*f.member, e, f.name);
  }
  if (run.has_frame) {
    CheckSize(run.node_kind, n, "node_kind");
    CheckSize(run.node_storey, n, "node_storey");
    CheckSize(run.node_panel, n, "node_panel");
    CheckSize(run.element_kind, e, "element_kind");
    CheckSize(run.element_storey, e, "element_storey");
  }
  // A frame: node data (x, v, w: 3 doubles, q: 4), element data, its views for XDMF readers
  // (2.7-3.7 kB) and its grid in the sidecar (~2 kB, on the same device).
  frame_bytes = 8 * 13 * static_cast<std::uint64_t>(n) +
                (has_plasticity ? 17 : 1) * static_cast<std::uint64_t>(e) + 8192;
  quat_buffer.resize(4 * n);
  intact_buffer.resize(e);
}

RunWriter::RunWriter(const std::string& path, const RunStatic& run, const RunWriterOptions& options)
    : impl_((h5::SilenceErrors(), new Impl)) {  // before Impl: its members call H5open
  Impl& w = *impl_;
  w.Setup(path, run, options);
  const std::size_t n = w.num_nodes, e = w.num_elements;
  const std::uint64_t static_bytes =
      run.scene_text.size() + run.scene_path.size() + (8 * 9 + 9) * static_cast<std::uint64_t>(n) +
      (8 * 3 + 6) * static_cast<std::uint64_t>(e) +
      8 * static_cast<std::uint64_t>(run.strength_f_y.size() + run.strength_f_c.size() +
                                     run.strength_eps_us.size());

  // The lock first: a second run on this path must not truncate the file of the first.
  w.sidecar.Lock(w.xmf_path, path);
  Id fapl = FileAccessList();
  w.file = h5::File(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()));
  if (!w.file) {
    const std::string why = h5::ErrorText();
    w.sidecar.RemoveIfCreated();
    throw InputError(path + ": cannot create run file" + (why.empty() ? "" : ": " + why));
  }
  try {
    w.CheckRoom(static_bytes + w.frame_bytes, "the run file");
    try {
      w.WriteStatic(run);
      w.Flush();
    } catch (const h5::IoError& err) {
      w.Abandon("cannot write the static part", err.what());
    } catch (const std::runtime_error& err) {
      // Not an I/O error (e.g. an attribute HDF5 refuses): bad input.
      w.closed = true;
      w.CloseHandles();
      w.file.Reset();
      throw InputError(err.what());
    }
    w.sidecar.Open(path, run);
  } catch (const WriteError&) {
    if (!w.closed) {
      w.closed = w.failed = true;
      w.CloseHandles();
      w.file.Reset();
    }
    // Nothing of the run is in the file: no file is better than an unreadable one.
    ::unlink(path.c_str());
    w.sidecar.RemoveIfCreated();
    throw;
  } catch (const InputError&) {
    ::unlink(path.c_str());
    w.sidecar.RemoveIfCreated();
    throw;
  }
}

RunWriter::~RunWriter() {
  if (impl_ && !impl_->closed) {
    try {
      Close("interrupted");
    } catch (...) {
      // A destructor must not throw; the file is as of the last flush.
    }
  }
}

void RunWriter::CheckNotInUse(const std::string& path) {
  const std::string xmf = runfile::XdmfPathFor(path);
  const int fd = ::open(xmf.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;  // no sidecar: no writer holds it
  const bool locked = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  if (locked) throw InputError(path + ": another rubble run is writing it (" + xmf + " is locked)");
}

std::string RunWriter::XdmfPathFor(const std::string& path) { return runfile::XdmfPathFor(path); }

// Frame k's views for XDMF readers (the sidecar's grid of that frame names them).
bool RunWriter::Impl::CreateFrameViews(hsize_t k) {
  Id views = h5::Group(H5Gcreate2(xdmf.get(), XdmfFrameName(static_cast<std::int64_t>(k)).c_str(),
                                  H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  bool ok =
      static_cast<bool>(views) &&
      CreateRowView(views.get(), "position", Kind::kF64, position, k, "/nodes/position", &kNaN) &&
      CreateRowView(views.get(), "velocity", Kind::kF64, velocity, k, "/nodes/velocity", &kNaN) &&
      CreateRowView(views.get(), "angular_velocity", Kind::kF64, angular_velocity, k,
                    "/nodes/angular_velocity", &kNaN);
  if (ok && num_elements > 0) {
    ok = CreateRowView(views.get(), "intact", Kind::kU8, intact, k, "/elements/intact", nullptr);
    if (ok && has_plasticity) {
      for (std::size_t i = 0; ok && i < kElementSeriesFields.size(); ++i) {
        const char* name = kElementSeriesFields[i].name;
        ok = CreateRowView(views.get(), name, Kind::kF64, element_series[i], k,
                           (std::string("/elements/") + name).c_str(), &kNaN);
      }
    }
  }
  return ok;
}

void RunWriter::Append(const Frame& frame) {
  Impl& w = *impl_;
  if (w.failed) throw WriteError(w.failure);
  if (w.closed) throw std::logic_error(w.path + ": Append after Close");
  const std::size_t n = w.num_nodes, e = w.num_elements;
  if (frame.position.size() != n || frame.velocity.size() != n ||
      frame.angular_velocity.size() != n || frame.orientation.size() != n ||
      frame.failure_time.size() != e) {
    throw std::invalid_argument(w.path + ": frame sizes do not match the run (" +
                                std::to_string(n) + " nodes, " + std::to_string(e) + " elements)");
  }
  if (w.has_plasticity &&
      (frame.failure_cause.size() != e || frame.damage.size() != e || frame.plastic.size() != e)) {
    throw std::invalid_argument(w.path + ": frame lacks failure_cause/damage/plastic of " +
                                std::to_string(e) + " elements");
  }
  const hsize_t k = static_cast<hsize_t>(w.frames);
  w.CheckRoom(w.frame_bytes, "frame " + std::to_string(k));
  for (std::size_t i = 0; i < n; ++i) {
    const Quat& q = frame.orientation[i];
    double* out = &w.quat_buffer[4 * i];
    out[0] = q.w();
    out[1] = q.x();
    out[2] = q.y();
    out[3] = q.z();
  }
  for (std::size_t j = 0; j < e; ++j) {
    w.intact_buffer[j] = frame.failure_time[j] <= frame.time ? 0 : 1;
  }
  // The compressed rows packed at once (PackRows); the extents and the other rows go to HDF5
  // in the schema's order, the packed chunks just before H5Fflush, which puts the whole frame
  // on disk.
  std::pair<Series*, const void*> rows[5 + kElementSeriesFields.size()];
  int num_rows = 0;
  rows[num_rows++] = {&w.orientation, w.quat_buffer.data()};  // 4 doubles a node
  rows[num_rows++] = {&w.position, frame.position.data()};    // 3
  rows[num_rows++] = {&w.velocity, frame.velocity.data()};
  rows[num_rows++] = {&w.angular_velocity, frame.angular_velocity.data()};
  if (w.has_plasticity && e > 0) {  // a double an element (a frame has ~2 elements a node)
    for (std::size_t i = 0; i < kElementSeriesFields.size(); ++i) {
      rows[num_rows++] = {&w.element_series[i], (frame.*kElementSeriesFields[i].member).data()};
    }
  }
  rows[num_rows++] = {&w.intact, w.intact_buffer.data()};  // a byte an element
  PackRows(rows, num_rows, std::max(1, w.options.threads));
  bool ok = AppendRow(w.position, k, frame.position.data()) &&
            AppendRow(w.orientation, k, w.quat_buffer.data()) &&
            AppendRow(w.velocity, k, frame.velocity.data()) &&
            AppendRow(w.angular_velocity, k, frame.angular_velocity.data()) &&
            AppendRow(w.intact, k, w.intact_buffer.data());
  for (std::size_t i = 0; ok && i < kEnergyFields.size(); ++i) {
    if (!w.energy[i].dset) continue;  // resumed in the file of an older rubble, without it
    ok = AppendRow(w.energy[i], k, &(frame.energies.*kEnergyFields[i].member));
  }
  const double total = frame.energies.Total();
  ok = ok && AppendRow(w.energy_total, k, &total) && AppendRow(w.step, k, &frame.step) &&
       AppendRow(w.time, k, &frame.time);
  if (ok && w.has_plasticity && e > 0) {
    for (std::size_t i = 0; ok && i < kElementSeriesFields.size(); ++i) {
      ok = AppendRow(w.element_series[i], k, (frame.*kElementSeriesFields[i].member).data());
    }
    ok = ok && H5Dwrite(w.failure_cause.get(), H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                        frame.failure_cause.data()) >= 0;
  }
  if (ok && e > 0) {
    ok = H5Dwrite(w.failure_time.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                  frame.failure_time.data()) >= 0;
  }
  ok = ok && w.CreateFrameViews(k);
  for (int i = 0; ok && i < num_rows; ++i) ok = WritePackedRow(*rows[i].first, k);
  if (!ok) w.Abandon("cannot write frame " + std::to_string(k));
  if (H5Fflush(w.file.get(), H5F_SCOPE_LOCAL) < 0) {
    w.Abandon("cannot write frame " + std::to_string(k));
  }
  ++w.frames;
  try {
    w.sidecar.AddFrame(static_cast<std::int64_t>(k), frame.time);
  } catch (const WriteError& err) {
    w.FailCleanly(err.what());  // the run file itself is complete up to this frame
  }
}

void RunWriter::Close(const std::string& status) {
  Impl& w = *impl_;
  if (w.closed) return;
  try {
    h5::WriteAttribute(w.file.get(), "status", status);
  } catch (const std::runtime_error& err) {
    w.Abandon("cannot record the status '" + status + "'", err.what());
  }
  w.closed = true;
  w.CloseHandles();
  const bool closed = w.file.Reset();
  w.ReleaseReserve();
  if (!closed) {
    w.failed = true;
    w.failure = w.path + ": cannot close: " + ShortIoError(h5::ErrorText());
    w.sidecar.Release();
    throw WriteError(w.failure);
  }
  w.sidecar.Release();
}

template <typename T>
void RunWriter::Impl::SetRootAttribute(const std::string& name, const T& value) {
  if (std::find(kSchemaAttributes.begin(), kSchemaAttributes.end(), name) !=
      kSchemaAttributes.end()) {
    throw std::invalid_argument("RunWriter::SetAttribute: '" + name + "' is set by the writer");
  }
  if (failed) return;  // the run is over; the WriteError said why
  if (closed) throw std::logic_error(path + ": SetAttribute after Close");
  try {
    h5::WriteAttribute(file.get(), name, value);
    Flush();
  } catch (const std::runtime_error& err) {
    Abandon("cannot write attribute '" + name + "'", err.what());
  }
}

void RunWriter::SetAttribute(const std::string& name, const std::string& value) {
  impl_->SetRootAttribute(name, value);
}

void RunWriter::SetAttribute(const std::string& name, const char* value) {
  SetAttribute(name, std::string(value));
}

void RunWriter::SetAttribute(const std::string& name, double value) {
  impl_->SetRootAttribute(name, value);
}

bool RunWriter::Impl::WriteCheckpointSlot(const Checkpoint& cp) {
  Id slot = h5::Group(H5Gopen2(file.get(),
                               (std::string("/checkpoint/") + kCheckpointSlots[next_slot]).c_str(),
                               H5P_DEFAULT));
  if (!slot) return false;
  // 1. The slot is no longer valid (the other one holds the newest complete checkpoint).
  if (H5Aexists(slot.get(), "sequence") > 0 && H5Adelete(slot.get(), "sequence") < 0) return false;
  if (H5Fflush(file.get(), H5F_SCOPE_LOCAL) < 0) return false;
  // 2. Its data, then 3. the mark, each flushed: a kill before the last flush leaves the slot
  // without `sequence`, which readers skip.
  try {
    for (const StateArray& a : cp.arrays) {
      if (!WriteStateArray(slot.get(), a)) return false;
    }
    h5::WriteAttribute(slot.get(), "frames", cp.frames);
    h5::WriteAttribute(slot.get(), "step", cp.step);
    h5::WriteAttribute(slot.get(), "time", cp.time);
    if (H5Fflush(file.get(), H5F_SCOPE_LOCAL) < 0) return false;
    h5::WriteAttribute(slot.get(), "sequence", next_sequence);
  } catch (const std::runtime_error&) {
    return false;
  }
  return H5Fflush(file.get(), H5F_SCOPE_LOCAL) >= 0;
}

void RunWriter::WriteCheckpoint(const Checkpoint& cp) {
  Impl& w = *impl_;
  if (w.failed) throw WriteError(w.failure);
  if (w.closed) throw std::logic_error(w.path + ": WriteCheckpoint after Close");
  if (cp.frames < 0 || cp.frames > w.frames) {
    throw std::invalid_argument(w.path + ": checkpoint of frame count " +
                                std::to_string(cp.frames) + ", the file has " +
                                std::to_string(w.frames));
  }
  std::uint64_t bytes = 0;
  for (const StateArray& a : cp.arrays) bytes += a.bytes.size() + 1024;
  w.CheckRoom(bytes, "checkpoint at frame " + std::to_string(cp.frames));
  if (!w.WriteCheckpointSlot(cp)) {
    w.Abandon("cannot write the checkpoint at frame " + std::to_string(cp.frames));
  }
  w.next_slot = 1 - w.next_slot;
  ++w.next_sequence;
}

bool RunWriter::Impl::RebuildViews(hsize_t kept) {
  const hid_t root = file.get();
  xdmf.Reset();
  // The old group is unlinked, not read (its objects stay in the file, unreachable).
  if (H5Lexists(root, kXdmfGroup, H5P_DEFAULT) > 0 &&
      H5Ldelete(root, kXdmfGroup, H5P_DEFAULT) < 0) {
    return false;
  }
  H5Eclear2(H5E_DEFAULT);
  xdmf = h5::Group(H5Gcreate2(root, kXdmfGroup, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  bool ok = static_cast<bool>(xdmf);
  for (hsize_t k = 0; ok && k < kept; ++k) ok = CreateFrameViews(k);
  return ok;
}

void RunWriter::Impl::OpenForResume(const RunStatic& run, const Checkpoint& from) {
  const hid_t root = file.get();
  // The checkpoint must still be the newest one (nothing wrote the file since it was read).
  const std::optional<Checkpoint> now = runfile::ReadNewestCheckpoint(root, /*with_arrays=*/false);
  if (!now || now->sequence != from.sequence || now->slot != from.slot ||
      now->frames != from.frames || now->step != from.step) {
    throw InputError(path + ": cannot resume: its checkpoint changed since it was read");
  }
  const hsize_t n = num_nodes, e = num_elements;
  time = OpenSeries(root, "/time", Kind::kF64, {}, path);
  step = OpenSeries(root, "/step", Kind::kI64, {}, path);
  position = OpenSeries(root, "/nodes/position", Kind::kF64, {n, 3}, path);
  orientation = OpenSeries(root, "/nodes/orientation", Kind::kF64, {n, 4}, path);
  velocity = OpenSeries(root, "/nodes/velocity", Kind::kF64, {n, 3}, path);
  angular_velocity = OpenSeries(root, "/nodes/angular_velocity", Kind::kF64, {n, 3}, path);
  intact = OpenSeries(root, "/elements/intact", Kind::kU8, {e}, path);
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    const std::string name = std::string("/energy/") + kEnergyFields[i].name;
    // An account the file's rubble did not have (EnergyField::optional): the file stays without
    // it, and its readers take 0.
    if (kEnergyFields[i].optional && H5Lexists(root, name.c_str(), H5P_DEFAULT) <= 0) continue;
    energy[i] = OpenSeries(root, name, Kind::kF64, {}, path);
  }
  H5Eclear2(H5E_DEFAULT);
  energy_total = OpenSeries(root, "/energy/total", Kind::kF64, {}, path);
  if (has_plasticity) {
    for (std::size_t i = 0; i < kElementSeriesFields.size(); ++i) {
      element_series[i] = OpenSeries(root, std::string("/elements/") + kElementSeriesFields[i].name,
                                     Kind::kF64, {e}, path);
    }
    failure_cause = h5::Dataset(H5Dopen2(root, "/elements/failure_cause", H5P_DEFAULT));
    if (!failure_cause) throw InputError(path + ": cannot resume: no '/elements/failure_cause'");
  }
  failure_time = h5::Dataset(H5Dopen2(root, "/elements/failure_time", H5P_DEFAULT));
  if (!failure_time) throw InputError(path + ": cannot resume: no '/elements/failure_time'");
  xdmf = h5::Group(H5Gopen2(root, kXdmfGroup, H5P_DEFAULT));
  // The times of the frames kept, for the sidecar.
  const hsize_t kept = static_cast<hsize_t>(from.frames);
  std::vector<double> times(kept);
  if (kept > 0) {
    Id file_space = h5::Space(H5Dget_space(time.dset.get()));
    Id mem = h5::Space(H5Screate_simple(1, &kept, nullptr));
    const hsize_t start = 0;
    if (!file_space || !mem ||
        H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &start, nullptr, &kept, nullptr) <
            0 ||
        H5Dread(time.dset.get(), H5T_NATIVE_DOUBLE, mem.get(), file_space.get(), H5P_DEFAULT,
                times.data()) < 0) {
      throw InputError(path + ": cannot resume: cannot read '/time': " + h5::ErrorText());
    }
  }
  // The room for the changes and the first frame, before any (CheckRoom's FailCleanly would
  // change the status of a file that resumes).
  if (const std::string why = Reserve(frame_bytes); !why.empty()) {
    throw WriteError(path + ": cannot resume: " + why + " (~" + Bytes(frame_bytes + kRoomMargin) +
                     " could not be reserved)");
  }
  // From here on the file is changed: the frames after the checkpoint's go, the status is
  // "running" again.
  bool ok = true;
  for (Series* s : {&time, &step, &position, &orientation, &velocity, &angular_velocity, &intact,
                    &energy_total}) {
    ok = ok && TruncateSeries(*s, kept);
  }
  for (Series& s : energy) ok = ok && (!s.dset || TruncateSeries(s, kept));
  if (has_plasticity) {
    for (Series& s : element_series) ok = ok && TruncateSeries(s, kept);
  }
  if (!ok) Abandon("cannot drop the frames after the checkpoint");
  // The dropped frames' views go too (their frames are written again, with new views). The
  // views are derived data: where the group does not read back whole (a kill during a flush
  // can leave it so, docs/hdf5-schema.md "What survives a crash"), or a kept frame's views are
  // missing, /xdmf is made anew for the frames kept.
  bool views_whole = static_cast<bool>(xdmf);
  for (hsize_t k = 0; views_whole && k < kept; ++k) {
    const std::string name = XdmfFrameName(static_cast<std::int64_t>(k));
    views_whole = H5Lexists(xdmf.get(), name.c_str(), H5P_DEFAULT) > 0;
  }
  for (hsize_t k = kept; views_whole; ++k) {
    const std::string name = XdmfFrameName(static_cast<std::int64_t>(k));
    const htri_t exists = H5Lexists(xdmf.get(), name.c_str(), H5P_DEFAULT);
    if (exists <= 0) {
      views_whole = exists == 0;
      break;
    }
    views_whole = H5Ldelete(xdmf.get(), name.c_str(), H5P_DEFAULT) >= 0;
  }
  H5Eclear2(H5E_DEFAULT);
  if (!views_whole && !RebuildViews(kept)) Abandon("cannot rebuild the per-frame views");
  try {
    h5::WriteAttribute(root, "status", std::string("running"));
    Flush();
  } catch (const std::runtime_error& err) {
    Abandon("cannot resume", err.what());
  }
  frames = from.frames;
  next_slot = 1 - from.slot;
  next_sequence = from.sequence + 1;
  sidecar.Open(path, run);
  for (hsize_t k = 0; k < kept; ++k) sidecar.AddFrame(static_cast<std::int64_t>(k), times[k]);
}

RunWriter::RunWriter(const std::string& path, const RunStatic& run, const Checkpoint& from,
                     const RunWriterOptions& options)
    : impl_((h5::SilenceErrors(), new Impl)) {
  Impl& w = *impl_;
  w.Setup(path, run, options);
  w.sidecar.Lock(w.xmf_path, path);
  Id fapl = FileAccessList();
  w.file = h5::File(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()));
  if (!w.file) {
    const std::string why = h5::ErrorText();
    w.sidecar.Release();
    throw InputError(path + ": cannot open to resume" + (why.empty() ? "" : ": " + why));
  }
  // Refused (InputError) or no room (WriteError): nothing was changed yet, so the file is
  // closed as it was.
  auto close_as_it_was = [&w] {
    w.closed = true;
    w.CloseHandles();
    w.file.Reset();
    w.sidecar.Release();
  };
  try {
    w.OpenForResume(run, from);
  } catch (const WriteError&) {
    close_as_it_was();
    throw;
  } catch (const InputError&) {
    close_as_it_was();
    throw;
  }
}

// =============================================================================================
// Element data added to a closed run file

namespace {

// A closed run file opened for adding one dataset to /elements: checked with RunReader (it
// is a run file, and its frame and element counts), then opened for writing.
struct ElementDataFile {
  std::string path;
  std::int64_t frames = 0;
  hsize_t elements = 0;
  Id file, group;

  explicit ElementDataFile(const std::string& file_path) : path(file_path) {
    RunWriter::CheckNotInUse(path);
    {
      const RunReader reader(path);  // closed before the file is opened for writing
      frames = reader.NumFrames();
      elements = reader.Static().NumElements();
    }
    Id fapl = FileAccessList();
    file = h5::File(H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl.get()));
    if (file) group = h5::Group(H5Gopen2(file.get(), "elements", H5P_DEFAULT));
    if (!group) throw InputError(path + ": cannot open for writing: " + h5::ErrorText());
  }
  [[noreturn]] void Fail(const std::string& name, const std::string& why) const {
    throw InputError(path + ": cannot write '/elements/" + name + "': " + why);
  }
  // Deletes /elements/NAME when it exists.
  void Replace(const std::string& name) const {
    if (H5Lexists(group.get(), name.c_str(), H5P_DEFAULT) > 0 &&
        H5Ldelete(group.get(), name.c_str(), H5P_DEFAULT) < 0) {
      Fail(name, h5::ErrorText());
    }
  }
  void Close(const std::string& name) {
    group.Reset();
    if (H5Fflush(file.get(), H5F_SCOPE_LOCAL) < 0 || !file.Reset()) Fail(name, h5::ErrorText());
  }
};

}  // namespace

void AddElementSeries(const std::string& path, const std::string& name,
                      const std::vector<double>& values) {
  if (std::none_of(kElementSeriesFields.begin(), kElementSeriesFields.end(),
                   [&](const ElementSeriesField& f) { return name == f.name; })) {
    throw InputError(path + ": '" + name + "' is not an element series (damage | plastic)");
  }
  h5::SilenceErrors();
  ElementDataFile f(path);
  const hsize_t e = f.elements, frames = static_cast<hsize_t>(f.frames);
  if (values.size() != frames * e) {
    f.Fail(name, std::to_string(values.size()) + " values, expected " + std::to_string(frames) +
                     " frames x " + std::to_string(e) + " elements");
  }
  f.Replace(name);
  try {
    Series s = CreateSeries(f.group.get(), name.c_str(), Kind::kF64, {e}, true, &kNaN);
    for (hsize_t k = 0; k < frames; ++k) {
      if (!AppendRow(s, k, values.data() + k * e)) f.Fail(name, h5::ErrorText());
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::runtime_error& err) {  // CreateSeries
    f.Fail(name, err.what());
  }
  f.Close(name);
}

void AddFailureCause(const std::string& path, const std::vector<std::int8_t>& cause) {
  const std::string name = "failure_cause";
  h5::SilenceErrors();
  ElementDataFile f(path);
  if (cause.size() != f.elements) {
    f.Fail(name, std::to_string(cause.size()) + " values, expected " + std::to_string(f.elements) +
                     " elements");
  }
  f.Replace(name);
  try {
    WriteArray(f.group.get(), name.c_str(), Kind::kI8, {f.elements}, cause.data());
  } catch (const std::runtime_error& err) {  // WriteArray
    f.Fail(name, err.what());
  }
  f.Close(name);
}

std::int64_t RunWriter::NumFrames() const { return impl_->frames; }
bool RunWriter::failed() const { return impl_->failed; }
const std::string& RunWriter::path() const { return impl_->path; }
const std::string& RunWriter::xdmf_path() const { return impl_->xmf_path; }

}  // namespace rubble
