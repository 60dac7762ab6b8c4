// `rubble run SCENE.toml -o OUT.h5`: simulate a scene and write its run file.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "outputs.hpp"
#include "progress.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble::app {

namespace {

std::atomic<bool> g_stop{false};
extern "C" void OnSignal(int) { g_stop.store(true); }

struct RunArgs {
  std::string scene, output, summary_json, integrator;
  std::vector<std::string> overrides;  // --set KEY=VALUE
  double t_end = 0, dt = 0;
  bool t_end_given = false, dt_given = false;
  int threads = 0;
  int element_lanes = 0, contact_lanes = 0;  // elements / sphere pairs per batch; 0: the widest
  bool quiet = false;
  bool force = false;                // overwrite existing outputs
  bool resume = false;               // continue the run file's run from its checkpoint
  double checkpoint_interval = 300;  // [s] wall time between checkpoints; 0 = every frame
};

// --element-lanes / --contact-lanes: the batch widths of the element and contact kernels (the
// speed changes, never the trajectory). 0 keeps the widest this CPU runs.
void SetLanes(const RunArgs& a, Model& model) {
  const struct {
    int width;
    void (Model::*set)(int);
    const char* option;
    const char* what;
  } lanes[] = {{a.element_lanes, &Model::SetBeamBatchWidth, "--element-lanes", "element kernel"},
               {a.contact_lanes, &Model::SetContactPairLanes, "--contact-lanes", "contact lanes"}};
  for (const auto& l : lanes) {
    if (l.width <= 0) continue;
    try {
      (model.*l.set)(l.width);
    } catch (const std::invalid_argument&) {
      throw InputError(std::string(l.option) + ": value '" + std::to_string(l.width) +
                       "': this build or CPU has no " + l.what +
                       " of that width (2, or 4 with AVX)");
    }
  }
}

// The outputs, before anything is read or printed: a run file or summary that cannot be
// written, that exists (without --force), that another run is writing, or that is the scene.
void CheckRunOutputs(const RunArgs& a) {
  if (a.resume && a.force) {
    throw InputError(
        "--resume: cannot be combined with --force (--force starts the run over, "
        "--resume continues it)");
  }
  // --resume opens the existing run file to continue it (and rewrites its summary).
  CheckOutputFile(a.output, "--output", a.force || a.resume, a.scene, "scene");
  if (a.resume && !std::filesystem::exists(a.output)) {
    throw InputError("--output: value '" + a.output + "': no such run file to resume");
  }
  const std::string xmf = RunWriter::XdmfPathFor(a.output);
  if (SameFile(xmf, a.scene)) {
    throw InputError("--output: value '" + a.output + "': its XDMF sidecar " + xmf +
                     " is the scene file");
  }
  RunWriter::CheckNotInUse(a.output);
  if (!a.summary_json.empty()) {
    CheckOutputFile(a.summary_json, "--summary-json", a.force || a.resume, a.scene, "scene");
    if (a.summary_json == a.output || a.summary_json == xmf || SameFile(a.summary_json, a.output)) {
      throw InputError("--summary-json: value '" + a.summary_json + "': is the run file's path");
    }
  }
}

// "N nodes, M elements" of a scene as read, for messages about its size.
std::string SizeOf(const Scene& scene) {
  return std::to_string(scene.nodes.size()) + " nodes, " + std::to_string(scene.elements.size()) +
         " elements";
}

int RunScene(const RunArgs& a, Scene& scene);

int Run(const RunArgs& a) {
  CheckRunOutputs(a);
  // Given on the command line (also as 0: an explicit 0 is an error, not "use the scene's").
  if (a.t_end_given && (!(a.t_end > 0) || !std::isfinite(a.t_end)))
    throw InputError("--t-end: value '" + FormatNumber(a.t_end) + "': must be positive");
  if (a.dt_given && (!(a.dt > 0) || !std::isfinite(a.dt)))
    throw InputError("--dt: value '" + FormatNumber(a.dt) + "': must be positive");
  if (a.threads < 0)
    throw InputError("--threads: value '" + std::to_string(a.threads) + "': must be >= 1");
  if (!(a.checkpoint_interval >= 0) || !std::isfinite(a.checkpoint_interval))
    throw InputError("--checkpoint-interval: value '" + FormatNumber(a.checkpoint_interval) +
                     "': must be >= 0 (seconds of wall time; 0 = at every frame)");
  Scene scene;
  try {
    scene = LoadScene(a.scene, a.overrides);
  } catch (const std::bad_alloc&) {
    throw InputError(a.scene + ": out of memory while building the scene (std::bad_alloc)");
  }
  try {
    return RunScene(a, scene);
  } catch (const std::bad_alloc&) {
    throw InputError(a.scene + ": out of memory for a model of " + SizeOf(scene) +
                     " (std::bad_alloc)");
  }
}

// The newest checkpoint of the run file to resume, restored into `sim`: refused (InputError,
// one line naming the file) when the file has none, was written from another scene or with
// other run options, or is complete.
Checkpoint ReadCheckpointToResume(const RunArgs& a, const Scene& scene, Simulation& sim,
                                  const RunControl& control) {
  const std::string cannot = a.output + ": cannot resume: ";
  std::optional<Checkpoint> cp;
  {
    RunReader reader(a.output);  // closed before the writer opens the file
    if (!SameSceneContent(reader.Static().scene_text, scene.source_text)) {
      throw InputError(cannot + "it was written from another scene (its 'scene' attribute says " +
                       "other values than " + a.scene +
                       (a.overrides.empty() ? "" : " with these --set overrides") +
                       "; comments and layout may differ)");
    }
    if (reader.Status() == RunStatus::kCompleted) throw InputError(cannot + "the run is complete");
    cp = reader.ReadCheckpoint();
    if (!cp) {
      throw InputError(cannot +
                       "it holds no checkpoint (killed before the first one, or written "
                       "by a rubble without checkpoints)");
    }
    if (cp->frames > reader.NumFrames()) {
      throw InputError(cannot + "its checkpoint is of frame " + std::to_string(cp->frames) +
                       ", but only " + std::to_string(reader.NumFrames()) +
                       " frames are stored (damaged?)");
    }
  }
  try {
    sim.RestoreState(*cp);
    CheckRunCheckpoint(*cp, sim, control);
  } catch (const InputError& e) {
    throw InputError(cannot + e.what());
  }
  return std::move(*cp);
}

// The command line's --t-end, --dt and --integrator over the scene's.
void ApplyRunOptions(const RunArgs& a, SimulationOptions& opt) {
  if (a.t_end_given) {
    opt.t_end = a.t_end;
    opt.t_end_key = "--t-end";
  }
  if (a.dt_given) {
    opt.dt = a.dt;
    opt.dt_key = "--dt";
  }
  if (!a.integrator.empty()) {
    opt.integrator = a.integrator == "verlet" ? IntegratorKind::kVerlet : IntegratorKind::kGear5;
  }
}

// The run's header: the model, the step and its stability, warnings about the scene's choices.
void PrintRunHeader(const RunArgs& a, const SimulationOptions& opt, Simulation& sim, int threads,
                    const Checkpoint* checkpoint) {
  const Model& model = sim.model();
  std::fprintf(stderr,
               "rubble: %zu nodes, %zu elements, %s, %d thread(s)\n"
               "rubble: dt = %.4g s (%s); stability estimate %.4g s (omega_max = %.4g rad/s, "
               "%s)\n",
               model.NumNodes(), model.NumElements(), sim.integrator().Name(), threads, sim.dt(),
               opt.dt ? "from the scene" : "derived", sim.dt_estimate(), sim.stability().omega_max,
               model.DescribeStability(sim.stability()).c_str());
  if (opt.inertia_scale_auto || model.inertia_scale() != 1.0) {
    std::fprintf(stderr, "rubble: rotational inertia x %.4g (%s)\n", model.inertia_scale(),
                 opt.inertia_scale_auto ? "inertia_scale = \"auto\"" : "the scene's");
  }
  if (opt.dt && *opt.dt > sim.dt_estimate()) {
    std::fprintf(stderr, "rubble: warning: dt %.4g s exceeds the stability estimate %.4g s\n",
                 *opt.dt, sim.dt_estimate());
  }
  if (opt.output_interval > opt.t_end) {
    std::fprintf(stderr,
                 "rubble: warning: output_interval %.4g s exceeds t_end %.4g s: the run file "
                 "holds the first and the last frame\n",
                 opt.output_interval, opt.t_end);
  }
  if (checkpoint) {
    std::fprintf(stderr, "rubble: resuming %s at frame %lld (t = %.6g s, step %lld)\n",
                 a.output.c_str(), static_cast<long long>(checkpoint->frames), checkpoint->time,
                 static_cast<long long>(checkpoint->step));
  }
}

// How the run went: the static equilibrium, the service load and removals, its end.
void PrintRunEnd(const RunArgs& a, const Simulation& sim, const RunResult& result, double rate) {
  const Model& model = sim.model();
  if (const auto& st = result.static_equilibrium) {
    std::fprintf(stderr,
                 "rubble: static equilibrium: %s after %d Newton iterations in %d load step(s), "
                 "residual %.3g x |F_ext|%s, %.3f s%s%s\n",
                 st->converged ? "converged" : "NOT converged", st->iterations, st->load_steps,
                 st->residual, st->used_lu ? " (SparseLU fallback)" : "", st->wall_s,
                 st->message.empty() ? "" : ": ", st->message.c_str());
  }
  if (sim.protocol().enabled) {
    // A run stopped while equilibrating has neither time (its service status says so): no
    // "nan" in the line.
    char equilibrium[96] = "", removal[96] = "no column removed";
    if (std::isfinite(result.equilibrium_time)) {
      std::snprintf(equilibrium, sizeof equilibrium, " (equilibrium %s at t = %.4g s)",
                    result.equilibrium_converged ? "reached" : "NOT reached by relax_t_max",
                    result.equilibrium_time);
    }
    const std::size_t groups = result.removal_times.size();
    const std::size_t removed = static_cast<std::size_t>(
        std::count_if(result.removal_times.begin(), result.removal_times.end(),
                      [](double t) { return std::isfinite(t); }));
    if (!sim.protocol().sequence.empty()) {
      std::snprintf(removal, sizeof removal, "%zu of %zu removal groups removed%s", removed, groups,
                    removed > 0 ? " from t = " : "");
      if (removed > 0) {
        std::snprintf(removal + std::strlen(removal), sizeof removal - std::strlen(removal),
                      "%.4g s to %.4g s", result.removal_times.front(),
                      result.removal_times[removed - 1]);
      }
    } else if (std::isfinite(result.removal_time)) {
      std::snprintf(removal, sizeof removal, "columns removed at t = %.4g s", result.removal_time);
    }
    std::fprintf(stderr, "rubble: service load: %s%s; %s; %zu elements failed; run ended by: %s\n",
                 ToString(result.service_status), equilibrium, removal, result.failed_elements,
                 ToString(result.end_phase));
  } else if (model.plastic()) {
    std::fprintf(stderr, "rubble: %zu elements failed; run ended by: %s\n", result.failed_elements,
                 ToString(result.end_phase));
  }
  std::fprintf(stderr,
               "rubble: %s: %lld steps, %lld frames, %.3f s wall, %.3g node-steps/s -> %s\n",
               result.status.c_str(), static_cast<long long>(result.steps),
               static_cast<long long>(result.frames), result.wall_s, rate, a.output.c_str());
}

// --summary-json: the run's outcome and cost as one JSON object. False (and a message) when
// it cannot be written.
bool WriteRunSummary(const RunArgs& a, const SimulationOptions& opt, Simulation& sim,
                     const RunResult& result, int threads, double rate) {
  const Model& model = sim.model();
  std::ofstream js(a.summary_json);
  if (!js) {
    std::fprintf(stderr, "rubble: error: --summary-json: value '%s': cannot write (%s)\n",
                 a.summary_json.c_str(), std::strerror(errno));
    return false;
  }
  auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  nlohmann::json removal_times = nlohmann::json::array();  // one per removal group
  for (double t : result.removal_times) removal_times.push_back(number(t));
  const nlohmann::ordered_json summary = {
      {"status", result.status},
      {"end_phase", ToString(result.end_phase)},
      {"service_status", ToString(result.service_status)},
      {"equilibrium_converged", result.equilibrium_converged},
      {"equilibrium_time", number(result.equilibrium_time)},
      {"removal_time", number(result.removal_time)},
      {"removal_times", removal_times},
      {"failed_elements", result.failed_elements},
      {"peak_kinetic_energy", number(result.peak_kinetic_energy)},
      {"exit_code", result.exit_code},
      {"scene", a.scene},
      {"output", a.output},
      {"integrator", sim.integrator().Name()},
      {"dt", number(sim.dt())},
      {"dt_estimate", number(sim.dt_estimate())},
      {"inertia_scale", number(model.inertia_scale())},
      {"t_end", number(opt.t_end)},
      {"time", number(result.time)},
      {"steps", result.steps},
      {"frames", result.frames},
      {"nodes", model.NumNodes()},
      {"elements", model.NumElements()},
      {"spheres_asleep", model.contacts().asleep()},  // at the end ([contact] sleep_velocity)
      {"threads", threads},
      {"wall_time_s", number(result.wall_s)},
      {"node_steps_per_s", number(rate)},
      {"resumed_at_step",
       result.resumed_at_step >= 0 ? nlohmann::json(result.resumed_at_step) : nlohmann::json()},
      {"checkpoints", result.checkpoints},
      {"checkpoint_wall_time_s", number(result.checkpoint_wall_s)},
  };
  // Invalid UTF-8 in a path is replaced, not a reason to lose the summary.
  js << summary.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << '\n';
  if (!js.flush()) {
    std::fprintf(stderr, "rubble: error: --summary-json: value '%s': cannot write\n",
                 a.summary_json.c_str());
    return false;
  }
  return true;
}

int RunScene(const RunArgs& a, Scene& scene) {
  SimulationOptions& opt = scene.simulation;
  ApplyRunOptions(a, opt);
  // Default: all cores, except for small models, where a step (~0.15 us per node) is
  // shorter than what the threads' barriers cost: a 9-node cantilever took 74 s on 2 threads
  // beside another process, 1.6 s on 1.
  constexpr std::size_t kNodesPerExtraThread = 1000;
  const int threads = a.threads > 0
                          ? a.threads
                          : (scene.nodes.size() < kNodesPerExtraThread ? 1 : omp_get_max_threads());

  Simulation sim(scene, threads);
  SetLanes(a, sim.model());
  const Model& model = sim.model();
  RunControl control;
  control.t_end = opt.t_end;
  control.output_interval = opt.output_interval;
  control.checkpoint_interval_s = a.checkpoint_interval;
  std::optional<Checkpoint> checkpoint;
  if (a.resume) {  // refused before anything is printed
    checkpoint = ReadCheckpointToResume(a, scene, sim, control);
    control.resume = &*checkpoint;
  }

  RunStatic run;
  sim.FillRunStatic(run);
  std::unique_ptr<RunWriter> writer_ptr;
  RunWriterOptions writer_options;
  writer_options.threads = threads;  // the frames' rows packed on the run's threads
  try {
    writer_ptr = checkpoint
                     ? std::make_unique<RunWriter>(a.output, run, *checkpoint, writer_options)
                     : std::make_unique<RunWriter>(a.output, run, writer_options);
  } catch (const WriteError& e) {
    std::fprintf(stderr, "rubble: error: %s\n", e.what());
    return 1;
  }
  RunWriter& writer = *writer_ptr;
  // The run's header only once the run file is open: a bad output path is one line alone.
  PrintRunHeader(a, opt, sim, threads, checkpoint ? &*checkpoint : nullptr);

  ProgressPrinter progress(a.quiet);
  control.progress = [&progress](const RunProgress& p) { progress(p); };
  control.stop = &g_stop;
  g_stop.store(false);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  const RunResult result = RunSimulation(sim, &writer, control);
  progress.Finish();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  try {
    writer.Close(result.status);
  } catch (const WriteError& e) {
    std::fprintf(stderr, "rubble: error: %s\n", e.what());
    return 1;
  }

  // The steps of this process (after the checkpoint when resumed).
  const std::int64_t steps_now =
      result.resumed_at_step >= 0 ? sim.steps() - result.resumed_at_step : result.steps;
  const double node_steps = static_cast<double>(steps_now) * static_cast<double>(model.NumNodes());
  const double rate = result.wall_s > 0 ? node_steps / result.wall_s : 0.0;
  PrintRunEnd(a, sim, result, rate);
  if (!a.summary_json.empty() && !WriteRunSummary(a, opt, sim, result, threads, rate)) return 1;
  if (result.exit_code != 0) {
    std::fprintf(stderr, "rubble: error: run %s\n", result.status.c_str());
  }
  return result.exit_code;
}

}  // namespace

void AddRunCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* sub = app.add_subcommand("run", "Simulate a scene and write its HDF5 run file");
  sub->add_option("scene", args->scene, "Scene file (TOML)")->required()->check(CLI::ExistingFile);
  sub->add_option("-o,--output", args->output, "Output run file (HDF5)")->required();
  CLI::Option* t_end =
      sub->add_option("--t-end", args->t_end, "End time [s] (overrides the scene)");
  CLI::Option* dt =
      sub->add_option("--dt", args->dt, "Time step [s] (overrides the scene and the estimate)");
  sub->add_option("--integrator", args->integrator, "Integrator")
      ->check(CLI::IsMember({"gear5", "verlet"}));
  sub->add_option("--set", args->overrides,
                  "Override a scene key, KEY=VALUE with a dotted key and a TOML value "
                  "(repeatable): --set frame.alpha=0.7 --set 'protocol.equilibrium=\"dynamic\"'")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  sub->add_option("--threads", args->threads, "OpenMP threads (default: all; 1 below 1000 nodes)")
      ->check(CLI::Validator(
          [](const std::string& text) {
            int n = 0;
            char rest = 0;
            if (std::sscanf(text.c_str(), "%d%c", &n, &rest) != 1 || n < 1) {
              return "value '" + text + "': must be an integer >= 1";
            }
            return std::string();
          },
          "INT>=1"));
  sub->add_option("--element-lanes", args->element_lanes,
                  "Elements per batch of the element kernel: 2, or 4 on an AVX CPU (default: "
                  "the widest; the speed changes, never the result)")
      ->check(CLI::IsMember(std::vector<int>{0, 2, 4}));
  sub->add_option("--contact-lanes", args->contact_lanes,
                  "Sphere pairs per batch of the contact law: 2, or 4 on an AVX CPU (default: "
                  "the widest; the speed changes, never the result)")
      ->check(CLI::IsMember(std::vector<int>{0, 2, 4}));
  sub->add_option("--summary-json", args->summary_json,
                  "Write a JSON summary (wall time, steps, rate, status)");
  sub->add_flag("-q,--quiet", args->quiet, "No progress display");
  sub->add_flag("--force", args->force,
                "Overwrite an existing run file and summary (never the scene, never a run "
                "file another run is writing)");
  sub->add_flag("--resume", args->resume,
                "Continue the run of an existing run file (killed or interrupted) from its last "
                "checkpoint, with the same scene and options; the frames written after the "
                "checkpoint are replaced");
  sub->add_option("--checkpoint-interval", args->checkpoint_interval,
                  "Wall time [s] between checkpoints of the full state into the run file, "
                  "written after a frame (default 300; 0 = after every frame); also on "
                  "SIGINT/SIGTERM");
  sub->callback([args, t_end, dt, &exit_code] {
    args->t_end_given = t_end->count() > 0;
    args->dt_given = dt->count() > 0;
    exit_code = Run(*args);
  });
}

}  // namespace rubble::app
