// HDF5 run files: writer, reader and the XDMF sidecar. Schema: docs/hdf5-schema.md.
//
// Crash safety (HDF5 1.10, no SWMR): the file keeps the default (earliest) format, so a file
// whose writer was killed carries no "open for writing" flag and opens anywhere, and every
// Append ends with H5Fflush. What a SIGKILL leaves is the file as of the last completed flush,
// plus possibly part of the next one. To make "part of the next one" harmless:
//  * per-frame node data are one chunk per frame, written once and never rewritten;
//  * the scalar series (time, step, energies) are chunked but not compressed, so their chunks
//    keep their size and are rewritten in place;
//  * /elements/failure_time is contiguous and overwritten in place;
//  * the reader takes the smallest frame count of all series and drops trailing frames whose
//    chunks are not allocated, whose time is the fill value (NaN) or that fail to read.
#include "rubble/engine/run_file.hpp"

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
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "hdf5_util.hpp"

#ifndef RUBBLE_VERSION
#define RUBBLE_VERSION "unknown"
#endif

namespace rubble {
namespace {

using h5::Id;
using h5::Kind;

constexpr unsigned kGzipLevel = 1;            // deflate level of per-frame node/element data
constexpr hsize_t kScalarChunkFrames = 1024;  // frames per chunk of the scalar series
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Checkpoint slots (docs/hdf5-schema.md, "Checkpoint"): written alternately, each marked valid
// by its `sequence` attribute, which is deleted before the slot is rewritten and written back
// only after the slot's data have been flushed.
constexpr std::array<const char*, 2> kCheckpointSlots{"slot0", "slot1"};
constexpr hsize_t kCheckpointChunkBytes = 1 << 20;  // at most this much per chunk

Kind KindOf(StateType t) {
  switch (t) {
    case StateType::kF64:
      return Kind::kF64;
    case StateType::kI64:
      return Kind::kI64;
    case StateType::kI32:
      return Kind::kI32;
    case StateType::kI8:
      return Kind::kI8;
    case StateType::kU8:
      return Kind::kU8;
  }
  return Kind::kF64;
}

// FrameParams scalars stored as attributes of /frame.
struct FrameIntField {
  const char* name;
  int FrameParams::*member;
};
constexpr std::array<FrameIntField, 5> kFrameIntFields{{
    {"cells_x", &FrameParams::cells_x},
    {"cells_y", &FrameParams::cells_y},
    {"storeys", &FrameParams::storeys},
    {"n_column", &FrameParams::n_column},
    {"n_beam", &FrameParams::n_beam},
}};
struct FrameDoubleField {
  const char* name;
  double FrameParams::*member;
};
constexpr std::array<FrameDoubleField, 14> kFrameDoubleFields{{
    {"L", &FrameParams::L},
    {"H", &FrameParams::H},
    {"alpha", &FrameParams::alpha},
    {"beta", &FrameParams::beta},
    {"lambda_c", &FrameParams::lambda_c},
    {"lambda_b", &FrameParams::lambda_b},
    {"lambda_s", &FrameParams::lambda_s},
    {"delta_c", &FrameParams::delta_c},
    {"delta_b", &FrameParams::delta_b},
    {"rho_c", &FrameParams::rho_c},
    {"rho_b", &FrameParams::rho_b},
    {"rho_s", &FrameParams::rho_s},
    {"dead_load", &FrameParams::dead_load},
    {"live_load", &FrameParams::live_load},
}};
// FrameParams::concrete, as attributes "concrete_<field>".
struct MaterialField {
  const char* name;
  double Material::*member;
};
constexpr std::array<MaterialField, 11> kConcreteFields{{
    {"concrete_E", &Material::E},
    {"concrete_G", &Material::G},
    {"concrete_density", &Material::density},
    {"concrete_gamma_L", &Material::gamma_L},
    {"concrete_gamma_T", &Material::gamma_T},
    {"concrete_gamma_B", &Material::gamma_B},
    {"concrete_f_c", &Material::f_c},
    {"concrete_eps_uc", &Material::eps_uc},
    {"concrete_E_s", &Material::E_s},
    {"concrete_f_y", &Material::f_y},
    {"concrete_eps_us", &Material::eps_us},
}};

// Root attributes the schema defines; SetAttribute refuses them.
constexpr std::array<const char*, 8> kSchemaAttributes{
    "scene",      "scene_path", "format_version", "rubble_version",
    "integrator", "dt",         "dt_estimate",    "status"};

// Per-frame views for XDMF readers: /xdmf/frame_NNNNNN/{position, velocity, ...} are virtual
// datasets, each mapped onto one row of its series in this same file (no data are copied).
constexpr const char* kXdmfGroup = "/xdmf";

std::string XdmfFrameName(std::int64_t k) {
  char name[32];
  std::snprintf(name, sizeof name, "frame_%06lld", static_cast<long long>(k));
  return name;
}

std::string XdmfPathFor(const std::string& path) {
  std::filesystem::path p(path);
  p.replace_extension(".xmf");
  if (p.string() == path) return path + ".xmf";
  return p.string();
}

std::string XmlEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string Dims(const std::vector<hsize_t>& d) {
  std::string s = "[";
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (i > 0) s += ",";
    s += std::to_string(d[i]);
  }
  return s + "]";
}

// ---------------------------------------------------------------------------------------------
// XDMF sidecar: a Temporal collection with one Grid per frame. The file is laid out as
// header, grids, footer; a new frame overwrites the footer with "grid + footer" in one pwrite,
// so the sidecar is a complete document between appends and grows by O(1) per frame.

class XdmfSidecar {
 public:
  XdmfSidecar() = default;
  ~XdmfSidecar() { Release(); }
  XdmfSidecar(const XdmfSidecar&) = delete;
  XdmfSidecar& operator=(const XdmfSidecar&) = delete;

  // Opens (creates) the sidecar without truncating it and takes an exclusive flock on it: the
  // lock of the whole run file (RunWriter's comment). `h5_path` names the run in messages.
  void Lock(const std::string& xmf_path, const std::string& h5_path) {
    path_ = xmf_path;
    fd_ = ::open(xmf_path.c_str(), O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    created_ = fd_ >= 0;
    if (fd_ < 0 && errno == EEXIST) fd_ = ::open(xmf_path.c_str(), O_RDWR | O_CLOEXEC);
    if (fd_ < 0) {
      throw InputError(h5_path + ": cannot create run file: " + std::strerror(errno) +
                       " (its XDMF sidecar " + xmf_path + ")");
    }
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      Release();
      throw InputError(err == EWOULDBLOCK ? h5_path + ": another rubble run is writing it (" +
                                                xmf_path + " is locked)"
                                          : xmf_path + ": cannot lock: " + std::strerror(err));
    }
  }
  // Closes the sidecar and so releases the lock.
  void Release() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  // Removes the sidecar when Lock created it (a run file that could not be written).
  void RemoveIfCreated() {
    Release();
    if (created_) ::unlink(path_.c_str());
  }

  // Writes the empty collection (the file was locked by Lock).
  void Open(const std::string& h5_path, const RunStatic& run) {
    h5_ = XmlEscape(std::filesystem::path(h5_path).filename().string());
    n_ = run.NumNodes();
    e_ = run.NumElements();
    has_frame_ = run.has_frame;
    has_plasticity_ = run.has_plasticity;
    if (::ftruncate(fd_, 0) != 0) {
      throw WriteError(path_ + ": cannot write XDMF sidecar: " + std::strerror(errno));
    }
    const std::string header =
        "<?xml version=\"1.0\" ?>\n"
        "<!-- rubble run: " +
        h5_ +
        " (written by rubble " RUBBLE_VERSION
        "; see docs/hdf5-schema.md) -->\n"
        "<Xdmf Version=\"3.0\">\n"
        "  <Domain>\n"
        "    <Grid Name=\"rubble\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
    end_ = 0;
    WriteAtEnd(header, /*advance=*/true);
    WriteAtEnd(Footer(), /*advance=*/false);
  }

  // Adds the grid of frame k (0-based) at `time`; frames 0..k are then in the file.
  void AddFrame(std::int64_t k, double time) {
    grid_.clear();
    AppendGrid(k, time, grid_);
    const std::size_t grid_size = grid_.size();
    grid_ += Footer();
    Pwrite(grid_);
    end_ += static_cast<off_t>(grid_size);
  }

 private:
  static const char* Footer() { return "    </Grid>\n  </Domain>\n</Xdmf>\n"; }

  void WriteAtEnd(const std::string& text, bool advance) {
    Pwrite(text);
    if (advance) end_ += static_cast<off_t>(text.size());
  }

  void Pwrite(const std::string& text) {
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t w =
          ::pwrite(fd_, text.data() + done, text.size() - done, end_ + static_cast<off_t>(done));
      if (w < 0) {
        if (errno == EINTR) continue;
        throw WriteError(path_ + ": cannot write XDMF sidecar: " + std::strerror(errno));
      }
      done += static_cast<std::size_t>(w);
    }
  }

  // An HDF DataItem naming a whole static dataset.
  void Item(std::string& out, const std::string& dims, const char* number_type, int precision,
            const std::string& dataset) const {
    out += "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + number_type + "\" Precision=\"" +
           std::to_string(precision) + "\" Format=\"HDF\">" + h5_ + ":" + dataset + "</DataItem>";
  }

  // Frame k of a series: the whole virtual dataset /xdmf/frame_k/NAME (RunWriter maps it onto
  // row k of the series), so every XDMF reader (Xdmf 3 and 2, meshio) reads just that frame.
  void Frame(std::string& out, const std::string& group, const std::string& dims,
             const char* number_type, int precision, const char* name) const {
    Item(out, dims, number_type, precision, group + "/" + name);
  }

  void AppendGrid(std::int64_t k, double time, std::string& out) const {
    const std::string name = XdmfFrameName(k), group = std::string(kXdmfGroup) + "/" + name;
    char time_text[40];
    std::snprintf(time_text, sizeof time_text, "%.17g", time);
    const std::string n = std::to_string(n_), e = std::to_string(e_);
    out += "      <Grid Name=\"" + name + "\" GridType=\"Uniform\">\n";
    out += "        <Time Value=\"" + std::string(time_text) + "\"/>\n";
    out += "        <Topology TopologyType=\"Polyline\" NodesPerElement=\"2\" NumberOfElements=\"" +
           e + "\">";
    Item(out, e + " 2", "Int", 4, "/elements/connectivity");
    out += "</Topology>\n";
    out += "        <Geometry GeometryType=\"XYZ\">";
    Frame(out, group, n + " 3", "Float", 8, "position");
    out += "</Geometry>\n";
    auto attribute = [&](const char* attr, const char* type, const char* center) {
      out += "        <Attribute Name=\"" + std::string(attr) + "\" AttributeType=\"" + type +
             "\" Center=\"" + center + "\">";
    };
    attribute("velocity", "Vector", "Node");
    Frame(out, group, n + " 3", "Float", 8, "velocity");
    out += "</Attribute>\n";
    attribute("angular_velocity", "Vector", "Node");
    Frame(out, group, n + " 3", "Float", 8, "angular_velocity");
    out += "</Attribute>\n";
    attribute("radius", "Scalar", "Node");
    Item(out, n, "Float", 8, "/nodes/radius");
    out += "</Attribute>\n";
    attribute("mass", "Scalar", "Node");
    Item(out, n, "Float", 8, "/nodes/mass");
    out += "</Attribute>\n";
    attribute("support", "Scalar", "Node");
    Item(out, n, "Char", 1, "/nodes/support");
    out += "</Attribute>\n";
    if (e_ > 0) {
      attribute("intact", "Scalar", "Cell");
      Frame(out, group, e, "UChar", 1, "intact");
      out += "</Attribute>\n";
      if (has_plasticity_) {
        attribute("damage", "Scalar", "Cell");
        Frame(out, group, e, "Float", 8, "damage");
        out += "</Attribute>\n";
        attribute("plastic", "Scalar", "Cell");
        Frame(out, group, e, "Float", 8, "plastic");
        out += "</Attribute>\n";
      }
    }
    if (has_frame_) {
      attribute("member_kind", "Scalar", "Cell");
      Item(out, e, "Char", 1, "/elements/member_kind");
      out += "</Attribute>\n";
      attribute("storey", "Scalar", "Cell");
      Item(out, e, "Int", 4, "/elements/storey");
      out += "</Attribute>\n";
    }
    out += "      </Grid>\n";
  }

  std::string path_, h5_, grid_;
  std::size_t n_ = 0, e_ = 0;
  bool has_frame_ = false;
  bool has_plasticity_ = false;
  bool created_ = false;
  int fd_ = -1;
  off_t end_ = 0;  // where the footer starts
};

// ---------------------------------------------------------------------------------------------
// Writing helpers.

// A dataset extendible along its first (frame) axis, with the memory space of one frame.
struct Series {
  Id dset;
  Id mem;                    // [1, row...]
  std::vector<hsize_t> row;  // dims after the frame axis
  hid_t mem_type = H5T_NATIVE_DOUBLE;
  hsize_t row_elements = 1;
};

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
    throw std::runtime_error(std::string("cannot create dataset '") + name +
                             "': " + h5::ErrorText());
  }
  return s;
}

// Writes `data` (one frame) as frame k, extending the dataset to k + 1 frames.
bool AppendRow(Series& s, hsize_t k, const void* data) {
  std::vector<hsize_t> dims{k + 1};
  dims.insert(dims.end(), s.row.begin(), s.row.end());
  if (H5Dset_extent(s.dset.get(), dims.data()) < 0) return false;
  if (s.row_elements == 0) return true;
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
  return s;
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
    throw std::runtime_error(std::string("cannot write dataset '") + name +
                             "': " + h5::ErrorText());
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

Id FileAccessList() {
  Id fapl = h5::Plist(H5Pcreate(H5P_FILE_ACCESS));
  // No flock: `rubble info` and analysis may read a run file while the run is writing it.
  H5Pset_file_locking(fapl.get(), false, true);
  return fapl;
}

}  // namespace

// =============================================================================================
// Checkpoint

std::size_t StateTypeSize(StateType type) {
  switch (type) {
    case StateType::kF64:
    case StateType::kI64:
      return 8;
    case StateType::kI32:
      return 4;
    case StateType::kI8:
    case StateType::kU8:
      return 1;
  }
  return 1;
}

const char* ToString(StateType type) { return h5::ToString(KindOf(type)); }

void Checkpoint::PutBytes(const std::string& name, StateType type, std::uint64_t rows,
                          std::uint64_t cols, const void* data) {
  StateArray* a = nullptr;
  for (StateArray& x : arrays) {
    if (x.name == name) a = &x;
  }
  if (a == nullptr) {
    arrays.emplace_back();
    a = &arrays.back();
    a->name = name;
  }
  a->type = type;
  a->rows = rows;
  a->cols = cols;
  a->bytes.resize(rows * cols * StateTypeSize(type));
  if (!a->bytes.empty()) std::memcpy(a->bytes.data(), data, a->bytes.size());
}

const StateArray* Checkpoint::Find(const std::string& name) const {
  for (const StateArray& a : arrays) {
    if (a.name == name) return &a;
  }
  return nullptr;
}

void Checkpoint::GetBytes(const std::string& name, StateType type, std::uint64_t cols,
                          std::int64_t rows, std::vector<std::uint8_t>* out, void* fixed) const {
  if (fixed != nullptr && rows < 0) throw std::logic_error("Checkpoint::GetBytes: rows needed");
  const StateArray* a = Find(name);
  const std::string what = "checkpoint array '" + name + "': ";
  if (a == nullptr) throw InputError(what + "missing");
  if (a->type != type || a->cols != cols) {
    throw InputError(what + ToString(a->type) + " x " + std::to_string(a->cols) + ", expected " +
                     ToString(type) + " x " + std::to_string(cols));
  }
  if (rows >= 0 && a->rows != static_cast<std::uint64_t>(rows)) {
    throw InputError(what + std::to_string(a->rows) + " rows, expected " + std::to_string(rows));
  }
  if (a->bytes.size() != a->rows * a->cols * StateTypeSize(a->type)) {
    throw InputError(what + "damaged (size)");
  }
  if (out != nullptr) *out = a->bytes;
  if (fixed != nullptr && !a->bytes.empty()) std::memcpy(fixed, a->bytes.data(), a->bytes.size());
}

namespace {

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

struct VisitedDatasets {
  std::vector<std::string> names;
};

herr_t CollectDataset(hid_t, const char* name, const H5O_info_t* info, void* client) {
  if (info->type == H5O_TYPE_DATASET)
    static_cast<VisitedDatasets*>(client)->names.emplace_back(name);
  return 0;
}

// The checkpoint in slot `slot` of an open run file (its arrays only `with_arrays`), or nullopt
// when the slot is absent, not marked valid (no `sequence`: never completed, or a write was
// interrupted) or unreadable.
std::optional<Checkpoint> ReadCheckpointSlot(hid_t file, int slot, bool with_arrays) {
  const std::string path = std::string("/checkpoint/") + kCheckpointSlots[slot];
  if (H5Lexists(file, "checkpoint", H5P_DEFAULT) <= 0 ||
      H5Lexists(file, path.c_str(), H5P_DEFAULT) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  Id group = h5::Group(H5Gopen2(file, path.c_str(), H5P_DEFAULT));
  if (!group) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  const auto sequence = h5::ReadAttribute(group.get(), "sequence");
  const auto frames = h5::ReadAttribute(group.get(), "frames");
  const auto step = h5::ReadAttribute(group.get(), "step");
  const auto time = h5::ReadAttribute(group.get(), "time");
  using T = h5::AttributeValue::Type;
  if (!sequence || sequence->type != T::kInteger || !frames || frames->type != T::kInteger ||
      !step || step->type != T::kInteger || !time || time->type != T::kDouble) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  Checkpoint cp;
  cp.slot = slot;
  cp.sequence = sequence->integer;
  cp.frames = frames->integer;
  cp.step = step->integer;
  cp.time = time->number;
  if (!with_arrays) return cp;
  VisitedDatasets visited;
  if (H5Ovisit2(group.get(), H5_INDEX_NAME, H5_ITER_INC, CollectDataset, &visited, H5O_INFO_BASIC) <
      0) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  for (const std::string& name : visited.names) {
    const auto info = h5::Describe(group.get(), name);
    if (!info || info->dims.empty() || info->dims.size() > 2) return std::nullopt;
    StateArray a;
    a.name = name;
    bool known = false;
    for (StateType t :
         {StateType::kF64, StateType::kI64, StateType::kI32, StateType::kI8, StateType::kU8}) {
      if (info->type == h5::ToString(KindOf(t))) {
        a.type = t;
        known = true;
      }
    }
    if (!known) return std::nullopt;
    a.rows = info->dims[0];
    a.cols = info->dims.size() == 2 ? info->dims[1] : 1;
    Id dset = h5::Dataset(H5Dopen2(group.get(), name.c_str(), H5P_DEFAULT));
    if (!dset) {
      H5Eclear2(H5E_DEFAULT);
      return std::nullopt;
    }
    a.bytes.resize(a.rows * a.cols * StateTypeSize(a.type));
    if (!a.bytes.empty() && H5Dread(dset.get(), h5::MemoryType(KindOf(a.type)), H5S_ALL, H5S_ALL,
                                    H5P_DEFAULT, a.bytes.data()) < 0) {
      H5Eclear2(H5E_DEFAULT);
      return std::nullopt;
    }
    cp.arrays.push_back(std::move(a));
  }
  return cp;
}

// The newest valid checkpoint of an open run file (without its arrays: the slot's attributes).
std::optional<Checkpoint> ReadNewestCheckpoint(hid_t file, bool with_arrays) {
  std::optional<Checkpoint> best;
  for (int slot = 0; slot < static_cast<int>(kCheckpointSlots.size()); ++slot) {
    std::optional<Checkpoint> cp = ReadCheckpointSlot(file, slot, with_arrays);
    if (cp && (!best || cp->sequence > best->sequence)) best = std::move(cp);
  }
  return best;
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
  Series damage, plastic;                   // [F, E] with the plastic law
  Id failure_cause;                         // [E] int8, overwritten at every frame
  std::vector<double> quat_buffer;          // [N, 4] as (w, x, y, z)
  std::vector<std::uint8_t> intact_buffer;  // [E]
  XdmfSidecar sidecar;
  int next_slot = 0;               // checkpoint slot written next
  std::int64_t next_sequence = 1;  // its `sequence`

  [[noreturn]] void Fail(const std::string& what) const {
    throw std::runtime_error(path + ": " + what + ": " + h5::ErrorText());
  }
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
  void CheckRoom(std::uint64_t bytes, const std::string& what);
  void OpenForResume(const RunStatic& run, const Checkpoint& from);
  bool WriteCheckpointSlot(const Checkpoint& cp);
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

}  // namespace

namespace {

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
  damage = {};
  plastic = {};
  failure_cause.Reset();
}

void RunWriter::Impl::Abandon(const std::string& what, const std::string& detail) {
  const std::string why = ShortIoError(detail.empty() ? h5::ErrorText() : detail);
  failure = path + ": " + what + (why.empty() ? "" : ": " + why);
  failed = closed = true;
  // Forget the file's handles without closing them (HDF5 would flush on close); the process'
  // exit closes the descriptor, and HDF5's exit-time clean-up is off (h5::SilenceErrors).
  for (Series* s : {&time, &step, &position, &orientation, &velocity, &angular_velocity, &intact,
                    &energy_total, &damage, &plastic}) {
    s->dset.Release();
  }
  for (auto& s : energy) s.dset.Release();
  failure_time.Release();
  failure_cause.Release();
  xdmf.Release();
  file.Release();
  RepairEndOfFile(path);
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
  sidecar.Release();
  throw WriteError(failure);
}

void RunWriter::Impl::CheckRoom(std::uint64_t bytes, const std::string& what) {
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
    damage = CreateSeries(elements.get(), "damage", Kind::kF64, {e}, true, &kNaN);
    plastic = CreateSeries(elements.get(), "plastic", Kind::kF64, {e}, true, &kNaN);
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
  xmf_path = XdmfPathFor(file_path);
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
  const std::uint64_t static_bytes = run.scene_text.size() + run.scene_path.size() +
                                     (8 * 9 + 9) * static_cast<std::uint64_t>(n) +
                                     (8 * 3 + 6) * static_cast<std::uint64_t>(e);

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
    } catch (const std::runtime_error& err) {
      const std::string msg = err.what();
      if (msg.find("write failed") == std::string::npos) {
        // Not an I/O error (e.g. an attribute HDF5 refuses): bad input.
        w.closed = true;
        w.CloseHandles();
        w.file.Reset();
        throw InputError(msg);
      }
      w.Abandon("cannot write the static part", msg);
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
  const std::string xmf = XdmfPathFor(path);
  const int fd = ::open(xmf.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;  // no sidecar: no writer holds it
  const bool locked = ::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  if (locked) throw InputError(path + ": another rubble run is writing it (" + xmf + " is locked)");
}

std::string RunWriter::XdmfPathFor(const std::string& path) { return rubble::XdmfPathFor(path); }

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
  // The rows go to HDF5's chunk caches; H5Fflush below puts the whole frame on disk.
  bool ok = AppendRow(w.position, k, frame.position.data()) &&
            AppendRow(w.orientation, k, w.quat_buffer.data()) &&
            AppendRow(w.velocity, k, frame.velocity.data()) &&
            AppendRow(w.angular_velocity, k, frame.angular_velocity.data()) &&
            AppendRow(w.intact, k, w.intact_buffer.data());
  for (std::size_t i = 0; ok && i < kEnergyFields.size(); ++i) {
    ok = AppendRow(w.energy[i], k, &(frame.energies.*kEnergyFields[i].member));
  }
  const double total = frame.energies.Total();
  ok = ok && AppendRow(w.energy_total, k, &total) && AppendRow(w.step, k, &frame.step) &&
       AppendRow(w.time, k, &frame.time);
  if (ok && w.has_plasticity && e > 0) {
    ok = AppendRow(w.damage, k, frame.damage.data()) &&
         AppendRow(w.plastic, k, frame.plastic.data()) &&
         H5Dwrite(w.failure_cause.get(), H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                  frame.failure_cause.data()) >= 0;
  }
  if (ok && e > 0) {
    ok = H5Dwrite(w.failure_time.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                  frame.failure_time.data()) >= 0;
  }
  if (ok) {
    // The frame's views for XDMF readers (the sidecar's grid of this frame names them).
    Id views =
        h5::Group(H5Gcreate2(w.xdmf.get(), XdmfFrameName(static_cast<std::int64_t>(k)).c_str(),
                             H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
    ok = static_cast<bool>(views) &&
         CreateRowView(views.get(), "position", Kind::kF64, w.position, k, "/nodes/position",
                       &kNaN) &&
         CreateRowView(views.get(), "velocity", Kind::kF64, w.velocity, k, "/nodes/velocity",
                       &kNaN) &&
         CreateRowView(views.get(), "angular_velocity", Kind::kF64, w.angular_velocity, k,
                       "/nodes/angular_velocity", &kNaN);
    if (ok && e > 0) {
      ok =
          CreateRowView(views.get(), "intact", Kind::kU8, w.intact, k, "/elements/intact", nullptr);
      if (ok && w.has_plasticity) {
        ok = CreateRowView(views.get(), "damage", Kind::kF64, w.damage, k, "/elements/damage",
                           &kNaN) &&
             CreateRowView(views.get(), "plastic", Kind::kF64, w.plastic, k, "/elements/plastic",
                           &kNaN);
      }
    }
  }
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
  if (!w.file.Reset()) {
    w.failed = true;
    w.failure = w.path + ": cannot close: " + ShortIoError(h5::ErrorText());
    w.sidecar.Release();
    throw WriteError(w.failure);
  }
  w.sidecar.Release();
}

void RunWriter::SetAttribute(const std::string& name, const std::string& value) {
  Impl& w = *impl_;
  if (std::find(kSchemaAttributes.begin(), kSchemaAttributes.end(), name) !=
      kSchemaAttributes.end()) {
    throw std::invalid_argument("RunWriter::SetAttribute: '" + name + "' is set by the writer");
  }
  if (w.failed) return;  // the run is over; the WriteError said why
  if (w.closed) throw std::logic_error(w.path + ": SetAttribute after Close");
  try {
    h5::WriteAttribute(w.file.get(), name, value);
    w.Flush();
  } catch (const std::runtime_error& err) {
    w.Abandon("cannot write attribute '" + name + "'", err.what());
  }
}

void RunWriter::SetAttribute(const std::string& name, const char* value) {
  SetAttribute(name, std::string(value));
}

void RunWriter::SetAttribute(const std::string& name, double value) {
  Impl& w = *impl_;
  if (std::find(kSchemaAttributes.begin(), kSchemaAttributes.end(), name) !=
      kSchemaAttributes.end()) {
    throw std::invalid_argument("RunWriter::SetAttribute: '" + name + "' is set by the writer");
  }
  if (w.failed) return;  // the run is over; the WriteError said why
  if (w.closed) throw std::logic_error(w.path + ": SetAttribute after Close");
  try {
    h5::WriteAttribute(w.file.get(), name, value);
    w.Flush();
  } catch (const std::runtime_error& err) {
    w.Abandon("cannot write attribute '" + name + "'", err.what());
  }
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

void RunWriter::Impl::OpenForResume(const RunStatic& run, const Checkpoint& from) {
  const hid_t root = file.get();
  // The checkpoint must still be the newest one (nothing wrote the file since it was read).
  const std::optional<Checkpoint> now = ReadNewestCheckpoint(root, /*with_arrays=*/false);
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
    energy[i] =
        OpenSeries(root, std::string("/energy/") + kEnergyFields[i].name, Kind::kF64, {}, path);
  }
  energy_total = OpenSeries(root, "/energy/total", Kind::kF64, {}, path);
  if (has_plasticity) {
    damage = OpenSeries(root, "/elements/damage", Kind::kF64, {e}, path);
    plastic = OpenSeries(root, "/elements/plastic", Kind::kF64, {e}, path);
    failure_cause = h5::Dataset(H5Dopen2(root, "/elements/failure_cause", H5P_DEFAULT));
    if (!failure_cause) throw InputError(path + ": cannot resume: no '/elements/failure_cause'");
  }
  failure_time = h5::Dataset(H5Dopen2(root, "/elements/failure_time", H5P_DEFAULT));
  if (!failure_time) throw InputError(path + ": cannot resume: no '/elements/failure_time'");
  xdmf = h5::Group(H5Gopen2(root, kXdmfGroup, H5P_DEFAULT));
  if (!xdmf) throw InputError(path + ": cannot resume: no '/xdmf' (the per-frame views)");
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
  // From here on the file is changed: the frames after the checkpoint's go, the status is
  // "running" again.
  bool ok = true;
  for (Series* s : {&time, &step, &position, &orientation, &velocity, &angular_velocity, &intact,
                    &energy_total}) {
    ok = ok && TruncateSeries(*s, kept);
  }
  for (Series& s : energy) ok = ok && TruncateSeries(s, kept);
  if (has_plasticity) ok = ok && TruncateSeries(damage, kept) && TruncateSeries(plastic, kept);
  // The dropped frames' views go too (their frames are written again, with new views).
  for (hsize_t k = kept; ok; ++k) {
    const std::string name = XdmfFrameName(static_cast<std::int64_t>(k));
    const htri_t exists = H5Lexists(xdmf.get(), name.c_str(), H5P_DEFAULT);
    if (exists <= 0) {
      ok = exists == 0;
      break;
    }
    ok = H5Ldelete(xdmf.get(), name.c_str(), H5P_DEFAULT) >= 0;
  }
  if (!ok) Abandon("cannot drop the frames after the checkpoint");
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
  try {
    w.OpenForResume(run, from);
  } catch (const InputError&) {
    // Nothing was changed yet: close the file as it was.
    w.closed = true;
    w.CloseHandles();
    w.file.Reset();
    w.sidecar.Release();
    throw;
  }
}

std::int64_t RunWriter::NumFrames() const { return impl_->frames; }
bool RunWriter::failed() const { return impl_->failed; }
const std::string& RunWriter::path() const { return impl_->path; }
const std::string& RunWriter::xdmf_path() const { return impl_->xmf_path; }

// =============================================================================================
// RunReader

namespace {

// Expected extent of one axis: a number, or "any" for the frame axis.
constexpr long long kAnyFrames = -1;

}  // namespace

struct RunReader::Impl {
  std::string path;
  Id file;
  RunStatic run;
  std::int64_t frames = 0;
  std::vector<double> times;
  Id time, step, position, orientation, velocity, angular_velocity, intact, failure_time;
  std::array<Id, kEnergyFields.size()> energy;
  Id energy_total;
  mutable std::vector<double> quat_buffer;

  [[noreturn]] void Error(const std::string& what) const { throw InputError(path + ": " + what); }

  // Opens `name` and checks its type and shape; returns the dataset and its dims.
  Id Require(const std::string& name, Kind kind, const std::vector<long long>& expected,
             std::vector<hsize_t>* dims_out = nullptr) const {
    const auto info = h5::Describe(file.get(), name);
    if (!info) Error("dataset '" + name + "': missing");
    if (info->dims.size() != expected.size()) {
      Error("dataset '" + name + "': rank " + std::to_string(info->dims.size()) + ", expected " +
            std::to_string(expected.size()));
    }
    if (info->type != h5::ToString(kind)) {
      Error("dataset '" + name + "': type " + info->type + ", expected " + h5::ToString(kind));
    }
    for (std::size_t i = 0; i < expected.size(); ++i) {
      if (expected[i] != kAnyFrames && info->dims[i] != static_cast<hsize_t>(expected[i])) {
        std::vector<hsize_t> want(info->dims);
        for (std::size_t j = 0; j < expected.size(); ++j) {
          if (expected[j] != kAnyFrames) want[j] = static_cast<hsize_t>(expected[j]);
        }
        Error("dataset '" + name + "': shape " + Dims(info->dims) + ", expected " + Dims(want));
      }
    }
    Id dset = h5::Dataset(H5Dopen2(file.get(), name.c_str(), H5P_DEFAULT));
    if (!dset) Error("dataset '" + name + "': cannot open: " + h5::ErrorText());
    if (dims_out != nullptr) *dims_out = info->dims;
    return dset;
  }

  // An upper bound of the rows (along the first axis) of `dset` that have storage in the
  // file. A damaged or crafted file can give a dataset an extent of 10^9 rows that were never
  // written: reading them would allocate and fill gigabytes with the fill value (`rubble info`
  // ran for minutes on such a file). Chunked: the allocated chunks times the rows per chunk;
  // contiguous: the stored bytes over the bytes of a row; otherwise the extent.
  static hsize_t StoredRows(const Id& dset, const std::vector<hsize_t>& dims) {
    if (dims.empty()) return 1;
    hsize_t bound = dims[0];
    Id dcpl = h5::Plist(H5Dget_create_plist(dset.get()));
    if (dcpl) {
      const H5D_layout_t layout = H5Pget_layout(dcpl.get());
      if (layout == H5D_CHUNKED) {
        std::vector<hsize_t> chunk(dims.size(), 0);
        hsize_t chunks = 0;
        // HDF5 1.10 wants the dataset's own file space here (H5S_ALL fails and left the
        // bound at the extent).
        Id space = h5::Space(H5Dget_space(dset.get()));
        if (space &&
            H5Pget_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()) ==
                static_cast<int>(dims.size()) &&
            H5Dget_num_chunks(dset.get(), space.get(), &chunks) >= 0 && chunk[0] > 0) {
          bound = chunks > bound / chunk[0] ? bound : std::min(bound, chunks * chunk[0]);
        }
      } else if (layout == H5D_CONTIGUOUS) {
        Id type = h5::Type(H5Dget_type(dset.get()));
        hsize_t row = type ? H5Tget_size(type.get()) : 0;
        for (std::size_t i = 1; i < dims.size(); ++i) row *= dims[i];
        if (row > 0) bound = std::min(bound, (H5Dget_storage_size(dset.get()) + row - 1) / row);
      }
    }
    H5Eclear2(H5E_DEFAULT);
    return bound;
  }

  template <typename T>
  void ReadAll(const std::string& name, Kind kind, const std::vector<long long>& expected,
               std::vector<T>& out) const {
    std::vector<hsize_t> dims;
    Id dset = Require(name, kind, expected, &dims);
    if (!dims.empty() && StoredRows(dset, dims) < dims[0]) {
      Error("dataset '" + name + "': shape " + Dims(dims) + ", but only " +
            std::to_string(StoredRows(dset, dims)) + " rows are stored (truncated or damaged?)");
    }
    std::size_t count = 1;
    for (hsize_t d : dims) count *= d;
    out.resize(count);
    if (count > 0 &&
        H5Dread(dset.get(), h5::MemoryType(kind), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()) < 0) {
      Error("dataset '" + name + "': cannot read: " + h5::ErrorText());
    }
  }

  std::string StringAttr(hid_t obj, const std::string& where, const std::string& name) const {
    const auto a = h5::ReadAttribute(obj, name);
    if (!a) Error("attribute '" + where + name + "': missing");
    if (a->type != h5::AttributeValue::Type::kString) {
      Error("attribute '" + where + name + "': not a string");
    }
    return a->text;
  }
  double NumberAttr(hid_t obj, const std::string& where, const std::string& name) const {
    const auto a = h5::ReadAttribute(obj, name);
    if (!a) Error("attribute '" + where + name + "': missing");
    if (a->type != h5::AttributeValue::Type::kDouble &&
        a->type != h5::AttributeValue::Type::kInteger) {
      Error("attribute '" + where + name + "': not a number");
    }
    return a->number;
  }

  // Reads row k of a [F, rest...] series (rest = row dims) into `out`.
  bool ReadRow(const Id& dset, Kind kind, hsize_t k, const std::vector<hsize_t>& rest,
               void* out) const {
    std::vector<hsize_t> start(rest.size() + 1, 0), count{1};
    start[0] = k;
    count.insert(count.end(), rest.begin(), rest.end());
    hsize_t elements = 1;
    for (hsize_t c : count) elements *= c;
    if (elements == 0) return true;
    Id file_space = h5::Space(H5Dget_space(dset.get()));
    Id mem = h5::Space(H5Screate_simple(static_cast<int>(count.size()), count.data(), nullptr));
    return file_space && mem &&
           H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr,
                               count.data(), nullptr) >= 0 &&
           H5Dread(dset.get(), h5::MemoryType(kind), mem.get(), file_space.get(), H5P_DEFAULT,
                   out) >= 0;
  }

  // True when the chunk holding frame k of `dset` has been written.
  static bool ChunkAllocated(const Id& dset, hsize_t k, std::size_t rank) {
    std::vector<hsize_t> offset(rank, 0);
    offset[0] = k;
    unsigned filter_mask = 0;
    haddr_t addr = HADDR_UNDEF;
    hsize_t size = 0;
    if (H5Dget_chunk_info_by_coord(dset.get(), offset.data(), &filter_mask, &addr, &size) < 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
    return addr != HADDR_UNDEF;
  }

  // Whether frame k is complete on disk (used on the last frames of a killed run).
  bool FrameComplete(std::int64_t k) const {
    const hsize_t kk = static_cast<hsize_t>(k);
    const hsize_t n = run.NumNodes(), e = run.NumElements();
    if (!std::isfinite(times[kk])) return false;
    if (n > 0 && !(ChunkAllocated(position, kk, 3) && ChunkAllocated(orientation, kk, 3) &&
                   ChunkAllocated(velocity, kk, 3) && ChunkAllocated(angular_velocity, kk, 3))) {
      return false;
    }
    if (e > 0 && !ChunkAllocated(intact, kk, 2)) return false;
    std::int64_t s = -1;
    if (!ReadRow(step, Kind::kI64, kk, {}, &s) || s < 0) return false;
    // Decompressing the node data proves the chunks are whole.
    std::vector<double> buffer(4 * n);
    std::vector<std::uint8_t> flags(e);
    const bool ok = ReadRow(position, Kind::kF64, kk, {n, 3}, buffer.data()) &&
                    ReadRow(orientation, Kind::kF64, kk, {n, 4}, buffer.data()) &&
                    ReadRow(velocity, Kind::kF64, kk, {n, 3}, buffer.data()) &&
                    ReadRow(angular_velocity, Kind::kF64, kk, {n, 3}, buffer.data()) &&
                    ReadRow(intact, Kind::kU8, kk, {e}, flags.data());
    H5Eclear2(H5E_DEFAULT);
    return ok;
  }

  void Open();
};

void RunReader::Impl::Open() {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) Error("cannot open: no such file");
  if (std::filesystem::is_directory(path, ec)) Error("cannot open: is a directory");
  // A FIFO or a device would block or never end the read.
  if (!std::filesystem::is_regular_file(path, ec)) Error("cannot open: not a regular file");
  if (access(path.c_str(), R_OK) != 0) {  // else H5Fis_hdf5 says "not an HDF5 file"
    Error(std::string("cannot open: ") + std::strerror(errno));
  }
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 <= 0) {
    h5::ErrorText();
    Error("not an HDF5 file");
  }
  Id fapl = FileAccessList();
  file = h5::File(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()));
  if (!file) {
    const std::string why = h5::ErrorText();
    Error("cannot open HDF5 file (truncated or damaged?)" + (why.empty() ? "" : ": " + why));
  }
  const hid_t root = file.get();

  // Root attributes.
  const auto version = h5::ReadAttribute(root, "format_version");
  if (!version) Error("attribute 'format_version': missing (not a rubble run file)");
  if (version->type != h5::AttributeValue::Type::kInteger) {
    Error("attribute 'format_version': not an integer (not a rubble run file)");
  }
  if (version->integer < 1 || version->integer > kRunFileFormatVersion) {
    Error("attribute 'format_version': value " + std::to_string(version->integer) +
          ": unsupported (this rubble reads version " + std::to_string(kRunFileFormatVersion) +
          ")");
  }
  run.scene_text = StringAttr(root, "", "scene");
  run.scene_path = StringAttr(root, "", "scene_path");
  run.integrator = StringAttr(root, "", "integrator");
  StringAttr(root, "", "rubble_version");
  StringAttr(root, "", "status");
  run.dt = NumberAttr(root, "", "dt");
  run.dt_estimate = NumberAttr(root, "", "dt_estimate");

  // Static datasets.
  std::vector<hsize_t> dims;
  Require("/nodes/mass", Kind::kF64, {kAnyFrames}, &dims);
  const long long n = static_cast<long long>(dims[0]);
  Require("/elements/rest_length", Kind::kF64, {kAnyFrames}, &dims);
  const long long e = static_cast<long long>(dims[0]);
  ReadAll("/nodes/mass", Kind::kF64, {n}, run.mass);
  ReadAll("/nodes/radius", Kind::kF64, {n}, run.radius);
  ReadAll("/nodes/inertia", Kind::kF64, {n}, run.inertia);
  ReadAll("/nodes/support", Kind::kI8, {n}, run.support);
  ReadAll("/nodes/id", Kind::kI64, {n}, run.node_id);
  {
    std::vector<hsize_t> d;
    Id dset = Require("/nodes/initial_position", Kind::kF64, {n, 3}, &d);
    if (StoredRows(dset, d) < d[0]) {
      Error("dataset '/nodes/initial_position': shape " + Dims(d) + ", but only " +
            std::to_string(StoredRows(dset, d)) + " rows are stored (truncated or damaged?)");
    }
    run.initial_position.resize(static_cast<std::size_t>(n));
    if (n > 0 && H5Dread(dset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                         run.initial_position.data()) < 0) {
      Error("dataset '/nodes/initial_position': cannot read: " + h5::ErrorText());
    }
  }
  ReadAll("/elements/connectivity", Kind::kI32, {e, 2}, run.connectivity);
  for (std::int32_t index : run.connectivity) {
    if (index < 0 || index >= n) {
      Error("dataset '/elements/connectivity': node index " + std::to_string(index) +
            " out of range [0, " + std::to_string(n) + ")");
    }
  }
  ReadAll("/elements/rest_length", Kind::kF64, {e}, run.rest_length);
  failure_time = Require("/elements/failure_time", Kind::kF64, {e});

  // Frame generator classification.
  H5O_info_t info;
  run.has_frame = H5Lexists(root, "frame", H5P_DEFAULT) > 0 &&
                  H5Oget_info_by_name2(root, "frame", &info, H5O_INFO_BASIC, H5P_DEFAULT) >= 0 &&
                  info.type == H5O_TYPE_GROUP;
  H5Eclear2(H5E_DEFAULT);
  if (run.has_frame) {
    ReadAll("/nodes/member_kind", Kind::kI8, {n}, run.node_kind);
    ReadAll("/nodes/storey", Kind::kI32, {n}, run.node_storey);
    ReadAll("/nodes/panel", Kind::kI32, {n}, run.node_panel);
    ReadAll("/elements/member_kind", Kind::kI8, {e}, run.element_kind);
    ReadAll("/elements/storey", Kind::kI32, {e}, run.element_storey);
    Id frame = h5::Group(H5Gopen2(root, "frame", H5P_DEFAULT));
    if (!frame) Error("group '/frame': cannot open: " + h5::ErrorText());
    for (const auto& f : kFrameIntFields) {
      run.frame.*f.member = static_cast<int>(NumberAttr(frame.get(), "/frame/", f.name));
    }
    for (const auto& f : kFrameDoubleFields) {
      run.frame.*f.member = NumberAttr(frame.get(), "/frame/", f.name);
    }
    run.frame.concrete.name = StringAttr(frame.get(), "/frame/", "concrete_name");
    for (const auto& f : kConcreteFields) {
      run.frame.concrete.*f.member = NumberAttr(frame.get(), "/frame/", f.name);
    }
  }

  // Time series: the frame count is the smallest extent along the frame axis, and no more
  // than the frames stored of the series that hold one (the node data one frame per chunk).
  hsize_t f = std::numeric_limits<hsize_t>::max();
  auto series = [&](const std::string& name, Kind kind, std::vector<long long> rest) {
    const bool per_frame_data = rest.empty() || rest[0] > 0;
    rest.insert(rest.begin(), kAnyFrames);
    std::vector<hsize_t> d;
    Id dset = Require(name, kind, rest, &d);
    f = std::min(f, d[0]);
    if (per_frame_data) f = std::min(f, StoredRows(dset, d));
    return dset;
  };
  time = series("/time", Kind::kF64, {});
  step = series("/step", Kind::kI64, {});
  position = series("/nodes/position", Kind::kF64, {n, 3});
  orientation = series("/nodes/orientation", Kind::kF64, {n, 4});
  velocity = series("/nodes/velocity", Kind::kF64, {n, 3});
  angular_velocity = series("/nodes/angular_velocity", Kind::kF64, {n, 3});
  intact = series("/elements/intact", Kind::kU8, {e});
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    energy[i] = series(std::string("/energy/") + kEnergyFields[i].name, Kind::kF64, {});
  }
  energy_total = series("/energy/total", Kind::kF64, {});

  times.resize(f);
  if (f > 0) {
    Id file_space = h5::Space(H5Dget_space(time.get()));
    Id mem = h5::Space(H5Screate_simple(1, &f, nullptr));
    const hsize_t start = 0;
    if (H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &start, nullptr, &f, nullptr) < 0 ||
        H5Dread(time.get(), H5T_NATIVE_DOUBLE, mem.get(), file_space.get(), H5P_DEFAULT,
                times.data()) < 0) {
      Error("dataset '/time': cannot read: " + h5::ErrorText());
    }
  }
  frames = static_cast<std::int64_t>(f);
  // A killed writer may leave its last frame half written: drop incomplete trailing frames.
  while (frames > 0 && !FrameComplete(frames - 1)) --frames;
  times.resize(static_cast<std::size_t>(frames));
  quat_buffer.resize(4 * static_cast<std::size_t>(n));
}

RunReader::RunReader(const std::string& path) : impl_((h5::SilenceErrors(), new Impl)) {
  impl_->path = path;
  impl_->Open();
}

RunReader::~RunReader() = default;

const RunStatic& RunReader::Static() const { return impl_->run; }
std::int64_t RunReader::NumFrames() const { return impl_->frames; }
std::vector<double> RunReader::Times() const { return impl_->times; }
const std::string& RunReader::path() const { return impl_->path; }

std::string RunReader::Status() const { return StringAttribute("status").value_or(""); }

void RunReader::ReadFrame(std::int64_t k, Frame& frame) const {
  const Impl& r = *impl_;
  if (k < 0 || k >= r.frames) {
    throw std::out_of_range(r.path + ": frame " + std::to_string(k) + " out of range [0, " +
                            std::to_string(r.frames) + ")");
  }
  const hsize_t kk = static_cast<hsize_t>(k);
  const hsize_t n = r.run.NumNodes(), e = r.run.NumElements();
  frame.time = r.times[kk];
  frame.position.resize(n);
  frame.velocity.resize(n);
  frame.angular_velocity.resize(n);
  frame.orientation.resize(n);
  frame.failure_time.resize(e);
  auto fail = [&](const char* name) {
    r.Error(std::string("dataset '") + name + "': cannot read frame " + std::to_string(k) + ": " +
            h5::ErrorText());
  };
  if (!r.ReadRow(r.step, Kind::kI64, kk, {}, &frame.step)) fail("/step");
  if (!r.ReadRow(r.position, Kind::kF64, kk, {n, 3}, frame.position.data())) {
    fail("/nodes/position");
  }
  if (!r.ReadRow(r.orientation, Kind::kF64, kk, {n, 4}, r.quat_buffer.data())) {
    fail("/nodes/orientation");
  }
  for (std::size_t i = 0; i < n; ++i) {
    const double* q = &r.quat_buffer[4 * i];
    frame.orientation[i] = Quat(q[0], q[1], q[2], q[3]);
  }
  if (!r.ReadRow(r.velocity, Kind::kF64, kk, {n, 3}, frame.velocity.data())) {
    fail("/nodes/velocity");
  }
  if (!r.ReadRow(r.angular_velocity, Kind::kF64, kk, {n, 3}, frame.angular_velocity.data())) {
    fail("/nodes/angular_velocity");
  }
  if (e > 0 && H5Dread(r.failure_time.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                       frame.failure_time.data()) < 0) {
    fail("/elements/failure_time");
  }
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    if (!r.ReadRow(r.energy[i], Kind::kF64, kk, {}, &(frame.energies.*kEnergyFields[i].member))) {
      fail(kEnergyFields[i].name);
    }
  }
}

std::optional<Checkpoint> RunReader::ReadCheckpoint() const {
  return ReadNewestCheckpoint(impl_->file.get(), /*with_arrays=*/true);
}

std::vector<Energies> RunReader::ReadEnergies() const {
  const Impl& r = *impl_;
  std::vector<Energies> out(static_cast<std::size_t>(r.frames));
  if (r.frames == 0) return out;
  hsize_t f = static_cast<hsize_t>(r.frames);
  std::vector<double> values(f);
  Id mem = h5::Space(H5Screate_simple(1, &f, nullptr));
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    Id file_space = h5::Space(H5Dget_space(r.energy[i].get()));
    const hsize_t start = 0;
    if (H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &start, nullptr, &f, nullptr) < 0 ||
        H5Dread(r.energy[i].get(), H5T_NATIVE_DOUBLE, mem.get(), file_space.get(), H5P_DEFAULT,
                values.data()) < 0) {
      r.Error(std::string("dataset '/energy/") + kEnergyFields[i].name +
              "': cannot read: " + h5::ErrorText());
    }
    for (hsize_t k = 0; k < f; ++k) out[k].*kEnergyFields[i].member = values[k];
  }
  return out;
}

std::vector<RunAttribute> RunReader::Attributes() const {
  std::vector<std::string> names = h5::AttributeNames(impl_->file.get());
  std::sort(names.begin(), names.end());
  std::vector<RunAttribute> out;
  for (const std::string& name : names) {
    const auto a = h5::ReadAttribute(impl_->file.get(), name);
    if (!a || a->type == h5::AttributeValue::Type::kOther) continue;
    RunAttribute ra;
    ra.name = name;
    ra.is_string = a->type == h5::AttributeValue::Type::kString;
    ra.text = a->text;
    ra.number = a->number;
    out.push_back(std::move(ra));
  }
  return out;
}

std::optional<std::string> RunReader::StringAttribute(const std::string& name) const {
  const auto a = h5::ReadAttribute(impl_->file.get(), name);
  if (!a || a->type != h5::AttributeValue::Type::kString) return std::nullopt;
  return a->text;
}

std::optional<double> RunReader::NumberAttribute(const std::string& name) const {
  const auto a = h5::ReadAttribute(impl_->file.get(), name);
  if (!a || (a->type != h5::AttributeValue::Type::kDouble &&
             a->type != h5::AttributeValue::Type::kInteger)) {
    return std::nullopt;
  }
  return a->number;
}

}  // namespace rubble
