// `rubble sweep SWEEP.toml -o DIR [--jobs N] [--boundary alpha_u_I,alpha_c_D]`: runs a grid of
// scene overrides (or bisects collapse boundaries), one `rubble run` per point, and writes
// DIR/table.csv, DIR/table.json (and DIR/boundaries.csv). Under `mpirun -n K` (when built with
// MPI) the chains are shared out over the ranks and rank 0 writes the same tables. The sweep
// itself is the studies library's (rubble/studies/sweep.hpp); here are its arguments, the
// signals, the MPI ranks and the lines printed.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>

#include "commands.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/studies/plots.hpp"
#include "rubble/studies/sweep.hpp"
#ifdef RUBBLE_HAVE_RENDER
#include "rubble/render/plot.hpp"
#endif
#ifdef RUBBLE_HAVE_MPI
#include <mpi.h>
#endif

namespace rubble::app {

namespace fs = std::filesystem;
namespace sweep = rubble::studies;
using sweep::Json;

std::string SelfExe() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("/proc/self/exe") : p.string();
}

studies::PlotWriter FigureWriter(const char* who, bool quiet) {
#ifdef RUBBLE_HAVE_RENDER
  (void)who;
  (void)quiet;
  return [](const render::PlotSpec& spec, const std::string& path) {
    render::WritePlotPng(spec, path);
  };
#else
  if (!quiet) PrintProgress(std::string(who) + ": built without the renderer: no figures");
  return {};
#endif
}

void PrintProgress(const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); }

namespace {
extern "C" void OnStopSignal(int) { sweep::RequestStop(); }
}  // namespace

void InstallStopSignals() {
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: waitpid returns EINTR and the runs are told to stop
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

namespace {

struct SweepArgs {
  std::string file, dir, boundary;
  int jobs = 0;
  bool quiet = false, no_plots = false, dry_run = false;
};

bool UnderMpiLauncher() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

// The last line of a sweep: how many points, where the tables are.
void PrintDone(const sweep::SweepSpec& spec, const SweepArgs& a, const sweep::Outcome& all) {
  if (a.quiet) return;
  std::fprintf(stderr, "sweep: %zu point(s)%s -> %s/table.csv%s\n", all.rows.size(),
               all.interrupted ? " (interrupted: run again to finish)" : "", a.dir.c_str(),
               spec.boundary ? ", boundaries.csv" : "");
}

int RunLocal(const sweep::SweepSpec& spec, const SweepArgs& a) {
  if (a.dry_run) {
    sweep::ValidatePoints(spec);
    for (const std::string& line : sweep::DescribePoints(spec)) std::printf("%s\n", line.c_str());
    return 0;
  }
  sweep::SweepOptions opt;
  opt.dir = a.dir;
  opt.rubble_exe = SelfExe();
  opt.jobs = a.jobs;
  if (!a.no_plots) opt.plots = FigureWriter("sweep", a.quiet);
  if (!a.quiet) opt.progress = PrintProgress;
  InstallStopSignals();
  const sweep::Outcome out = sweep::RunSweep(spec, opt);
  PrintDone(spec, a, out);
  return sweep::ExitStatus(out);
}

#ifdef RUBBLE_HAVE_MPI
// Every rank runs the chains i with i % size == rank; rank 0 gathers the rows and writes the
// tables. Errors found before the runs (bad sweep, DIR in use) stop every rank.
int RunMpi(const sweep::SweepSpec& spec, const SweepArgs& a) {
  MPI_Init(nullptr, nullptr);
  int rank = 0, size = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &size);
  std::string error;
  int lock = -1;
  if (rank == 0) {
    try {
      sweep::ValidatePoints(spec);
      lock = sweep::LockDirectory(a.dir);
      sweep::CheckManifest(spec, a.dir);
    } catch (const std::exception& e) {
      error = e.what();
    }
  }
  int error_len = static_cast<int>(error.size());
  MPI_Bcast(&error_len, 1, MPI_INT, 0, MPI_COMM_WORLD);
  if (error_len > 0) {
    if (rank == 0) std::fprintf(stderr, "rubble: error: %s\n", error.c_str());
    MPI_Finalize();
    return 2;
  }
  sweep::RunOptions opt;
  opt.dir = a.dir;
  opt.rubble_exe = SelfExe();
  if (!a.quiet) opt.progress = PrintProgress;
  opt.jobs = a.jobs > 0 ? a.jobs : 1;
  // threads = "auto": the ranks on one machine share its cores.
  MPI_Comm node;
  int ranks_here = 1;
  if (MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank, MPI_INFO_NULL, &node) ==
      MPI_SUCCESS) {
    MPI_Comm_size(node, &ranks_here);
    MPI_Comm_free(&node);
  }
  opt.cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()) / ranks_here);
  opt.offset = static_cast<std::size_t>(rank);
  opt.stride = static_cast<std::size_t>(size);
  InstallStopSignals();
  int code = 0;
  sweep::Outcome mine;
  try {
    mine = sweep::RunChains(spec, opt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rubble: error: rank %d: %s\n", rank, e.what());
    mine.interrupted = true;
    code = 1;
  }
  Json part;
  part["rows"] = mine.rows;
  part["boundaries"] = mine.boundaries;
  part["interrupted"] = mine.interrupted;
  const std::string text = part.dump();
  int len = static_cast<int>(text.size());
  std::vector<int> lens(size), displs(size);
  MPI_Gather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::string all_text;
  if (rank == 0) {
    int total = 0;
    for (int r = 0; r < size; ++r) {
      displs[r] = total;
      total += lens[r];
    }
    all_text.resize(static_cast<std::size_t>(total));
  }
  MPI_Gatherv(text.data(), len, MPI_CHAR, all_text.data(), lens.data(), displs.data(), MPI_CHAR, 0,
              MPI_COMM_WORLD);
  if (rank == 0) {
    sweep::Outcome all;
    for (int r = 0; r < size; ++r) {
      const Json p = Json::parse(
          all_text.substr(static_cast<std::size_t>(displs[r]), static_cast<std::size_t>(lens[r])));
      for (const Json& row : p["rows"]) all.rows.push_back(row);
      for (const Json& b : p["boundaries"]) all.boundaries.push_back(b);
      all.interrupted = all.interrupted || p["interrupted"].get<bool>();
    }
    sweep::WriteTables(spec, a.dir, all.rows, all.boundaries);
    if (!a.no_plots) sweep::WritePlots(spec, a.dir, FigureWriter("sweep", a.quiet));
    PrintDone(spec, a, all);
    const int c = sweep::ExitStatus(all);
    code = code ? code : c;
    close(lock);
  }
  MPI_Bcast(&code, 1, MPI_INT, 0, MPI_COMM_WORLD);
  MPI_Finalize();
  return code;
}
#endif

int Sweep(const SweepArgs& a) {
  if (a.jobs < 0) throw InputError("--jobs: value '" + std::to_string(a.jobs) + "': must be >= 1");
  const sweep::SweepSpec spec = sweep::LoadSweep(a.file, a.boundary);
#ifdef RUBBLE_HAVE_MPI
  if (UnderMpiLauncher()) return RunMpi(spec, a);
#else
  if (UnderMpiLauncher()) {
    throw InputError(
        "mpirun: this rubble was built without MPI (install libopenmpi-dev and rebuild); run "
        "`rubble sweep` without mpirun for local jobs");
  }
#endif
  return RunLocal(spec, a);
}

}  // namespace

void AddSweepCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<SweepArgs>();
  CLI::App* sub = app.add_subcommand(
      "sweep",
      "Run a scene over a grid of settings, or bisect collapse boundaries (docs/sweeps.md)");
  sub->add_option("sweep", args->file, "Sweep file (TOML)")->required()->check(CLI::ExistingFile);
  sub->add_option("-o,--output", args->dir, "Output directory (resumable)")->required();
  sub->add_option("--jobs", args->jobs,
                  "Runs at once (default: the cores, or cores / threads per run; 1 per MPI rank)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--boundary", args->boundary,
                  "Bisect for " + sweep::BoundaryKindNames(" and/or ") +
                      " (comma-separated) at every grid point");
  sub->add_flag("--no-plots", args->no_plots, "No PNG figures");
  sub->add_flag("--dry-run", args->dry_run,
                "Check every point's scene and list the points known before running; run nothing");
  sub->add_flag("-q,--quiet", args->quiet, "No progress lines");
  sub->callback([args, &exit_code] { exit_code = Sweep(*args); });
}

}  // namespace rubble::app
