// rubble: progressive-collapse simulation of RC frames (see README.md).
#include <cstdio>
#include <exception>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"rubble: DEM simulation of progressive collapse in RC frames"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("rubble ") + RUBBLE_APP_VERSION);
  int exit_code = 0;
  rubble::app::AddRunCommand(app, exit_code);
#ifdef RUBBLE_HAVE_INFO
  rubble::app::AddInfoCommand(app, exit_code);
#endif
#ifdef RUBBLE_HAVE_ANALYZE
  rubble::app::AddAnalyzeCommand(app, exit_code);
#endif
#ifdef RUBBLE_HAVE_RENDER
  rubble::app::AddRenderCommand(app, exit_code);
#endif
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;  // bad usage is exit code 2
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rubble: error: %s\n", e.what());
    return 2;
  }
  return exit_code;
}
