// Energy budget and closure error (see energy.hpp).
#include "rubble/analysis/energy.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {
namespace {

double Relative(double error, double scale) {
  if (scale > 0) return error / scale;
  return error == 0 ? 0.0 : std::numeric_limits<double>::infinity();
}

}  // namespace

EnergyBudget ComputeEnergyBudget(const std::vector<double>& time,
                                 const std::vector<Energies>& energies) {
  if (time.size() != energies.size()) {
    throw InputError("energy budget: " + std::to_string(time.size()) + " times but " +
                     std::to_string(energies.size()) + " energy records");
  }
  EnergyBudget b;
  b.time = time;
  if (energies.empty()) return b;
  const Energies& e0 = energies.front();
  const double total0 = e0.Total();
  for (const Energies& e : energies) {
    for (std::size_t k = 0; k < kEnergyFields.size(); ++k) {
      b.series[k].push_back(e.*kEnergyFields[k].member);
    }
    b.series[kEnergyFields.size()].push_back(e.Total());
    b.scale = std::max(b.scale, e.MovedSince(e0));
    const double error = std::abs(e.Total() - total0);
    b.closure_error.push_back(error);
    b.max_closure_error = std::max(b.max_closure_error, error);
  }
  b.max_relative_closure_error = Relative(b.max_closure_error, b.scale);
  b.final_relative_closure_error = Relative(b.closure_error.back(), b.scale);
  return b;
}

}  // namespace rubble::analysis
