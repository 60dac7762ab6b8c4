// Run-file write speed: RunWriter::Append of a frame the size of the paper's frame (20,000
// nodes, 40,000 elements, every per-frame dataset, random data: the worst case for deflate).
// Moved here from the test suite (RunFileTest.AppendSpeedOf20kNodeFrames, issue 14): speed is
// measured in bench/, never asserted in tests.
//
//   Append/20000: one Append of a 20k-node frame, 100 of them into one file (the test's 100
//     frames); Time is the wall time per frame, CPU the main thread's (HDF5 and deflate
//     run there); counter file_MB: the file after the 100 frames.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <random>
#include <string>

#include "rubble/engine/run_file.hpp"

namespace rubble {
namespace {

namespace fs = std::filesystem;

constexpr double kInf = std::numeric_limits<double>::infinity();

// A frame-like run: n nodes, e elements, the member classification present (as a frame's).
RunStatic MakeStatic(std::size_t n, std::size_t e) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0.1, 10.0);
  RunStatic run;
  run.scene_text = "# bench scene\n";
  run.scene_path = "bench.toml";
  run.integrator = "gear5";
  run.dt = 1.25e-5;
  run.dt_estimate = 2.5e-5;
  for (std::size_t i = 0; i < n; ++i) {
    run.node_id.push_back(static_cast<std::int64_t>(i));
    run.mass.push_back(u(rng));
    run.radius.push_back(u(rng) * 0.01);
    run.inertia.push_back(u(rng) * 1e-3);
    run.support.push_back(static_cast<std::int8_t>(i % 3));
    run.initial_position.emplace_back(u(rng), u(rng), u(rng));
    run.node_kind.push_back(static_cast<std::int8_t>(i % 3));
    run.node_storey.push_back(static_cast<std::int32_t>(i % 4));
    run.node_panel.push_back(i % 2 == 0 ? -1 : static_cast<std::int32_t>(i));
  }
  for (std::size_t j = 0; j < e; ++j) {
    run.connectivity.push_back(static_cast<std::int32_t>(j % n));
    run.connectivity.push_back(static_cast<std::int32_t>((j + 1) % n));
    run.rest_length.push_back(u(rng));
    run.element_kind.push_back(static_cast<std::int8_t>(j % 3));
    run.element_storey.push_back(static_cast<std::int32_t>(1 + j % 4));
  }
  run.has_frame = true;
  return run;
}

// Random state around the initial positions, half the elements failed.
void MakeFrame(const RunStatic& run, Frame& f) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t n = run.NumNodes(), e = run.NumElements();
  f.position.resize(n);
  f.velocity.resize(n);
  f.angular_velocity.resize(n);
  f.orientation.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    f.position[i] = run.initial_position[i] + 1e-3 * Vec3(g(rng), g(rng), g(rng));
    f.velocity[i] = Vec3(g(rng), g(rng), g(rng));
    f.angular_velocity[i] = Vec3(g(rng), g(rng), g(rng));
    f.orientation[i] = Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
  }
  f.failure_time.assign(e, kInf);
  for (std::size_t j = 1; j < e; j += 2) f.failure_time[j] = 1e-3 * static_cast<double>(j);
  f.energies.kinetic = 1.0;
  f.energies.elastic = 2.5;
}

void BM_Append(benchmark::State& state) {
  const auto nodes = static_cast<std::size_t>(state.range(0));
  const RunStatic run = MakeStatic(nodes, 2 * nodes);
  Frame f;
  MakeFrame(run, f);
  const fs::path path =
      fs::temp_directory_path() / ("rubble_run_file_bench_" + std::to_string(::getpid()) + ".h5");
  std::int64_t frames = 0;
  {
    RunWriter writer(path.string(), run);
    for (auto _ : state) {
      // Smooth motion, as in a run: small changes from frame to frame.
      for (std::size_t i = 0; i < nodes; ++i) {
        f.position[i].z() -= 1e-4 * static_cast<double>(i % 7);
      }
      f.time = 0.01 * static_cast<double>(frames);
      f.step = 100 * frames;
      writer.Append(f);
      ++frames;
    }
    writer.Close("completed");
  }
  state.counters["file_MB"] = static_cast<double>(fs::file_size(path)) / 1e6;
  state.SetItemsProcessed(frames);
  fs::remove(path);
}
BENCHMARK(BM_Append)
    ->Name("Append")
    ->Arg(20000)
    ->Iterations(100)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace rubble

BENCHMARK_MAIN();
