// Optional per-element datasets of run files, HDF5 C API (see element_fields.hpp).
#include "rubble/render/element_fields.hpp"

#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <mutex>

#include "rubble/engine/scene.hpp"  // InputError

namespace rubble::render {

namespace {

void SilenceHdf5() {
  static std::once_flag once;
  std::call_once(once, [] { H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr); });
}

// Opens `path`. HDF5 refuses a second open of a file that is already open (by the engine's
// RunReader, in the same process) with other file-locking or close-degree settings, and those are
// the engine's private choice: try the combinations until one matches.
hid_t OpenShared(const std::string& path, unsigned flags) {
  const H5F_close_degree_t degrees[] = {H5F_CLOSE_DEFAULT, H5F_CLOSE_WEAK, H5F_CLOSE_SEMI,
                                        H5F_CLOSE_STRONG};
  for (const bool locking : {false, true}) {
    for (const H5F_close_degree_t degree : degrees) {
      const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
      H5Pset_file_locking(fapl, locking, true);
      H5Pset_fclose_degree(fapl, degree);
      const hid_t f = H5Fopen(path.c_str(), flags, fapl);
      H5Pclose(fapl);
      if (f >= 0) return f;
    }
  }
  H5Eclear2(H5E_DEFAULT);
  return -1;
}

bool Exists(hid_t file, const char* path) {
  // Every link on the way must exist for H5Lexists not to fail.
  std::string p;
  const std::string full = path;
  std::size_t pos = 1;
  while (pos <= full.size()) {
    const std::size_t next = full.find('/', pos);
    p = full.substr(0, next);
    if (H5Lexists(file, p.c_str(), H5P_DEFAULT) <= 0) return false;
    if (next == std::string::npos) break;
    pos = next + 1;
  }
  return true;
}

// Dimensions of a dataset; empty when it cannot be opened.
std::vector<hsize_t> Dims(hid_t file, const char* path) {
  std::vector<hsize_t> dims;
  const hid_t d = H5Dopen2(file, path, H5P_DEFAULT);
  if (d < 0) return dims;
  const hid_t s = H5Dget_space(d);
  const int rank = H5Sget_simple_extent_ndims(s);
  if (rank > 0) {
    dims.resize(rank);
    H5Sget_simple_extent_dims(s, dims.data(), nullptr);
  }
  H5Sclose(s);
  H5Dclose(d);
  return dims;
}

}  // namespace

ElementFields::ElementFields(const std::string& run_path) : path_(run_path) {
  SilenceHdf5();
  if (H5Fis_hdf5(run_path.c_str()) <= 0) {
    throw InputError(run_path + ": not an HDF5 file (or cannot be read)");
  }
  const hid_t f = OpenShared(run_path, H5F_ACC_RDONLY);
  if (f < 0) throw InputError(run_path + ": cannot open the HDF5 file (truncated or damaged?)");
  file_ = f;
  if (Exists(f, "/elements/rest_length")) {
    const auto d = Dims(f, "/elements/rest_length");
    if (d.size() == 1) elements_ = static_cast<std::int64_t>(d[0]);
  }
  auto check_series = [&](const char* name) -> std::int64_t {
    if (!Exists(f, name)) return -1;
    const auto d = Dims(f, name);
    if (d.size() != 2 || (elements_ >= 0 && static_cast<std::int64_t>(d[1]) != elements_)) {
      throw InputError(path_ + ": dataset " + name + " is not frames x elements");
    }
    return static_cast<std::int64_t>(d[0]);
  };
  try {
    damage_rows_ = check_series("/elements/damage");
    plastic_rows_ = check_series("/elements/plastic");
    if (Exists(f, "/elements/failure_cause")) {
      const auto d = Dims(f, "/elements/failure_cause");
      if (d.size() != 1 || (elements_ >= 0 && static_cast<std::int64_t>(d[0]) != elements_)) {
        throw InputError(path_ + ": dataset /elements/failure_cause is not [elements]");
      }
      has_cause_ = true;
    }
  } catch (...) {
    H5Fclose(f);
    throw;
  }
}

ElementFields::~ElementFields() {
  if (file_ >= 0) H5Fclose(static_cast<hid_t>(file_));
}

std::vector<std::int8_t> ElementFields::FailureCause() const {
  std::vector<std::int8_t> out;
  if (!has_cause_) return out;
  const hid_t f = static_cast<hid_t>(file_);
  const auto d = Dims(f, "/elements/failure_cause");
  out.resize(d.empty() ? 0 : d[0]);
  const hid_t ds = H5Dopen2(f, "/elements/failure_cause", H5P_DEFAULT);
  const herr_t st =
      ds < 0 ? -1 : H5Dread(ds, H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data());
  if (ds >= 0) H5Dclose(ds);
  if (st < 0) throw InputError(path_ + ": cannot read /elements/failure_cause");
  return out;
}

void ElementFields::ReadRow(const char* name, std::int64_t rows, std::int64_t frame,
                            std::vector<float>& out) const {
  if (rows < 0) throw InputError(path_ + ": no dataset " + name);
  if (frame < 0 || frame >= rows) {
    throw InputError(path_ + ": dataset " + name + " has " + std::to_string(rows) +
                     " frames, frame " + std::to_string(frame) + " requested");
  }
  const hid_t f = static_cast<hid_t>(file_);
  const hid_t ds = H5Dopen2(f, name, H5P_DEFAULT);
  if (ds < 0) throw InputError(path_ + ": cannot open " + name);
  const hid_t space = H5Dget_space(ds);
  hsize_t dims[2] = {0, 0};
  H5Sget_simple_extent_dims(space, dims, nullptr);
  const hsize_t start[2] = {static_cast<hsize_t>(frame), 0}, count[2] = {1, dims[1]};
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
  const hid_t mem = H5Screate_simple(1, &dims[1], nullptr);
  out.resize(dims[1]);
  const herr_t st = H5Dread(ds, H5T_NATIVE_FLOAT, mem, space, H5P_DEFAULT, out.data());
  H5Sclose(mem);
  H5Sclose(space);
  H5Dclose(ds);
  if (st < 0)
    throw InputError(path_ + ": cannot read frame " + std::to_string(frame) + " of " + name);
}

void ElementFields::ReadDamage(std::int64_t frame, std::vector<float>& out) const {
  ReadRow("/elements/damage", damage_rows_, frame, out);
}

void ElementFields::ReadPlastic(std::int64_t frame, std::vector<float>& out) const {
  ReadRow("/elements/plastic", plastic_rows_, frame, out);
}

float ElementFields::MaxPlastic() const {
  float max_value = 0;
  std::vector<float> row;
  for (std::int64_t k = 0; k < plastic_rows_; ++k) {
    ReadPlastic(k, row);
    for (float v : row) {
      if (std::isfinite(v)) max_value = std::max(max_value, v);
    }
  }
  return max_value;
}

namespace {

void WriteDataset(const std::string& run_path, const std::string& name, hid_t mem_type,
                  hid_t file_type, const void* data, int rank, const hsize_t* dims) {
  SilenceHdf5();
  const hid_t f = OpenShared(run_path, H5F_ACC_RDWR);
  if (f < 0) throw InputError(run_path + ": cannot open for writing");
  if (!Exists(f, "/elements")) {
    const hid_t g = H5Gcreate2(f, "/elements", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    if (g >= 0) H5Gclose(g);
  }
  if (Exists(f, name.c_str())) H5Ldelete(f, name.c_str(), H5P_DEFAULT);
  const hid_t space = H5Screate_simple(rank, dims, nullptr);
  const hid_t ds =
      H5Dcreate2(f, name.c_str(), file_type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  herr_t st = ds < 0 ? -1 : H5Dwrite(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  if (ds >= 0) H5Dclose(ds);
  H5Sclose(space);
  if (H5Fclose(f) < 0) st = -1;
  if (st < 0) throw InputError(run_path + ": cannot write " + name);
}

}  // namespace

void WriteElementField(const std::string& run_path, const std::string& name,
                       const std::vector<float>& values, std::int64_t frames,
                       std::int64_t elements) {
  if (name != "damage" && name != "plastic") {
    throw InputError("WriteElementField: unknown field '" + name + "' (damage | plastic)");
  }
  if (frames < 0 || elements < 0 || values.size() != static_cast<std::size_t>(frames * elements)) {
    throw InputError("WriteElementField: values size != frames x elements");
  }
  const hsize_t dims[2] = {static_cast<hsize_t>(frames), static_cast<hsize_t>(elements)};
  WriteDataset(run_path, "/elements/" + name, H5T_NATIVE_FLOAT, H5T_IEEE_F32LE, values.data(), 2,
               dims);
}

void WriteFailureCause(const std::string& run_path, const std::vector<std::int8_t>& cause) {
  const hsize_t dims[1] = {cause.size()};
  WriteDataset(run_path, "/elements/failure_cause", H5T_NATIVE_INT8, H5T_STD_I8LE, cause.data(), 1,
               dims);
}

}  // namespace rubble::render
