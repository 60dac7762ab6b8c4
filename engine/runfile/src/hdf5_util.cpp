#include "hdf5_util.hpp"

#include <mutex>
#include <stdexcept>

namespace rubble::h5 {

namespace {

// H5dont_atexit only works before the library starts, and the first HDF5 call can be hidden
// in an initializer (H5T_NATIVE_DOUBLE calls H5open): call it when the engine is loaded.
const bool kNoAtexit = H5dont_atexit() >= 0;

}  // namespace

void SilenceErrors() {
  static std::once_flag once;
  std::call_once(once, [] {
    // No clean-up at exit: HDF5's atexit handler closes what is still open, and a file whose
    // write failed (disk full) is left open on purpose (RunWriter abandons it, so that no
    // metadata of the failed frame reaches the disk); closing it there crashed in
    // H5F__close_cb after main returned. Every handle rubble opens is closed explicitly.
    // Only effective before the library starts (see kNoAtexit).
    if (!kNoAtexit) H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  });
}

namespace {

herr_t TakeDeepest(unsigned n, const H5E_error2_t* err, void* client) {
  auto* out = static_cast<std::string*>(client);
  if (n == 0 && err != nullptr && err->desc != nullptr) *out = err->desc;
  return 0;
}

herr_t FindIoError(unsigned, const H5E_error2_t* err, void* client) {
  if (err != nullptr && err->maj_num == H5E_IO) *static_cast<bool*>(client) = true;
  return 0;
}

}  // namespace

std::string ErrorText() {
  std::string text;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, TakeDeepest, &text);
  H5Eclear2(H5E_DEFAULT);
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text;
}

void Throw(const std::string& what) {
  bool io = false;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, FindIoError, &io);
  const std::string message = what + ": " + ErrorText();
  if (io) throw IoError(message);
  throw std::runtime_error(message);
}

hid_t FileType(Kind k) {
  switch (k) {
    case Kind::kF64:
      return H5T_IEEE_F64LE;
    case Kind::kI64:
      return H5T_STD_I64LE;
    case Kind::kI32:
      return H5T_STD_I32LE;
    case Kind::kI8:
      return H5T_STD_I8LE;
    case Kind::kU8:
      return H5T_STD_U8LE;
  }
  return H5T_IEEE_F64LE;
}

hid_t MemoryType(Kind k) {
  switch (k) {
    case Kind::kF64:
      return H5T_NATIVE_DOUBLE;
    case Kind::kI64:
      return H5T_NATIVE_INT64;
    case Kind::kI32:
      return H5T_NATIVE_INT32;
    case Kind::kI8:
      return H5T_NATIVE_INT8;
    case Kind::kU8:
      return H5T_NATIVE_UINT8;
  }
  return H5T_NATIVE_DOUBLE;
}

const char* ToString(Kind k) {
  switch (k) {
    case Kind::kF64:
      return "float64";
    case Kind::kI64:
      return "int64";
    case Kind::kI32:
      return "int32";
    case Kind::kI8:
      return "int8";
    case Kind::kU8:
      return "uint8";
  }
  return "?";
}

std::string TypeName(hid_t type) {
  const H5T_class_t cls = H5Tget_class(type);
  const std::size_t size = H5Tget_size(type);
  if (cls == H5T_FLOAT) return "float" + std::to_string(8 * size);
  if (cls == H5T_INTEGER) {
    const bool is_signed = H5Tget_sign(type) == H5T_SGN_2;
    return std::string(is_signed ? "int" : "uint") + std::to_string(8 * size);
  }
  if (cls == H5T_STRING) return "string";
  if (cls == H5T_COMPOUND) return "compound";
  return "other";
}

std::optional<DatasetInfo> Describe(hid_t loc, const std::string& path) {
  // Walk the path one link at a time so a missing group is not an error.
  std::size_t pos = 0;
  while (true) {
    pos = path.find('/', pos + 1);
    const std::string prefix = path.substr(0, pos);
    if (prefix.empty() || prefix == "/") {
      if (pos == std::string::npos) return std::nullopt;
      continue;
    }
    if (H5Lexists(loc, prefix.c_str(), H5P_DEFAULT) <= 0) {
      H5Eclear2(H5E_DEFAULT);
      return std::nullopt;
    }
    if (pos == std::string::npos) break;
  }
  H5O_info_t info;
  if (H5Oget_info_by_name2(loc, path.c_str(), &info, H5O_INFO_BASIC, H5P_DEFAULT) < 0 ||
      info.type != H5O_TYPE_DATASET) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  Id dset = Dataset(H5Dopen2(loc, path.c_str(), H5P_DEFAULT));
  if (!dset) return std::nullopt;
  Id space = Space(H5Dget_space(dset.get()));
  Id type = Type(H5Dget_type(dset.get()));
  if (!space || !type) return std::nullopt;
  DatasetInfo out;
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) return std::nullopt;
  out.dims.resize(static_cast<std::size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), out.dims.data(), nullptr);
  out.type = TypeName(type.get());
  return out;
}

Id VarStringType() {
  Id t = Type(H5Tcopy(H5T_C_S1));
  H5Tset_size(t.get(), H5T_VARIABLE);
  H5Tset_cset(t.get(), H5T_CSET_UTF8);
  return t;
}

namespace {

void WriteScalarAttribute(hid_t obj, const std::string& name, hid_t file_type, hid_t mem_type,
                          const void* value) {
  if (H5Aexists(obj, name.c_str()) > 0) H5Adelete(obj, name.c_str());
  Id space = Space(H5Screate(H5S_SCALAR));
  Id attr = Attr(H5Acreate2(obj, name.c_str(), file_type, space.get(), H5P_DEFAULT, H5P_DEFAULT));
  if (!attr || H5Awrite(attr.get(), mem_type, value) < 0) {
    Throw("cannot write attribute '" + name + "'");
  }
}

}  // namespace

void WriteAttribute(hid_t obj, const std::string& name, const std::string& value) {
  Id type = VarStringType();
  const char* data = value.c_str();
  WriteScalarAttribute(obj, name, type.get(), type.get(), &data);
}

void WriteAttribute(hid_t obj, const std::string& name, double value) {
  WriteScalarAttribute(obj, name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, &value);
}

void WriteAttribute(hid_t obj, const std::string& name, std::int64_t value) {
  WriteScalarAttribute(obj, name, H5T_STD_I64LE, H5T_NATIVE_INT64, &value);
}

std::optional<AttributeValue> ReadAttribute(hid_t obj, const std::string& name) {
  if (H5Aexists(obj, name.c_str()) <= 0) {
    H5Eclear2(H5E_DEFAULT);
    return std::nullopt;
  }
  Id attr = Attr(H5Aopen(obj, name.c_str(), H5P_DEFAULT));
  if (!attr) return std::nullopt;
  Id type = Type(H5Aget_type(attr.get()));
  Id space = Space(H5Aget_space(attr.get()));
  if (!type || !space) return std::nullopt;
  AttributeValue out;
  if (H5Sget_simple_extent_npoints(space.get()) != 1) return out;  // kOther: not a scalar
  const H5T_class_t cls = H5Tget_class(type.get());
  if (cls == H5T_STRING) {
    if (H5Tis_variable_str(type.get()) > 0) {
      Id mem = VarStringType();
      char* data = nullptr;
      if (H5Aread(attr.get(), mem.get(), &data) < 0) return std::nullopt;
      out.text = data != nullptr ? data : "";
      H5free_memory(data);
    } else {
      const std::size_t size = H5Tget_size(type.get());
      Id mem = Type(H5Tcopy(H5T_C_S1));
      H5Tset_size(mem.get(), size + 1);
      H5Tset_strpad(mem.get(), H5T_STR_NULLTERM);
      std::vector<char> buffer(size + 1, '\0');
      if (H5Aread(attr.get(), mem.get(), buffer.data()) < 0) return std::nullopt;
      out.text = buffer.data();
    }
    out.type = AttributeValue::Type::kString;
  } else if (cls == H5T_FLOAT) {
    if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &out.number) < 0) return std::nullopt;
    out.type = AttributeValue::Type::kDouble;
  } else if (cls == H5T_INTEGER) {
    if (H5Aread(attr.get(), H5T_NATIVE_INT64, &out.integer) < 0) return std::nullopt;
    out.number = static_cast<double>(out.integer);
    out.type = AttributeValue::Type::kInteger;
  }
  return out;
}

namespace {

herr_t CollectName(hid_t, const char* name, const H5A_info_t*, void* client) {
  static_cast<std::vector<std::string>*>(client)->emplace_back(name);
  return 0;
}

}  // namespace

std::vector<std::string> AttributeNames(hid_t obj) {
  std::vector<std::string> names;
  hsize_t index = 0;
  H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_INC, &index, CollectName, &names);
  return names;
}

}  // namespace rubble::h5
