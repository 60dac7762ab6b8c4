#include "rubble/engine/static_solver.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "rubble/engine/math.hpp"

namespace rubble {

namespace {

constexpr double kEpsilon = std::numeric_limits<double>::epsilon();
constexpr double kFloorUlps = 16;    // increments below this many ulps of the coordinates
constexpr int kEasySteps = 4;        // a load step this fast doubles the next increment
constexpr double kDivergence = 1e3;  // ||R|| / ||F_ext|| beyond which Newton is diverging
constexpr double kStagnation = 0.5;  // an iterate that keeps more of ||R|| than this: stagnant

// Loads of one element on its 12 degrees of freedom: force and moment on node 0, then node 1.
using Vec12 = Eigen::Matrix<double, 12, 1>;
Vec12 Stack(const BeamLoads& l) {
  Vec12 out;
  out << -l.f1, l.t0, l.f1, l.t1;
  return out;
}

}  // namespace

void StaticSolver::BuildDofMap(const Model& model) {
  const NodeState& s = model.nodes();
  const std::size_t n = s.size();
  dof_.assign(6 * n, -1);
  num_dofs_ = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (s.inv_mass[i] != 0) {
      for (int k = 0; k < 3; ++k) dof_[6 * i + k] = num_dofs_++;
    }
    if (s.inv_inertia[i] != 0) {
      for (int k = 3; k < 6; ++k) dof_[6 * i + k] = num_dofs_++;
    }
  }
  const std::size_t m = model.NumElements();
  block_offset_.assign(m + 1, 0);
  for (std::size_t e = 0; e < m; ++e) {
    std::int64_t free = 0;
    if (model.IsIntact(e)) {
      const BeamParams& p = model.elements()[e];
      for (int k = 0; k < 6; ++k) free += (dof_[6 * p.n0 + k] >= 0) + (dof_[6 * p.n1 + k] >= 0);
    }
    block_offset_[e + 1] = block_offset_[e] + free * free;
  }
  triplets_.resize(block_offset_[m]);
  residual_.resize(num_dofs_);
  increment_.setZero(num_dofs_);
  displacement_.setZero(num_dofs_);
  loads_.Resize(n);
  ldlt_analysed_ = lu_analysed_ = false;
}

void StaticSolver::ComputeResidual(Model& model) {
  model.ComputeForces(loads_, /*commit=*/false);
  for (std::size_t i = 0; i < loads_.f.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (dof_[6 * i + k] >= 0) residual_[dof_[6 * i + k]] = loads_.f[i][k];
      if (dof_[6 * i + 3 + k] >= 0) residual_[dof_[6 * i + 3 + k]] = loads_.t[i][k];
    }
  }
}

void StaticSolver::AssembleTangent(const Model& model, bool symmetrise) {
  const NodeState& s = model.nodes();
  const std::int64_t m = static_cast<std::int64_t>(model.NumElements());
  const int nt = model.threads() > 0 ? model.threads() : omp_get_max_threads();
#pragma omp parallel for num_threads(nt) schedule(static)
  for (std::int64_t e = 0; e < m; ++e) {
    if (block_offset_[e + 1] == block_offset_[e]) continue;
    const BeamParams& p = model.elements()[e];
    const std::int32_t node[2] = {p.n0, p.n1};
    std::int64_t dof[12];
    for (int k = 0; k < 12; ++k) dof[k] = dof_[6 * node[k / 6] + k % 6];
    // K = -dF/du by central differences; q <- exp(h e_k) q is the parametrisation of the
    // Newton update, so the columns are consistent with it.
    Eigen::Matrix<double, 12, 12> k_e = Eigen::Matrix<double, 12, 12>::Zero();
    for (int k = 0; k < 12; ++k) {
      if (dof[k] < 0) continue;
      Vec3 x[2] = {s.x[p.n0], s.x[p.n1]};
      Quat q[2] = {s.q[p.n0], s.q[p.n1]};
      const int end = k / 6, axis = k % 3;
      const bool rotation = k % 6 >= 3;
      const double h = rotation ? options_.fd_rotation : options_.fd_translation * p.L0;
      Vec12 f[2];
      for (int side = 0; side < 2; ++side) {
        const double step = side == 0 ? h : -h;
        Vec3 xs[2] = {x[0], x[1]};
        Quat qs[2] = {q[0], q[1]};
        if (rotation) {
          qs[end] = QuatMul(QuatFromRotationVector(step * Vec3::Unit(axis)), q[end]).normalized();
        } else {
          xs[end][axis] += step;
        }
        f[side] = Stack(model.ElementLoads(e, xs[0], qs[0], xs[1], qs[1]));
      }
      k_e.col(k) = (f[1] - f[0]) / (2 * h);
    }
    if (symmetrise) k_e = (0.5 * (k_e + k_e.transpose())).eval();
    std::int64_t slot = block_offset_[e];
    for (int c = 0; c < 12; ++c) {
      if (dof[c] < 0) continue;
      for (int r = 0; r < 12; ++r) {
        if (dof[r] >= 0) triplets_[slot++] = Eigen::Triplet<double>(dof[r], dof[c], k_e(r, c));
      }
    }
  }
  tangent_.resize(num_dofs_, num_dofs_);
  tangent_.setFromTriplets(triplets_.begin(), triplets_.end());
}

void StaticSolver::ApplyIncrement(Model& model) {
  NodeState& s = model.nodes();
  for (std::size_t i = 0; i < s.size(); ++i) {
    const std::int64_t* d = &dof_[6 * i];
    if (d[0] >= 0) s.x[i] += Vec3(increment_[d[0]], increment_[d[1]], increment_[d[2]]);
    if (d[3] >= 0) {
      const Vec3 dtheta(increment_[d[3]], increment_[d[4]], increment_[d[5]]);
      s.q[i] = QuatMul(QuatFromRotationVector(dtheta), s.q[i]).normalized();
    }
  }
  displacement_ += increment_;
}

StaticSolver::Outcome StaticSolver::Newton(Model& model, Linear linear, StaticResult& result) {
  ComputeResidual(model);
  double r = residual_.norm(), r_before = r;
  bool have_increment = false;
  for (int it = 0;; ++it) {
    if (!std::isfinite(r)) return Outcome::kDiverged;
    result.residual = RelativeResidual();
    const double du = increment_.lpNorm<Eigen::Infinity>();
    const bool small_increment =
        !have_increment ||
        du <= options_.increment_tolerance * displacement_.lpNorm<Eigen::Infinity>();
    if (r <= options_.tolerance * external_norm_ && small_increment) return Outcome::kConverged;
    // The residual has a floor: coordinates carry round-off of ~1e-16 |x|, which stiff
    // elements turn into forces (EA / L0 |x| 1e-16: ~1e-8 ||F_ext|| for the paper's frame).
    // An increment that moves no node by more than a few ulps of its coordinates is Newton at
    // that floor; accepted below floor_tolerance.
    // Soft modes (slender members: bending against axial stiffness) turn that noise into
    // increments far above the ulps, so the residual's no longer falling is the other sign.
    const bool at_floor = have_increment && du <= kFloorUlps * kEpsilon * position_scale_;
    const bool stagnant = have_increment && r > kStagnation * r_before;
    if ((at_floor || stagnant) && r <= options_.floor_tolerance * external_norm_) {
      return Outcome::kConverged;
    }
    if (it == options_.max_iterations) return Outcome::kStalled;
    ++result.iterations;
    AssembleTangent(model, linear == Linear::kLDLT);
    if (linear == Linear::kLDLT) {
      // The pattern is that of the element blocks: the same for every iteration and step.
      if (!ldlt_analysed_) ldlt_.analyzePattern(tangent_);
      ldlt_analysed_ = true;
      ldlt_.factorize(tangent_);
      if (ldlt_.info() != Eigen::Success) return Outcome::kSingular;
      increment_ = ldlt_.solve(residual_);
    } else {
      if (!lu_analysed_) lu_.analyzePattern(tangent_);
      lu_analysed_ = true;
      lu_.factorize(tangent_);
      if (lu_.info() != Eigen::Success) return Outcome::kSingular;
      increment_ = lu_.solve(residual_);
    }
    if (!increment_.allFinite()) return Outcome::kSingular;
    ApplyIncrement(model);
    r_before = r;
    ComputeResidual(model);
    if (options_.stop_at_yield) step_yielding_ = std::max(step_yielding_, model.NumYieldingNow());
    r = residual_.norm();
    // Far outside the basin (elements yielding in the trial state make the tangent nearly
    // singular): a smaller load increment, not more iterations.
    if (!(r <= kDivergence * external_norm_)) return Outcome::kDiverged;
    have_increment = true;
  }
}

StaticResult StaticSolver::Solve(Model& model) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  StaticResult result;
  NodeState& s = model.nodes();
  const double energy_before = model.ComputeEnergies().Total();
  std::fill(s.v.begin(), s.v.end(), Vec3::Zero());
  std::fill(s.w.begin(), s.w.end(), Vec3::Zero());
  BuildDofMap(model);

  // ||F_ext||: gravity weights and nodal loads at the free degrees of freedom, full factor.
  Eigen::VectorXd external = Eigen::VectorXd::Zero(num_dofs_);
  for (std::size_t i = 0; i < s.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (dof_[6 * i + k] >= 0) external[dof_[6 * i + k]] = s.mass[i] * model.gravity()[k];
    }
  }
  for (const LoadRecord& l : model.loads()) {
    for (int k = 0; k < 3; ++k) {
      if (dof_[6 * l.node + k] >= 0) external[dof_[6 * l.node + k]] += l.force[k];
      if (dof_[6 * l.node + 3 + k] >= 0) external[dof_[6 * l.node + 3 + k]] += l.moment[k];
    }
  }
  external_norm_ = external.norm();
  position_scale_ = 0;
  for (const Vec3& x : s.x)
    position_scale_ = std::max(position_scale_, x.lpNorm<Eigen::Infinity>());
  for (const BeamParams& p : model.elements()) position_scale_ = std::max(position_scale_, p.L0);

  const std::size_t failures_before = model.failures().size();
  const std::size_t plasticised_before = options_.stop_at_yield ? model.NumPlasticised() : 0;
  double factor = 0, increment = 1;
  while (factor < 1) {
    const double target = std::min(1.0, factor + increment);
    x_saved_ = s.x;
    q_saved_ = s.q;
    const Eigen::VectorXd displacement_saved = displacement_;
    model.set_load_factor(target);
    const int iterations_before = result.iterations;
    step_yielding_ = 0;
    Outcome outcome = Newton(model, Linear::kLDLT, result);
    if (outcome == Outcome::kSingular) {
      // Symmetrising drops the non-symmetric part of the tangent (corotational moments about
      // the current axes, the compression bonus of the yield moment); when Newton stalls
      // with it, or the LDLT factorisation fails, the full tangent with pivoting. A diverging
      // Newton (overshoot past yield) needs a smaller load increment instead.
      s.x = x_saved_;
      s.q = q_saved_;
      displacement_ = displacement_saved;
      result.used_lu = true;
      outcome = Newton(model, Linear::kLU, result);
    }
    if (outcome != Outcome::kConverged) {
      // Asked for the first yield: Newton stalls on the non-smooth return once elements yield
      // within the step, so elements beyond their yield surface at any of its iterates, after
      // an elastic last converged step, place the first yield within this increment.
      const std::size_t yielding = step_yielding_;
      s.x = x_saved_;
      s.q = q_saved_;
      displacement_ = displacement_saved;
      if (yielding > 0 && increment <= options_.min_increment) {
        result.element_yielded = true;
        std::ostringstream os;
        os << "up to " << yielding << " element(s) beyond the yield surface at load factor "
           << target << ", where Newton stopped converging (last converged " << factor
           << ", elastic)";
        result.message = os.str();
        break;
      }
      increment *= 0.5;
      if (increment < options_.min_increment) {
        std::ostringstream os;
        os << "Newton did not converge at load factor " << target << " (last converged " << factor
           << ", residual " << result.residual << " x |F_ext| after " << options_.max_iterations
           << " iterations)";
        result.message = os.str();
        break;
      }
      continue;
    }
    factor = target;
    result.load_factor = factor;
    ++result.load_steps;
    if (result.iterations - iterations_before <= kEasySteps) increment *= 2;
    // Commit the plastic history at the converged state (failures are stamped model.time()).
    model.ComputeForces(loads_, /*commit=*/true);
    if (model.failures().size() > failures_before) {
      result.element_failed = true;
      std::ostringstream os;
      os << model.failures().size() - failures_before << " element(s) failed at load factor "
         << factor;
      result.message = os.str();
      break;
    }
    if (options_.stop_at_yield) {
      const std::size_t plasticised = model.NumPlasticised();
      if (plasticised > plasticised_before) {
        result.element_yielded = true;
        std::ostringstream os;
        os << plasticised - plasticised_before << " element(s) yielded at load factor " << factor;
        result.message = os.str();
        break;
      }
    }
  }
  model.set_load_factor(1.0);
  if (result.message.empty()) {
    result.converged = true;
  } else {
    ComputeResidual(model);
    result.residual = RelativeResidual();
  }
  model.AccumulateDamping(energy_before - model.ComputeEnergies().Total());
  result.wall_s = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace rubble
