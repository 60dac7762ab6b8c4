// RenderRun: run file -> PNG frames and/or movie (see run_render.hpp).
#include "rubble/render/run_render.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>

#include "rubble/analysis/report.hpp"
#include "rubble/analysis/run_data.hpp"
#include "rubble/engine/frame.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/render/movie.hpp"

namespace rubble::render {

namespace {

// Largest finite value of /elements/plastic over all frames (0 when there is none), as the
// renderer's floats.
float MaxPlastic(const RunReader& reader) {
  float max_value = 0;
  std::vector<double> row;
  for (std::int64_t k = 0; k < reader.NumFrames(); ++k) {
    reader.ReadPlastic(k, row);
    for (double v : row) {
      const auto f = static_cast<float>(v);
      if (std::isfinite(f)) max_value = std::max(max_value, f);
    }
  }
  return max_value;
}

std::string FrameFileName(std::int64_t k) {
  char name[64];
  std::snprintf(name, sizeof name, "frame_%06lld.png", static_cast<long long>(k));
  return name;
}

}  // namespace

std::vector<std::int64_t> ParseFrameList(std::string_view list, std::int64_t num_frames) {
  std::vector<std::int64_t> out;
  auto bad = [&](std::string_view item, const std::string& why) {
    return InputError("--frames: '" + std::string(item) + "': " + why);
  };
  auto parse_index = [&](std::string_view item, std::string_view s) {
    if (s.empty()) throw bad(item, "empty index");
    std::size_t i = 0;
    bool neg = false;
    if (s[0] == '-') {
      neg = true;
      i = 1;
    }
    if (i >= s.size()) throw bad(item, "not an integer");
    std::int64_t v = 0;
    for (; i < s.size(); ++i) {
      if (s[i] < '0' || s[i] > '9') throw bad(item, "not an integer");
      v = v * 10 + (s[i] - '0');
      if (v > (std::int64_t{1} << 40)) throw bad(item, "too large");
    }
    if (neg) v = num_frames - v;
    if (v < 0 || v >= num_frames) {
      throw bad(item, "out of range, the run has " + std::to_string(num_frames) + " frames (0.." +
                          std::to_string(num_frames - 1) + ")");
    }
    return v;
  };
  std::size_t pos = 0;
  while (pos <= list.size()) {
    std::size_t comma = list.find(',', pos);
    if (comma == std::string_view::npos) comma = list.size();
    std::string_view item = list.substr(pos, comma - pos);
    while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
    while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
    if (item.empty()) throw bad(item, "empty item");
    // A range a-b: a '-' that is not the leading sign of the first number.
    const std::size_t dash = item.find('-', 1);
    if (dash != std::string_view::npos) {
      const std::int64_t a = parse_index(item, item.substr(0, dash));
      const std::int64_t b = parse_index(item, item.substr(dash + 1));
      if (b < a) throw bad(item, "empty range");
      for (std::int64_t k = a; k <= b; ++k) out.push_back(k);
    } else {
      out.push_back(parse_index(item, item));
    }
    pos = comma + 1;
  }
  return out;
}

CollapseModel MakeCollapseModel(const RunStatic& run) {
  CollapseModel model;
  model.initial_position = run.initial_position;
  model.radius = run.radius;
  model.connectivity = run.connectivity;
  model.node_kind = run.node_kind;
  model.element_kind = run.element_kind;
  const std::size_t ne = run.connectivity.size() / 2;
  // Sections of a generated frame (docs/scene-format.md): columns h_c x b_c, beams h_b deep and
  // b_b wide, slab strips h_s thick and a quarter of their length wide (intact slab cells are
  // drawn as panels instead). Explicit scenes: from the node radii.
  if (run.has_frame && run.element_kind.size() == ne) {
    const FrameGeometry g = ComputeFrameGeometry(run.frame);
    model.element_depth.resize(ne);
    model.element_width.resize(ne);
    for (std::size_t e = 0; e < ne; ++e) {
      double d = 0, w = 0;
      switch (static_cast<MemberKind>(run.element_kind[e])) {
        case MemberKind::kColumn:
          d = g.h_c;
          w = g.b_c;
          break;
        case MemberKind::kBeam:
          d = g.h_b;
          w = g.b_b;
          break;
        case MemberKind::kSlab:
          d = g.h_s;
          w = std::max(g.h_s, 0.25 * g.L_s);
          break;
        default:
          d = w = 2 * std::min(run.radius[run.connectivity[2 * e]],
                               run.radius[run.connectivity[2 * e + 1]]);
      }
      model.element_depth[e] = static_cast<float>(d);
      model.element_width[e] = static_cast<float>(w);
    }
  }

  return model;
}

namespace {

// The options that need no run file: something to write, a valid step and movie format.
void CheckOptions(const RunRenderOptions& opt) {
  if (opt.out_dir.empty() && opt.movie.empty()) {
    throw InputError("render: nothing to write (give --out DIR and/or --movie FILE)");
  }
  if (opt.every < 1) throw InputError("--every must be >= 1");
  if (!opt.movie.empty()) {
    try {
      MovieWriter::FormatFor(opt.movie);
    } catch (const std::runtime_error& e) {
      throw InputError(e.what());
    }
    if (MovieWriter::FormatFor(opt.movie) == MovieFormat::kMp4 &&
        (opt.width % 2 != 0 || opt.height % 2 != 0)) {
      throw InputError("--movie " + opt.movie + ": MP4 needs an even --size, got " +
                       std::to_string(opt.width) + "x" + std::to_string(opt.height));
    }
  }
}

// The frames to draw: --frames, or every --every-th frame.
std::vector<std::int64_t> SelectFrames(const RunRenderOptions& opt, std::int64_t num_frames) {
  std::vector<std::int64_t> selection = opt.frames;
  for (std::int64_t k : selection) {
    if (k < 0 || k >= num_frames) {
      throw InputError("--frames: frame " + std::to_string(k) + " out of range, the run has " +
                       std::to_string(num_frames) + " frames");
    }
  }
  if (selection.empty()) {
    for (std::int64_t k = 0; k < num_frames; k += opt.every) selection.push_back(k);
  }
  return selection;
}

// The datasets the colouring needs are in the run file.
void CheckColorData(const RunRenderOptions& opt, const RunReader& reader, const RunStatic& run) {
  if (opt.color == ColorBy::kDamage && !reader.HasDamage()) {
    throw InputError(opt.input +
                     ": --color damage needs the dataset /elements/damage, which this "
                     "run file does not have");
  }
  if (opt.color == ColorBy::kPlastic && !reader.HasPlastic()) {
    throw InputError(opt.input +
                     ": --color plastic needs the dataset /elements/plastic, which "
                     "this run file does not have");
  }
  if (opt.color == ColorBy::kCause && !reader.HasFailureCause()) {
    throw InputError(opt.input +
                     ": --color cause needs the dataset /elements/failure_cause (plastic law), "
                     "which this run file does not have");
  }
  if (opt.color == ColorBy::kMember && run.node_kind.empty()) {
    throw InputError(opt.input +
                     ": --color member needs a generated frame (no member kinds in "
                     "this run file)");
  }
}

// The elements the protocol removed (drawn as gaps), or empty when none was.
std::vector<std::uint8_t> RemovedElements(RunReader& reader, const RunStatic& run, Frame& frame) {
  const std::size_t ne = run.connectivity.size() / 2;
  std::vector<std::uint8_t> removed;
  if (reader.HasFailureCause()) {
    const auto cause = reader.ReadFailureCause();
    removed.assign(ne, 0);
    for (std::size_t e = 0; e < ne && e < cause.size(); ++e) {
      removed[e] = cause[e] == static_cast<std::int8_t>(FailureCause::kRemoved) ? 1 : 0;
    }
  } else {
    // Without /elements/failure_cause (elastic law): the elements that failed at or before the
    // protocol's removal time (root attribute removal_time, else t = 0) are the removed ones;
    // the elastic law breaks nothing by itself.
    double removal_time = 0.0;
    if (const auto t = reader.NumberAttribute("removal_time"); t && std::isfinite(*t)) {
      removal_time = *t;
    }
    reader.ReadFrame(0, frame);
    removed.assign(ne, 0);
    const double eps = 1e-12 * std::max(1.0, std::abs(removal_time));
    for (std::size_t e = 0; e < ne; ++e) {
      removed[e] = frame.failure_time[e] <= removal_time + eps ? 1 : 0;
    }
  }
  if (std::none_of(removed.begin(), removed.end(), [](auto r) { return r != 0; })) {
    removed.clear();
  }
  return removed;
}

// The whole run in view: the bounding box of every frame's spheres (and the initial ones).
std::optional<std::array<double, 6>> RunBounds(RunReader& reader, const RunStatic& run) {
  const std::int64_t num_frames = reader.NumFrames();
  std::array<double, 6> box = {kInf, -kInf, kInf, -kInf, kInf, -kInf};
  auto add = [&](const std::vector<Vec3>& position) {
    for (std::size_t i = 0; i < position.size(); ++i) {
      const Vec3& p = position[i];
      if (!p.allFinite()) continue;
      for (int k = 0; k < 3; ++k) {
        box[2 * k] = std::min(box[2 * k], p[k] - run.radius[i]);
        box[2 * k + 1] = std::max(box[2 * k + 1], p[k] + run.radius[i]);
      }
    }
  };
  add(run.initial_position);
  std::vector<Vec3> p;
  for (std::int64_t k = 0; k < num_frames; ++k) {
    reader.ReadPositions(k, p);
    add(p);
  }
  if (box[0] <= box[1]) return box;
  return std::nullopt;
}

// The style of the whole movie; the velocity and plastic colour scales are fixed for it.
CollapseStyle StyleFor(const RunRenderOptions& opt, const RunReader& reader, const RunStatic& run) {
  CollapseStyle style;
  style.width = opt.width;
  style.height = opt.height;
  style.color = opt.color;
  style.camera = opt.camera;
  style.members = opt.members;
  style.ambient_occlusion = opt.ambient_occlusion;
  if (opt.color == ColorBy::kVelocity) {
    // Free-fall speed from the top of the structure: a fixed scale for the whole movie.
    double zmin = kInf, zmax = -kInf;
    for (const Vec3& p : run.initial_position) {
      zmin = std::min(zmin, p.z());
      zmax = std::max(zmax, p.z());
    }
    const double h =
        run.initial_position.empty() ? 1.0 : std::max(zmax - std::min(zmin, 0.0), 0.05);
    style.value_max = std::sqrt(2 * 9.81 * h);
  } else if (opt.color == ColorBy::kPlastic) {
    const float m = MaxPlastic(reader);
    style.value_max = m > 0 ? m : 1.0;
  }
  return style;
}

// The fragments of each frame as `rubble analyze` finds them (same function, same defaults),
// in buffers that the frame's spans point into.
class FragmentColouring {
 public:
  FragmentColouring(const RunStatic& run, const analysis::RunExtras& extras) : run_(run) {
    failures_.cause = extras.failure_cause;
    failures_.removal_time = extras.removal_time;
  }
  // Labels the frame's nodes by fragment into cf (and its caption); returns the fragment count.
  int Fill(const Frame& frame, CollapseFrame& cf) {
    failures_.failure_time = frame.failure_time;
    const analysis::FrameFragments found =
        analysis::FindFrameFragments(run_, frame, failures_, options_, exclude_removed_);
    const analysis::Components& c = found.components;
    label_ = c.label;
    for (std::size_t n = 0; n < label_.size() && !found.excluded.empty(); ++n) {
      if (found.excluded[n]) label_[n] = -1;
    }
    standing_.assign(static_cast<std::size_t>(c.count), 0);
    for (int sc : c.standing) standing_[static_cast<std::size_t>(sc)] = 1;
    component_mass_.assign(static_cast<std::size_t>(c.count), 0.0);
    for (const analysis::Fragment& fr : found.fragments.fragments) {
      component_mass_[static_cast<std::size_t>(fr.component)] = fr.mass;
    }
    cf.fragment = label_;
    cf.standing = standing_;
    cf.component_mass = component_mass_;
    const int count = static_cast<int>(found.fragments.fragments.size());
    cf.caption = std::to_string(count) + (count == 1 ? " fragment" : " fragments");
    return count;
  }

 private:
  const RunStatic& run_;
  analysis::FailureData failures_;
  const analysis::FragmentOptions options_ = analysis::AnalyzeOptions{}.fragments;
  const bool exclude_removed_ = analysis::AnalyzeOptions{}.exclude_removed_nodes;
  std::vector<int> label_;
  std::vector<std::uint8_t> standing_;
  std::vector<double> component_mass_;
};

}  // namespace

RunRenderResult RenderRun(const RunRenderOptions& opt) {
  const auto t_start = std::chrono::steady_clock::now();
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(opt.input, ec)) throw InputError(opt.input + ": no such file");
  if (fs::is_directory(opt.input, ec)) throw InputError(opt.input + ": is a directory");
  CheckOptions(opt);

  RunReader reader(opt.input);  // one-line InputError for missing, non-HDF5 or broken files
  const RunStatic& run = reader.Static();
  const std::int64_t num_frames = reader.NumFrames();
  if (num_frames == 0) throw InputError(opt.input + ": the run file has no frames");
  const std::vector<std::int64_t> selection = SelectFrames(opt, num_frames);
  CheckColorData(opt, reader, run);

  // Static model
  CollapseModel model = MakeCollapseModel(run);
  Frame frame;
  model.removed = RemovedElements(reader, run, frame);
  if (opt.color == ColorBy::kCause) model.element_cause = reader.ReadFailureCause();
  if (opt.camera != CameraView::kFollow) model.view_bounds = RunBounds(reader, run);
  FragmentColouring fragments(run, analysis::ReadRunExtras(reader));
  CollapseRenderer renderer(std::move(model), StyleFor(opt, reader, run));

  if (!opt.out_dir.empty()) {
    fs::create_directories(opt.out_dir, ec);
    if (!fs::is_directory(opt.out_dir)) {
      throw InputError("--out " + opt.out_dir + ": cannot create the directory" +
                       (ec ? ": " + ec.message() : std::string()));
    }
  }
  std::unique_ptr<MovieWriter> movie;
  if (!opt.movie.empty()) {
    movie = std::make_unique<MovieWriter>(opt.movie, opt.width, opt.height, opt.fps);
  }

  int fragment_count = 0;
  std::vector<float> values;
  Image image;
  RunRenderResult result;
  const auto total = static_cast<std::int64_t>(selection.size());
  for (std::int64_t i = 0; i < total; ++i) {
    const std::int64_t k = selection[i];
    reader.ReadFrame(k, frame);
    CollapseFrame cf;
    cf.time = frame.time;
    cf.position = frame.position;
    cf.failure_time = frame.failure_time;
    cf.velocity = frame.velocity;
    if (opt.color == ColorBy::kFragment) {
      fragment_count = fragments.Fill(frame, cf);
    } else if (opt.color == ColorBy::kDamage) {
      values.assign(frame.damage.begin(), frame.damage.end());
      cf.element_value = values;
    } else if (opt.color == ColorBy::kPlastic) {
      values.assign(frame.plastic.begin(), frame.plastic.end());
      cf.element_value = values;
    }
    cf.caption = "frame " + std::to_string(k) + "/" + std::to_string(num_frames - 1) +
                 (cf.caption.empty() ? "" : ", " + cf.caption);
    if (opt.camera == CameraView::kOrbit) {
      renderer.SetOrbitAngle(360.0 * static_cast<double>(i) / static_cast<double>(total));
    }
    const auto t0 = std::chrono::steady_clock::now();
    renderer.Render(cf, image);
    result.render_seconds +=
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!opt.out_dir.empty()) WritePng(image, (fs::path(opt.out_dir) / FrameFileName(k)).string());
    if (movie) movie->AddFrame(image);
    ++result.frames;
    RenderedFrame rf;
    rf.index = k;
    rf.time = frame.time;
    rf.fragments = fragment_count;
    rf.drawn_fragments = opt.color == ColorBy::kFragment ? renderer.FragmentCount() : 0;
    rf.legend = renderer.Legend();
    result.rendered.push_back(std::move(rf));
    if (opt.progress) opt.progress(i + 1, total);
  }
  if (movie) movie->Close();
  result.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return result;
}

}  // namespace rubble::render
