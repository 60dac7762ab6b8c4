// `rubble render OUT.h5 --out DIR [...]`: headless frames and movies of a run (docs/rendering.md).
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.hpp"
#include "outputs.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/render/collapse_renderer.hpp"
#include "rubble/render/movie.hpp"
#include "rubble/render/run_render.hpp"

namespace rubble::app {

namespace {

struct RenderArgs {
  std::string file, out, frames, size = "1280x720", color = "fragment", camera = "iso",
                                 members = "solid", movie;
  std::int64_t every = 1;
  double fps = 30;
  bool quiet = false, ambient_occlusion = false;
};

void ParseSize(const std::string& s, int& w, int& h) {
  char x = 0;
  char rest = 0;
  if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || (x != 'x' && x != 'X') ||
      w < 16 || h < 16 || w > 8192 || h > 8192) {
    throw InputError("--size '" + s + "': expected WxH with 16 <= W, H <= 8192 (e.g. 1280x720)");
  }
}

void Run(const RenderArgs& a) {
  // The outputs before the run file is read and the renderer starts.
  if (!a.out.empty()) CheckOutputDirectory(a.out, "--out");
  if (!a.movie.empty()) {
    try {
      render::MovieWriter::FormatFor(a.movie);
    } catch (const std::runtime_error&) {
      throw InputError("--movie: value '" + a.movie +
                       "': unknown format (use a .mp4 or .gif file name)");
    }
    CheckOutputFile(a.movie, "--movie", /*force=*/true, a.file, "run");
  }
  render::RunRenderOptions opt;
  opt.input = a.file;
  opt.out_dir = a.out;
  opt.movie = a.movie;
  opt.every = a.every;
  opt.fps = a.fps;
  ParseSize(a.size, opt.width, opt.height);
  const auto color = render::ParseColorBy(a.color);
  const auto camera = render::ParseCameraView(a.camera);
  if (!color) throw InputError("--color '" + a.color + "': unknown scheme");
  if (!camera) throw InputError("--camera '" + a.camera + "': unknown camera");
  const auto members = render::ParseMemberStyle(a.members);
  if (!members) throw InputError("--members '" + a.members + "': expected solid or line");
  opt.color = *color;
  opt.camera = *camera;
  opt.members = *members;
  opt.ambient_occlusion = a.ambient_occlusion;
  if (!a.frames.empty()) {
    // The frame count is needed to resolve negative indices and to check ranges.
    const RunReader probe(a.file);
    if (probe.NumFrames() == 0) throw InputError(a.file + ": the run file has no frames");
    opt.frames = render::ParseFrameList(a.frames, probe.NumFrames());
  }
  const bool tty = !a.quiet && isatty(STDERR_FILENO) != 0;
  if (tty) {
    opt.progress = [](std::int64_t done, std::int64_t total) {
      std::fprintf(stderr, "\rrendering frame %lld/%lld", static_cast<long long>(done),
                   static_cast<long long>(total));
      if (done == total) std::fputc('\n', stderr);
    };
  }
  const render::RunRenderResult r = render::RenderRun(opt);
  if (!a.quiet) {
    std::printf(
        "rendered %lld frames (%dx%d, --color %s, --camera %s, --members %s) in %.1f s (%.0f "
        "ms/frame "
        "rendering)",
        static_cast<long long>(r.frames), opt.width, opt.height, a.color.c_str(), a.camera.c_str(),
        a.members.c_str(), r.seconds, r.frames > 0 ? 1e3 * r.render_seconds / r.frames : 0.0);
    if (!opt.out_dir.empty()) std::printf(" -> %s/frame_*.png", opt.out_dir.c_str());
    if (!opt.movie.empty()) std::printf(" -> %s", opt.movie.c_str());
    std::printf("\n");
  }
}

}  // namespace

void AddRenderCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render", "Render frames of a run file headless (OSMesa) to PNG files and/or a movie");
  cmd->add_option("file", args->file, "run file written by `rubble run` (HDF5)")->required();
  cmd->add_option("--out,-o", args->out,
                  "directory for PNG frames frame_NNNNNN.png (NNNNNN = "
                  "frame index in the run file); needed unless --movie");
  auto* every = cmd->add_option("--every", args->every, "render every N-th frame (default 1)")
                    ->check(CLI::PositiveNumber);
  cmd->add_option("--frames", args->frames,
                  "frames to render, e.g. 0,10,20-30,-1 (ranges inclusive, negative from the end)")
      ->excludes(every);
  cmd->add_option("--size", args->size, "image size WxH (default 1280x720)");
  cmd->add_option("--color", args->color, "colour scheme (default fragment)")
      ->check(CLI::IsMember({"fragment", "damage", "velocity", "member", "plastic", "cause"}));
  cmd->add_option("--camera", args->camera,
                  "camera (default iso, framing the whole run; orbit turns once over the frames; "
                  "follow frames each frame's debris)")
      ->check(CLI::IsMember({"iso", "front", "side", "top", "orbit", "follow"}));
  cmd->add_option("--members", args->members,
                  "members as solids of their section (default) or as lines")
      ->check(CLI::IsMember({"solid", "line"}));
  cmd->add_option("--movie", args->movie,
                  "also write a movie: FILE.mp4 (H.264) or FILE.gif (ffmpeg)");
  cmd->add_option("--fps", args->fps, "movie frame rate (default 30)")
      ->check(CLI::Range(0.1, 240.0));
  cmd->add_flag("--ambient-occlusion", args->ambient_occlusion,
                "screen-space ambient occlusion (slower: about 3x a frame)");
  cmd->add_flag("--quiet,-q", args->quiet, "print nothing but errors");
  cmd->callback([args, &exit_code] {
    try {
      Run(*args);
      exit_code = 0;
    } catch (const InputError& e) {
      std::fprintf(stderr, "rubble: error: %s\n", e.what());
      exit_code = 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "rubble: error: render: %s\n", e.what());
      exit_code = 1;
    }
  });
}

}  // namespace rubble::app
