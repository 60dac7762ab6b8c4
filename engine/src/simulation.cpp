#include "rubble/engine/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

namespace rubble {

Simulation::Simulation(const Scene& scene, int threads)
    : options_(scene.simulation),
      model_(std::make_unique<Model>(scene)),
      integrator_(MakeIntegrator(scene.simulation.integrator)),
      scene_text_(scene.source_text),
      scene_path_(scene.source_path) {
  model_->SetThreads(threads);
  stability_ = model_->EstimateStability();
  const double safety =
      options_.dt_safety > 0 ? options_.dt_safety : integrator_->DefaultSafety();
  dt_estimate_ = stability_.omega_max > 0 ? safety / stability_.omega_max : kInf;
  if (options_.dt) {
    dt_ = *options_.dt;
  } else if (std::isfinite(dt_estimate_)) {
    dt_ = dt_estimate_;
  } else {
    // No elements: loose spheres in free flight; any dt integrates gravity exactly.
    dt_ = std::min(options_.output_interval, options_.t_end) / 10.0;
  }
  integrator_->Initialize(*model_, dt_);
}

void Simulation::Advance(std::int64_t n) {
  for (std::int64_t k = 0; k < n; ++k) {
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
        os << " (dt = " << dt_ << " s, stability estimate " << dt_estimate_
           << " s from the " << stability_.mode << " mode of "
           << model_->DescribeElement(stability_.element) << ")";
        *why = os.str();
      }
      return false;
    }
  }
  return true;
}

RunResult RunSimulation(Simulation& sim, RunWriter* writer, const RunControl& control) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const auto wall = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  RunResult result;
  Frame frame;
  const double dt = sim.dt();
  const std::int64_t steps_per_frame =
      std::max<std::int64_t>(1, std::llround(control.output_interval / dt));
  const std::int64_t total_steps = std::max<std::int64_t>(
      0, static_cast<std::int64_t>(std::ceil(control.t_end / dt - 1e-9)));
  // Checks and progress between chunks of at most this many steps.
  const std::int64_t chunk = std::min<std::int64_t>(steps_per_frame, 200);
  const std::int64_t first_step = sim.steps();
  auto write_frame = [&] {
    if (writer) {
      sim.FillFrame(frame);
      writer->Append(frame);
    }
    ++result.frames;
  };
  write_frame();
  double last_progress = -1e30;
  std::int64_t next_frame = first_step + steps_per_frame;
  result.status = "completed";
  while (sim.steps() - first_step < total_steps) {
    const std::int64_t remaining = first_step + total_steps - sim.steps();
    const std::int64_t n = std::min({chunk, remaining, next_frame - sim.steps()});
    sim.Advance(n);
    std::string why;
    if (!sim.StateIsSane(control.max_speed, &why)) {
      result.status = "failed: integration blew up: " + why;
      result.exit_code = 1;  // the blown-up state is not written; earlier frames are kept
      break;
    }
    if (sim.steps() == next_frame || sim.steps() - first_step == total_steps) {
      write_frame();
      next_frame = sim.steps() + steps_per_frame;
    }
    const double w = wall();
    if (control.progress && w - last_progress >= control.progress_interval_s) {
      last_progress = w;
      RunProgress p{sim.time(), control.t_end, sim.steps(), w,
                    w > 0 ? (sim.steps() - first_step) / w : 0.0, result.frames};
      control.progress(p);
    }
    if (control.stop && control.stop->load()) {
      result.status = "interrupted";
      result.exit_code = 1;
      write_frame();
      break;
    }
  }
  result.steps = sim.steps() - first_step;
  result.wall_s = wall();
  result.time = sim.time();
  if (control.progress) {
    RunProgress p{sim.time(), control.t_end, sim.steps(), result.wall_s,
                  result.wall_s > 0 ? result.steps / result.wall_s : 0.0, result.frames};
    control.progress(p);
  }
  return result;
}

}  // namespace rubble
