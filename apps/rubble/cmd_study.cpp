// `rubble study accuracy STUDY.toml -o DIR [--quick] [--jobs N]`: the accuracy study of the
// studies library (rubble/studies/accuracy.hpp, docs/ACCURACY.md); here are its arguments, the
// signals and the lines printed.
#include <cstdio>
#include <memory>
#include <string>

#include "commands.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/studies/accuracy.hpp"

namespace rubble::app {
namespace {

struct StudyArgs {
  std::string kind, file, dir;
  int jobs = 0;
  bool quick = false, quiet = false, dry_run = false;
};

int Study(const StudyArgs& a) {
  if (a.kind != "accuracy")
    throw InputError("study: value '" + a.kind + "': unknown study (expected accuracy)");
  if (a.dry_run) {
    for (const std::string& line : studies::DescribeAccuracyStudy(a.file, a.quick))
      std::printf("%s\n", line.c_str());
    return 0;
  }
  studies::AccuracyOptions opt;
  opt.dir = a.dir;
  opt.rubble_exe = SelfExe();
  opt.jobs = a.jobs;
  opt.quick = a.quick;
  opt.plots = FigureWriter("study", a.quiet);
  if (!a.quiet) opt.progress = PrintProgress;
  InstallStopSignals();
  const studies::AccuracyResult r = studies::RunAccuracyStudy(a.file, opt);
  if (!a.quiet) std::fprintf(stderr, "%sstudy: -> %s\n", r.summary.c_str(), r.table.c_str());
  return r.exit_status;
}

}  // namespace

void AddStudyCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<StudyArgs>();
  CLI::App* sub = app.add_subcommand(
      "study", "Speed against accuracy: reference problems over method choices (docs/ACCURACY.md)");
  sub->add_option("kind", args->kind, "Which study: accuracy")->required();
  sub->add_option("study", args->file, "Study file (TOML; e.g. examples/study-accuracy.toml)")
      ->required();
  sub->add_option("-o,--output", args->dir, "Output directory (resumable)")->required();
  sub->add_option("--jobs", args->jobs, "Runs at once (default: cores)")
      ->check(CLI::PositiveNumber);
  sub->add_flag("--quick", args->quick, "The reduced grid of each problem (minutes)");
  sub->add_flag("-q,--quiet", args->quiet, "No progress lines");
  sub->add_flag("--dry-run", args->dry_run, "Check the study's scenes and list it; run nothing");
  sub->callback([args, &exit_code] { exit_code = Study(*args); });
}

}  // namespace rubble::app
