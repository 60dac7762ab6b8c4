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

// Labels the nodes by connected component of the elements intact at `time`
// (failure_time[e] > time): label[n] in [0, count), standing[c] = 1 when component c holds a
// pinned or clamped node. `rubble render` passes rubble::analysis::FindComponents.
using FragmentFunction =
    std::function<void(const RunStatic& run, const std::vector<double>& failure_time, double time,
                       std::vector<int>& label, std::vector<std::uint8_t>& standing)>;

// A self-contained union-find implementation of FragmentFunction (same definition as
// rubble::analysis::FindComponents), used when none is given.
void LabelFragments(const RunStatic& run, const std::vector<double>& failure_time, double time,
                    std::vector<int>& label, std::vector<std::uint8_t>& standing);

struct RunRenderOptions {
  std::string input;       // run file (.h5)
  std::string out_dir;     // PNG frames frame_NNNNNN.png (run-file frame index); "" = none
  std::string movie;       // .mp4 or .gif; "" = none
  std::int64_t every = 1;  // every N-th frame (when `frames` is empty)
  std::vector<std::int64_t> frames;  // explicit frame indices, in this order
  int width = 1280, height = 720;
  ColorBy color = ColorBy::kFragment;
  CameraView camera = CameraView::kIso;
  double fps = 30;
  FragmentFunction fragments;                                           // empty = LabelFragments
  std::function<void(std::int64_t done, std::int64_t total)> progress;  // after each frame
};

struct RunRenderResult {
  std::int64_t frames = 0;    // frames rendered
  double seconds = 0;         // wall time, all included
  double render_seconds = 0;  // rendering + read-back only
};

// Throws rubble::InputError (one line) on bad input: missing or broken file, no frames, frame
// index out of range, --color damage/plastic without the dataset; std::runtime_error on
// rendering or ffmpeg failures.
RunRenderResult RenderRun(const RunRenderOptions& options);

// Parses a frame list such as "0,10,20-30,-1" (ranges inclusive, negative = from the end) for a
// run of `num_frames` frames. Throws InputError naming the bad item.
std::vector<std::int64_t> ParseFrameList(std::string_view list, std::int64_t num_frames);

}  // namespace rubble::render
