// rubble: progressive-collapse simulation of RC frames (see README.md).
#include <malloc.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <new>
#include <string>

#include "commands.hpp"
#include "rubble/engine/run_file.hpp"

namespace {

// OpenMP threads that wait at a barrier spin for a long while by default (libgomp: 300,000
// iterations). On a machine where another process holds a core, the spinning thread takes
// the core its partner needs, and `--threads 2` ran 14x slower than `--threads 1`
// (docs/PERFORMANCE.md, "Shared machines"). A short spin keeps the quiet-machine speed and
// sleeps when contended. libgomp reads its settings once, when it is loaded, before main:
// so when the user set none, set them and start the program again (once; the variables
// are then set).
constexpr const char* kSpinCount = "1000";  // measured: docs/PERFORMANCE.md, "Shared machines"

void UseShortOpenMPSpin(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") || std::getenv("GOMP_SPINCOUNT")) return;
  if (setenv("GOMP_SPINCOUNT", kSpinCount, 0) != 0) return;
  execv("/proc/self/exe", argv);
  // exec failed (no /proc): carry on with the long spin.
}

// glibc gives freed memory back to the kernel as soon as 128 kB lie free at the top of the heap,
// and serves blocks above a (dynamic) threshold by mmap / munmap. HDF5 allocates and frees its
// chunk, filter and metadata buffers at every frame, so each frame paid for brk / munmap and
// their TLB shoot-downs (costly in a virtual machine): a cantilever writing 1,001 frames spent
// 13.8 s, 1.7 s of them user time (docs/performance/scale.md, "Output"). Keeping up to 256 MB free
// at the top and mmapping only blocks above 32 MB took it to 3.0 s. Set before anything allocates.
void KeepFreedMemory() {
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
}

}  // namespace

int main(int argc, char** argv) {
  UseShortOpenMPSpin(argv);
  KeepFreedMemory();
  CLI::App app{"rubble: DEM simulation of progressive collapse in RC frames"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("rubble ") + RUBBLE_APP_VERSION);
  int exit_code = 0;
  rubble::app::AddRunCommand(app, exit_code);
  rubble::app::AddInfoCommand(app, exit_code);
  rubble::app::AddAnalyzeCommand(app, exit_code);
#ifdef RUBBLE_HAVE_RENDER
  rubble::app::AddRenderCommand(app, exit_code);
#endif
  rubble::app::AddSweepCommand(app, exit_code);
  rubble::app::AddStudyCommand(app, exit_code);
  // Usage errors on one line, naming the option and the value (CLI11's default adds a second
  // line, "Run with --help for more information.").
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    std::string what = e.what();
    for (char& c : what) {
      if (c == '\n' || c == '\r') c = ' ';
    }
    return "rubble: error: " + what + " (see --help)\n";
  });
  // An unknown subcommand or option before it: CLI11 says only "A subcommand is required".
  if (argc > 1 && argv[1][0] == '-') {
    const std::string first = argv[1];
    if (first != "-h" && first != "--help" && first != "--version") {
      std::fprintf(stderr,
                   "rubble: error: unknown option '%s' (options go after the subcommand; see "
                   "--help)\n",
                   argv[1]);
      return 2;
    }
  } else if (argc > 1) {
    std::string names;
    bool known = false;
    for (const CLI::App* sub : app.get_subcommands({})) {
      known = known || sub->get_name() == argv[1];
      names += (names.empty() ? "" : ", ") + sub->get_name();
    }
    if (!known) {
      std::fprintf(stderr, "rubble: error: unknown subcommand '%s' (one of %s; see --help)\n",
                   argv[1], names.c_str());
      return 2;
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // bad usage is exit code 2
  } catch (const rubble::WriteError& e) {
    std::fprintf(stderr, "rubble: error: %s\n", e.what());
    return 1;  // a run file that could not be written: the run failed
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "rubble: error: out of memory (std::bad_alloc)\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rubble: error: %s\n", e.what());
    return 2;
  }
  return exit_code;
}
