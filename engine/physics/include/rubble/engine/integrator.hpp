// Time integrators. An integrator owns its history (e.g. Gear's scaled derivatives) and
// advances a Model by one step of size dt, calling Model::ComputeForces once per step.
// New schemes implement this interface and register in MakeIntegrator().
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "rubble/engine/model.hpp"
#include "rubble/engine/scene.hpp"

namespace rubble {

class Integrator {
 public:
  virtual ~Integrator() = default;
  virtual const char* Name() const = 0;
  // Fraction of the linear stability limit 1/omega_max used when dt is derived.
  virtual double DefaultSafety() const = 0;
  // Prepares the history from the model's current state (evaluates forces once).
  virtual void Initialize(Model& model, double dt) = 0;
  // Advances the model by dt. Allocation-free.
  virtual void Step(Model& model) = 0;
  // The history is invalid after an external change of the state (e.g. an element removed):
  // the next Step restarts from the current positions and velocities.
  virtual void Restart(Model& model) = 0;
  virtual double dt() const = 0;
  // The history for a checkpoint (names "integrator/..."); RestoreState throws InputError when
  // it does not fit (another integrator, another node count).
  virtual void SaveState(Checkpoint& cp) const = 0;
  virtual void RestoreState(const Checkpoint& cp, std::size_t nodes) = 0;
};

std::unique_ptr<Integrator> MakeIntegrator(IntegratorKind kind);

// Sixth-value (5th-order) Gear predictor-corrector with the coefficients for
// velocity-dependent forces (c0 = 3/16). Translations by Gear on positions; rotations by
// Gear on the world-frame rotation vector (spheres have isotropic inertia, so dw/dt = T / I),
// whose increment each step is applied to the orientation quaternion.
class Gear5 final : public Integrator {
 public:
  static constexpr double kC[6] = {3.0 / 16.0,  251.0 / 360.0, 1.0,
                                   11.0 / 18.0, 1.0 / 6.0,     1.0 / 60.0};
  const char* Name() const override { return "gear5"; }
  double DefaultSafety() const override { return 0.25; }
  void Initialize(Model& model, double dt) override;
  void Step(Model& model) override;
  void Restart(Model& model) override;
  double dt() const override { return dt_; }
  void SaveState(Checkpoint& cp) const override;
  void RestoreState(const Checkpoint& cp, std::size_t nodes) override;

 private:
  double dt_ = 0;
  // r[k] = dt^k / k! * d^k x / dt^k for k = 1..5 (positions live in the model).
  std::vector<Vec3> r_[6];
  std::vector<Vec3> p_[6];  // same for the rotation vector (p_[0] unused)
  std::vector<Quat> q_start_;
  NodeLoads loads_;
};

// Velocity Verlet's first node loop over nodes [begin, end) of `s`: the half kick by the loads
// `l` (v += dt/2 f / m, w += dt/2 t / I), the drift (x += dt v) and the rotation (q <- exp(dt w)
// q, renormalised), `width` nodes at a time in SIMD lanes: 1 (one by one), 2 (SSE2), 4 (AVX,
// where the build or the CPU has it), 0 = the widest there is. Every width gives every node the
// one-by-one result bit for bit (a group of nodes off the lanes' path, a rotation beyond the
// per-step series or a norm drifted from 1, goes one by one). Returns the width used (a width
// not available runs the widest below it).
int VerletKickDrift(NodeState& s, const NodeLoads& l, std::int64_t begin, std::int64_t end,
                    double dt, int width = 0);

// Velocity Verlet (kick-drift-kick); rotations drift by the exact quaternion exponential
// of w dt. Damping forces use the half-step velocities.
class VelocityVerlet final : public Integrator {
 public:
  const char* Name() const override { return "verlet"; }
  double DefaultSafety() const override { return 1.0; }
  void Initialize(Model& model, double dt) override;
  void Step(Model& model) override;
  void Restart(Model& model) override;
  double dt() const override { return dt_; }
  void SaveState(Checkpoint& cp) const override;
  void RestoreState(const Checkpoint& cp, std::size_t nodes) override;

 private:
  double dt_ = 0;
  double last_power_ = 0;
  NodeLoads loads_;
};

}  // namespace rubble
