// Fragments of a run at one instant: the connected components that are not standing.
//
// A component that holds a clamped or pinned support is the standing structure (it may be
// badly damaged, but it is still attached to the ground); every other component is a
// fragment. Nodes can be excluded altogether (the column removed by the damage protocol is
// neither structure nor rubble); excluded nodes count in no mass at all.
#pragma once

#include <string>
#include <vector>

#include "rubble/analysis/components.hpp"
#include "rubble/engine/types.hpp"

namespace rubble::analysis {

struct FragmentOptions {
  // A fragment touches the ground when its lowest sphere's gap z - r to the plane z = 0 is at
  // most ground_tolerance * r (the gap is negative while the sphere overlaps the ground).
  double ground_tolerance = 0.1;  // [-], fraction of the lowest sphere's radius
  // A fragment is at rest when the mass-weighted RMS speed of its spheres,
  // sqrt(sum m |v|^2 / sum m), is at most rest_speed.
  double rest_speed = 0.1;  // [m/s]
  // Checks the values; on failure writes one sentence to *error (when not null).
  bool IsValid(std::string* error) const;
};

struct Fragment {
  int component = -1;  // id in Components
  int node_count = 0;
  double mass = 0;               // [kg]
  Vec3 centroid = Vec3::Zero();  // centre of mass [m]
  int lowest_node = -1;          // node with the smallest z - r
  double lowest_gap = 0;         // z - r of that node [m]
  double rms_speed = 0;          // mass-weighted RMS speed [m/s]
  bool touches_ground = false;
  bool at_rest = false;
  bool Resting() const { return touches_ground && at_rest; }  // "resting on the ground"
};

struct FragmentSet {
  std::vector<Fragment> fragments;    // heaviest first (ties: smaller component id first)
  std::vector<int> fragment_of_node;  // index into fragments; -1 standing or excluded
  double total_mass = 0;              // M_tot: all nodes not excluded [kg]
  double fragment_mass = 0;           // M_F: sum of fragment masses [kg]
  double single_sphere_mass = 0;      // M_1: sum of masses of one-sphere fragments [kg]
  double standing_mass = 0;           // mass in standing components [kg]
  int standing_node_count = 0;
  int excluded_node_count = 0;
  // M_1 / M_F; NaN without fragments.
  double SingleSphereShare() const;
  // Fragment masses divided by M_tot (the samples of p(m / M_tot)).
  std::vector<double> NormalisedMasses() const;
};

// Builds the fragments from `components` and the node state. `excluded` is empty or one flag
// per node (nonzero: leave the node out). Throws InputError when sizes disagree.
FragmentSet FindFragments(const std::vector<double>& mass, const std::vector<double>& radius,
                          const Components& components, const std::vector<Vec3>& position,
                          const std::vector<Vec3>& velocity, const FragmentOptions& options,
                          const std::vector<char>& excluded = {});

}  // namespace rubble::analysis
