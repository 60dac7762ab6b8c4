// Renderer speed (docs/rendering.md, "Performance"). Synthetic building-like scene, no engine run:
// 4 x 4 bays of 4 m, 4 storeys of 3 m (16 m x 16 m x 12 m); every floor a 71 x 71 slab grid and
// 25 columns of 13 elements per storey: about 21.4k nodes and 41k elements. BM_PaperFrame*: the
// paper's frame itself (examples/frame-4x4x4.toml, 20,669 nodes, 39,236 elements, generated, not
// run), with the sections of its FrameGeometry, a corner of the top two storeys falling.
//   build/bench/render_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only
//   build/bench/render_bench --benchmark_filter=PaperFrame --benchmark_repetitions=7
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "rubble/render/collapse_renderer.hpp"
#include "rubble/render/movie.hpp"
#include "rubble/render/plot.hpp"
#include "rubble/render/run_render.hpp"

namespace {

using rubble::Vec3;
using namespace rubble::render;

struct Scene {
  CollapseModel model;
  std::vector<int> fragment;
  std::vector<std::uint8_t> standing;
  std::vector<double> failure_time;
};

Scene BuildingScene() {
  Scene s;
  auto& m = s.model;
  constexpr int kGrid = 71, kStoreys = 4, kColumnSegments = 13;
  constexpr double kSize = 16.0, kStorey = 3.0, kStep = kSize / (kGrid - 1);
  auto add_node = [&](Vec3 p, double r, std::int8_t kind) {
    m.initial_position.push_back(p);
    m.radius.push_back(r);
    m.node_kind.push_back(kind);
    return static_cast<std::int32_t>(m.radius.size() - 1);
  };
  auto add_element = [&](std::int32_t a, std::int32_t b, std::int8_t kind) {
    m.connectivity.push_back(a);
    m.connectivity.push_back(b);
    m.element_kind.push_back(kind);
  };
  std::vector<std::int32_t> floor_node((kStoreys + 1) * kGrid * kGrid, -1);
  auto floor_id = [&](int f, int i, int j) -> std::int32_t& {
    return floor_node[(f * kGrid + j) * kGrid + i];
  };
  for (int f = 1; f <= kStoreys; ++f) {
    for (int j = 0; j < kGrid; ++j) {
      for (int i = 0; i < kGrid; ++i) {
        const bool beam = i % 17 == 0 || j % 17 == 0;
        floor_id(f, i, j) =
            add_node(Vec3(i * kStep, j * kStep, f * kStorey), 0.45 * kStep, beam ? 1 : 2);
      }
    }
    for (int j = 0; j < kGrid; ++j) {
      for (int i = 0; i < kGrid; ++i) {
        const bool beam_x = j % 17 == 0, beam_y = i % 17 == 0;
        if (i + 1 < kGrid) add_element(floor_id(f, i, j), floor_id(f, i + 1, j), beam_x ? 1 : 2);
        if (j + 1 < kGrid) add_element(floor_id(f, i, j), floor_id(f, i, j + 1), beam_y ? 1 : 2);
      }
    }
  }
  const double seg = kStorey / kColumnSegments;
  for (int cj = 0; cj < 5; ++cj) {
    for (int ci = 0; ci < 5; ++ci) {
      const int gi = ci * 17 + (ci == 4 ? 2 : 0), gj = cj * 17 + (cj == 4 ? 2 : 0);
      std::int32_t below = add_node(Vec3(gi * kStep, gj * kStep, 0), 0.45 * seg, 0);
      for (int f = 1; f <= kStoreys; ++f) {
        for (int k = 1; k < kColumnSegments; ++k) {
          const std::int32_t n =
              add_node(Vec3(gi * kStep, gj * kStep, (f - 1) * kStorey + k * seg), 0.45 * seg, 0);
          add_element(below, n, 0);
          below = n;
        }
        add_element(below, floor_id(f, gi, gj), 0);
        below = floor_id(f, gi, gj);
      }
    }
  }
  // A few fragments: quarters of the top floor fall off.
  const std::size_t n = m.radius.size(), e = m.connectivity.size() / 2;
  s.fragment.assign(n, 0);
  s.standing = {1, 0, 0, 0};
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      if (i > 40 && j > 40) s.fragment[floor_id(4, i, j)] = 1;
      if (i < 20 && j > 50) s.fragment[floor_id(4, i, j)] = 2;
      if (i > 50 && j < 20) s.fragment[floor_id(3, i, j)] = 3;
    }
  }
  s.failure_time.assign(e, rubble::kInf);
  m.removed.assign(e, 0);
  for (std::size_t k = 0; k < e; ++k) {
    const int a = m.connectivity[2 * k], b = m.connectivity[2 * k + 1];
    if (s.fragment[a] != s.fragment[b]) s.failure_time[k] = 0.1;
    // The first column (kind 0) segments of storey 1 are "removed".
    if (m.element_kind[k] == 0 && m.initial_position[a].z() < 3.0 &&
        m.initial_position[a].x() < 1 && m.initial_position[a].y() > 7 &&
        m.initial_position[a].y() < 9) {
      m.removed[k] = 1;
      s.failure_time[k] = 0;
    }
  }
  return s;
}

// Moves the fragments down a little, as a collapse would, so every frame uploads new data.
void Animate(const Scene& s, int step, std::vector<Vec3>& pos) {
  pos = s.model.initial_position;
  const double dz = 0.01 * step;
  for (std::size_t i = 0; i < pos.size(); ++i) {
    if (s.fragment[i] != 0) pos[i].z() -= dz * s.fragment[i];
  }
}

double MaxRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

void FrameBench(benchmark::State& state, bool png, ColorBy color) {
  static const Scene scene = BuildingScene();
  CollapseStyle style;
  style.width = 1280;
  style.height = 720;
  style.color = color;
  style.value_max = 15;
  CollapseRenderer renderer(scene.model, style);
  std::vector<Vec3> pos, vel(scene.model.radius.size(), Vec3(0, 0, -3));
  CollapseFrame f;
  f.failure_time = scene.failure_time;
  f.fragment = scene.fragment;
  f.standing = scene.standing;
  f.velocity = vel;
  Image image;
  Animate(scene, 0, pos);
  f.position = pos;
  renderer.Render(f, image);  // first frame: shader compilation, not timed
  const std::string path =
      (std::filesystem::temp_directory_path() / "rubble_render_bench.png").string();
  int step = 0;
  for (auto _ : state) {
    Animate(scene, ++step % 50, pos);
    f.time = 0.01 * step;
    renderer.Render(f, image);
    if (png) WritePng(image, path);
    benchmark::DoNotOptimize(image.rgb.data());
  }
  state.counters["nodes"] = static_cast<double>(scene.model.radius.size());
  state.counters["elements"] = static_cast<double>(scene.model.connectivity.size() / 2);
  std::filesystem::remove(path);
}

// The paper's 4x4x4 frame at 1280x720: the generated structure (no steps), a corner block of the
// two top storeys (x, y > 8 m, z > 6 m) falling as one fragment, the elements across its
// boundary failed. Arg: MemberStyle (0 solid, 1 line).
void BM_PaperFrame(benchmark::State& state) {
  static const auto data = [] {
    struct Data {
      rubble::RunStatic run;
      std::vector<int> fragment;
      std::vector<double> failure_time;
    } d;
    const rubble::Scene scene =
        rubble::LoadScene(std::string(RUBBLE_SOURCE_DIR) + "/examples/frame-4x4x4.toml");
    rubble::Simulation sim(scene, 1);
    sim.FillRunStatic(d.run);
    const std::size_t n = d.run.NumNodes(), e = d.run.connectivity.size() / 2;
    d.fragment.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& p = d.run.initial_position[i];
      if (p.x() > 8.1 && p.y() > 8.1 && p.z() > 6.1) d.fragment[i] = 1;
    }
    d.failure_time.assign(e, rubble::kInf);
    for (std::size_t k = 0; k < e; ++k) {
      if (d.fragment[d.run.connectivity[2 * k]] != d.fragment[d.run.connectivity[2 * k + 1]]) {
        d.failure_time[k] = 0.05;
      }
    }
    return d;
  }();
  CollapseStyle style;
  style.width = 1280;
  style.height = 720;
  style.members = state.range(0) == 1 ? MemberStyle::kLine : MemberStyle::kSolid;
  style.ambient_occlusion = state.range(0) == 2;
  CollapseRenderer renderer(MakeCollapseModel(data.run), style);
  const std::vector<std::uint8_t> standing = {1, 0};
  const std::vector<double> mass = {0, 1e5};
  std::vector<Vec3> pos = data.run.initial_position;
  CollapseFrame f;
  f.position = pos;
  f.failure_time = data.failure_time;
  f.fragment = data.fragment;
  f.standing = standing;
  f.component_mass = mass;
  Image image;
  renderer.Render(f, image);  // first frame: shader compilation, not timed
  int step = 0;
  for (auto _ : state) {
    ++step;
    for (std::size_t i = 0; i < pos.size(); ++i) {
      if (data.fragment[i] != 0) pos[i].z() = data.run.initial_position[i].z() - 0.02 * (step % 50);
    }
    f.time = 0.1 + 0.01 * step;
    renderer.Render(f, image);
    benchmark::DoNotOptimize(image.rgb.data());
  }
  state.counters["nodes"] = static_cast<double>(pos.size());
  state.counters["elements"] = static_cast<double>(data.failure_time.size());
}

void BM_Frame(benchmark::State& state) { FrameBench(state, false, ColorBy::kFragment); }
void BM_FrameVelocity(benchmark::State& state) { FrameBench(state, false, ColorBy::kVelocity); }
void BM_FramePng(benchmark::State& state) { FrameBench(state, true, ColorBy::kFragment); }

// A whole movie: frames rendered and piped to ffmpeg (H.264), orbit camera.
void BM_Movie(benchmark::State& state) {
  static const Scene scene = BuildingScene();
  const int frames = static_cast<int>(state.range(0));
  const std::string path =
      (std::filesystem::temp_directory_path() / "rubble_render_bench.mp4").string();
  for (auto _ : state) {
    CollapseStyle style;
    style.camera = CameraView::kOrbit;
    CollapseRenderer renderer(scene.model, style);
    MovieWriter movie(path, style.width, style.height, 30);
    std::vector<Vec3> pos;
    CollapseFrame f;
    f.failure_time = scene.failure_time;
    f.fragment = scene.fragment;
    f.standing = scene.standing;
    Image image;
    for (int k = 0; k < frames; ++k) {
      Animate(scene, k % 50, pos);
      f.position = pos;
      f.time = k / 30.0;
      renderer.SetOrbitAngle(360.0 * k / frames);
      renderer.Render(f, image);
      movie.AddFrame(image);
    }
    movie.Close();
  }
  state.counters["max_rss_MB"] = MaxRssMb();
  std::filesystem::remove(path);
}

// The whole `rubble render` pipeline (RenderRun): a run file of the building scene written with
// RunWriter, read frame by frame, fragments labelled, rendered, piped into an MP4.
void BM_RenderRunMovie(benchmark::State& state) {
  static const Scene scene = BuildingScene();
  const int frames = static_cast<int>(state.range(0));
  const auto dir = std::filesystem::temp_directory_path() / "rubble_render_bench_run";
  std::filesystem::create_directories(dir);
  const std::string run_path = (dir / "run.h5").string();
  {
    rubble::RunStatic run;
    run.scene_text = "# render benchmark\n";
    run.integrator = "gear5";
    run.dt = 1e-5;
    const std::size_t n = scene.model.radius.size(), e = scene.model.connectivity.size() / 2;
    run.initial_position = scene.model.initial_position;
    run.radius = scene.model.radius;
    run.connectivity = scene.model.connectivity;
    run.mass.assign(n, 1.0);
    run.inertia.assign(n, 1.0);
    run.node_id.resize(n);
    for (std::size_t i = 0; i < n; ++i) run.node_id[i] = static_cast<std::int64_t>(i);
    run.support.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i) {
      if (run.initial_position[i].z() == 0) run.support[i] = 2;
    }
    run.rest_length.assign(e, 0.2);
    rubble::RunWriter writer(run_path, run);
    rubble::Frame f;
    f.velocity.assign(n, Vec3::Zero());
    f.angular_velocity.assign(n, Vec3::Zero());
    f.orientation.assign(n, rubble::Quat::Identity());
    for (int k = 0; k < frames; ++k) {
      f.time = k / 30.0;
      f.step = k;
      Animate(scene, k % 50, f.position);
      f.failure_time = scene.failure_time;
      for (double& t : f.failure_time) t = t == 0.1 ? 0.5 : t;
      writer.Append(f);
    }
    writer.Close("completed");
  }
  for (auto _ : state) {
    RunRenderOptions opt;
    opt.input = run_path;
    opt.movie = (dir / "movie.mp4").string();
    opt.camera = CameraView::kOrbit;
    const RunRenderResult r = RenderRun(opt);
    state.counters["render_ms_per_frame"] = 1e3 * r.render_seconds / r.frames;
  }
  state.counters["run_file_MB"] = std::filesystem::file_size(run_path) / 1e6;
  state.counters["max_rss_MB"] = MaxRssMb();
  std::filesystem::remove_all(dir);
}

void BM_Plot(benchmark::State& state) {
  PlotSpec spec;
  spec.title = "kinetic energy";
  spec.x_label = "t [s]";
  spec.y_label = "E [J]";
  spec.log_y = true;
  PlotSeries s{"kinetic", {}, {}, false};
  for (int i = 1; i <= 2000; ++i) {
    s.x.push_back(i * 1e-3);
    s.y.push_back(1 + std::exp(-i * 1e-3) * (1.1 + std::sin(i * 0.01)));
  }
  spec.series = {s};
  const std::string path =
      (std::filesystem::temp_directory_path() / "rubble_render_bench_plot.png").string();
  for (auto _ : state) WritePlotPng(spec, path);
  std::filesystem::remove(path);
}

}  // namespace

BENCHMARK(BM_PaperFrame)
    ->ArgName("line")
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(3.0);
BENCHMARK(BM_Frame)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK(BM_FrameVelocity)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);
BENCHMARK(BM_FramePng)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(3.0);
BENCHMARK(BM_Plot)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Movie)->Arg(100)->Arg(300)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_RenderRunMovie)->Arg(60)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);

BENCHMARK_MAIN();
