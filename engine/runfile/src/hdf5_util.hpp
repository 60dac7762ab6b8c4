// Small helpers over the HDF5 C API used by the run-file writer and reader (run_writer.cpp,
// run_reader.cpp): an owning id, error-stack capture, dataset creation and attribute access.
// Internal to rubble::engine; not a public header.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace rubble::h5 {

// Turns off HDF5's automatic printing of its error stack (once per process). Every entry point
// that touches HDF5 calls this; errors are reported through exceptions instead.
void SilenceErrors();

// The most specific message on the current thread's HDF5 error stack (e.g. "truncated file:
// eof = 100, ..."), on one line; "" when the stack is empty. Clears the stack.
std::string ErrorText();

// An HDF5 call failed writing to the device: its error stack held an I/O error (H5E_IO: the
// disk is full, a file-size limit). The run writer abandons the file on it; any other HDF5
// failure is a plain std::runtime_error.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Takes the current thread's HDF5 error stack and throws `what: ErrorText()`, as IoError when
// the stack held an I/O error, else as std::runtime_error.
[[noreturn]] void Throw(const std::string& what);

// An owning HDF5 id of any kind, closed with the function it was made with.
class Id {
 public:
  using Closer = herr_t (*)(hid_t);
  Id() = default;
  Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~Id() { Reset(); }
  Id(Id&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = H5I_INVALID_HID; }
  Id& operator=(Id&& o) noexcept {
    if (this != &o) {
      Reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  Id(const Id&) = delete;
  Id& operator=(const Id&) = delete;

  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }
  explicit operator bool() const { return valid(); }
  // Closes now; returns false when the close failed (e.g. the final write of a file).
  bool Reset() {
    bool ok = true;
    if (id_ >= 0 && closer_ != nullptr) ok = closer_(id_) >= 0;
    id_ = H5I_INVALID_HID;
    return ok;
  }
  // Forgets the id without closing it (a file abandoned after a failed write: closing would
  // flush metadata that describes data that never reached the disk).
  void Release() { id_ = H5I_INVALID_HID; }

 private:
  hid_t id_ = H5I_INVALID_HID;
  Closer closer_ = nullptr;
};

inline Id File(hid_t id) { return Id(id, H5Fclose); }
inline Id Group(hid_t id) { return Id(id, H5Gclose); }
inline Id Dataset(hid_t id) { return Id(id, H5Dclose); }
inline Id Space(hid_t id) { return Id(id, H5Sclose); }
inline Id Type(hid_t id) { return Id(id, H5Tclose); }
inline Id Plist(hid_t id) { return Id(id, H5Pclose); }
inline Id Attr(hid_t id) { return Id(id, H5Aclose); }

// Element types of the run file, as the file stores them (little endian).
enum class Kind { kF64, kI64, kI32, kI8, kU8 };
hid_t FileType(Kind k);        // e.g. H5T_IEEE_F64LE
hid_t MemoryType(Kind k);      // e.g. H5T_NATIVE_DOUBLE
const char* ToString(Kind k);  // "float64", ...

// Description of a dataset found in a file: its rank, dims and element type.
struct DatasetInfo {
  std::vector<hsize_t> dims;
  std::string type;  // "float64", "int32", ... or "other" (e.g. "string", "compound")
};
// Element type name of a type id in the terms of ToString(Kind).
std::string TypeName(hid_t type);
// nullopt when `path` does not exist or is not a dataset.
std::optional<DatasetInfo> Describe(hid_t loc, const std::string& path);

// A variable-length UTF-8 string type (caller owns it).
Id VarStringType();

// Root (or any object) attributes. Existing attributes are replaced.
void WriteAttribute(hid_t obj, const std::string& name, const std::string& value);
void WriteAttribute(hid_t obj, const std::string& name, double value);
void WriteAttribute(hid_t obj, const std::string& name, std::int64_t value);

// An attribute value as read back: a string, a floating-point or an integer scalar.
struct AttributeValue {
  enum class Type { kString, kDouble, kInteger, kOther };
  Type type = Type::kOther;
  std::string text;
  double number = 0;
  std::int64_t integer = 0;
};
std::optional<AttributeValue> ReadAttribute(hid_t obj, const std::string& name);
std::vector<std::string> AttributeNames(hid_t obj);

}  // namespace rubble::h5
