// Subcommands of the `rubble` tool. Each Add*Command registers its subcommand on `app`; when
// the subcommand runs, its callback stores the process exit code in `exit_code`
// (0 done, 1 run failed, 2 bad usage or input).
#pragma once

#include <CLI/CLI.hpp>

namespace rubble::app {

void AddRunCommand(CLI::App& app, int& exit_code);
void AddInfoCommand(CLI::App& app, int& exit_code);
void AddAnalyzeCommand(CLI::App& app, int& exit_code);
void AddSweepCommand(CLI::App& app, int& exit_code);
void AddStudyCommand(CLI::App& app, int& exit_code);
#ifdef RUBBLE_HAVE_RENDER
void AddRenderCommand(CLI::App& app, int& exit_code);
#endif

}  // namespace rubble::app
