// A simulation: a Model, an integrator and the clock. The engine's entry point as a library:
// the CLI builds one from a scene and drives it with RunSimulation().
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <string>

#include "rubble/engine/integrator.hpp"
#include "rubble/engine/model.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/static_solver.hpp"

namespace rubble {

// The most steps a run may take: beyond, t_end / dt is nonsense (years of wall time even for
// a few nodes; 2^53 ~ 9e15 is where step counts stop being exact doubles).
inline constexpr double kMaxSteps = 1e12;

class Simulation {
 public:
  // Builds the model and the integrator of scene.simulation; dt from the scene or, when
  // absent, safety / omega_max of the stability estimate. `threads` = 0: OpenMP default.
  // Throws InputError (naming the scene file, the key and its value) when the run would be
  // meaningless: a stability estimate that is 0 or not finite (a stiffness, mass or damping
  // out of range), or more than kMaxSteps steps to t_end (docs/RELIABILITY.md).
  explicit Simulation(const Scene& scene, int threads = 0);

  Model& model() { return *model_; }
  const Model& model() const { return *model_; }
  Integrator& integrator() { return *integrator_; }
  const SimulationOptions& options() const { return options_; }

  double time() const { return time_; }
  std::int64_t steps() const { return steps_; }
  double dt() const { return dt_; }
  // The dt the stability estimate gives with the integrator's safety factor.
  double dt_estimate() const { return dt_estimate_; }
  const StabilityEstimate& stability() const { return stability_; }

  const ProtocolOptions& protocol() const { return protocol_; }
  // The checks of the constructor (its comment); `file` names the scene in messages.
  void CheckRunIsMeaningful(const std::string& file) const;
  // The protocol's removal groups, resolved to elements at construction: the groups of
  // [[protocol.sequence]], or one group of the `remove` columns at `removal_delay`; none
  // without a [protocol].
  std::size_t NumRemovalGroups() const { return removal_group_time_.size(); }
  // Group k's time [s] after the equilibrium (the sequence's `time`, or removal_delay).
  double RemovalGroupTime(std::size_t k) const { return removal_group_time_[k]; }
  // Removes group k's elements (cause "removed"; an element that failed already stays as it
  // is) at the current time; the first group also perturbs the velocities
  // (protocol.perturbation). The integrator restarts from the new state.
  void RemoveGroup(std::size_t k);
  // Removes every group at once (the first one's perturbation included).
  void RemoveColumns();
  // Every group's elements, in group order.
  const std::vector<int>& removal_elements() const { return removal_elements_; }

  // Advances n steps. Allocation-free.
  void Advance(std::int64_t n);
  // Fills `frame` with the current state (reuses its buffers).
  void FillFrame(Frame& frame) const;
  void FillRunStatic(RunStatic& run) const;
  // False when a position or velocity is not finite or a speed exceeds max_speed.
  bool StateIsSane(double max_speed, std::string* why) const;

  // The complete dynamic state (names "sim/...", "model/...", "contact/...", "integrator/...";
  // docs/hdf5-schema.md, "Checkpoint"): a Simulation built from the same scene and restored
  // from it continues bit for bit as this one would (with the same thread count). Also sets
  // cp.step and cp.time. RestoreState throws InputError (without a file name) when the
  // checkpoint does not fit: another model, integrator or dt.
  void SaveState(Checkpoint& cp) const;
  void RestoreState(const Checkpoint& cp);

 private:
  void AfterRemoval(bool first_removal);

  SimulationOptions options_;
  std::unique_ptr<Model> model_;
  std::unique_ptr<Integrator> integrator_;
  StabilityEstimate stability_;
  double dt_ = 0, dt_estimate_ = 0, time_ = 0;
  std::int64_t steps_ = 0;
  std::string scene_text_, scene_path_;
  ProtocolOptions protocol_;
  std::vector<int> removal_elements_;
  std::vector<std::size_t> removal_group_end_;  // group k: [end[k - 1], end[k]) of the above
  std::vector<double> removal_group_time_;
};

struct RunProgress {
  double time = 0, t_end = 0;
  std::int64_t steps = 0;
  double wall_s = 0;
  double steps_per_s = 0;
  std::int64_t frames = 0;
};

struct RunControl {
  double t_end = 1.0;
  double output_interval = 0.01;
  double max_speed = 1000.0;         // [m/s]; faster means the integration blew up
  double progress_interval_s = 0.5;  // wall time between progress callbacks
  std::function<void(const RunProgress&)> progress;
  const std::atomic<bool>* stop = nullptr;  // set to true to interrupt (e.g. on SIGINT)
  // Checkpoints into the writer (RunWriter::WriteCheckpoint): right after a frame, when this
  // much wall time [s] has passed since the run (or its resumption) began or since the last
  // checkpoint, 0 = after every frame; and when the run is interrupted (`stop`). < 0: never.
  // Not after the last frame of a run that ends.
  double checkpoint_interval_s = 300;
  // Continue the run of this checkpoint instead of starting one: `sim` must hold its state
  // already (Simulation::RestoreState) and the writer must have been opened on it (RunWriter's
  // resume constructor). Check it first with CheckRunCheckpoint.
  const Checkpoint* resume = nullptr;
};

struct RunResult {
  std::string status;  // "completed" | "failed: ..." | "interrupted"
  int exit_code = 0;   // 0 done, 1 run failed
  std::int64_t steps = 0, frames = 0;
  double wall_s = 0, time = 0;
  // What ended the run (outcomes.hpp; written as the root attribute `end_phase`).
  EndPhase end_phase = EndPhase::kTEnd;
  // With a [protocol]: the intact structure under its service load (intact, plasticised,
  // failed, not converged, ...); kNone without. Equilibrium and removal times: NaN when not
  // reached.
  ServiceStatus service_status = ServiceStatus::kNone;
  bool equilibrium_converged = false;
  double equilibrium_time = std::numeric_limits<double>::quiet_NaN();
  double removal_time = std::numeric_limits<double>::quiet_NaN();  // the first group's
  // Each removal group's time (Simulation::NumRemovalGroups; NaN until removed).
  std::vector<double> removal_times;
  std::size_t failed_elements = 0;  // failures, not counting removed columns
  double peak_kinetic_energy = 0;   // [J] largest kinetic energy after the removal (at checks)
  // The static solve, when the protocol equilibrated statically (not after a resume).
  std::optional<StaticResult> static_equilibrium;
  std::int64_t checkpoints = 0;       // written by this call
  double checkpoint_wall_s = 0;       // [s] spent writing them
  std::int64_t resumed_at_step = -1;  // the checkpoint's step when resumed, else -1
};

// Throws InputError (without a file name) when `cp` cannot continue a run of `sim` under
// `control`: it lacks the run loop's state, or was written for another t_end, dt or output
// interval.
void CheckRunCheckpoint(const Checkpoint& cp, const Simulation& sim, const RunControl& control);

// Runs to control.t_end, writing a frame at t = 0 and every output_interval to `writer`
// (may be null). Output and checks happen between batches of steps, never inside them.
// With the scene's [protocol]: (i) equilibration under the service load, by a static solve at
// the start (StaticSolver; without convergence the run ends, "no-equilibrium", exit code 1)
// or by damped dynamic relaxation until at rest (kinetic energy below rest_kinetic_energy for
// rest_duration) or relax_t_max; a failure then ends the run ("service-failure"); (ii) the
// columns are removed after removal_delay, or each group of a removal sequence at its time;
// (iii) the run goes on without the relaxation damping until at rest (after the last group) or
// t_end. The phases
// are recorded as root attributes of the run file (docs/hdf5-schema.md). Checkpoints and
// resumption: RunControl::checkpoint_interval_s and RunControl::resume.
RunResult RunSimulation(Simulation& sim, RunWriter* writer, const RunControl& control);

}  // namespace rubble
