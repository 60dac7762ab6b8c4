// Scenes built in code for the engine's physics tests.
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include "rubble/engine/scene.hpp"

namespace rubble::test {

// Concrete-like material; damping off unless asked.
inline Material TestMaterial(bool damping = false) {
  Material m;
  m.name = "concrete";
  m.E = 30e9;
  m.G = 12.5e9;
  m.density = 2500;
  if (!damping) m.gamma_L = m.gamma_T = m.gamma_B = 0;
  return m;
}

inline Section SquareSection(double a) {
  Section s;
  s.name = "square";
  s.b = s.h = a;
  s.A = a * a;
  s.Iy = s.Iz = a * a * a * a / 12.0;
  s.J = 0.1406 * a * a * a * a;  // Saint-Venant, square
  return s;
}

// A straight line of n elements from the origin along `axis`; node 0 clamped unless `free`.
// Node masses by Eq. (1); radii `radius`. Gravity off.
inline Scene LineScene(int n, double length, double a, const Vec3& axis = Vec3::UnitX(),
                       double radius = 0.05, Support base = Support::kClamped) {
  Scene sc;
  sc.source_path = "<test>";
  sc.simulation.gravity = Vec3::Zero();
  sc.simulation.t_end = 1;
  sc.materials.push_back(TestMaterial());
  sc.sections.push_back(SquareSection(a));
  const double le = length / n;
  const double me = sc.materials[0].density * sc.sections[0].A * le;
  for (int i = 0; i <= n; ++i) {
    NodeRecord r;
    r.id = i;
    r.x = axis.normalized() * (le * i);
    r.radius = radius;
    r.mass = (i == 0 || i == n) ? 0.5 * me : me;
    if (i == 0) r.support = base;
    sc.nodes.push_back(r);
  }
  for (int i = 0; i < n; ++i) {
    ElementRecord e;
    e.n0 = i;
    e.n1 = i + 1;
    sc.elements.push_back(e);
  }
  return sc;
}

}  // namespace rubble::test
