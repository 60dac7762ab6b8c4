// Two hand-made scenes shared by the analysis tests (see the comments for what is known).
#pragma once

#include "analysis/test_runs.hpp"

namespace rubble::analysis::testing {

// Scene A, no frame classification. Standing: nodes 0 (clamped) - 1, masses 10 + 10.
// Fragments at t >= 0.5: triangle {2, 3, 4} (masses 1, 2, 3) resting on the ground; spheres 5
// and 6 (4 kg each; their element fails at t = 0.5), 5 resting, 6 in the air falling at 3 m/s;
// sphere 7 (1 kg) isolated in the air. M_tot = 35, M_F = 15, M_1 = 9.
struct SceneA {
  RunStatic run;
  std::vector<double> failure_time;
  static constexpr double kFailure = 0.5;
  SceneA() {
    RunBuilder b;
    b.AddNode({0, 0, 0.1}, 10, 0.1, Support::kClamped);
    b.AddNode({0, 0, 1.1}, 10);
    b.AddNode({1.0, 0, 0.1}, 1);
    b.AddNode({1.2, 0, 0.1}, 2);
    b.AddNode({1.1, 0.2, 0.1}, 3);
    b.AddNode({3, 0, 0.1}, 4);
    b.AddNode({3, 0, 2.0}, 4);
    b.AddNode({5, 5, 3.0}, 1);
    b.AddElement(0, 1);
    b.AddElement(2, 3);
    b.AddElement(3, 4);
    b.AddElement(4, 2);
    b.AddElement(5, 6);
    run = b.Build();
    failure_time.assign(run.NumElements(), kInf);
    failure_time[4] = kFailure;
  }
  Frame Final() const {
    Frame f = MakeFrame(run, 1.0, failure_time);
    f.velocity[6] = Vec3(0, 0, -3);
    return f;
  }
};

// Scene B, a frame of 2 x 1 cells and 2 storeys (L = 4, H = 3: default drop threshold 0.5 m).
// Panel p = 2 (floor - 1) + cell has four interior slab nodes (a square of slab elements) tied
// to its own clamped anchor by one beam element. A removed column (nodes R0 clamped, R1, R2;
// two column elements of storey 1 removed at t = 0.1, cause 4) stands beside.
// Failures: panel 1's tie at t = 0.2 (tension); one slab element of panel 1 at t = 0.6
// (rotation; the square stays connected).
// Frames: t = 0 at rest; t = 0.5 unmoved; t = 1: panel 2 dropped 1 m (all four nodes), panel 3
// two of four nodes dropped 1 m. DR: 0, 0.25, 0.5 (floors 1 and 2: 0.5 each at t = 1).
struct SceneB {
  RunStatic run;
  std::vector<double> failure_time;
  std::vector<std::int8_t> cause;
  std::vector<std::vector<int>> panel_nodes;  // [panel] -> 4 node indices
  std::vector<int> tie;                       // [panel] -> tie element
  std::vector<int> removed_nodes;             // R1, R2
  int slab_failure = -1;
  static constexpr double kRemoval = 0.1;
  SceneB() {
    RunBuilder b;
    FrameParams p;
    p.cells_x = 2;
    p.cells_y = 1;
    p.storeys = 2;
    p.L = 4;
    p.H = 3;
    b.SetFrame(p);
    panel_nodes.resize(4);
    std::vector<int> slab_elements;
    for (int floor = 1; floor <= 2; ++floor) {
      for (int cell = 0; cell < 2; ++cell) {
        const int panel = 2 * (floor - 1) + cell;
        const double z = floor * p.H, x0 = cell * p.L;
        const int anchor =
            b.AddNode({x0, 0, z}, 50, 0.15, Support::kClamped, MemberKind::kColumn, floor);
        for (const auto& [dx, dy] : {std::pair{1.5, 1.5}, {2.5, 1.5}, {2.5, 2.5}, {1.5, 2.5}}) {
          panel_nodes[panel].push_back(b.AddNode({x0 + dx, dy, z}, 20, 0.2, Support::kFree,
                                                 MemberKind::kSlab, floor, panel));
        }
        for (int k = 0; k < 4; ++k) {
          slab_elements.push_back(b.AddElement(
              panel_nodes[panel][k], panel_nodes[panel][(k + 1) % 4], MemberKind::kSlab, floor));
        }
        tie.push_back(b.AddElement(anchor, panel_nodes[panel][0], MemberKind::kBeam, floor));
      }
    }
    const int r0 = b.AddNode({8, 0, 0}, 30, 0.15, Support::kClamped, MemberKind::kColumn, 1);
    const int r1 = b.AddNode({8, 0, 1.5}, 30, 0.15, Support::kFree, MemberKind::kColumn, 1);
    const int r2 = b.AddNode({8, 0, 3.0}, 30, 0.15, Support::kFree, MemberKind::kColumn, 1);
    removed_nodes = {r1, r2};
    const int c0 = b.AddElement(r0, r1, MemberKind::kColumn, 1);
    const int c1 = b.AddElement(r1, r2, MemberKind::kColumn, 1);
    run = b.Build();
    failure_time.assign(run.NumElements(), kInf);
    cause.assign(run.NumElements(), 0);
    failure_time[c0] = failure_time[c1] = kRemoval;
    cause[c0] = cause[c1] = 4;
    failure_time[tie[1]] = 0.2;
    cause[tie[1]] = 1;
    slab_failure = slab_elements[4 + 1];  // panel 1, second edge
    failure_time[slab_failure] = 0.6;
    cause[slab_failure] = 3;
  }
  Frame At(int k) const {
    static constexpr double kTimes[3] = {0.0, 0.5, 1.0};
    Frame f = MakeFrame(run, kTimes[k], failure_time);
    if (k == 2) {
      for (int i : panel_nodes[2]) f.position[i].z() -= 1.0;
      for (int j = 0; j < 2; ++j) f.position[panel_nodes[3][j]].z() -= 1.0;
    }
    // Energies: total 100 J at first, 99 J at the end; kinetic + |gravity change| peaks at 25 J.
    const double kinetic[3] = {0, 10, 5}, gravity[3] = {100, 90, 80}, dissipated[3] = {0, 0, 14};
    f.energies.kinetic = kinetic[k];
    f.energies.gravitational = gravity[k];
    f.energies.contact_dissipated = dissipated[k];
    return f;
  }
  // Writes the three frames, the attributes and the failure causes.
  void Write(const std::string& path, bool with_extras = true) const {
    {
      RunWriter w(path, run);
      for (int k = 0; k < 3; ++k) w.Append(At(k));
      if (with_extras) {
        w.SetAttribute("removal_time", kRemoval);
        w.SetAttribute("service_status", "intact");
        w.SetAttribute("end_phase", "rest");
      }
      w.Close("completed");
    }
    if (with_extras) WriteFailureCause(path, cause);
  }
};

}  // namespace rubble::analysis::testing
