// Optional run-file datasets and the positions-only reader (HDF5 C API; see run_data.hpp).
#include "rubble/analysis/run_data.hpp"

#include <hdf5.h>

#include <stdexcept>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

// Closes an HDF5 id with the function it was made with.
class H5Handle {
 public:
  using Closer = herr_t (*)(hid_t);
  H5Handle(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~H5Handle() {
    if (id_ >= 0) closer_(id_);
  }
  H5Handle(const H5Handle&) = delete;
  H5Handle& operator=(const H5Handle&) = delete;
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_;
  Closer closer_;
};

// Turns HDF5's error-stack printing off while alive (errors become exceptions here).
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~QuietHdf5() { H5Eset_auto2(H5E_DEFAULT, func_, data_); }
  QuietHdf5(const QuietHdf5&) = delete;
  QuietHdf5& operator=(const QuietHdf5&) = delete;

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
};

// Opens a file the RunReader holds open too. HDF5 shares one file object between the two opens
// and refuses the second unless its close degree matches the first's; H5F_CLOSE_DEFAULT adopts
// the open file's degree, the explicit ones are fallbacks.
hid_t OpenReadOnly(const std::string& path) {
  for (const H5F_close_degree_t degree :
       {H5F_CLOSE_DEFAULT, H5F_CLOSE_STRONG, H5F_CLOSE_WEAK, H5F_CLOSE_SEMI}) {
    H5Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    // As the engine's reader: no file locks, so a running simulation's file can be read.
    H5Pset_file_locking(fapl.get(), false, true);
    H5Pset_fclose_degree(fapl.get(), degree);
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get());
    if (file >= 0) return file;
  }
  return H5I_INVALID_HID;
}

bool LinkExists(hid_t file, const char* path) {
  // Check each level: H5Lexists fails on a missing intermediate group.
  return H5Lexists(file, "elements", H5P_DEFAULT) > 0 && H5Lexists(file, path, H5P_DEFAULT) > 0;
}

std::optional<std::string> AttributeText(const RunReader& reader, const std::string& name) {
  if (auto s = reader.StringAttribute(name)) return s;
  if (auto x = reader.NumberAttribute(name)) return FormatNumber(*x);
  return std::nullopt;
}

}  // namespace

RunExtras ReadRunExtras(const RunReader& reader) {
  RunExtras extras;
  extras.removal_time = reader.NumberAttribute("removal_time");
  extras.end_phase = AttributeText(reader, "end_phase");
  extras.service_status = AttributeText(reader, "service_status");

  QuietHdf5 quiet;
  const std::string& path = reader.path();
  H5Handle file(OpenReadOnly(path), H5Fclose);
  if (!file.valid()) throw InputError(path + ": cannot reopen the run file");
  constexpr const char* kCause = "/elements/failure_cause";
  if (!LinkExists(file.get(), kCause)) return extras;
  auto fail = [&](const std::string& what) {
    throw InputError(path + ": dataset '" + kCause + "': " + what);
  };
  H5Handle dset(H5Dopen2(file.get(), kCause, H5P_DEFAULT), H5Dclose);
  if (!dset.valid()) fail("cannot open");
  H5Handle space(H5Dget_space(dset.get()), H5Sclose);
  H5Handle type(H5Dget_type(dset.get()), H5Tclose);
  if (!space.valid() || !type.valid() || H5Tget_class(type.get()) != H5T_INTEGER) {
    fail("not an integer dataset");
  }
  const std::size_t num_elements = reader.Static().NumElements();
  hsize_t dims[2] = {0, 0};
  if (H5Sget_simple_extent_ndims(space.get()) != 1 ||
      H5Sget_simple_extent_dims(space.get(), dims, nullptr) != 1 || dims[0] != num_elements) {
    fail("expected shape [" + std::to_string(num_elements) + "]");
  }
  extras.failure_cause.resize(num_elements);
  if (num_elements > 0 && H5Dread(dset.get(), H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                  extras.failure_cause.data()) < 0) {
    fail("cannot read (truncated or damaged?)");
  }
  return extras;
}

struct PositionReader::Impl {
  std::string path;
  std::size_t num_nodes = 0;
  std::int64_t num_frames = 0;
  hid_t file = H5I_INVALID_HID, dset = H5I_INVALID_HID, file_space = H5I_INVALID_HID,
        mem_space = H5I_INVALID_HID;
  ~Impl() {
    if (mem_space >= 0) H5Sclose(mem_space);
    if (file_space >= 0) H5Sclose(file_space);
    if (dset >= 0) H5Dclose(dset);
    if (file >= 0) H5Fclose(file);
  }
};

PositionReader::PositionReader(const RunReader& reader) : impl_(new Impl) {
  QuietHdf5 quiet;
  Impl& r = *impl_;
  r.path = reader.path();
  r.num_nodes = reader.Static().NumNodes();
  r.num_frames = reader.NumFrames();
  r.file = OpenReadOnly(r.path);
  if (r.file < 0) throw InputError(r.path + ": cannot reopen the run file");
  // RunReader has validated the shape [F, N, 3] and the element type.
  r.dset = H5Dopen2(r.file, "/nodes/position", H5P_DEFAULT);
  if (r.dset >= 0) r.file_space = H5Dget_space(r.dset);
  const hsize_t count[3] = {1, r.num_nodes, 3};
  r.mem_space = H5Screate_simple(3, count, nullptr);
  if (r.dset < 0 || r.file_space < 0 || r.mem_space < 0) {
    throw InputError(r.path + ": dataset '/nodes/position': cannot open");
  }
}

PositionReader::~PositionReader() = default;

void PositionReader::Read(std::int64_t k, std::vector<Vec3>& position) const {
  const Impl& r = *impl_;
  if (k < 0 || k >= r.num_frames) {
    throw std::out_of_range(r.path + ": frame " + std::to_string(k) + " out of range [0, " +
                            std::to_string(r.num_frames) + ")");
  }
  position.resize(r.num_nodes);
  if (r.num_nodes == 0) return;
  QuietHdf5 quiet;
  const hsize_t start[3] = {static_cast<hsize_t>(k), 0, 0};
  const hsize_t count[3] = {1, r.num_nodes, 3};
  static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");
  if (H5Sselect_hyperslab(r.file_space, H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
      H5Dread(r.dset, H5T_NATIVE_DOUBLE, r.mem_space, r.file_space, H5P_DEFAULT, position.data()) <
          0) {
    throw InputError(r.path + ": dataset '/nodes/position': cannot read frame " +
                     std::to_string(k) + " (truncated or damaged?)");
  }
}

}  // namespace rubble::analysis
