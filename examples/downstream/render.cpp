// Renders frames of a run file to PNG files with rubble::render (rubble/render/run_render.hpp),
// what `rubble render RUN.h5 --out DIR --frames LIST` does: an executable linked with
// rubble_link_render() (CMakeLists.txt), which headless VTK over OSMesa needs.
#include <cstdio>
#include <exception>
#include <string>

#include "rubble/render/run_render.hpp"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s RUN.h5 OUT_DIR FRAME\n", argv[0]);
    return 2;
  }
  try {
    rubble::render::RunRenderOptions options;
    options.input = argv[1];
    options.out_dir = argv[2];
    options.frames = {std::stoll(argv[3])};
    options.width = 320;
    options.height = 180;
    const rubble::render::RunRenderResult r = rubble::render::RenderRun(options);
    for (const rubble::render::RenderedFrame& f : r.rendered) {
      std::printf("frame %lld time %.6g fragments %d drawn %d\n", static_cast<long long>(f.index),
                  f.time, f.fragments, f.drawn_fragments);
    }
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "downstream_render: %s\n", ex.what());
    return 2;
  }
  return 0;
}
