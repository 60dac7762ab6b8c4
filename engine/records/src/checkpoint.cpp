// Checkpoint: the named state arrays of a run (run_records.hpp); stored in the run file by
// RunWriter::WriteCheckpoint and read back by RunReader::ReadCheckpoint.
#include <cstring>
#include <stdexcept>

#include "rubble/engine/run_records.hpp"

namespace rubble {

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

// The names of the run file's element types (h5::ToString in runfile/src/hdf5_util.cpp).
const char* ToString(StateType type) {
  switch (type) {
    case StateType::kF64:
      return "float64";
    case StateType::kI64:
      return "int64";
    case StateType::kI32:
      return "int32";
    case StateType::kI8:
      return "int8";
    case StateType::kU8:
      return "uint8";
  }
  return "?";
}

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

}  // namespace rubble
