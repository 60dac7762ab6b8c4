// The physics alone (rubble::physics, rubble/engine/model.hpp): a cantilever built from records
// in code, no scene file and no run file, so the executable links neither toml++ nor HDF5. Its
// tip, under a load P and damped to rest, sinks by P L^3 / (3 E I); prints both.
#include <cmath>
#include <cstdio>
#include <exception>
#include <memory>

#include "rubble/engine/integrator.hpp"
#include "rubble/engine/model.hpp"

int main() {
  try {
    const int n = 4;                         // elements
    const double L = 4.0, a = 0.3, P = 1e3;  // [m], [m] square section, [N]
    rubble::Scene scene;
    scene.source_path = "<in code>";
    scene.simulation.gravity = rubble::Vec3::Zero();
    scene.simulation.global_damping = 100.0;  // [1/s], about critical for the first mode
    rubble::Material concrete;
    concrete.gamma_L = concrete.gamma_T = concrete.gamma_B = 0;
    scene.materials.push_back(concrete);
    rubble::Section square;
    square.b = square.h = a;
    square.A = a * a;
    square.Iy = square.Iz = a * a * a * a / 12.0;
    square.J = 0.1406 * a * a * a * a;
    scene.sections.push_back(square);
    const double m = concrete.density * square.A * L / n;  // one element's mass [kg]
    for (int i = 0; i <= n; ++i) {
      rubble::NodeRecord node;
      node.id = i;
      node.x = rubble::Vec3(L * i / n, 0, 0);
      node.radius = 0.05;
      node.mass = (i == 0 || i == n) ? m / 2 : m;
      node.support = i == 0 ? rubble::Support::kClamped : rubble::Support::kFree;
      scene.nodes.push_back(node);
      if (i > 0) scene.elements.push_back(rubble::ElementRecord{i - 1, i});
    }
    scene.loads.push_back(rubble::LoadRecord{n, rubble::Vec3(0, 0, -P), rubble::Vec3::Zero()});

    rubble::Model model(scene);
    model.SetThreads(1);
    std::unique_ptr<rubble::Integrator> gear =
        rubble::MakeIntegrator(rubble::IntegratorKind::kGear5);
    const double dt = gear->DefaultSafety() / model.EstimateStability().omega_max;
    gear->Initialize(model, dt);
    const long steps = std::lround(0.6 / dt);
    for (long k = 0; k < steps; ++k) {
      model.set_time((k + 1) * dt);
      gear->Step(model);
    }
    const double w = -model.nodes().x[n].z();
    const double w_exact = P * L * L * L / (3 * concrete.E * square.Iy);
    std::printf("steps %ld tip %.9g closed-form %.9g\n", steps, w, w_exact);
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "downstream_physics: %s\n", ex.what());
    return 2;
  }
  return 0;
}
