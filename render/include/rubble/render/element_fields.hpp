// Optional per-element datasets of a run file, read with the HDF5 C API (docs/hdf5-schema.md):
//   /elements/failure_cause [E]   int8: 0 intact, 1 tension, 2 compression, 3 rotation,
//                                       4 removed by the protocol
//   /elements/damage        [F,E] float: failure-criterion value in [0, 1]
//   /elements/plastic       [F,E] float: accumulated plastic measure
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rubble/engine/outcomes.hpp"  // FailureCause: the failure_cause codes

namespace rubble::render {

class ElementFields {
 public:
  // Opens `run_path` read-only. Throws rubble::InputError (one line) when it is not HDF5.
  explicit ElementFields(const std::string& run_path);
  ~ElementFields();
  ElementFields(const ElementFields&) = delete;
  ElementFields& operator=(const ElementFields&) = delete;

  bool HasFailureCause() const { return has_cause_; }
  bool HasDamage() const { return damage_rows_ >= 0; }
  bool HasPlastic() const { return plastic_rows_ >= 0; }

  std::vector<std::int8_t> FailureCause() const;  // [E]; empty when absent
  // Row `frame` of /elements/damage or /elements/plastic into `out` ([E]). Throws InputError
  // when absent, malformed or shorter than `frame`.
  void ReadDamage(std::int64_t frame, std::vector<float>& out) const;
  void ReadPlastic(std::int64_t frame, std::vector<float>& out) const;
  // Largest finite value of /elements/plastic over all frames (0 when empty); reads it row by row.
  float MaxPlastic() const;

 private:
  void ReadRow(const char* name, std::int64_t rows, std::int64_t frame,
               std::vector<float>& out) const;
  std::string path_;
  std::int64_t file_ = -1;  // hid_t
  std::int64_t elements_ = -1;
  bool has_cause_ = false;
  std::int64_t damage_rows_ = -1, plastic_rows_ = -1;
};

// Writes (creates or replaces) one of the optional datasets in an existing run file. For tests
// and post-processing tools; the engine writes its own. `values` is frames x elements (row-major)
// for damage/plastic, elements for failure_cause. Throws InputError.
void WriteElementField(const std::string& run_path, const std::string& name,
                       const std::vector<float>& values, std::int64_t frames,
                       std::int64_t elements);
void WriteFailureCause(const std::string& run_path, const std::vector<std::int8_t>& cause);

}  // namespace rubble::render
