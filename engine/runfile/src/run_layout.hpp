// The run file's layout as its writer (run_writer.cpp) and its reader (run_reader.cpp) share
// it: the checkpoint slots, the /frame attributes, the element types and the file access.
// Schema: docs/hdf5-schema.md. Internal to rubble::engine; not a public header.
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
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "hdf5_util.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::runfile {

// Checkpoint slots (docs/hdf5-schema.md, "Checkpoint"): written alternately, each marked valid
// by its `sequence` attribute, which is deleted before the slot is rewritten and written back
// only after the slot's data have been flushed.
inline constexpr std::array<const char*, 2> kCheckpointSlots{"slot0", "slot1"};

inline h5::Kind KindOf(StateType t) {
  switch (t) {
    case StateType::kF64:
      return h5::Kind::kF64;
    case StateType::kI64:
      return h5::Kind::kI64;
    case StateType::kI32:
      return h5::Kind::kI32;
    case StateType::kI8:
      return h5::Kind::kI8;
    case StateType::kU8:
      return h5::Kind::kU8;
  }
  return h5::Kind::kF64;
}

// FrameParams scalars stored as attributes of /frame.
struct FrameIntField {
  const char* name;
  int FrameParams::*member;
};
inline constexpr std::array<FrameIntField, 5> kFrameIntFields{{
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
inline constexpr std::array<FrameDoubleField, 14> kFrameDoubleFields{{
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
// An irregular frame's per-bay widths and per-storey heights, as f64 datasets /frame/NAME
// (present only when the list is not empty).
struct FrameListField {
  const char* name;
  std::vector<double> FrameParams::*member;
};
inline constexpr std::array<FrameListField, 3> kFrameListFields{{
    {"bays_x", &FrameParams::bays_x},
    {"bays_y", &FrameParams::bays_y},
    {"storeys", &FrameParams::storey_heights},
}};
// FrameParams::setbacks as the rows [from_storey, i0, i1, j0, j1] of the i32 dataset
// /frame/setbacks (present only with setbacks).
inline std::vector<std::int32_t> SetbackRows(const std::vector<FrameSetback>& setbacks) {
  std::vector<std::int32_t> rows;
  for (const FrameSetback& s : setbacks) {
    rows.insert(rows.end(), {s.from_storey, s.block.i0, s.block.i1, s.block.j0, s.block.j1});
  }
  return rows;
}

// FrameParams::concrete, as attributes "concrete_<field>".
struct MaterialField {
  const char* name;
  double Material::*member;
};
inline constexpr std::array<MaterialField, 11> kConcreteFields{{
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

// [scatter]'s per-element strengths, /elements/NAME [E] f64, written only when the scene has
// [scatter] (RunStatic's vectors are then non-empty): the one list of writer and reader.
struct ElementStrengthField {
  const char* name;
  std::vector<double> RunStatic::*member;
};
inline constexpr std::array<ElementStrengthField, 3> kElementStrengthFields{{
    {"f_y", &RunStatic::strength_f_y},
    {"f_c", &RunStatic::strength_f_c},
    {"eps_us", &RunStatic::strength_eps_us},
}};

// "[3,4]": dims in messages.
inline std::string Dims(const std::vector<hsize_t>& d) {
  std::string s = "[";
  for (std::size_t i = 0; i < d.size(); ++i) {
    if (i > 0) s += ",";
    s += std::to_string(d[i]);
  }
  return s + "]";
}

// The file access list of writer and reader.
inline h5::Id FileAccessList() {
  h5::Id fapl = h5::Plist(H5Pcreate(H5P_FILE_ACCESS));
  // No flock: `rubble info` and analysis may read a run file while the run is writing it.
  H5Pset_file_locking(fapl.get(), false, true);
  return fapl;
}

// The newest valid checkpoint of an open run file (its arrays only `with_arrays`), or nullopt
// when neither slot holds a complete one (run_reader.cpp; the writer checks it on resume).
std::optional<Checkpoint> ReadNewestCheckpoint(hid_t file, bool with_arrays);

}  // namespace rubble::runfile
