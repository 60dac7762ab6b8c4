#include "rubble/engine/simulation.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <sstream>
#include <type_traits>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/static_solver.hpp"

namespace rubble {

namespace {

// The scene's [simulation], once every options struct of the scene is in range
// (ValidateOptions): a Scene built in code is refused before the model is built from it, with
// the scene reader's one-line message.
const SimulationOptions& ValidatedOptions(const Scene& scene) {
  ValidateOptions(scene);
  return scene.simulation;
}

}  // namespace

Simulation::Simulation(const Scene& scene, int threads)
    : options_(ValidatedOptions(scene)),
      model_(std::make_unique<Model>(scene)),
      integrator_(MakeIntegrator(scene.simulation.integrator)),
      scene_text_(scene.source_text),
      scene_path_(scene.source_path) {
  model_->SetThreads(threads);
  stability_ = model_->EstimateStability();
  const double safety = options_.dt_safety > 0 ? options_.dt_safety : integrator_->DefaultSafety();
  dt_estimate_ = stability_.omega_max > 0 ? safety / stability_.omega_max : kInf;
  if (stability_.damping_rate > 0) {
    // Strong damping (contacts) bounds dt on the negative real axis: c dt < ~0.17 for Gear-6
    // with velocity-dependent forces, < 2 for velocity Verlet (docs/contacts.md).
    const double limit = options_.integrator == IntegratorKind::kGear5 ? 0.1 : 1.0;
    const double dt_damping =
        (safety / integrator_->DefaultSafety()) * limit / stability_.damping_rate;
    if (dt_damping < dt_estimate_) {
      dt_estimate_ = dt_damping;
      stability_.mode = StabilityMode::kContactDamping;
      stability_.node = stability_.damping_node;
      stability_.element = -1;
    }
  }
  if (stability_.damping_rate > 0 && stability_.mode == StabilityMode::kContactDamping &&
      model_->global_damping() >= stability_.damping_rate) {
    stability_.mode = StabilityMode::kGlobalDamping;
  }
  if (options_.dt) {
    dt_ = *options_.dt;
  } else if (std::isfinite(dt_estimate_)) {
    dt_ = dt_estimate_;
  } else {
    // No elements: loose spheres in free flight; any dt integrates gravity exactly.
    dt_ = std::min(options_.output_interval, options_.t_end) / 10.0;
  }
  CheckRunIsMeaningful(scene.source_path);
  integrator_->Initialize(*model_, dt_);
  protocol_ = scene.protocol;
  if (protocol_.enabled && protocol_.sequence.empty()) {
    for (const ColumnRef& c : protocol_.remove) {
      const std::vector<int> elements = ColumnElements(scene, c.i, c.j, c.storey);
      if (elements.empty()) {
        throw InputError(scene.source_path + ": key 'protocol.remove': value '[" +
                         std::to_string(c.i) + ", " + std::to_string(c.j) + ", " +
                         std::to_string(c.storey) + "]': no column there");
      }
      removal_elements_.insert(removal_elements_.end(), elements.begin(), elements.end());
    }
    removal_group_end_.push_back(removal_elements_.size());
    removal_group_time_.push_back(protocol_.removal_delay);
  } else if (protocol_.enabled) {
    // The scene reader refused items that match nothing and elements in two items.
    for (std::size_t k = 0; k < protocol_.sequence.size(); ++k) {
      ForEachRemovalItem(
          scene, protocol_.sequence[k],
          [&](std::string_view list, std::size_t m, const std::vector<int>& found) {
            if (found.empty()) {
              throw InputError(InputErrorMessage(scene.source_path,
                                                 "protocol.sequence[" + std::to_string(k) + "]." +
                                                     std::string(list) + "[" + std::to_string(m) +
                                                     "]",
                                                 "", "matches no element"));
            }
            removal_elements_.insert(removal_elements_.end(), found.begin(), found.end());
          });
      removal_group_end_.push_back(removal_elements_.size());
      removal_group_time_.push_back(protocol_.sequence[k].time);
    }
  }
}

namespace {

// "key 'simulation.t_end'" for a scene key, "--t-end" for an option of the command line.
std::string KeyText(const std::string& key) {
  return key.rfind("--", 0) == 0 ? key : "key '" + key + "'";
}

std::string Short(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", x);
  return buf;
}

}  // namespace

void Simulation::CheckRunIsMeaningful(const std::string& file) const {
  const std::string where = file.empty() ? "scene" : file;
  auto source = [&] {
    std::ostringstream os;
    os << ToString(stability_.mode) << " mode";
    if (stability_.mode == StabilityMode::kGlobalDamping) {
      os << " (key 'simulation.global_damping': value '" << FormatNumber(model_->global_damping())
         << "')";
    } else if (stability_.element >= 0) {
      os << " of " << model_->DescribeElement(stability_.element);
    } else if (stability_.node >= 0) {
      os << " at node " << stability_.node;
    }
    return os.str();
  };
  // An infinite frequency or damping rate (an overflowing stiffness, a mass that rounds to
  // 0) gives an estimate of 0; a NaN one poisons every later step.
  if (std::isnan(stability_.omega_max) || std::isinf(stability_.omega_max) ||
      !std::isfinite(stability_.damping_rate) || !(dt_estimate_ > 0)) {
    std::ostringstream os;
    os << where << ": the stability estimate is " << Short(dt_estimate_)
       << " s (omega_max = " << Short(stability_.omega_max) << " rad/s, damping rate "
       << Short(stability_.damping_rate) << " 1/s, " << source()
       << "): a modulus, section, length, mass, radius or damping there is out of range";
    throw InputError(os.str());
  }
  if (!(dt_ > 0) || !std::isfinite(dt_)) {
    throw InputError(where + ": " + KeyText(options_.dt_key) + ": value '" + FormatNumber(dt_) +
                     "': must be positive and finite");
  }
  const double steps = options_.t_end / dt_;
  if (!(steps <= kMaxSteps)) {
    std::ostringstream os;
    os << where << ": ";
    if (options_.dt) {
      os << KeyText(options_.t_end_key) << " and " << KeyText(options_.dt_key) << ": values '"
         << FormatNumber(options_.t_end) << "' and '" << FormatNumber(dt_) << "'";
    } else {
      os << KeyText(options_.t_end_key) << ": value '" << FormatNumber(options_.t_end)
         << "' at the derived dt = " << Short(dt_) << " s (" << source() << ")";
    }
    os << ": " << Short(steps) << " steps, more than " << Short(kMaxSteps);
    throw InputError(os.str());
  }
}

void Simulation::RemoveGroup(std::size_t k) {
  const std::size_t begin = k == 0 ? 0 : removal_group_end_[k - 1];
  for (std::size_t n = begin; n < removal_group_end_[k]; ++n) {
    model_->RemoveElement(removal_elements_[n], time_, FailureCause::kRemoved);
  }
  AfterRemoval(k == 0);
}

void Simulation::RemoveColumns() {
  for (int e : removal_elements_) model_->RemoveElement(e, time_, FailureCause::kRemoved);
  AfterRemoval(true);
}

// The perturbation of the first removal, and the integrator's restart after any.
void Simulation::AfterRemoval(bool first_removal) {
  if (first_removal && protocol_.perturbation > 0) {
    // Isotropic directions by rejection from the unit ball (the same draws for a seed and a
    // standard library, whatever the thread count).
    std::mt19937_64 rng(static_cast<std::uint64_t>(protocol_.seed));
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    NodeState& s = model_->nodes();
    for (std::size_t i = 0; i < s.size(); ++i) {
      Vec3 d;
      do {
        d = Vec3(u(rng), u(rng), u(rng));
      } while (d.squaredNorm() > 1.0 || d.squaredNorm() < 1e-6);
      if (s.inv_mass[i] > 0) s.v[i] += protocol_.perturbation * d.normalized();
    }
  }
  // The integrator's history (Gear's higher derivatives) belongs to the state before.
  integrator_->Restart(*model_);
}

void Simulation::Advance(std::int64_t n) {
  for (std::int64_t k = 0; k < n; ++k) {
    model_->set_time(static_cast<double>(steps_ + 1) * dt_);  // failures are stamped at t + dt
    integrator_->Step(*model_);
    model_->UpdateSleep();
    ++steps_;
  }
  time_ = static_cast<double>(steps_) * dt_;
}

void Simulation::FillFrame(Frame& frame) const {
  const NodeState& s = model_->nodes();
  frame.time = time_;
  frame.step = steps_;
  frame.position = s.x;
  frame.velocity = s.v;
  frame.angular_velocity = s.w;
  frame.orientation = s.q;
  frame.failure_time = model_->failure_time();
  if (model_->plastic()) {
    frame.failure_cause = model_->failure_cause();
    model_->FillDamage(frame.damage, frame.plastic);
  }
  frame.energies = model_->ComputeEnergies();
}

void Simulation::FillRunStatic(RunStatic& run) const {
  model_->FillRunStatic(run);
  run.scene_text = scene_text_;
  run.scene_path = scene_path_;
  run.integrator = integrator_->Name();
  run.dt = dt_;
  run.dt_estimate = dt_estimate_;
}

bool Simulation::StateIsSane(double max_speed, std::string* why) const {
  const NodeState& s = model_->nodes();
  const double v2max = max_speed * max_speed;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double v2 = s.v[i].squaredNorm();
    if (!std::isfinite(s.x[i].squaredNorm()) || !std::isfinite(v2) ||
        !std::isfinite(s.w[i].squaredNorm()) || v2 > v2max) {
      if (why) {
        std::ostringstream os;
        os << "node " << i << " at t = " << time_ << " s has ";
        if (!std::isfinite(v2) || !std::isfinite(s.x[i].squaredNorm()))
          os << "a non-finite state";
        else
          os << "speed " << std::sqrt(v2) << " m/s > " << max_speed << " m/s";
        os << " (dt = " << dt_ << " s, stability estimate " << dt_estimate_ << " s from the "
           << model_->DescribeStability(stability_) << ")";
        *why = os.str();
      }
      return false;
    }
  }
  return true;
}

void Simulation::SaveState(Checkpoint& cp) const {
  cp.step = steps_;
  cp.time = time_;
  cp.PutScalar("sim/steps", steps_);
  cp.PutScalar("sim/time", time_);
  cp.PutScalar("sim/dt", dt_);
  model_->SaveState(cp);
  integrator_->SaveState(cp);
}

void Simulation::RestoreState(const Checkpoint& cp) {
  const double dt = cp.GetScalar<double>("sim/dt");
  if (dt != dt_) {
    throw InputError("the checkpoint was written at dt = " + FormatNumber(dt) +
                     " s, this run's dt is " + FormatNumber(dt_) + " s (--dt, --integrator?)");
  }
  const auto nodes = cp.Find("model/x");
  const auto elements = cp.Find("model/intact");
  if (nodes && elements &&
      (nodes->rows != model_->NumNodes() || elements->rows != model_->NumElements())) {
    throw InputError("the checkpoint is of a model of " + std::to_string(nodes->rows) + " nodes, " +
                     std::to_string(elements->rows) + " elements, this one has " +
                     std::to_string(model_->NumNodes()) + " nodes, " +
                     std::to_string(model_->NumElements()) + " elements");
  }
  model_->RestoreState(cp);
  integrator_->RestoreState(cp, model_->NumNodes());
  steps_ = cp.GetScalar<std::int64_t>("sim/steps");
  time_ = cp.GetScalar<double>("sim/time");
}

namespace {

// "At rest": kinetic energy below a threshold for a sustained time. The threshold is the
// larger of an absolute one and, when `relative` > 0, that fraction of the peak kinetic
// energy since the last Reset (a collapse releases MJ; its heap creeps on at a small fraction
// of the peak under history-free friction and never reaches a few joules).
class RestDetector {
 public:
  RestDetector(double threshold, double duration, double relative = 0)
      : threshold_(threshold), duration_(duration), relative_(relative) {}
  void Reset(double t) {
    start_ = t;
    below_since_ = -1;
    exceeded_ = false;
    peak_ = 0;
  }
  bool Update(double t, double kinetic) {
    peak_ = std::max(peak_, kinetic);
    const double threshold = std::max(threshold_, relative_ * peak_);
    if (kinetic >= threshold) {
      exceeded_ = true;
      below_since_ = -1;
      return false;
    }
    if (below_since_ < 0) below_since_ = t;
    // Right after a change (gravity switched on, a column removed) the structure has not
    // started moving yet: wait until it did, or for twice the duration.
    const bool settled = exceeded_ || t - start_ >= 2 * duration_;
    return settled && t - below_since_ >= duration_;
  }
  double peak() const { return peak_; }
  // For checkpoints: start, below_since, peak, exceeded.
  void Save(double* out) const {
    out[0] = start_;
    out[1] = below_since_;
    out[2] = peak_;
    out[3] = exceeded_ ? 1.0 : 0.0;
  }
  void Restore(const double* in) {
    start_ = in[0];
    below_since_ = in[1];
    peak_ = in[2];
    exceeded_ = in[3] != 0.0;
  }

 private:
  double threshold_, duration_, relative_;
  double start_ = 0, below_since_ = -1, peak_ = 0;
  bool exceeded_ = false;
};

// "Quiet": after the removal, for `duration`, no element failed or yielded, the largest failure
// index stayed below `margin`, and neither it nor the kinetic energy grew: their peaks over the
// last half of that time at most those over the half before. A frame that holds and vibrates on,
// far enough from failing (a falling piece gains kinetic energy, an element approaching its
// failure raises the index; a failure or a yield restarts the count). Off when duration is 0.
class QuietDetector {
 public:
  QuietDetector(double duration, double margin) : duration_(duration), margin_(margin) {}
  void Reset(double t, std::size_t failures, double plastic_work) {
    constexpr double kNone = std::numeric_limits<double>::infinity();  // no half-window yet
    s_ = State{t, t, kNone, 0.0, kNone, 0.0, static_cast<double>(failures), plastic_work};
  }
  bool Update(double t, double kinetic, double index, std::size_t failures, double plastic_work) {
    if (!(duration_ > 0)) return false;
    if (static_cast<double>(failures) != s_.failures || plastic_work != s_.plastic_work) {
      Reset(t, failures, plastic_work);
      return false;
    }
    s_.kinetic = std::max(s_.kinetic, kinetic);
    s_.index = std::max(s_.index, index);
    if (t - s_.window < 0.5 * duration_) return false;
    if (t - s_.since >= duration_ && s_.kinetic <= s_.kinetic_before &&
        s_.index <= s_.index_before && s_.index_before < margin_) {
      return true;
    }
    s_.kinetic_before = s_.kinetic;
    s_.index_before = s_.index;
    s_.kinetic = s_.index = 0;
    s_.window = t;
    return false;
  }
  // The checkpoint's run/quiet: State's members in order.
  static constexpr std::size_t kStateSize = 8;
  void Save(double* out) const { std::memcpy(out, &s_, sizeof s_); }
  void Restore(const double* in) { std::memcpy(&s_, in, sizeof s_); }

 private:
  struct State {
    double since, window;            // quiet since; this half-window's start
    double kinetic_before, kinetic;  // kinetic energy peaks: half-window before, this one
    double index_before, index;      // largest failure index peaks: the same
    double failures, plastic_work;   // failure events and plastic work last seen
  };
  static_assert(sizeof(State) == kStateSize * sizeof(double) &&
                std::is_trivially_copyable_v<State>);
  double duration_, margin_;
  State s_{};  // trivially copyable: Save and Restore copy its bytes
};

// ---- The protocol's phases (docs/model.md, "Protocol") ----------------------------------------
//
//   equilibrate --equilibrium--> wait --removal--> collapse --rest, quiet, failure--> end
//        \--service failure--> end                    ^--removal (a sequence's later groups)
//
// An equilibrium ends the run with stop_at_equilibrium, a rest with stop_at_rest, a failure
// with stop_at_failure, quiet with quiet_duration > 0. Without equilibrate the run starts waiting;
// kRun is a run without a [protocol] (no phases). t_end, a blow-up, an interruption or a write
// error end a run in any phase. The values are the checkpoint's codes (run/counters).
enum class Phase { kRun, kEquilibrate, kWaitRemoval, kCollapse };

// What ends a phase.
enum class PhaseEvent {
  kNone,
  kEquilibrium,     // equilibrate: at rest, or relax_t_max reached (or the static solve)
  kServiceFailure,  // equilibrate: an element failed under the service load
  kRemoval,         // wait, collapse: a removal group's time after the equilibrium
  kFailure,         // collapse: an element failed after the last removal (stop_at_failure)
  kRest,            // collapse: at rest after the last removal (stop_at_rest)
  kQuiet,           // collapse: quiet after the last removal (quiet_duration)
};

// The protocol's own state between checks.
struct ProtocolState {
  Phase phase = Phase::kRun;
  double removal_at = 0;              // [s] when the next removal group goes
  std::size_t events_at_removal = 0;  // failure events (removals included) after the last removal
  // Removal groups (Simulation::NumRemovalGroups), those removed, and the time their times
  // count from (the equilibrium, or the start without equilibration).
  std::size_t groups = 0, next_group = 0;
  double removal_base = 0;
};

// What a check between batches of steps sees.
struct PhaseCheck {
  double t = 0;
  bool at_rest = false;      // by the current phase's rest detector
  std::size_t failures = 0;  // failure events so far (removals included)
  bool quiet = false;        // by the collapse's quiet detector
};

struct Transition {
  PhaseEvent event = PhaseEvent::kNone;
  Phase next = Phase::kRun;
  bool ends_run = false;
};

// The one transition function: the event that ends the current phase at this check (kNone
// when it goes on), the phase after it and whether the run ends there.
Transition NextPhase(const ProtocolState& st, const ProtocolOptions& proto, const PhaseCheck& c,
                     double dt) {
  switch (st.phase) {
    case Phase::kRun:
      break;
    case Phase::kEquilibrate:
      if (c.failures > 0) return {PhaseEvent::kServiceFailure, st.phase, true};
      if (c.at_rest || c.t >= proto.relax_t_max) {
        return {PhaseEvent::kEquilibrium, Phase::kWaitRemoval, proto.stop_at_equilibrium};
      }
      break;
    case Phase::kWaitRemoval:
      if (c.t >= st.removal_at - 0.5 * dt) return {PhaseEvent::kRemoval, Phase::kCollapse, false};
      break;
    case Phase::kCollapse:
      // A removal sequence's later groups at their times; the ends only after the last one.
      if (st.next_group < st.groups) {
        if (c.t >= st.removal_at - 0.5 * dt) return {PhaseEvent::kRemoval, st.phase, false};
        break;
      }
      if (proto.stop_at_failure && c.failures > st.events_at_removal) {
        return {PhaseEvent::kFailure, st.phase, true};
      }
      if (proto.stop_at_rest && c.at_rest) return {PhaseEvent::kRest, st.phase, true};
      if (c.quiet) return {PhaseEvent::kQuiet, st.phase, true};
      break;
  }
  return {PhaseEvent::kNone, st.phase, false};
}

// The step plan of a run: steps to t_end and steps per frame.
struct StepPlan {
  std::int64_t total_steps = 0, steps_per_frame = 1;
};

StepPlan PlanSteps(const RunControl& control, double dt) {
  // Step counts as doubles first: a cast of one beyond int64 is undefined (a t_end of 1e300
  // ran 0 steps and said "completed"; an output interval of 1e300 wrote every step).
  const double total_d = std::ceil(control.t_end / dt - 1e-9);
  if (!(total_d <= kMaxSteps)) {
    throw InputError("run to t_end = " + FormatNumber(control.t_end) +
                     " s at dt = " + FormatNumber(dt) + " s: " + FormatNumber(total_d) +
                     " steps, more than " + FormatNumber(kMaxSteps));
  }
  StepPlan plan;
  plan.total_steps = std::max<std::int64_t>(0, static_cast<std::int64_t>(total_d));
  // An output interval beyond t_end: the first and the last frame.
  const double per_frame_d = std::round(control.output_interval / dt);
  plan.steps_per_frame = per_frame_d >= static_cast<double>(plan.total_steps)
                             ? std::max<std::int64_t>(1, plan.total_steps)
                             : std::max<std::int64_t>(1, static_cast<std::int64_t>(per_frame_d));
  return plan;
}

// The run loop's own state in a checkpoint ("run/..."; docs/hdf5-schema.md).
struct LoopState {
  // run/counters (i64): phase, first_step, next_frame, frames, events_at_removal,
  // total_steps, steps_per_frame, service_status
  std::array<std::int64_t, 8> counters{};
  // run/values (f64): t_end, removal_at, equilibrium_converged, equilibrium_time,
  // removal_time, total_start, energy_noise, energy_scale
  std::array<double, 8> values{};
  std::array<double, 8> rest{};  // run/rest [2, 4]: rest, collapse_rest (RestDetector::Save)
  std::array<double, QuietDetector::kStateSize> quiet{};  // run/quiet: QuietDetector::Save
  bool has_quiet = false;  // a checkpoint written before run/quiet existed has none
  std::array<double, kEnergyFields.size()> energy_start{};  // run/energy_start
};

// Removal groups go in order: those removed have a finite time, the first ones.
std::size_t RemovedGroups(const std::vector<double>& times) {
  std::size_t k = 0;
  while (k < times.size() && std::isfinite(times[k])) ++k;
  return k;
}

void PutLoopState(Checkpoint& cp, const LoopState& l) {
  cp.PutBytes("run/counters", StateType::kI64, l.counters.size(), 1, l.counters.data());
  cp.PutBytes("run/values", StateType::kF64, l.values.size(), 1, l.values.data());
  cp.PutBytes("run/rest", StateType::kF64, 2, 4, l.rest.data());
  cp.PutBytes("run/quiet", StateType::kF64, l.quiet.size(), 1, l.quiet.data());
  cp.PutBytes("run/energy_start", StateType::kF64, l.energy_start.size(), 1, l.energy_start.data());
}

LoopState GetLoopState(const Checkpoint& cp) {
  LoopState l;
  cp.GetBytes("run/counters", StateType::kI64, 1, static_cast<std::int64_t>(l.counters.size()),
              nullptr, l.counters.data());
  cp.GetBytes("run/values", StateType::kF64, 1, static_cast<std::int64_t>(l.values.size()), nullptr,
              l.values.data());
  cp.GetBytes("run/rest", StateType::kF64, 4, 2, nullptr, l.rest.data());
  l.has_quiet = cp.Find("run/quiet") != nullptr;
  if (l.has_quiet) {
    cp.GetBytes("run/quiet", StateType::kF64, 1, static_cast<std::int64_t>(l.quiet.size()), nullptr,
                l.quiet.data());
  }
  // One value per account, in kEnergyFields' order; the checkpoint of an older rubble lacks
  // the optional accounts added since (the last rows): they start at 0.
  std::vector<double> start;
  cp.Get("run/energy_start", start);
  if (start.size() < kRequiredEnergyFields || start.size() > l.energy_start.size()) {
    throw InputError("checkpoint array 'run/energy_start': " + std::to_string(start.size()) +
                     " rows, expected " + std::to_string(l.energy_start.size()));
  }
  std::copy(start.begin(), start.end(), l.energy_start.begin());
  return l;
}

}  // namespace

void CheckRunCheckpoint(const Checkpoint& cp, const Simulation& sim, const RunControl& control) {
  const LoopState l = GetLoopState(cp);
  const StepPlan plan = PlanSteps(control, sim.dt());
  if (l.values[0] != control.t_end || l.counters[5] != plan.total_steps) {
    throw InputError("the checkpoint is of a run to t_end = " + FormatNumber(l.values[0]) +
                     " s, this one runs to " + FormatNumber(control.t_end) + " s (--t-end?)");
  }
  if (l.counters[6] != plan.steps_per_frame) {
    throw InputError("the checkpoint is of a run with a frame every " +
                     std::to_string(l.counters[6]) + " steps, this one writes one every " +
                     std::to_string(plan.steps_per_frame) + " (output_interval?)");
  }
  if (l.counters[0] < static_cast<std::int64_t>(Phase::kRun) ||
      l.counters[0] > static_cast<std::int64_t>(Phase::kCollapse) || l.counters[3] != cp.frames ||
      l.counters[1] > cp.step || l.counters[2] <= cp.step) {
    throw InputError("the checkpoint's run state is inconsistent (damaged?)");
  }
  const std::size_t groups = sim.NumRemovalGroups();
  if (const StateArray* a = cp.Find("run/removal_times")) {
    if (a->rows != groups) {
      throw InputError("the checkpoint is of a run with " + std::to_string(a->rows) +
                       " removal group(s), this one has " + std::to_string(groups));
    }
    std::vector<double> times(groups);
    cp.GetBytes("run/removal_times", StateType::kF64, 1, static_cast<std::int64_t>(groups), nullptr,
                times.data());
    const std::size_t removed = RemovedGroups(times);
    const bool collapse = l.counters[0] == static_cast<std::int64_t>(Phase::kCollapse);
    if ((removed > 0) != collapse || !cp.Find("run/removal_base")) {
      throw InputError("the checkpoint's run state is inconsistent (damaged?)");
    }
  } else if (groups > 1) {
    throw InputError(
        "the checkpoint holds no removal sequence state (written by a rubble before "
        "[[protocol.sequence]])");
  }
}

namespace {

// The run of RunSimulation: its state, and its steps as member functions in the order of a
// run (Run). Output, checks and progress happen between chunks of steps, never inside them
// (Simulation::Advance allocates nothing and does no I/O).
class RunLoop {
 public:
  RunLoop(Simulation& sim, RunWriter* writer, const RunControl& control);
  RunResult Run();

 private:
  using Clock = std::chrono::steady_clock;
  double Wall() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

  // The start: a resumed run's state, or the protocol's first phase (with a static solve).
  void Resume();
  void StartProtocol();
  void SolveStaticEquilibrium();
  // A chunk of steps and what follows it.
  std::int64_t StepsDone() const { return sim_.steps() - first_step_; }
  void AdvanceChunk();
  bool BlewUp();
  bool OutputFrame();
  void ReportProgress();
  // The protocol at a check: the current phase's rest detector, then its transitions.
  void CheckProtocol(bool& frame_now);
  void Apply(const Transition& tr, double t, bool at_rest, bool& frame_now);
  void AtEquilibrium(double t, bool converged);
  void RemoveGroup(double t);
  void ServiceFailure(double t);
  // The energy budget watch (blow-up by slow growth).
  void EnergyBaseline();
  bool EnergyGrew(const Energies& e);
  bool FrameIsSane();
  // Output: frames, root attributes, checkpoints, progress.
  void WriteFrame();
  void WriteFailed(const WriteError& err);
  template <class T>
  void SetAttribute(const char* name, T value);
  void RecordProtocol();
  LoopState SaveLoop(std::int64_t frames) const;
  void RestoreLoop(const LoopState& l);
  void WriteCheckpoint(std::int64_t frames);
  bool CheckpointDue() const;
  void Progress(double wall) const;
  // The end: a run interrupted (control.stop), and the result's last fields.
  bool Interrupted(bool frame_now);
  RunResult Finish();

  Simulation& sim_;
  Model& model_;
  RunWriter* writer_;
  const RunControl& control_;
  const ProtocolOptions& proto_;
  const Clock::time_point start_ = Clock::now();
  const double dt_;
  const StepPlan plan_;
  // Checks and progress between chunks of at most this many steps. Chunks start at frames, so
  // a run resumed at a frame or at the end of a chunk (an interruption) checks at the same
  // steps as one that was not stopped.
  const std::int64_t chunk_;
  std::int64_t first_step_;        // a resumed run: the original run's first step
  const std::int64_t start_step_;  // the step this call starts at
  std::int64_t next_frame_;
  RunResult result_;
  Frame frame_;
  bool frame_filled_ = false;  // `frame_` already holds the current state (and its energies)
  bool stop_ = false;
  // A failed write (disk full, file size limit) ends the run; the writer has closed or
  // abandoned the file (run_file.hpp) and is not used again.
  std::string write_error_;
  // Energy budget watch: the budget's total may drift by integrator error, never grow by more
  // than energy_tolerance of the energy moved so far. The baseline is the first frame's state
  // (after a static equilibrium, if any).
  const double energy_tolerance_;
  Energies energy_start_;
  double total_start_ = 0, energy_noise_ = 0, energy_scale_ = 0;
  std::string energy_why_;
  // The protocol. The relative rest threshold applies to the collapse only: equilibration
  // starts from rest.
  ProtocolState protocol_;
  RestDetector rest_, collapse_rest_;
  QuietDetector quiet_;
  const double collapse_damping_;
  // Checkpoints (their buffers reused from one to the next) and progress.
  Checkpoint checkpoint_;
  double last_checkpoint_wall_ = 0;
  std::int64_t checkpoint_step_ = -1;
  double last_progress_ = -1e30;
};

RunLoop::RunLoop(Simulation& sim, RunWriter* writer, const RunControl& control)
    : sim_(sim),
      model_(sim.model()),
      writer_(writer),
      control_(control),
      proto_(sim.protocol()),
      dt_(sim.dt()),
      plan_(PlanSteps(control, sim.dt())),
      chunk_(std::min<std::int64_t>(plan_.steps_per_frame, 200)),
      first_step_(sim.steps()),
      start_step_(sim.steps()),
      next_frame_(first_step_ + plan_.steps_per_frame),
      energy_tolerance_(sim.options().energy_tolerance),
      rest_(proto_.rest_kinetic_energy, proto_.rest_duration),
      collapse_rest_(proto_.rest_kinetic_energy, proto_.rest_duration, proto_.rest_relative),
      quiet_(proto_.quiet_duration, proto_.quiet_margin),
      collapse_damping_(sim.options().global_damping) {
  rest_.Reset(sim.time());
  protocol_.groups = sim.NumRemovalGroups();
  result_.removal_times.assign(protocol_.groups, std::numeric_limits<double>::quiet_NaN());
  result_.status = "completed";
  result_.end_phase = EndPhase::kTEnd;
}

RunResult RunLoop::Run() {
  if (control_.resume) {
    Resume();
  } else {
    if (proto_.enabled) StartProtocol();
    EnergyBaseline();
    WriteFrame();
  }
  while (!stop_ && StepsDone() < plan_.total_steps) {
    AdvanceChunk();
    if (BlewUp()) break;
    bool frame_now = sim_.steps() == next_frame_ || StepsDone() == plan_.total_steps;
    CheckProtocol(frame_now);
    if (frame_now && !OutputFrame()) break;
    ReportProgress();
    if (Interrupted(frame_now)) break;
  }
  return Finish();
}

// ---- The steps of a chunk -----------------------------------------------------------------------

// Steps up to the next frame, at most a chunk, at most to t_end.
void RunLoop::AdvanceChunk() {
  const std::int64_t remaining = first_step_ + plan_.total_steps - sim_.steps();
  sim_.Advance(std::min({chunk_, remaining, next_frame_ - sim_.steps()}));
}

// A non-finite or too fast state ends the run; it is not written, earlier frames are kept.
bool RunLoop::BlewUp() {
  std::string why;
  if (sim_.StateIsSane(control_.max_speed, &why)) return false;
  result_.status = "failed: integration blew up: " + why;
  result_.end_phase = EndPhase::kBlowUp;
  result_.exit_code = 1;
  return true;
}

// The frame of this check after the energy watch (false: the run blew up, nothing written),
// then a checkpoint right after it, unless the run ends here.
bool RunLoop::OutputFrame() {
  if (!FrameIsSane()) {
    result_.status = "failed: integration blew up: " + energy_why_;
    result_.end_phase = EndPhase::kBlowUp;
    result_.exit_code = 1;
    return false;
  }
  WriteFrame();
  next_frame_ = sim_.steps() + plan_.steps_per_frame;
  if (!stop_ && StepsDone() < plan_.total_steps && CheckpointDue()) {
    WriteCheckpoint(result_.frames);
  }
  return true;
}

void RunLoop::ReportProgress() {
  const double w = Wall();
  if (control_.progress && w - last_progress_ >= control_.progress_interval_s) {
    last_progress_ = w;
    Progress(w);
  }
}

// ---- The start ---------------------------------------------------------------------------------

void RunLoop::Resume() {
  const Checkpoint& cp = *control_.resume;
  CheckRunCheckpoint(cp, sim_, control_);
  RestoreLoop(GetLoopState(cp));
  if (cp.Find("run/removal_times")) {
    cp.GetBytes("run/removal_times", StateType::kF64, 1,
                static_cast<std::int64_t>(protocol_.groups), nullptr, result_.removal_times.data());
    cp.GetBytes("run/removal_base", StateType::kF64, 1, 1, nullptr, &protocol_.removal_base);
    protocol_.next_group = RemovedGroups(result_.removal_times);
  } else if (protocol_.phase == Phase::kCollapse) {
    // Written before removal sequences: one group, removed once the collapse began.
    protocol_.next_group = 1;
    result_.removal_times[0] = result_.removal_time;
  }
  checkpoint_step_ = sim_.steps();  // that checkpoint is in the file
  result_.resumed_at_step = sim_.steps();
}

void RunLoop::StartProtocol() {
  if (!proto_.equilibrate) {
    protocol_.phase = Phase::kWaitRemoval;
    protocol_.removal_base = sim_.time();
    protocol_.removal_at = sim_.time() + sim_.RemovalGroupTime(0);
    result_.service_status = ServiceStatus::kNotChecked;
    return;
  }
  protocol_.phase = Phase::kEquilibrate;
  SetAttribute("phase", "equilibrate");
  SetAttribute("equilibrium_method", ToString(proto_.equilibrium));
  if (proto_.equilibrium == EquilibriumMethod::kDynamic) {
    model_.set_global_damping(proto_.relax_damping);
  } else {
    SolveStaticEquilibrium();
  }
}

// Static: solved now; the first frame is the equilibrium (with v = w = 0).
void RunLoop::SolveStaticEquilibrium() {
  const double t = sim_.time();
  model_.set_time(t);  // a failure in the solve is stamped now
  StaticOptions options;
  options.stop_at_yield = proto_.static_stop_at_yield;
  StaticSolver solver(options);
  const StaticResult& st = result_.static_equilibrium.emplace(solver.Solve(model_));
  SetAttribute("equilibrium_residual", st.residual);
  bool frame_now = true;  // the first frame follows
  if (st.element_failed) {
    ServiceFailure(t);
  } else if (st.element_yielded) {
    // Asked whether the static service load plasticises the frame: it does; nothing follows.
    result_.service_status = ServiceStatus::kPlasticised;
    result_.end_phase = EndPhase::kYield;
    result_.equilibrium_time = t;
    RecordProtocol();
    stop_ = true;
  } else if (!st.converged) {
    // Newton on the non-smooth plastic return does not always reach the full load (the
    // paper's frame at alpha = 0.6: docs/model.md). The state of the last converged load
    // step is still the best start: damped dynamic relaxation under the full load takes it
    // from there (`static_fallback`, the default), or the run stops.
    if (proto_.static_fallback) {
      SetAttribute("equilibrium_method", "static, then dynamic");
      sim_.integrator().Restart(model_);
      model_.set_global_damping(proto_.relax_damping);
    } else {
      result_.service_status = ServiceStatus::kNotConverged;
      result_.status = "failed: no static equilibrium: " + st.message;
      result_.end_phase = EndPhase::kNoEquilibrium;
      result_.exit_code = 1;
      stop_ = true;
    }
  } else {
    sim_.integrator().Restart(model_);  // the history from the equilibrium
    Apply(Transition{PhaseEvent::kEquilibrium, Phase::kWaitRemoval, proto_.stop_at_equilibrium}, t,
          true, frame_now);
    // The removals too, those due at once; nothing else can end a phase yet.
    while (!stop_) {
      const Transition tr = NextPhase(protocol_, proto_, PhaseCheck{t, false, 0}, dt_);
      if (tr.event != PhaseEvent::kRemoval) break;
      Apply(tr, t, false, frame_now);
    }
  }
}

// ---- The protocol at a check -------------------------------------------------------------------

void RunLoop::CheckProtocol(bool& frame_now) {
  if (protocol_.phase == Phase::kRun) return;
  const double t = sim_.time();
  const double kinetic = model_.KineticEnergy();
  const bool collapse = protocol_.phase == Phase::kCollapse;
  bool at_rest = collapse ? collapse_rest_.Update(t, kinetic) : rest_.Update(t, kinetic);
  bool quiet = collapse && proto_.quiet_duration > 0 &&
               quiet_.Update(t, kinetic, model_.MaxFailureIndex(), model_.failures().size(),
                             model_.plastic_work());
  // A phase's events until none fires: an equilibrium may be followed by the removal at the
  // same check (removal_delay = 0), a removal by the next group's. A phase just begun has seen
  // no state yet (not at rest).
  for (;;) {
    const Transition tr =
        NextPhase(protocol_, proto_, PhaseCheck{t, at_rest, model_.failures().size(), quiet}, dt_);
    if (tr.event == PhaseEvent::kNone) return;
    Apply(tr, t, at_rest, frame_now);
    if (stop_) return;
    at_rest = quiet = false;
  }
}

// What a transition does at time t: the phase's records, attributes and the model's changes;
// every transition writes a frame at this check.
void RunLoop::Apply(const Transition& tr, double t, bool at_rest, bool& frame_now) {
  switch (tr.event) {
    case PhaseEvent::kNone:
      return;
    case PhaseEvent::kEquilibrium:
      model_.set_global_damping(collapse_damping_);  // the relaxation's damping off
      AtEquilibrium(t, at_rest);
      break;
    case PhaseEvent::kServiceFailure:
      ServiceFailure(t);
      break;
    case PhaseEvent::kRemoval:
      if (!frame_now) WriteFrame();  // the state just before the removal
      RemoveGroup(t);
      break;
    case PhaseEvent::kFailure:
      result_.end_phase = EndPhase::kFailure;
      break;
    case PhaseEvent::kRest:
      result_.end_phase = EndPhase::kRest;
      break;
    case PhaseEvent::kQuiet:
      result_.end_phase = EndPhase::kQuiet;
      break;
  }
  protocol_.phase = tr.next;
  if (tr.ends_run) stop_ = true;
  frame_now = true;
}

// The equilibrium reached at time t (either method): the service state and the wait for the
// removal begin.
void RunLoop::AtEquilibrium(double t, bool converged) {
  result_.equilibrium_converged = converged;
  result_.equilibrium_time = t;
  result_.service_status =
      model_.NumPlasticised() > 0 ? ServiceStatus::kPlasticised : ServiceStatus::kIntact;
  RecordProtocol();
  model_.RecordServiceMoments();
  protocol_.removal_base = t;
  protocol_.removal_at = t + sim_.RemovalGroupTime(0);
  if (proto_.stop_at_equilibrium) result_.end_phase = EndPhase::kEquilibrium;
}

// The next removal group at time t. The collapse's detectors count from the last one.
void RunLoop::RemoveGroup(double t) {
  const std::size_t k = protocol_.next_group++;
  sim_.RemoveGroup(k);
  protocol_.events_at_removal = model_.failures().size();
  result_.removal_times[k] = t;
  if (k == 0) result_.removal_time = t;
  if (protocol_.next_group < protocol_.groups) {
    protocol_.removal_at = protocol_.removal_base + sim_.RemovalGroupTime(protocol_.next_group);
  }
  collapse_rest_.Reset(t);
  quiet_.Reset(t, model_.failures().size(), model_.plastic_work());
  SetAttribute("phase", "collapse");
  RecordProtocol();
}

void RunLoop::ServiceFailure(double t) {
  result_.service_status = ServiceStatus::kFailed;
  result_.end_phase = EndPhase::kServiceFailure;
  result_.equilibrium_time = t;
  stop_ = true;
}

// ---- The energy watch --------------------------------------------------------------------------

void RunLoop::EnergyBaseline() {
  energy_start_ = model_.ComputeEnergies();
  total_start_ = energy_start_.Total();
  // Round-off of the budget's terms (gravitational energies of ~1e8 J carry ~1e-8 J).
  energy_noise_ = 1e-9 * (std::abs(energy_start_.gravitational) + std::abs(total_start_)) + 1e-12;
}

bool RunLoop::EnergyGrew(const Energies& e) {
  energy_scale_ = std::max(energy_scale_, e.MovedSince(energy_start_));
  const double growth = e.Total() - total_start_;
  if (energy_tolerance_ <= 0 || growth <= energy_noise_ ||
      growth <= energy_tolerance_ * energy_scale_) {
    return false;
  }
  std::ostringstream os;
  os << "the total energy grew by " << growth << " J, " << 100 * growth / energy_scale_
     << " % of the energy moved (" << energy_scale_ << " J; tolerance " << 100 * energy_tolerance_
     << " %) by t = " << sim_.time() << " s (dt = " << dt_ << " s, stability estimate "
     << sim_.dt_estimate() << " s from the " << model_.DescribeStability(sim_.stability()) << ")";
  energy_why_ = os.str();
  return true;
}

// The state of a frame about to be written passes the energy watch first (a blown-up state
// is not written); with a writer the frame's own energies are used, not computed twice.
bool RunLoop::FrameIsSane() {
  if (energy_tolerance_ <= 0) return true;
  if (!writer_) return !EnergyGrew(model_.ComputeEnergies());
  sim_.FillFrame(frame_);
  frame_filled_ = true;
  return !EnergyGrew(frame_.energies);
}

// ---- Output ------------------------------------------------------------------------------------

void RunLoop::WriteFrame() {
  if (!write_error_.empty()) return;
  if (writer_) {
    if (!frame_filled_) sim_.FillFrame(frame_);
    try {
      writer_->Append(frame_);
    } catch (const WriteError& err) {
      WriteFailed(err);
      frame_filled_ = false;
      return;
    }
  }
  frame_filled_ = false;
  ++result_.frames;
}

void RunLoop::WriteFailed(const WriteError& err) {
  write_error_ = err.what();
  writer_ = nullptr;
  stop_ = true;
}

template <class T>
void RunLoop::SetAttribute(const char* name, T value) {
  if (!writer_) return;
  try {
    writer_->SetAttribute(name, value);
  } catch (const WriteError& err) {
    WriteFailed(err);
  }
}

// The protocol's record as known so far. Written when a phase ends, not only at the end, so
// that a run killed later (SIGKILL, a machine shut down) still says how its intact structure
// carried the service load and when the columns went.
void RunLoop::RecordProtocol() {
  SetAttribute("service_status", ToString(result_.service_status));
  SetAttribute("equilibrium_converged", result_.equilibrium_converged ? 1.0 : 0.0);
  SetAttribute("equilibrium_time", result_.equilibrium_time);
  SetAttribute("removal_time", result_.removal_time);
  if (!proto_.sequence.empty()) {
    for (std::size_t k = 0; k < result_.removal_times.size(); ++k) {
      SetAttribute(("removal_time_" + std::to_string(k)).c_str(), result_.removal_times[k]);
    }
  }
  SetAttribute("plasticised_elements", static_cast<double>(model_.NumPlasticised()));
}

// The loop's state in a checkpoint, and back (a resumed run). `frames`: the frames kept.
LoopState RunLoop::SaveLoop(std::int64_t frames) const {
  LoopState l;
  l.counters = {static_cast<std::int64_t>(protocol_.phase),
                first_step_,
                next_frame_,
                frames,
                static_cast<std::int64_t>(protocol_.events_at_removal),
                plan_.total_steps,
                plan_.steps_per_frame,
                static_cast<std::int64_t>(result_.service_status)};
  l.values = {control_.t_end,
              protocol_.removal_at,
              result_.equilibrium_converged ? 1.0 : 0.0,
              result_.equilibrium_time,
              result_.removal_time,
              total_start_,
              energy_noise_,
              energy_scale_};
  rest_.Save(&l.rest[0]);
  collapse_rest_.Save(&l.rest[4]);
  quiet_.Save(l.quiet.data());
  l.has_quiet = true;
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    l.energy_start[i] = energy_start_.*kEnergyFields[i].member;
  }
  return l;
}

void RunLoop::RestoreLoop(const LoopState& l) {
  protocol_.phase = static_cast<Phase>(l.counters[0]);
  first_step_ = l.counters[1];
  next_frame_ = l.counters[2];
  result_.frames = l.counters[3];
  protocol_.events_at_removal = static_cast<std::size_t>(l.counters[4]);
  result_.service_status = static_cast<ServiceStatus>(l.counters[7]);
  protocol_.removal_at = l.values[1];
  result_.equilibrium_converged = l.values[2] != 0.0;
  result_.equilibrium_time = l.values[3];
  result_.removal_time = l.values[4];
  total_start_ = l.values[5];
  energy_noise_ = l.values[6];
  energy_scale_ = l.values[7];
  rest_.Restore(&l.rest[0]);
  collapse_rest_.Restore(&l.rest[4]);
  // A checkpoint from before the quiet rule: its count starts at the resumed state.
  if (l.has_quiet) {
    quiet_.Restore(l.quiet.data());
  } else {
    quiet_.Reset(sim_.time(), model_.failures().size(), model_.plastic_work());
  }
  for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
    energy_start_.*kEnergyFields[i].member = l.energy_start[i];
  }
}

void RunLoop::WriteCheckpoint(std::int64_t frames) {
  if (!writer_ || control_.checkpoint_interval_s < 0 || checkpoint_step_ == sim_.steps()) return;
  const double w0 = Wall();
  sim_.SaveState(checkpoint_);
  checkpoint_.frames = frames;
  PutLoopState(checkpoint_, SaveLoop(frames));
  if (protocol_.groups > 0) {
    checkpoint_.PutBytes("run/removal_times", StateType::kF64, protocol_.groups, 1,
                         result_.removal_times.data());
    checkpoint_.PutBytes("run/removal_base", StateType::kF64, 1, 1, &protocol_.removal_base);
  }
  try {
    writer_->WriteCheckpoint(checkpoint_);
    ++result_.checkpoints;
    checkpoint_step_ = sim_.steps();
  } catch (const WriteError& err) {
    WriteFailed(err);
  }
  last_checkpoint_wall_ = Wall();
  result_.checkpoint_wall_s += last_checkpoint_wall_ - w0;
}

// Read the wall clock only here, after a frame.
bool RunLoop::CheckpointDue() const {
  return control_.checkpoint_interval_s == 0 ||
         (control_.checkpoint_interval_s > 0 &&
          Wall() - last_checkpoint_wall_ >= control_.checkpoint_interval_s);
}

void RunLoop::Progress(double wall) const {
  const RunProgress p{sim_.time(),
                      control_.t_end,
                      sim_.steps(),
                      wall,
                      wall > 0 ? (sim_.steps() - start_step_) / wall : 0.0,
                      result_.frames};
  control_.progress(p);
}

// ---- The end -----------------------------------------------------------------------------------

// (A run that ended here anyway, at rest or at the equilibrium, is not interrupted.)
bool RunLoop::Interrupted(bool frame_now) {
  if (stop_ || !control_.stop || !control_.stop->load()) return false;
  result_.status = "interrupted";
  result_.end_phase = EndPhase::kInterrupted;
  result_.exit_code = 1;
  // The state at the interruption as a last frame, unless this step's frame was just
  // written. The checkpoint keeps only the regular frames: a resumed run drops that extra
  // one and continues the series as if never stopped.
  const std::int64_t regular_frames = result_.frames;
  if (!frame_now) WriteFrame();
  WriteCheckpoint(regular_frames);
  return true;
}

RunResult RunLoop::Finish() {
  if (!write_error_.empty()) {
    result_.status = "failed: write error: " + write_error_;
    result_.end_phase = EndPhase::kWriteError;
    result_.exit_code = 1;
  }
  result_.peak_kinetic_energy = collapse_rest_.peak();
  result_.steps = sim_.steps() - first_step_;  // the whole run's, also when resumed
  result_.wall_s = Wall();
  result_.time = sim_.time();
  for (const FailureEvent& f : model_.failures()) {
    if (f.cause != FailureCause::kRemoved) ++result_.failed_elements;
  }
  if (proto_.enabled && result_.service_status == ServiceStatus::kNone) {
    result_.service_status = ServiceStatus::kUndetermined;
  }
  SetAttribute("end_phase", ToString(result_.end_phase));
  if (proto_.enabled) RecordProtocol();
  SetAttribute("failed_elements", static_cast<double>(result_.failed_elements));
  if (control_.progress) Progress(result_.wall_s);
  return result_;
}

}  // namespace

RunResult RunSimulation(Simulation& sim, RunWriter* writer, const RunControl& control) {
  RunLoop loop(sim, writer, control);
  return loop.Run();
}

}  // namespace rubble
