// Subcommands of the `rubble` tool. Each Add*Command registers its subcommand on `app`; when
// the subcommand runs, its callback stores the process exit code in `exit_code`
// (0 done, 1 run failed, 2 bad usage or input).
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "rubble/studies/sweep.hpp"

namespace rubble::app {

void AddRunCommand(CLI::App& app, int& exit_code);
void AddInfoCommand(CLI::App& app, int& exit_code);
void AddAnalyzeCommand(CLI::App& app, int& exit_code);
void AddSweepCommand(CLI::App& app, int& exit_code);
void AddStudyCommand(CLI::App& app, int& exit_code);
#ifdef RUBBLE_HAVE_RENDER
void AddRenderCommand(CLI::App& app, int& exit_code);
#endif

// For `rubble sweep` and `rubble study` (cmd_sweep.cpp): this executable's path
// (/proc/self/exe), which their points run as `rubble run`; a progress line to stderr; SIGINT
// and SIGTERM stop the sweep (rubble::studies::RequestStop: the runs are sent SIGTERM and left
// unfinished).
std::string SelfExe();
void PrintProgress(const std::string& line);
void InstallStopSignals();
// The figures' writer of a sweep or study: the renderer's render::WritePlotPng; without the
// renderer none, after the line "WHO: built without the renderer: no figures" (unless quiet).
studies::PlotWriter FigureWriter(const char* who, bool quiet);

}  // namespace rubble::app
