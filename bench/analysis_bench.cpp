// Analysis speed on synthetic run files (numbers in docs/analysis.md).
//
//   AnalyzeOneFrame: AnalyzeRun on a 100k-node, 200k-element scene with 55 % of its elements
//     failed (tens of thousands of fragments): read, components, fragments, power-law fit, DR,
//     failure counts, energy budget and the (two-frame) history pass. Target < 1 s.
//   DemolitionHistory: DR(t) over 500 frames of a 20k-node frame whose elements fail
//     throughout the run, so that the components change at almost every frame. Target < 10 s.
//   FullHistory: the same pass with the mechanism detectors as well.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "rubble/analysis/history.hpp"
#include "rubble/analysis/report.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"

namespace {

using rubble::Frame;
using rubble::RunStatic;
using rubble::Vec3;

// Floors of nx x ny slab nodes (spacing 0.5 m, floors 3 m apart), grid elements in each floor,
// vertical "column" elements between floors every `column_step` nodes, clamped supports under
// floor 1's column positions, panels of 4 x 4 nodes.
RunStatic SyntheticFrame(int nx, int ny, int floors, int column_step) {
  RunStatic run;
  run.integrator = "gear5";
  run.dt = run.dt_estimate = 1e-5;
  run.has_frame = true;
  run.frame.cells_x = nx / 8;
  run.frame.cells_y = ny / 8;
  run.frame.storeys = floors;
  run.frame.L = 2.0;  // a 4 x 4-node panel spans 2 m
  run.frame.H = 3.0;
  auto id = [&](int f, int i, int j) { return (f * ny + j) * nx + i; };
  const int panels_x = (nx + 3) / 4, panels_y = (ny + 3) / 4;
  for (int f = 0; f < floors; ++f) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const bool column = i % column_step == 0 && j % column_step == 0;
        run.node_id.push_back(static_cast<std::int64_t>(run.mass.size()));
        run.mass.push_back(100.0);
        run.radius.push_back(0.2);
        run.inertia.push_back(1.6);
        run.support.push_back(f == 0 && column ? 2 : 0);
        run.initial_position.emplace_back(0.5 * i, 0.5 * j, 3.0 * (f + 1));
        run.node_kind.push_back(2);
        run.node_storey.push_back(f + 1);
        run.node_panel.push_back((f * panels_y + j / 4) * panels_x + i / 4);
      }
    }
  }
  auto add = [&](int a, int b, int kind, int storey) {
    run.connectivity.push_back(a);
    run.connectivity.push_back(b);
    run.rest_length.push_back(0.5);
    run.element_kind.push_back(static_cast<std::int8_t>(kind));
    run.element_storey.push_back(storey);
  };
  for (int f = 0; f < floors; ++f) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        if (i + 1 < nx) add(id(f, i, j), id(f, i + 1, j), 2, f + 1);
        if (j + 1 < ny) add(id(f, i, j), id(f, i, j + 1), 2, f + 1);
        if (f + 1 < floors && i % column_step == 0 && j % column_step == 0) {
          add(id(f, i, j), id(f + 1, i, j), 0, f + 2);
        }
      }
    }
  }
  return run;
}

struct RunFile {
  std::string path;
  ~RunFile() {
    std::error_code ec;
    std::filesystem::remove(path, ec);
    std::filesystem::remove(std::filesystem::path(path).replace_extension(".xmf"), ec);
  }
};

std::string TempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("rubble_bench_" + std::to_string(::getpid()) + "_" + name))
      .string();
}

// 100 x 100 x 10 = 100k nodes; 198,000 floor + 5,625 column elements.
const RunFile& LargeScene() {
  static const std::unique_ptr<RunFile> file = [] {
    auto f = std::make_unique<RunFile>();
    f->path = TempPath("large.h5");
    const RunStatic run = SyntheticFrame(100, 100, 10, 4);
    std::mt19937_64 gen(1);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Frame frame;
    frame.position = run.initial_position;
    frame.velocity.assign(run.NumNodes(), Vec3::Zero());
    frame.angular_velocity.assign(run.NumNodes(), Vec3::Zero());
    frame.orientation.assign(run.NumNodes(), rubble::Quat::Identity());
    frame.failure_time.assign(run.NumElements(), rubble::kInf);
    for (double& t : frame.failure_time) {
      if (u(gen) < 0.55) t = 0.5 * u(gen);
    }
    rubble::RunWriter w(f->path, run);
    w.Append(frame);
    frame.time = 1.0;
    for (std::size_t i = 0; i < run.NumNodes(); ++i) {
      frame.position[i].z() *= u(gen);  // everything dropping somewhere
      frame.velocity[i] = Vec3(0, 0, -u(gen));
    }
    w.Append(frame);
    w.Close("completed");
    return f;
  }();
  return *file;
}

// 100 x 100 x 2 = 20k nodes, 40,756 elements, 500 frames; 10 % of the elements fail, spread
// over the run; failed floor nodes sink a little every frame.
constexpr int kHistoryFrames = 500;
const RunFile& HistoryScene() {
  static const std::unique_ptr<RunFile> file = [] {
    auto f = std::make_unique<RunFile>();
    f->path = TempPath("history.h5");
    const RunStatic run = SyntheticFrame(100, 100, 2, 3);
    std::mt19937_64 gen(2);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Frame frame;
    frame.position = run.initial_position;
    frame.velocity.assign(run.NumNodes(), Vec3::Zero());
    frame.angular_velocity.assign(run.NumNodes(), Vec3::Zero());
    frame.orientation.assign(run.NumNodes(), rubble::Quat::Identity());
    frame.failure_time.assign(run.NumElements(), rubble::kInf);
    for (double& t : frame.failure_time) {
      if (u(gen) < 0.1) t = 0.01 * kHistoryFrames * u(gen);
    }
    rubble::RunWriter w(f->path, run);
    for (int k = 0; k < kHistoryFrames; ++k) {
      frame.time = 0.01 * k;
      for (std::size_t i = 0; i < run.NumNodes(); ++i) {
        if (i % 7 == static_cast<std::size_t>(k % 7)) frame.position[i].z() -= 0.01 * u(gen);
      }
      w.Append(frame);
    }
    w.Close("completed");
    return f;
  }();
  return *file;
}

void AnalyzeOneFrame(benchmark::State& state) {
  const std::string& path = LargeScene().path;
  std::size_t fragments = 0;
  for (auto _ : state) {
    const rubble::analysis::AnalysisReport r = rubble::analysis::AnalyzeRun(path);
    fragments = r.fragments.fragments.size();
    benchmark::DoNotOptimize(r.dr.total);
  }
  state.counters["fragments"] = static_cast<double>(fragments);
}
BENCHMARK(AnalyzeOneFrame)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

void DemolitionHistory(benchmark::State& state) {
  const std::string& path = HistoryScene().path;
  int updates = 0;
  for (auto _ : state) {
    const rubble::RunReader reader(path);
    rubble::Frame last;
    reader.ReadFrame(reader.NumFrames() - 1, last);
    rubble::analysis::DemolitionCalculator dr(reader.Static(), {});
    const auto h = rubble::analysis::ScanFrames(reader, last.failure_time, &dr, nullptr);
    updates = h.component_updates;
    benchmark::DoNotOptimize(h.total.back());
  }
  state.counters["component_updates"] = updates;
  state.counters["frames"] = kHistoryFrames;
}
BENCHMARK(DemolitionHistory)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

void FullHistory(benchmark::State& state) {
  const std::string& path = HistoryScene().path;
  for (auto _ : state) {
    const rubble::RunReader reader(path);
    rubble::Frame last;
    reader.ReadFrame(reader.NumFrames() - 1, last);
    rubble::analysis::DemolitionCalculator dr(reader.Static(), {});
    const rubble::analysis::FailureData failures{last.failure_time, {}, std::nullopt};
    rubble::analysis::MechanismDetector mechanisms(reader.Static(), failures, dr.DropThreshold(),
                                                   0.1, {});
    const auto h = rubble::analysis::ScanFrames(reader, last.failure_time, &dr, &mechanisms);
    benchmark::DoNotOptimize(mechanisms.Finish().frames);
  }
}
BENCHMARK(FullHistory)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
