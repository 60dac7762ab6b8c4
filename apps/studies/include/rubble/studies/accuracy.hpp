// The accuracy study (docs/ACCURACY.md): reference problems of a study file run over a grid of
// method choices (integrator, dt, rotational inertia, mesh, ...); each choice's error against a
// closed form or against the spread of a reference ensemble, its cost (CPU seconds), the Pareto
// front and whether any choice beats the default on both. Each problem's runs are two sweeps
// (sweep.hpp), DIR/PROBLEM/choices and DIR/PROBLEM/reference, so a study resumes.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "rubble/studies/sweep.hpp"

namespace rubble::studies {

struct AccuracyOptions {
  std::string dir;             // the output directory (resumable)
  std::string rubble_exe;      // the `rubble` executable of the runs (RunOptions::rubble_exe)
  int jobs = 0;                // runs at once; 0: the cores
  bool quick = false;          // each problem's reduced grid ([problem] quick, full_only)
  PlotWriter plots;            // writes the charts DIR/PROBLEM_MEASURE.png; empty: none
  Progress progress;           // "study: PROBLEM: choices" and the sweeps' lines
  std::function<bool()> stop;  // as RunOptions::stop
};

struct AccuracyResult {
  std::string table;    // DIR/accuracy.csv: a row per problem, measure and choice
  std::string summary;  // DIR/summary.txt: a line per default (is it beaten on both?)
  int exit_status = 0;  // 1 when interrupted or a reference ensemble has too few runs
};

// Reads and checks the study file and every problem's points, as RunAccuracyStudy does before
// it runs anything (one-line InputError naming file, key and value); a line per problem:
// "NAME: N choice(s) x M measure(s), reference ensemble of K".
std::vector<std::string> DescribeAccuracyStudy(const std::string& file, bool quick);

// Runs the study of `file` into options.dir: the sweeps of every problem, then DIR/accuracy.csv,
// DIR/summary.txt and (with options.plots) a chart per problem and measure,
// DIR/PROBLEM_MEASURE.png (error against cost, the Pareto front and the default marked).
AccuracyResult RunAccuracyStudy(const std::string& file, const AccuracyOptions& options);

}  // namespace rubble::studies
