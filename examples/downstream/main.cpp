// Loads a scene, advances it 100 steps (or argv[2]) on one thread and prints the energy budget:
// the engine as a library (rubble/engine/simulation.hpp), what `rubble run` builds on.
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: %s SCENE.toml [STEPS]\n", argv[0]);
    return 2;
  }
  const long steps = argc == 3 ? std::strtol(argv[2], nullptr, 10) : 100;
  try {
    const rubble::Scene scene = rubble::LoadScene(argv[1]);
    rubble::Simulation sim(scene, /*threads=*/1);
    sim.Advance(steps);
    const rubble::Energies e = sim.model().ComputeEnergies();
    std::printf("nodes %zu elements %zu steps %lld time %.9g\n", sim.model().NumNodes(),
                sim.model().NumElements(), static_cast<long long>(sim.steps()), sim.time());
    for (const rubble::EnergyField& f : rubble::kEnergyFields) {
      std::printf("%s %.17g\n", f.name, e.*f.member);
    }
    std::printf("total %.17g\n", e.Total());
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "downstream: %s\n", ex.what());
    return 2;
  }
  return 0;
}
