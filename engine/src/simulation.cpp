#include "rubble/engine/simulation.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <sstream>

#include "rubble/engine/frame.hpp"
#include "rubble/engine/static_solver.hpp"

namespace rubble {

Simulation::Simulation(const Scene& scene, int threads)
    : options_(scene.simulation),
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
    // with velocity-dependent forces, < 2 for velocity Verlet (docs/model.md, "Contacts").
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
  if (protocol_.enabled) {
    for (const ColumnRef& c : protocol_.remove) {
      const std::vector<int> elements = ColumnElements(scene, c.i, c.j, c.storey);
      if (elements.empty()) {
        throw InputError(scene.source_path + ": key 'protocol.remove': value '[" +
                         std::to_string(c.i) + ", " + std::to_string(c.j) + ", " +
                         std::to_string(c.storey) + "]': no column there");
      }
      removal_elements_.insert(removal_elements_.end(), elements.begin(), elements.end());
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

void Simulation::RemoveColumns() {
  for (int e : removal_elements_) model_->RemoveElement(e, time_, FailureCause::kRemoved);
  if (protocol_.perturbation > 0) {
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
           << ToString(stability_.mode) << " mode of "
           << model_->DescribeElement(stability_.element) << ")";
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

enum class Phase { kRun, kEquilibrate, kWaitRemoval, kCollapse };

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
  std::array<double, kEnergyFields.size()> energy_start{};  // run/energy_start
};

void PutLoopState(Checkpoint& cp, const LoopState& l) {
  cp.PutBytes("run/counters", StateType::kI64, l.counters.size(), 1, l.counters.data());
  cp.PutBytes("run/values", StateType::kF64, l.values.size(), 1, l.values.data());
  cp.PutBytes("run/rest", StateType::kF64, 2, 4, l.rest.data());
  cp.PutBytes("run/energy_start", StateType::kF64, l.energy_start.size(), 1, l.energy_start.data());
}

LoopState GetLoopState(const Checkpoint& cp) {
  LoopState l;
  cp.GetBytes("run/counters", StateType::kI64, 1, static_cast<std::int64_t>(l.counters.size()),
              nullptr, l.counters.data());
  cp.GetBytes("run/values", StateType::kF64, 1, static_cast<std::int64_t>(l.values.size()), nullptr,
              l.values.data());
  cp.GetBytes("run/rest", StateType::kF64, 4, 2, nullptr, l.rest.data());
  cp.GetBytes("run/energy_start", StateType::kF64, 1,
              static_cast<std::int64_t>(l.energy_start.size()), nullptr, l.energy_start.data());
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
}

RunResult RunSimulation(Simulation& sim, RunWriter* writer, const RunControl& control) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const auto wall = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  RunResult result;
  Frame frame;
  Model& model = sim.model();
  const ProtocolOptions& proto = sim.protocol();
  const double dt = sim.dt();
  const StepPlan plan = PlanSteps(control, dt);
  const std::int64_t total_steps = plan.total_steps;
  const std::int64_t steps_per_frame = plan.steps_per_frame;
  // Checks and progress between chunks of at most this many steps. Chunks start at frames, so
  // a run resumed at a frame or at the end of a chunk (an interruption) checks at the same
  // steps as one that was not stopped.
  const std::int64_t chunk = std::min<std::int64_t>(steps_per_frame, 200);
  std::int64_t first_step = sim.steps();        // a resumed run: the original run's first step
  const std::int64_t start_step = sim.steps();  // the step this call starts at
  // Energy budget watch (blow-up by slow growth): the budget's total may drift by integrator
  // error, never grow by more than energy_tolerance of the energy moved so far.
  const double energy_tolerance = sim.options().energy_tolerance;
  // The baseline is the first frame's state (after a static equilibrium, if any).
  Energies energy_start;
  double total_start = 0, energy_noise = 0;
  auto energy_baseline = [&] {
    energy_start = model.ComputeEnergies();
    total_start = energy_start.Total();
    // Round-off of the budget's terms (gravitational energies of ~1e8 J carry ~1e-8 J).
    energy_noise = 1e-9 * (std::abs(energy_start.gravitational) + std::abs(total_start)) + 1e-12;
  };
  double energy_scale = 0;
  std::string energy_why;
  auto energy_grew = [&](const Energies& e) {
    energy_scale = std::max(energy_scale, e.MovedSince(energy_start));
    const double growth = e.Total() - total_start;
    if (energy_tolerance <= 0 || growth <= energy_noise ||
        growth <= energy_tolerance * energy_scale) {
      return false;
    }
    std::ostringstream os;
    os << "the total energy grew by " << growth << " J, " << 100 * growth / energy_scale
       << " % of the energy moved (" << energy_scale << " J; tolerance " << 100 * energy_tolerance
       << " %) by t = " << sim.time() << " s (dt = " << dt << " s, stability estimate "
       << sim.dt_estimate() << " s from the " << ToString(sim.stability().mode) << " mode of "
       << model.DescribeElement(sim.stability().element) << ")";
    energy_why = os.str();
    return true;
  };
  bool frame_filled = false;  // `frame` already holds the current state (and its energies)
  bool stop = false;
  // A failed write (disk full, file size limit) ends the run; the writer has closed or
  // abandoned the file (run_file.hpp) and is not used again.
  std::string write_error;
  auto write_failed = [&](const WriteError& err) {
    write_error = err.what();
    writer = nullptr;
    stop = true;
  };
  auto write_frame = [&] {
    if (!write_error.empty()) return;
    if (writer) {
      if (!frame_filled) sim.FillFrame(frame);
      try {
        writer->Append(frame);
      } catch (const WriteError& err) {
        write_failed(err);
        frame_filled = false;
        return;
      }
    }
    frame_filled = false;
    ++result.frames;
  };
  // The state of a frame about to be written passes the energy watch first (a blown-up
  // state is not written); with a writer the frame's own energies are used, not computed twice.
  auto frame_is_sane = [&] {
    if (energy_tolerance <= 0) return true;
    if (!writer) return !energy_grew(model.ComputeEnergies());
    sim.FillFrame(frame);
    frame_filled = true;
    return !energy_grew(frame.energies);
  };
  auto set_attribute = [&](const char* name, auto value) {
    if (!writer) return;
    try {
      writer->SetAttribute(name, value);
    } catch (const WriteError& err) {
      write_failed(err);
    }
  };
  // The protocol's record as known so far. Written when a phase ends, not only at the end, so
  // that a run killed later (SIGKILL, a machine shut down) still says how its intact structure
  // carried the service load and when the columns went.
  auto record_protocol = [&] {
    set_attribute("service_status", ToString(result.service_status));
    set_attribute("equilibrium_converged", result.equilibrium_converged ? 1.0 : 0.0);
    set_attribute("equilibrium_time", result.equilibrium_time);
    set_attribute("removal_time", result.removal_time);
    set_attribute("plasticised_elements", static_cast<double>(model.NumPlasticised()));
  };

  Phase phase = Phase::kRun;
  // The relative threshold applies to the collapse only: equilibration starts from rest.
  RestDetector rest(proto.rest_kinetic_energy, proto.rest_duration);
  RestDetector collapse_rest(proto.rest_kinetic_energy, proto.rest_duration, proto.rest_relative);
  rest.Reset(sim.time());
  double removal_at = 0;
  result.status = "completed";
  result.end_phase = EndPhase::kTEnd;
  std::size_t events_at_removal = 0;  // failure events (removals included) after the removal
  auto remove_columns = [&](double t) {
    sim.RemoveColumns();
    events_at_removal = model.failures().size();
    result.removal_time = t;
    phase = Phase::kCollapse;
    collapse_rest.Reset(t);
    set_attribute("phase", "collapse");
    record_protocol();
  };
  // The equilibrium reached at time t (either method): the service state and the wait for the
  // removal begin.
  auto at_equilibrium = [&](double t, bool converged) {
    result.equilibrium_converged = converged;
    result.equilibrium_time = t;
    result.service_status =
        model.NumPlasticised() > 0 ? ServiceStatus::kPlasticised : ServiceStatus::kIntact;
    record_protocol();
    model.RecordServiceMoments();
    phase = Phase::kWaitRemoval;
    removal_at = t + proto.removal_delay;
    if (proto.stop_at_equilibrium) {
      result.end_phase = EndPhase::kEquilibrium;
      stop = true;
    }
  };
  auto service_failure = [&](double t) {
    result.service_status = ServiceStatus::kFailed;
    result.end_phase = EndPhase::kServiceFailure;
    result.equilibrium_time = t;
    stop = true;
  };
  std::int64_t next_frame = first_step + steps_per_frame;
  // The loop's state in a checkpoint, and back (a resumed run). `frames`: the frames kept.
  auto loop_state = [&](std::int64_t frames) {
    LoopState l;
    l.counters = {static_cast<std::int64_t>(phase),
                  first_step,
                  next_frame,
                  frames,
                  static_cast<std::int64_t>(events_at_removal),
                  total_steps,
                  steps_per_frame,
                  static_cast<std::int64_t>(result.service_status)};
    l.values = {control.t_end,
                removal_at,
                result.equilibrium_converged ? 1.0 : 0.0,
                result.equilibrium_time,
                result.removal_time,
                total_start,
                energy_noise,
                energy_scale};
    rest.Save(&l.rest[0]);
    collapse_rest.Save(&l.rest[4]);
    for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
      l.energy_start[i] = energy_start.*kEnergyFields[i].member;
    }
    return l;
  };
  auto restore_loop_state = [&](const LoopState& l) {
    phase = static_cast<Phase>(l.counters[0]);
    first_step = l.counters[1];
    next_frame = l.counters[2];
    result.frames = l.counters[3];
    events_at_removal = static_cast<std::size_t>(l.counters[4]);
    result.service_status = static_cast<ServiceStatus>(l.counters[7]);
    removal_at = l.values[1];
    result.equilibrium_converged = l.values[2] != 0.0;
    result.equilibrium_time = l.values[3];
    result.removal_time = l.values[4];
    total_start = l.values[5];
    energy_noise = l.values[6];
    energy_scale = l.values[7];
    rest.Restore(&l.rest[0]);
    collapse_rest.Restore(&l.rest[4]);
    for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
      energy_start.*kEnergyFields[i].member = l.energy_start[i];
    }
  };
  Checkpoint checkpoint;  // its buffers are reused from one checkpoint to the next
  double last_checkpoint_wall = 0;
  std::int64_t checkpoint_step = -1;
  auto write_checkpoint = [&](std::int64_t frames) {
    if (!writer || control.checkpoint_interval_s < 0 || checkpoint_step == sim.steps()) return;
    const double w0 = wall();
    sim.SaveState(checkpoint);
    checkpoint.frames = frames;
    PutLoopState(checkpoint, loop_state(frames));
    try {
      writer->WriteCheckpoint(checkpoint);
      ++result.checkpoints;
      checkpoint_step = sim.steps();
    } catch (const WriteError& err) {
      write_failed(err);
    }
    last_checkpoint_wall = wall();
    result.checkpoint_wall_s += last_checkpoint_wall - w0;
  };
  // Read the wall clock only here, after a frame.
  auto checkpoint_due = [&] {
    return control.checkpoint_interval_s == 0 ||
           (control.checkpoint_interval_s > 0 &&
            wall() - last_checkpoint_wall >= control.checkpoint_interval_s);
  };
  const double collapse_damping = sim.options().global_damping;

  if (control.resume) {
    CheckRunCheckpoint(*control.resume, sim, control);
    restore_loop_state(GetLoopState(*control.resume));
    checkpoint_step = sim.steps();  // that checkpoint is in the file
    result.resumed_at_step = sim.steps();
  } else if (proto.enabled) {
    if (proto.equilibrate) {
      phase = Phase::kEquilibrate;
      set_attribute("phase", "equilibrate");
      set_attribute("equilibrium_method", ToString(proto.equilibrium));
      if (proto.equilibrium == EquilibriumMethod::kDynamic) {
        model.set_global_damping(proto.relax_damping);
      } else {
        // Static: solved now; the first frame is the equilibrium (with v = w = 0).
        const double t = sim.time();
        model.set_time(t);  // a failure in the solve is stamped now
        StaticSolver solver;
        const StaticResult& st = result.static_equilibrium.emplace(solver.Solve(model));
        set_attribute("equilibrium_residual", st.residual);
        if (st.element_failed) {
          service_failure(t);
        } else if (!st.converged) {
          // Newton on the non-smooth plastic return does not always reach the full load (the
          // paper's frame at alpha = 0.6: docs/model.md). The state of the last converged load
          // step is still the best start: damped dynamic relaxation under the full load takes
          // it from there (`static_fallback`, the default), or the run stops.
          if (proto.static_fallback) {
            set_attribute("equilibrium_method", "static, then dynamic");
            sim.integrator().Restart(model);
            model.set_global_damping(proto.relax_damping);
          } else {
            result.service_status = ServiceStatus::kNotConverged;
            result.status = "failed: no static equilibrium: " + st.message;
            result.end_phase = EndPhase::kNoEquilibrium;
            result.exit_code = 1;
            stop = true;
          }
        } else {
          sim.integrator().Restart(model);  // the history from the equilibrium
          at_equilibrium(t, true);
          if (!stop && t >= removal_at - 0.5 * dt) remove_columns(t);
        }
      }
    } else {
      phase = Phase::kWaitRemoval;
      removal_at = sim.time() + proto.removal_delay;
      result.service_status = ServiceStatus::kNotChecked;
    }
  }
  if (!control.resume) {
    energy_baseline();
    write_frame();
  }
  double last_progress = -1e30;
  while (!stop && sim.steps() - first_step < total_steps) {
    const std::int64_t remaining = first_step + total_steps - sim.steps();
    const std::int64_t n = std::min({chunk, remaining, next_frame - sim.steps()});
    sim.Advance(n);
    std::string why;
    if (!sim.StateIsSane(control.max_speed, &why)) {
      result.status = "failed: integration blew up: " + why;
      result.end_phase = EndPhase::kBlowUp;
      result.exit_code = 1;  // the blown-up state is not written; earlier frames are kept
      break;
    }
    bool frame_now = sim.steps() == next_frame || sim.steps() - first_step == total_steps;
    if (phase != Phase::kRun) {
      const double t = sim.time();
      const bool at_rest = phase == Phase::kCollapse
                               ? collapse_rest.Update(t, model.KineticEnergy())
                               : rest.Update(t, model.KineticEnergy());
      if (phase == Phase::kEquilibrate) {
        if (!model.failures().empty()) {
          service_failure(t);
          frame_now = true;
        } else if (at_rest || t >= proto.relax_t_max) {
          model.set_global_damping(collapse_damping);
          at_equilibrium(t, at_rest);
          frame_now = true;
        }
      }
      if (stop) {
        // ended by the equilibrium (stop_at_equilibrium) or a service failure
      } else if (phase == Phase::kWaitRemoval && t >= removal_at - 0.5 * dt) {
        if (!frame_now) write_frame();  // the state just before the removal
        remove_columns(t);
        frame_now = true;
      } else if (phase == Phase::kCollapse && proto.stop_at_failure &&
                 model.failures().size() > events_at_removal) {
        result.end_phase = EndPhase::kFailure;
        frame_now = stop = true;
      } else if (phase == Phase::kCollapse && proto.stop_at_rest && at_rest) {
        result.end_phase = EndPhase::kRest;
        frame_now = stop = true;
      }
    }
    if (frame_now && !frame_is_sane()) {
      result.status = "failed: integration blew up: " + energy_why;
      result.end_phase = EndPhase::kBlowUp;
      result.exit_code = 1;
      break;
    }
    if (frame_now) {
      write_frame();
      next_frame = sim.steps() + steps_per_frame;
      // A checkpoint right after the frame, unless the run ends here.
      if (!stop && sim.steps() - first_step < total_steps && checkpoint_due()) {
        write_checkpoint(result.frames);
      }
    }
    const double w = wall();
    if (control.progress && w - last_progress >= control.progress_interval_s) {
      last_progress = w;
      RunProgress p{
          sim.time(),   control.t_end, sim.steps(), w, w > 0 ? (sim.steps() - start_step) / w : 0.0,
          result.frames};
      control.progress(p);
    }
    // (A run that ended here anyway, at rest or at the equilibrium, is not interrupted.)
    if (!stop && control.stop && control.stop->load()) {
      result.status = "interrupted";
      result.end_phase = EndPhase::kInterrupted;
      result.exit_code = 1;
      // The state at the interruption as a last frame, unless this step's frame was just
      // written. The checkpoint keeps only the regular frames: a resumed run drops that extra
      // one and continues the series as if never stopped.
      const std::int64_t regular_frames = result.frames;
      if (!frame_now) write_frame();
      write_checkpoint(regular_frames);
      break;
    }
  }
  if (!write_error.empty()) {
    result.status = "failed: write error: " + write_error;
    result.end_phase = EndPhase::kWriteError;
    result.exit_code = 1;
  }
  result.peak_kinetic_energy = collapse_rest.peak();
  result.steps = sim.steps() - first_step;  // the whole run's, also when resumed
  result.wall_s = wall();
  result.time = sim.time();
  for (const FailureEvent& f : model.failures()) {
    if (f.cause != FailureCause::kRemoved) ++result.failed_elements;
  }
  if (proto.enabled && result.service_status == ServiceStatus::kNone) {
    result.service_status = ServiceStatus::kUndetermined;
  }
  set_attribute("end_phase", ToString(result.end_phase));
  if (proto.enabled) record_protocol();
  set_attribute("failed_elements", static_cast<double>(result.failed_elements));
  if (control.progress) {
    RunProgress p{sim.time(),
                  control.t_end,
                  sim.steps(),
                  result.wall_s,
                  result.wall_s > 0 ? (sim.steps() - start_step) / result.wall_s : 0.0,
                  result.frames};
    control.progress(p);
  }
  return result;
}

}  // namespace rubble
