// The physical system: node state (struct of arrays), elements, supports, loads, and the force
// evaluation that integrators call once per step.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rubble/engine/beam.hpp"
#include "rubble/engine/beam_batch.hpp"
#include "rubble/engine/contact.hpp"
#include "rubble/engine/plastic.hpp"
#include "rubble/engine/run_records.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/types.hpp"
#include "rubble/engine/work_split.hpp"

namespace rubble {

// Node state, struct of arrays. Integrators read and write x, v, q, w; forces read them.
struct NodeState {
  std::vector<Vec3> x;                        // position [m]
  std::vector<Vec3> v;                        // velocity [m/s]
  std::vector<Quat> q;                        // orientation, body -> world
  std::vector<Vec3> w;                        // angular velocity, world frame [rad/s]
  std::vector<double> mass, inertia, radius;  // [kg], [kg m^2] (2/5 m r^2), [m]
  std::vector<double> inv_mass, inv_inertia;  // 0 for fixed degrees of freedom
  std::vector<Support> support;
  // 1 where the integrators update q (an end of an element of the scene: elements are what
  // read orientations), 0 where q keeps its value and only w is integrated (a loose sphere:
  // its orientation moves no force). Empty: every node is oriented.
  std::vector<std::uint8_t> oriented;
  std::size_t size() const { return x.size(); }
};

// Net force and torque on every node (world frame).
struct NodeLoads {
  std::vector<Vec3> f, t;
  void Resize(std::size_t n) {
    f.assign(n, Vec3::Zero());
    t.assign(n, Vec3::Zero());
  }
};

// Where the stability estimate came from (printed by the CLI, and in blow-up messages).
struct StabilityEstimate {
  double omega_max = 0;       // [rad/s], upper estimate of the highest eigenfrequency
  std::int32_t node = -1;     // node whose row gave it
  std::int32_t element = -1;  // stiffest element at that node
  StabilityMode mode = StabilityMode::kNone;  // translational, rotational or contact
  // Contact and global damping: rate c / m [1/s] (bounds dt on the real axis; simulation.cpp).
  double damping_rate = 0;
  std::int32_t damping_node = -1;
};

// One element failure (or removal), in the order they happened.
struct FailureEvent {
  double time = 0;
  std::int32_t element = 0;
  FailureCause cause = FailureCause::kIntact;
};

class Model {
 public:
  // Builds the model from a complete scene (defaults filled by the parser or generator).
  // Throws InputError when the scene is inconsistent (e.g. zero mass on a free node).
  explicit Model(const Scene& scene);

  NodeState& nodes() { return nodes_; }
  const NodeState& nodes() const { return nodes_; }
  const std::vector<BeamParams>& elements() const { return elements_; }
  std::size_t NumNodes() const { return nodes_.size(); }
  std::size_t NumElements() const { return elements_.size(); }
  const std::vector<double>& failure_time() const { return failure_time_; }
  bool IsIntact(std::size_t e) const { return intact_[e] != 0; }

  // Removes element e at time t (its strain energy goes to the `removed` account).
  void RemoveElement(std::size_t e, double t, FailureCause cause = FailureCause::kRemoved);

  // Evaluates all forces and torques at the current state into `out` (sized by the Model).
  // Returns the power dissipated by element and global damping [W]. Allocation-free.
  // With `commit`, the plastic history is updated, plastic work is accounted and elements that
  // meet the failure rule are removed at time(); without it (trial states, e.g. an
  // integrator's start-up), the state of the model is left unchanged.
  double ComputeForces(NodeLoads& out, bool commit = true);

  // Clock used to time-stamp failures; the Simulation sets it before each step.
  void set_time(double t) { time_ = t; }
  double time() const { return time_; }
  void set_global_damping(double c) { global_damping_ = c; }
  // Scales gravity and the nodal loads in ComputeForces (the static solver's load stepping;
  // 1 otherwise). Energies always use the full loads.
  void set_load_factor(double f) { load_factor_ = f; }
  double load_factor() const { return load_factor_; }

  // End loads of intact element e for the given states of its two nodes, at zero velocity,
  // with the trial return mapping from the committed plastic history (which is not changed):
  // what ComputeForces(commit = false) gathers from that element at that state. The static
  // solver differentiates it for the tangent stiffness.
  BeamLoads ElementLoads(std::size_t e, const Vec3& x0, const Quat& q0, const Vec3& x1,
                         const Quat& q1) const;

  bool plastic() const { return plastic_; }
  // Each element's strengths with [scatter], in element order; empty without it.
  const std::vector<double>& strength_f_y() const { return strength_f_y_; }
  const std::vector<double>& strength_f_c() const { return strength_f_c_; }
  const std::vector<double>& strength_eps_us() const { return strength_eps_us_; }
  // Element e's yield and failure thresholds (a scene with [plasticity] only).
  const PlasticParams& element_plastic_params(std::size_t e) const { return plastic_params(e); }
  const std::vector<FailureEvent>& failures() const { return failures_; }
  const std::vector<std::int8_t>& failure_cause() const { return failure_cause_; }
  // Elements with any plastic deformation.
  std::size_t NumPlasticised() const;
  // Intact elements whose state now lies beyond their yield surface: the return mapping from
  // the committed history would yield them (nothing is committed); 0 without [plasticity].
  std::size_t NumYieldingNow() const;
  // [J] plastic work so far: it changes exactly when some element yields (committed steps).
  double plastic_work() const { return plastic_work_; }
  // The largest failure index (paper Eq. failure rule; 1 = fails) of the intact elements at the
  // last committed force evaluation; 0 without [plasticity].
  double MaxFailureIndex() const;
  // Records the sign of the current moment about local y at both ends of every beam and slab
  // element as the service-load sign (asymmetric reinforcement, psi < 1).
  void RecordServiceMoments();
  // Failure index (clamped to [0, 1]) and normalised plastic deformation of every element.
  void FillDamage(std::vector<double>& damage, std::vector<double>& plastic) const;

  // Energies of the current state (accumulated terms from the Model's accounts).
  Energies ComputeEnergies() const;
  double KineticEnergy() const;
  // Integrators call this after each step with the dissipated power of that step.
  void AccumulateDamping(double energy) { dissipated_damping_ += energy; }
  // Integrators call this after each step: the accounts that need dt (work of nodal moments,
  // forces have a potential; contact dissipation, the work of the step's dissipative contact
  // loads at the end-of-step velocities).
  void AccumulateExternalWork(double dt);
  // The same as a step of a parallel region: every thread of the team calls it after the
  // step's last node loop (its barrier passed); thread 0 books the accounts, bit for bit as
  // AccumulateExternalWork with that team (one region per step fewer: VelocityVerlet::Step).
  void AccumulateExternalWorkInTeam(double dt);

  // Sleeping ([contact] sleep_velocity > 0, ContactModel::UpdateSleep): called after every
  // step (Simulation::Advance); the kinetic energy of the spheres put to sleep goes to the
  // contact dissipation account. Nothing without sleeping.
  void UpdateSleep() {
    if (contacts_.sleeping()) contact_dissipated_ += contacts_.UpdateSleep(nodes_, time_, threads_);
  }

  StabilityEstimate EstimateStability() const;
  // The factor the spheres' rotational inertia carries (the scene's inertia_scale, or the one
  // "auto" chose).
  double inertia_scale() const { return inertia_scale_; }
  // The largest factor inertia_scale = "auto" picks.
  static constexpr double kAutoInertiaScaleMax = 10.0;
  // One-line description of element e for messages.
  std::string DescribeElement(std::int32_t e) const;
  // Where a stability estimate came from, for messages: "translational mode of element 12
  // (...)", or the mode alone where no element gave it ("contact damping mode").
  std::string DescribeStability(const StabilityEstimate& s) const;

  const std::vector<LoadRecord>& loads() const { return loads_; }
  const Vec3& gravity() const { return gravity_; }
  double global_damping() const { return global_damping_; }
  // Static part of the run file (node/element data, classification).
  void FillRunStatic(RunStatic& run) const;
  // Number of OpenMP threads used by ComputeForces (0 = OpenMP default).
  void SetThreads(int n) {
    threads_ = n;
    // One cache line of partial sums per thread, also for more threads than OpenMP's default.
    if (thread_partials_.size() < static_cast<std::size_t>(n) * 8) {
      thread_partials_.assign(static_cast<std::size_t>(n) * 8, 0.0);
    }
  }
  int threads() const { return threads_; }
  // The element loop's split between the threads (work_split.hpp): its chunks' measured costs
  // place the boundaries. Tests set costs to force a split; the results never depend on it.
  WorkSplit& element_split() { return element_split_; }
  // The dynamic state for a checkpoint (names "model/..." and "contact/..."): node state,
  // element flags, failure times and causes, the failure events, the plastic history, the
  // energy accounts, the clock, the damping and load factor the protocol set, and the contact
  // search. RestoreState (into a Model built from the same scene) throws InputError when the
  // checkpoint does not fit it.
  void SaveState(Checkpoint& cp) const;
  void RestoreState(const Checkpoint& cp);
  // The checkpointed scalars, each under "model/scalar/NAME": the energy accounts, the clock
  // and what the protocol changes. The one list SaveState and RestoreState share: a new
  // account is one line here, after the first kFormerScalars (those of run-file format 1; the
  // checkpoint of an older rubble lacks a later one, which restores to 0).
  static constexpr int kFormerScalars = 8;
  template <class Self, class F>
  static void ForEachCheckpointScalar(Self& self, F&& f) {
    f("plastic_work", self.plastic_work_);
    f("dissipated_damping", self.dissipated_damping_);
    f("removed_energy", self.removed_energy_);
    f("moment_work", self.moment_work_);
    f("contact_dissipated", self.contact_dissipated_);
    f("time", self.time_);
    f("global_damping", self.global_damping_);
    f("load_factor", self.load_factor_);
  }
  // Contacts between spheres and with the ground (contact.hpp).
  const ContactModel& contacts() const { return contacts_; }
  // Sphere pairs per batch of the contact law's lanes (ContactModel::SetPairLanes: the speed,
  // never the result, changes).
  void SetContactPairLanes(int width) { contacts_.SetPairLanes(width); }
  // Elements per batch of the element kernel (BeamBatchKernelOfWidth: 2, or 4 on an AVX CPU;
  // the speed, never the result, changes, the energy accounts included); throws
  // std::invalid_argument for a width this build or CPU lacks. The default is
  // BeamBatchKernel()'s.
  void SetBeamBatchWidth(int width);
  int beam_batch_width() const { return beam_batch_.width; }

 private:
  void BuildPlasticity(const Scene& scene);
  double ElasticEnergyOf(std::size_t e) const;  // with the plastic history (not updated)
  void AccumulateMomentWork(double dt);         // the nodal moments' work over a step of dt

  NodeState nodes_;
  std::vector<BeamParams> elements_;
  std::vector<std::uint8_t> intact_;
  // The intact elements in element order, the element loop's list: rebuilt by ComputeForces
  // after a removal (live_dirty_), so the loop never visits a failed element.
  std::vector<std::int32_t> live_;
  bool live_dirty_ = true;
  std::vector<double> failure_time_;
  std::vector<MemberKind> element_kind_;
  std::vector<std::int32_t> element_storey_;
  BeamBatchChoice beam_batch_;            // the element loop's kinematics kernel and width
  std::vector<BeamLoads> element_loads_;  // per-element scratch, gathered per node
  std::vector<std::int32_t> adj_offset_;  // CSR node -> (element << 1 | end)
  std::vector<std::int32_t> adj_;
  std::vector<LoadRecord> loads_;
  // CSR node -> indices into loads_, in record order: the node loop adds a node's external loads
  // (in parallel, in the order the records list them).
  std::vector<std::int32_t> load_offset_;
  std::vector<std::int32_t> load_index_;
  std::vector<std::int32_t> moment_loads_;  // the records with a moment, for its work per step
  std::vector<Vec3> x_initial_;
  std::vector<double> thread_partials_;
  // The element loop's chunks (runs of batches, a contiguous range of them per thread) and
  // each chunk's damping power and plastic work, summed in chunk order. A chunk is a fixed
  // number of intact elements at every batch width (1, 2 and 4 divide it), so the sums, and the
  // energy accounts, do not depend on the width the CPU chose.
  static constexpr std::int64_t kChunkElements = 256;
  std::int64_t ChunkBatches() const { return kChunkElements / beam_batch_.width; }
  std::vector<double> chunk_sums_;
  // The threads' ranges of those chunks, at about equal measured time (work_split.hpp).
  WorkSplit element_split_;
  // Plastic law (empty when the scene has no [plasticity])
  bool plastic_ = false;
  // Yield and failure data are shared by every element of a member kind with the same length,
  // so they live in a small table (a few entries for a frame, in cache) indexed per element:
  // the element loop then streams 4 bytes per element instead of the whole record. With
  // [scatter] each element has its own entry: examples/frame-scatter.toml at alpha = 0.9 to
  // t = 1.5 s took 4.02-4.18 user CPU s, 3.91-4.04 s with its CVs at 0 (3 runs each).
  std::vector<PlasticParams> plastic_table_;
  std::vector<std::uint32_t> plastic_index_;
  const PlasticParams& plastic_params(std::size_t e) const {
    return plastic_table_[plastic_index_[e]];
  }
  // Each element's f_y, f_c and eps_us with [scatter] (scatter.hpp), for the run file; empty
  // without it (the materials' values then hold).
  std::vector<double> strength_f_y_, strength_f_c_, strength_eps_us_;
  std::vector<PlasticState> plastic_state_;
  std::vector<float> damage_;
  std::vector<std::int8_t> pending_failure_;  // per element, set inside the parallel loop
  std::vector<std::int8_t> failure_cause_;
  std::vector<FailureEvent> failures_;  // reserved to the element count
  double plastic_work_ = 0;
  double time_ = 0;
  Vec3 gravity_;
  double load_factor_ = 1;
  double global_damping_ = 0;
  double dissipated_damping_ = 0;
  double removed_energy_ = 0;
  double moment_work_ = 0;
  int threads_ = 0;
  std::vector<std::int64_t> node_id_;
  std::vector<MemberKind> node_kind_;
  std::vector<std::int32_t> node_storey_, node_panel_;
  bool has_frame_ = false;
  FrameParams frame_;
  ContactModel contacts_;
  double contact_dissipated_ = 0;  // [J]
  double inertia_scale_ = 1;

  // Largest translational and rotational Gershgorin row of M^-1/2 K M^-1/2 (rad^2/s^2), with
  // every free sphere's inverse rotational inertia times inv_inertia_factor; fills est's node,
  // element and mode when est is given.
  struct RowBounds {
    double trans = 0, rot = 0;
  };
  RowBounds GershgorinRows(double inv_inertia_factor, StabilityEstimate* est) const;
  // inertia_scale = "auto": the smallest factor whose rotational rows do not exceed the others.
  double ChooseInertiaScale() const;
};

}  // namespace rubble
