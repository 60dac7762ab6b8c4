// `rubble render`: frames of a run file to PNG files and/or a movie, streamed one frame at a
// time (memory does not depend on the number of frames). See docs/rendering.md.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "rubble/engine/run_file.hpp"
#include "rubble/render/collapse_renderer.hpp"

namespace rubble::render {

struct RunRenderOptions {
  std::string input;       // run file (.h5)
  std::string out_dir;     // PNG frames frame_NNNNNN.png (run-file frame index); "" = none
  std::string movie;       // .mp4 or .gif; "" = none
  std::int64_t every = 1;  // every N-th frame (when `frames` is empty)
  std::vector<std::int64_t> frames;  // explicit frame indices, in this order
  int width = 1280, height = 720;
  ColorBy color = ColorBy::kFragment;
  CameraView camera = CameraView::kIso;
  MemberStyle members = MemberStyle::kSolid;
  bool ambient_occlusion = false;  // CollapseStyle::ambient_occlusion
  double fps = 30;
  std::function<void(std::int64_t done, std::int64_t total)> progress;  // after each frame
};

// What one rendered frame shows.
struct RenderedFrame {
  std::int64_t index = 0;  // frame index in the run file
  double time = 0;         // [s]
  // ColorBy::kFragment: the fragments rubble::analysis::FindFrameFragments finds (the count
  // `rubble analyze --frame index` reports) and those the renderer drew and counted.
  int fragments = 0, drawn_fragments = 0;
  std::vector<LegendEntry> legend;  // the swatches drawn
};

struct RunRenderResult {
  std::int64_t frames = 0;              // frames rendered
  std::vector<RenderedFrame> rendered;  // one per frame rendered, in order
  double seconds = 0;                   // wall time, all included
  double render_seconds = 0;            // rendering + read-back only
};

// The static part of the renderer's model from a run file's static data: positions, radii,
// connectivity, member kinds and, for a generated frame, the element sections of its
// FrameGeometry (columns h_c x b_c, beams h_b deep and b_b wide, slab strips h_s thick).
CollapseModel MakeCollapseModel(const RunStatic& run);

// Throws rubble::InputError (one line) on bad input: missing or broken file, no frames, frame
// index out of range, --color damage/plastic without the dataset; std::runtime_error on
// rendering or ffmpeg failures.
RunRenderResult RenderRun(const RunRenderOptions& options);

// Parses a frame list such as "0,10,20-30,-1" (ranges inclusive, negative = from the end) for a
// run of `num_frames` frames. Throws InputError naming the bad item.
std::vector<std::int64_t> ParseFrameList(std::string_view list, std::int64_t num_frames);

}  // namespace rubble::render
