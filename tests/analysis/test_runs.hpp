// Hand-made runs for the analysis tests: small node/element sets whose fragments, panels and
// failures are known by construction, and helpers to write them as run files.
#pragma once

#include <hdf5.h>
#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble::analysis::testing {

// A RunStatic builder: nodes and elements added one by one.
class RunBuilder {
 public:
  int AddNode(const Vec3& x, double mass, double radius = 0.1, Support support = Support::kFree,
              MemberKind kind = MemberKind::kNone, int storey = -1, int panel = -1) {
    run_.node_id.push_back(static_cast<std::int64_t>(run_.mass.size()));
    run_.mass.push_back(mass);
    run_.radius.push_back(radius);
    run_.inertia.push_back(0.4 * mass * radius * radius);
    run_.support.push_back(static_cast<std::int8_t>(support));
    run_.initial_position.push_back(x);
    run_.node_kind.push_back(static_cast<std::int8_t>(kind));
    run_.node_storey.push_back(storey);
    run_.node_panel.push_back(panel);
    return static_cast<int>(run_.mass.size()) - 1;
  }
  int AddElement(int a, int b, MemberKind kind = MemberKind::kNone, int storey = -1) {
    run_.connectivity.push_back(a);
    run_.connectivity.push_back(b);
    run_.rest_length.push_back((run_.initial_position[static_cast<std::size_t>(a)] -
                                run_.initial_position[static_cast<std::size_t>(b)])
                                   .norm());
    run_.element_kind.push_back(static_cast<std::int8_t>(kind));
    run_.element_storey.push_back(storey);
    return static_cast<int>(run_.rest_length.size()) - 1;
  }
  // Marks the run as a generated frame with these parameters (keeps the classification).
  void SetFrame(const FrameParams& params) {
    run_.has_frame = true;
    run_.frame = params;
  }
  RunStatic Build() const {
    RunStatic run = run_;
    run.integrator = "gear5";
    run.dt = 1e-5;
    run.dt_estimate = 1e-5;
    run.scene_text = "# hand-made test run";
    if (!run.has_frame) {  // explicit scenes carry no classification
      run.node_kind.clear();
      run.node_storey.clear();
      run.node_panel.clear();
      run.element_kind.clear();
      run.element_storey.clear();
    }
    return run;
  }

 private:
  RunStatic run_;
};

// A frame of `run` at `time` with the initial positions, zero velocities, and failure times.
inline Frame MakeFrame(const RunStatic& run, double time, const std::vector<double>& failure_time) {
  Frame f;
  f.time = time;
  f.step = static_cast<std::int64_t>(time / run.dt + 0.5);
  f.position = run.initial_position;
  f.velocity.assign(run.NumNodes(), Vec3::Zero());
  f.angular_velocity.assign(run.NumNodes(), Vec3::Zero());
  f.orientation.assign(run.NumNodes(), Quat::Identity());
  f.failure_time = failure_time;
  return f;
}

// Adds /elements/failure_cause (int8, [E]) to a closed run file.
inline bool WriteFailureCause(const std::string& path, const std::vector<std::int8_t>& cause) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (file < 0) return false;
  const hsize_t dims[1] = {cause.size()};
  const hid_t space = H5Screate_simple(1, dims, nullptr);
  const hid_t dset = H5Dcreate2(file, "/elements/failure_cause", H5T_STD_I8LE, space, H5P_DEFAULT,
                                H5P_DEFAULT, H5P_DEFAULT);
  const bool ok = dset >= 0 &&
                  H5Dwrite(dset, H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, cause.data()) >= 0;
  if (dset >= 0) H5Dclose(dset);
  H5Sclose(space);
  H5Fclose(file);
  return ok;
}

// Deletes one link (e.g. "/nodes/mass") from a closed HDF5 file.
inline bool DeleteLink(const std::string& path, const std::string& link) {
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  if (file < 0) return false;
  const bool ok = H5Ldelete(file, link.c_str(), H5P_DEFAULT) >= 0;
  H5Fclose(file);
  return ok;
}

}  // namespace rubble::analysis::testing
