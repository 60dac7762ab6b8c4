// Energy budget of a run over time and how well it closes (docs/analysis.md, "Energy budget").
//
// The engine's Energies sum to a conserved Total() (every account of kEnergyFields,
// run_records.hpp). The closure error at time t is |Total(t) - Total(0)|; it is made relative
// to the energy the run actually moved around,
//   scale = max over t of [ kinetic(t) + elastic(t) + contact_elastic(t)
//                           + |gravitational(t) - gravitational(0)| + |external(t) - external(0)|
//                           ],
// i.e. the largest amount of energy that was in motion, stored, or released by the loads, not
// the (arbitrary) absolute level of gravitational energy. When the scale is zero the relative
// error is 0 if the absolute one is 0 and +inf otherwise.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "rubble/engine/run_file.hpp"

namespace rubble::analysis {

// The budget's components: the engine's accounts (kEnergyFields, run_records.hpp: a new account
// appears here by itself), then their sum "total".
inline constexpr std::size_t kEnergyComponents = kEnergyFields.size() + 1;
inline constexpr std::array<const char*, kEnergyComponents> kEnergyComponentNames = [] {
  std::array<const char*, kEnergyComponents> names{};
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) names[i] = kEnergyFields[i].name;
  names[kEnergyFields.size()] = "total";
  return names;
}();

struct EnergyBudget {
  std::vector<double> time;                                   // [s]
  std::array<std::vector<double>, kEnergyComponents> series;  // [J], per kEnergyComponentNames
  std::vector<double> closure_error;                          // |total(t) - total(0)| [J]
  double scale = 0;                                           // see the header comment [J]
  double max_closure_error = 0;                               // [J]
  double max_relative_closure_error = 0;                      // max closure_error / scale
  double final_relative_closure_error = 0;                    // at the last frame
};

// Throws InputError when time and energies differ in length. Empty input gives an empty budget.
EnergyBudget ComputeEnergyBudget(const std::vector<double>& time,
                                 const std::vector<Energies>& energies);

}  // namespace rubble::analysis
