// `rubble sweep SWEEP.toml -o DIR [--jobs N] [--boundary alpha_u_I,alpha_c_D]`: runs a grid of
// scene overrides (or bisects collapse boundaries), one `rubble run` per point, and writes
// DIR/table.csv, DIR/table.json (and DIR/boundaries.csv). Under `mpirun -n K` (when built with
// MPI) the chains are shared out over the ranks and rank 0 writes the same tables.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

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
#include "sweep.hpp"
#include "sweep_plots.hpp"
#ifdef RUBBLE_HAVE_MPI
#include <mpi.h>
#endif

namespace rubble::app {
namespace {

namespace fs = std::filesystem;
using sweep::Json;

struct SweepArgs {
  std::string file, dir, boundary;
  int jobs = 0;
  bool quiet = false, no_plots = false, dry_run = false;
};

bool UnderMpiLauncher() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

int Finish(const sweep::SweepSpec& spec, const SweepArgs& a, sweep::Outcome all) {
  const std::size_t rows = all.rows.size();
  sweep::WriteTables(spec, a.dir, all.rows, all.boundaries);
  if (!a.no_plots) sweep::WritePlots(spec, a.dir);
  if (!a.quiet) {
    std::fprintf(stderr, "sweep: %zu point(s)%s -> %s/table.csv%s\n", rows,
                 all.interrupted ? " (interrupted: run again to finish)" : "", a.dir.c_str(),
                 spec.boundary ? ", boundaries.csv" : "");
  }
  if (all.interrupted) return 1;
  for (const Json& r : all.rows) {
    if (r["exit_code"].is_number() && r["exit_code"].get<int>() == 2) return 1;
  }
  return 0;
}

int RunLocal(const sweep::SweepSpec& spec, const SweepArgs& a) {
  sweep::ValidatePoints(spec);
  if (a.dry_run) {
    for (const std::string& line : sweep::DescribePoints(spec)) std::printf("%s\n", line.c_str());
    return 0;
  }
  const int lock = sweep::LockDirectory(a.dir);
  sweep::CheckManifest(spec, a.dir);
  sweep::RunOptions opt;
  opt.dir = a.dir;
  opt.quiet = a.quiet;
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  opt.jobs = a.jobs > 0 ? a.jobs : std::max(1, cores / spec.threads);
  opt.live_tables = true;
  sweep::InstallStopSignals();
  sweep::Outcome out = sweep::RunChains(spec, opt);
  const int code = Finish(spec, a, std::move(out));
  close(lock);
  return code;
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
  opt.quiet = a.quiet;
  opt.jobs = a.jobs > 0 ? a.jobs : 1;
  opt.offset = static_cast<std::size_t>(rank);
  opt.stride = static_cast<std::size_t>(size);
  sweep::InstallStopSignals();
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
    const int c = Finish(spec, a, std::move(all));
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
                  "Runs at once (default: cores / threads per run; 1 per MPI rank)")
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
