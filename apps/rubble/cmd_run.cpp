// `rubble run SCENE.toml -o OUT.h5`: simulate a scene and write its run file.
#include <omp.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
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
  bool quiet = false;
  bool force = false;  // overwrite existing outputs
};

// The outputs, before anything is read or printed: a run file or summary that cannot be
// written, that exists (without --force), that another run is writing, or that is the scene.
void CheckRunOutputs(const RunArgs& a) {
  CheckOutputFile(a.output, "--output", a.force, a.scene, "scene");
  const std::string xmf = RunWriter::XdmfPathFor(a.output);
  if (SameFile(xmf, a.scene)) {
    throw InputError("--output: value '" + a.output + "': its XDMF sidecar " + xmf +
                     " is the scene file");
  }
  RunWriter::CheckNotInUse(a.output);
  if (!a.summary_json.empty()) {
    CheckOutputFile(a.summary_json, "--summary-json", a.force, a.scene, "scene");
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

int RunScene(const RunArgs& a, Scene& scene) {
  SimulationOptions& opt = scene.simulation;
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
  // Default: all cores, except for small models, where a step (~0.15 us per node) is
  // shorter than what the threads' barriers cost: a 9-node cantilever took 74 s on 2 threads
  // beside another process, 1.6 s on 1.
  constexpr std::size_t kNodesPerExtraThread = 1000;
  const int threads = a.threads > 0
                          ? a.threads
                          : (scene.nodes.size() < kNodesPerExtraThread ? 1 : omp_get_max_threads());

  Simulation sim(scene, threads);
  const Model& model = sim.model();
  std::fprintf(stderr,
               "rubble: %zu nodes, %zu elements, %s, %d thread(s)\n"
               "rubble: dt = %.4g s (%s); stability estimate %.4g s (omega_max = %.4g rad/s, "
               "%s mode of %s)\n",
               model.NumNodes(), model.NumElements(), sim.integrator().Name(), threads, sim.dt(),
               opt.dt ? "from the scene" : "derived", sim.dt_estimate(), sim.stability().omega_max,
               ToString(sim.stability().mode),
               model.DescribeElement(sim.stability().element).c_str());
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

  RunStatic run;
  sim.FillRunStatic(run);
  std::unique_ptr<RunWriter> writer_ptr;
  try {
    writer_ptr = std::make_unique<RunWriter>(a.output, run);
  } catch (const WriteError& e) {
    std::fprintf(stderr, "rubble: error: %s\n", e.what());
    return 1;
  }
  RunWriter& writer = *writer_ptr;

  ProgressPrinter progress(a.quiet);
  RunControl control;
  control.t_end = opt.t_end;
  control.output_interval = opt.output_interval;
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

  const double node_steps =
      static_cast<double>(result.steps) * static_cast<double>(model.NumNodes());
  const double rate = result.wall_s > 0 ? node_steps / result.wall_s : 0.0;
  if (const auto& st = result.static_equilibrium) {
    std::fprintf(stderr,
                 "rubble: static equilibrium: %s after %d Newton iterations in %d load step(s), "
                 "residual %.3g x |F_ext|%s, %.3f s%s%s\n",
                 st->converged ? "converged" : "NOT converged", st->iterations, st->load_steps,
                 st->residual, st->used_lu ? " (SparseLU fallback)" : "", st->wall_s,
                 st->message.empty() ? "" : ": ", st->message.c_str());
  }
  if (sim.protocol().enabled) {
    std::fprintf(stderr,
                 "rubble: service load: %s (equilibrium %s at t = %.4g s); columns removed at "
                 "t = %.4g s; %zu elements failed; run ended by: %s\n",
                 ToString(result.service_status),
                 result.equilibrium_converged ? "reached" : "NOT reached", result.equilibrium_time,
                 result.removal_time, result.failed_elements, ToString(result.end_phase));
  } else if (model.plastic()) {
    std::fprintf(stderr, "rubble: %zu elements failed; run ended by: %s\n", result.failed_elements,
                 ToString(result.end_phase));
  }
  std::fprintf(stderr,
               "rubble: %s: %lld steps, %lld frames, %.3f s wall, %.3g node-steps/s -> %s\n",
               result.status.c_str(), static_cast<long long>(result.steps),
               static_cast<long long>(result.frames), result.wall_s, rate, a.output.c_str());
  if (!a.summary_json.empty()) {
    std::ofstream js(a.summary_json);
    if (!js) {
      std::fprintf(stderr, "rubble: error: --summary-json: value '%s': cannot write (%s)\n",
                   a.summary_json.c_str(), std::strerror(errno));
      return 1;
    }
    auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
    const nlohmann::ordered_json summary = {
        {"status", result.status},
        {"end_phase", ToString(result.end_phase)},
        {"service_status", ToString(result.service_status)},
        {"equilibrium_converged", result.equilibrium_converged},
        {"equilibrium_time", number(result.equilibrium_time)},
        {"removal_time", number(result.removal_time)},
        {"failed_elements", result.failed_elements},
        {"peak_kinetic_energy", number(result.peak_kinetic_energy)},
        {"exit_code", result.exit_code},
        {"scene", a.scene},
        {"output", a.output},
        {"integrator", sim.integrator().Name()},
        {"dt", number(sim.dt())},
        {"dt_estimate", number(sim.dt_estimate())},
        {"t_end", number(opt.t_end)},
        {"time", number(result.time)},
        {"steps", result.steps},
        {"frames", result.frames},
        {"nodes", model.NumNodes()},
        {"elements", model.NumElements()},
        {"threads", threads},
        {"wall_time_s", number(result.wall_s)},
        {"node_steps_per_s", number(rate)},
    };
    // Invalid UTF-8 in a path is replaced, not a reason to lose the summary.
    js << summary.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << '\n';
    if (!js.flush()) {
      std::fprintf(stderr, "rubble: error: --summary-json: value '%s': cannot write\n",
                   a.summary_json.c_str());
      return 1;
    }
  }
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
  sub->add_option("--summary-json", args->summary_json,
                  "Write a JSON summary (wall time, steps, rate, status)");
  sub->add_flag("-q,--quiet", args->quiet, "No progress display");
  sub->add_flag("--force", args->force,
                "Overwrite an existing run file and summary (never the scene, never a run "
                "file another run is writing)");
  sub->callback([args, t_end, dt, &exit_code] {
    args->t_end_given = t_end->count() > 0;
    args->dt_given = dt->count() > 0;
    exit_code = Run(*args);
  });
}

}  // namespace rubble::app
