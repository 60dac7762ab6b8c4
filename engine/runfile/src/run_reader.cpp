// RunReader: opens and validates run files, drops the incomplete frames a killed writer
// leaves, and reads frames, energies, attributes and checkpoints (run_file.hpp; schema:
// docs/hdf5-schema.md; the crash-safety rules are in run_layout.hpp).
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "hdf5_util.hpp"
#include "rubble/engine/run_file.hpp"
#include "run_layout.hpp"

namespace rubble {
namespace {

using h5::Id;
using h5::Kind;
using namespace runfile;  // NOLINT(build/namespaces): the layout this file reads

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

}  // namespace

namespace runfile {

std::optional<Checkpoint> ReadNewestCheckpoint(hid_t file, bool with_arrays) {
  std::optional<Checkpoint> best;
  for (int slot = 0; slot < static_cast<int>(kCheckpointSlots.size()); ++slot) {
    std::optional<Checkpoint> cp = ReadCheckpointSlot(file, slot, with_arrays);
    if (cp && (!best || cp->sequence > best->sequence)) best = std::move(cp);
  }
  return best;
}

}  // namespace runfile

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
  // The plastic law's element data; invalid ids when the file has none.
  Id failure_cause;
  std::array<Id, kElementSeriesFields.size()> element_series;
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
  // any other layout (contiguous, compact): the stored bytes over the bytes of a row. Where
  // the file does not say (its chunk index or creation properties unreadable: a fuzzed file's
  // damaged B-tree), no row counts as stored, so the reader reports the dataset instead of
  // allocating its extent.
  static hsize_t StoredRows(const Id& dset, const std::vector<hsize_t>& dims) {
    if (dims.empty()) return 1;
    const hsize_t extent = dims[0];
    hsize_t bound = 0;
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
          bound = chunks > extent / chunk[0] ? extent : std::min(extent, chunks * chunk[0]);
        }
      } else if (layout >= 0) {
        Id type = h5::Type(H5Dget_type(dset.get()));
        hsize_t row = type ? H5Tget_size(type.get()) : 0;
        for (std::size_t i = 1; i < dims.size(); ++i) row *= dims[i];
        bound = row > 0 ? std::min(extent, (H5Dget_storage_size(dset.get()) + row - 1) / row)
                        : extent;  // rows of no bytes: nothing to allocate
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

  // A number attribute that must be an integer of int's range (a count, an index).
  int IntAttr(hid_t obj, const std::string& where, const std::string& name) const {
    const double v = NumberAttr(obj, where, name);
    if (!(v >= std::numeric_limits<int>::min() && v <= std::numeric_limits<int>::max()) ||
        v != std::floor(v)) {
      std::ostringstream os;
      os << "attribute '" << where << name << "': value " << v << " is not an integer";
      Error(os.str());
    }
    return static_cast<int>(v);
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
    bool ok = ReadRow(position, Kind::kF64, kk, {n, 3}, buffer.data()) &&
              ReadRow(orientation, Kind::kF64, kk, {n, 4}, buffer.data()) &&
              ReadRow(velocity, Kind::kF64, kk, {n, 3}, buffer.data()) &&
              ReadRow(angular_velocity, Kind::kF64, kk, {n, 3}, buffer.data()) &&
              ReadRow(intact, Kind::kU8, kk, {e}, flags.data());
    for (const Id& series : element_series) {
      if (!ok || !series || e == 0) continue;
      std::vector<double> row(e);
      ok = ChunkAllocated(series, kk, 2) && ReadRow(series, Kind::kF64, kk, {e}, row.data());
    }
    H5Eclear2(H5E_DEFAULT);
    return ok;
  }

  void CheckFrame(std::int64_t k) const {
    if (k < 0 || k >= frames) {
      throw std::out_of_range(path + ": frame " + std::to_string(k) + " out of range [0, " +
                              std::to_string(frames) + ")");
    }
  }

  // Row k of element series i into `out` ([E]); false when the read fails.
  bool ReadElementRow(std::size_t i, std::int64_t k, std::vector<double>& out) const {
    const hsize_t e = run.NumElements();
    out.resize(e);
    return ReadRow(element_series[i], Kind::kF64, static_cast<hsize_t>(k), {e}, out.data());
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
  for (const auto& f : kElementStrengthFields) {  // [scatter] only
    const std::string name = std::string("/elements/") + f.name;
    if (H5Lexists(root, "elements", H5P_DEFAULT) > 0 &&
        H5Lexists(root, name.c_str(), H5P_DEFAULT) > 0) {
      ReadAll(name.c_str(), Kind::kF64, {e}, run.*f.member);
    }
    H5Eclear2(H5E_DEFAULT);
  }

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
      run.frame.*f.member = IntAttr(frame.get(), "/frame/", f.name);
    }
    for (const auto& f : kFrameDoubleFields) {
      run.frame.*f.member = NumberAttr(frame.get(), "/frame/", f.name);
    }
    run.frame.concrete.name = StringAttr(frame.get(), "/frame/", "concrete_name");
    for (const auto& f : kConcreteFields) {
      run.frame.concrete.*f.member = NumberAttr(frame.get(), "/frame/", f.name);
    }
    // An irregular frame's lists: one entry per bay or storey, and setbacks rows of 5.
    const int counts[] = {run.frame.cells_x, run.frame.cells_y, run.frame.storeys};
    for (std::size_t k = 0; k < kFrameListFields.size(); ++k) {
      const std::string name = std::string("/frame/") + kFrameListFields[k].name;
      if (H5Lexists(root, name.c_str(), H5P_DEFAULT) <= 0) continue;
      ReadAll(name, Kind::kF64, {std::max(counts[k], 0)}, run.frame.*kFrameListFields[k].member);
    }
    if (H5Lexists(root, "/frame/setbacks", H5P_DEFAULT) > 0) {
      std::vector<std::int32_t> rows;
      ReadAll("/frame/setbacks", Kind::kI32, {kAnyFrames, 5}, rows);
      for (std::size_t k = 0; k + 4 < rows.size(); k += 5) {
        run.frame.setbacks.push_back(
            FrameSetback{rows[k], FrameBlock{rows[k + 1], rows[k + 2], rows[k + 3], rows[k + 4]}});
      }
    }
    H5Eclear2(H5E_DEFAULT);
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
    const std::string name = std::string("/energy/") + kEnergyFields[i].name;
    // An account added since the file's rubble (EnergyField::optional): no id, read as 0.
    if (kEnergyFields[i].optional && H5Lexists(root, name.c_str(), H5P_DEFAULT) <= 0) continue;
    energy[i] = series(name, Kind::kF64, {});
  }
  H5Eclear2(H5E_DEFAULT);
  energy_total = series("/energy/total", Kind::kF64, {});
  // The plastic law's element data, when the file has them (the elastic law writes none):
  // failure_cause is static like failure_time, the element series count like the others.
  const char* cause = "/elements/failure_cause";
  if (H5Lexists(root, cause, H5P_DEFAULT) > 0) failure_cause = Require(cause, Kind::kI8, {e});
  bool all_plastic = static_cast<bool>(failure_cause);
  for (std::size_t i = 0; i < kElementSeriesFields.size(); ++i) {
    const std::string name = std::string("/elements/") + kElementSeriesFields[i].name;
    if (H5Lexists(root, name.c_str(), H5P_DEFAULT) <= 0) {
      all_plastic = false;
      continue;
    }
    // Without elements the writer appends no rows: they tell nothing about the frames.
    element_series[i] =
        e > 0 ? series(name, Kind::kF64, {e}) : Require(name, Kind::kF64, {kAnyFrames, 0});
  }
  H5Eclear2(H5E_DEFAULT);
  run.has_plasticity = all_plastic;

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

std::string RunReader::StatusText() const { return StringAttribute("status").value_or(""); }

std::optional<RunStatus> RunReader::Status() const { return ParseRunStatus(StatusText()); }

void RunReader::ReadFrame(std::int64_t k, Frame& frame) const {
  const Impl& r = *impl_;
  r.CheckFrame(k);
  const hsize_t kk = static_cast<hsize_t>(k);
  const hsize_t n = r.run.NumNodes(), e = r.run.NumElements();
  frame.time = r.times[kk];
  frame.position.resize(n);
  frame.velocity.resize(n);
  frame.angular_velocity.resize(n);
  frame.orientation.resize(n);
  frame.failure_time.resize(e);
  auto fail = [&](const std::string& name) {
    r.Error("dataset '" + name + "': cannot read frame " + std::to_string(k) + ": " +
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
  if (!r.failure_cause) {
    frame.failure_cause.clear();
  } else {
    frame.failure_cause.resize(e);
    if (e > 0 && H5Dread(r.failure_cause.get(), H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                         frame.failure_cause.data()) < 0) {
      fail("/elements/failure_cause");
    }
  }
  for (std::size_t i = 0; i < kElementSeriesFields.size(); ++i) {
    std::vector<double>& values = frame.*kElementSeriesFields[i].member;
    if (!r.element_series[i]) {
      values.clear();
    } else if (!r.ReadElementRow(i, k, values)) {
      fail(std::string("/elements/") + kElementSeriesFields[i].name);
    }
  }
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    double& value = frame.energies.*kEnergyFields[i].member;
    if (!r.energy[i]) {
      value = 0.0;  // an account the file's rubble did not have
    } else if (!r.ReadRow(r.energy[i], Kind::kF64, kk, {}, &value)) {
      fail(kEnergyFields[i].name);
    }
  }
}

void RunReader::ReadPositions(std::int64_t k, std::vector<Vec3>& position) const {
  const Impl& r = *impl_;
  r.CheckFrame(k);
  const hsize_t n = r.run.NumNodes();
  position.resize(n);
  if (!r.ReadRow(r.position, Kind::kF64, static_cast<hsize_t>(k), {n, 3}, position.data())) {
    r.Error("dataset '/nodes/position': cannot read frame " + std::to_string(k) + ": " +
            h5::ErrorText());
  }
}

// ReadDamage and ReadPlastic name their rows of kElementSeriesFields.
constexpr std::size_t kDamage = 0, kPlastic = 1;
static_assert(kElementSeriesFields[kDamage].member == &Frame::damage &&
              kElementSeriesFields[kPlastic].member == &Frame::plastic);

bool RunReader::HasFailureCause() const { return static_cast<bool>(impl_->failure_cause); }
bool RunReader::HasDamage() const { return static_cast<bool>(impl_->element_series[kDamage]); }
bool RunReader::HasPlastic() const { return static_cast<bool>(impl_->element_series[kPlastic]); }

std::vector<std::int8_t> RunReader::ReadFailureCause() const {
  const Impl& r = *impl_;
  std::vector<std::int8_t> out;
  if (!r.failure_cause) return out;
  out.resize(r.run.NumElements());
  if (!out.empty() && H5Dread(r.failure_cause.get(), H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                              out.data()) < 0) {
    r.Error("dataset '/elements/failure_cause': cannot read: " + h5::ErrorText());
  }
  return out;
}

void RunReader::ReadElementSeries(std::size_t i, std::int64_t k, std::vector<double>& out) const {
  const Impl& r = *impl_;
  const std::string name = std::string("/elements/") + kElementSeriesFields[i].name;
  if (!r.element_series[i]) r.Error("no dataset '" + name + "' (a run without the plastic law)");
  r.CheckFrame(k);
  if (!r.ReadElementRow(i, k, out)) {
    r.Error("dataset '" + name + "': cannot read frame " + std::to_string(k) + ": " +
            h5::ErrorText());
  }
}

void RunReader::ReadDamage(std::int64_t k, std::vector<double>& out) const {
  ReadElementSeries(kDamage, k, out);
}

void RunReader::ReadPlastic(std::int64_t k, std::vector<double>& out) const {
  ReadElementSeries(kPlastic, k, out);
}

std::optional<Checkpoint> RunReader::ReadCheckpoint() const {
  return runfile::ReadNewestCheckpoint(impl_->file.get(), /*with_arrays=*/true);
}

std::vector<Energies> RunReader::ReadEnergies() const {
  const Impl& r = *impl_;
  std::vector<Energies> out(static_cast<std::size_t>(r.frames));
  if (r.frames == 0) return out;
  hsize_t f = static_cast<hsize_t>(r.frames);
  std::vector<double> values(f);
  Id mem = h5::Space(H5Screate_simple(1, &f, nullptr));
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    if (!r.energy[i]) continue;  // an account the file's rubble did not have: 0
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
