// Static equilibrium of a Model under its loads (gravity, nodal loads, contacts): Newton's
// method on the assembled tangent stiffness with a sparse direct solver, with load stepping.
// The [protocol]'s default equilibration (docs/model.md, "Static equilibrium").
//
// Unknowns: 6 per node (translation; rotation vector in the world frame, applied as
// q <- exp(dtheta) q), without the degrees of freedom a support holds (inv_mass = 0: the
// translation; inv_inertia = 0: the rotation). Residual: the net nodal loads of
// Model::ComputeForces(commit = false) at zero velocity, exactly what the dynamics would see.
// Tangent: per element, central differences of Model::ElementLoads with respect to the 12
// degrees of freedom of its two nodes, the plastic history frozen at the last converged load
// step (the algorithmic tangent of the return mapping). Contacts are not in the tangent: they
// enter the residual only (bonded pairs never touch, so an intact frame has none).
#pragma once

#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <Eigen/SparseLU>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "rubble/engine/model.hpp"

namespace rubble {

struct StaticOptions {
  double tolerance = 1e-9;            // converged when ||R|| <= tolerance ||F_ext||, and ...
  double increment_tolerance = 1e-6;  // ... the last Newton increment <= this x the displacement
  // ... or when the increment is at round-off (static_solver.cpp) and ||R|| <= this ||F_ext||.
  double floor_tolerance = 1e-6;
  int max_iterations = 40;          // Newton iterations per load step and linear solver
  double min_increment = 1.0 / 64;  // smallest load-factor increment before giving up
  double fd_translation = 1e-6;     // finite-difference step / element rest length
  double fd_rotation = 1e-6;        // finite-difference step [rad]
  // End at the first converged load step at which an element has yielded (the question "does
  // the service load, applied statically, plasticise the frame?" is then answered).
  bool stop_at_yield = false;
};

struct StaticResult {
  bool converged = false;        // in equilibrium under the full loads
  bool element_failed = false;   // an element met the failure rule at a converged load step
  bool element_yielded = false;  // stop_at_yield: an element yielded at a converged load step
  int iterations = 0;            // Newton iterations (all load steps and attempts)
  int load_steps = 0;            // converged load steps
  double load_factor = 0;        // of the last converged load step
  double residual = std::numeric_limits<double>::quiet_NaN();  // final ||R|| / ||F_ext||
  bool used_lu = false;                                        // the SparseLU fallback was needed
  double wall_s = 0;
  std::string message;  // why it did not converge ("" when it did)
};

class StaticSolver {
 public:
  explicit StaticSolver(StaticOptions options = {}) : options_(options) {}

  // Moves the model to its static equilibrium under the full loads, with v = w = 0. The load
  // factor is ramped: one step first, the increment halved when Newton fails (down to
  // min_increment). After each converged load step the plastic history is committed by one
  // ComputeForces(commit = true) at model.time(), so a failure is stamped then; an element
  // failure ends the solve (element_failed). Without convergence the model is left at the last
  // converged load step. The energy the solve removes (what dynamic relaxation would dissipate
  // by its damping) is added to the damping account, so the energy budget still closes.
  StaticResult Solve(Model& model);

 private:
  using SparseMatrix = Eigen::SparseMatrix<double>;
  enum class Linear { kLDLT, kLU };
  // kStalled: max_iterations without convergence; kSingular: the factorisation failed;
  // kDiverged: no step along the Newton direction is acceptable (or non-finite loads).
  enum class Outcome { kConverged, kStalled, kSingular, kDiverged };

  void BuildDofMap(const Model& model);
  // Net loads at the current state, at the free degrees of freedom, into residual_.
  void ComputeResidual(Model& model);
  void AssembleTangent(const Model& model, bool symmetrise);
  // Newton iterations at the model's current load factor from its current state.
  Outcome Newton(Model& model, Linear linear, StaticResult& result);
  void ApplyIncrement(Model& model);
  // ||residual_|| / ||F_ext|| (the absolute norm without external loads).
  double RelativeResidual() const {
    return residual_.norm() / (external_norm_ > 0 ? external_norm_ : 1.0);
  }

  StaticOptions options_;
  std::vector<std::int64_t> dof_;  // 6 per node: equation index, -1 when held
  std::int64_t num_dofs_ = 0;
  std::vector<std::int64_t> block_offset_;  // per element: first triplet of its block
  std::vector<Eigen::Triplet<double>> triplets_;
  SparseMatrix tangent_;
  Eigen::SimplicialLDLT<SparseMatrix> ldlt_;
  Eigen::SparseLU<SparseMatrix> lu_;
  bool ldlt_analysed_ = false, lu_analysed_ = false;
  // stop_at_yield: the most elements beyond their yield surface at any Newton iterate of the
  // current load step (the trial states Newton stalls on).
  std::size_t step_yielding_ = 0;
  Eigen::VectorXd residual_, increment_, displacement_;
  double external_norm_ = 0;
  double position_scale_ = 0;  // largest coordinate or element length [m]
  NodeLoads loads_;
  std::vector<Vec3> x_saved_;
  std::vector<Quat> q_saved_;
};

}  // namespace rubble
