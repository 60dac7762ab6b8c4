// Contact speed on a settled block of loose spheres, and the same state for LAMMPS.
// Numbers and commands in docs/performance/contacts.md; bench/run_contact_comparison.sh
// runs this beside LAMMPS and prints the ratio.
//
// The state (PileScene): N spheres of radius 0.1 m and concrete density (10.47 kg), the
// paper's contact coefficients, gravity, in 10 layers of a square, slightly jittered simple
// cubic packing on the ground. Vertical overlaps are those of equilibrium under the weight of
// the layers above (Y V(delta) = k m g, ground Y^g V_cap = 10 m g); neighbours in a layer
// overlap by 0.1 % of the diameter +- the jitter, so each sphere has ~6 contacts, like a
// settled random pile (4 in its layer, 1 above, 1 below or the ground).
//
//   ContactForces/<N>/<threads>: Model::ComputeForces on that state (no elements: the
//     contact search and loads plus the gravity node loop), the list already built.
//   PileSteps/<N>/<threads>: full velocity-Verlet steps of the block (integration, contacts,
//     list rebuilds as the block settles under the paper's soft Y), after 200 warm-up steps.
//   FrameStanding/<contacts>/<threads>: Gear steps of examples/frame-4x4x4.toml (the intact
//     frame under gravity and the service loads) with contacts off (0) or on (1), after 100
//     warm-up steps: the cost of contact handling while the structure stands.
// Counters: particle_steps (per wall second), cpu_ns (process CPU per particle-step, all
// threads), contacts (per sphere), rebuilds; FrameStanding: cpu_ms_per_step, pairs, active.
//
// `contact_bench --lammps-data N PATH` writes the state as a LAMMPS data file (atom_style
// sphere, SI units) and exits; `--dt N` prints the derived Verlet time step; `--run N STEPS
// THREADS` runs PileSteps' loop once (200 warm-up steps, then STEPS timed) without the
// benchmark library, for profilers and bench/run_contact_comparison.sh; `--run N STEPS THREADS
// V T W` the same with sleeping (sleep_velocity V m/s, sleep_time T s) after W warm-up steps.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "rubble/engine/contact.hpp"
#include "rubble/engine/model.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace {

using rubble::Model;
using rubble::NodeLoads;
using rubble::Scene;
using rubble::Simulation;
using rubble::Vec3;

constexpr double kRadius = 0.1;      // [m]
constexpr double kDensity = 2500.0;  // [kg/m^3]
constexpr double kGravity = 9.81;    // [m/s^2]
constexpr int kLayers = 10;
constexpr double kLateralOverlap = 1e-3;  // in-layer overlap / diameter
constexpr double kJitter = 2e-4;          // in-layer position jitter / diameter (uniform +-)
constexpr int kWarmupSteps = 200;
constexpr int kStepsPerIteration = 20;

double SphereMass() { return kDensity * 4.0 / 3.0 * rubble::kPi * std::pow(kRadius, 3); }

// Overlap delta in (0, r) with Y V(delta) = force, by bisection on the exact volume.
template <typename Volume>
double SolveOverlap(double force, double Y, Volume volume) {
  double lo = 0.0, hi = kRadius;
  for (int k = 0; k < 100; ++k) {
    const double mid = 0.5 * (lo + hi);
    (Y * volume(mid) < force ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

Scene PileScene(int n) {
  const int side = std::max(1, static_cast<int>(std::lround(std::sqrt(n / double(kLayers)))));
  Scene scene;
  scene.source_path = "<contact_bench>";
  scene.simulation.gravity = Vec3(0, 0, -kGravity);
  scene.simulation.integrator = rubble::IntegratorKind::kVerlet;
  scene.contact.enabled = true;
  const double m = SphereMass(), d = 2.0 * kRadius;
  const rubble::ContactCoefficients& cs = scene.contact.sphere_sphere;
  const rubble::ContactCoefficients& cg = scene.contact.sphere_ground;
  // Heights of the layers: ground cap under all layers, lens under the layers above.
  std::vector<double> z(kLayers);
  z[0] = kRadius - SolveOverlap(kLayers * m * kGravity, cg.Y,
                                [](double h) { return rubble::CapVolume(kRadius, h); });
  for (int k = 1; k < kLayers; ++k) {
    const double delta = SolveOverlap((kLayers - k) * m * kGravity, cs.Y, [](double x) {
      return rubble::LensVolume(kRadius, kRadius, x);
    });
    z[k] = z[k - 1] + d - delta;
  }
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> jitter(-kJitter * d, kJitter * d);
  const double pitch = d * (1.0 - kLateralOverlap);
  std::int64_t id = 0;
  for (int k = 0; k < kLayers; ++k) {
    for (int j = 0; j < side; ++j) {
      for (int i = 0; i < side; ++i) {
        rubble::NodeRecord r;
        r.id = id++;
        r.x = Vec3(i * pitch + jitter(rng), j * pitch + jitter(rng), z[k]);
        r.radius = kRadius;
        r.mass = m;
        scene.nodes.push_back(r);
      }
    }
  }
  return scene;
}

const Scene& CachedPile(int n) {
  static std::vector<std::pair<int, Scene>> cache;
  for (const auto& [size, scene] : cache) {
    if (size == n) return scene;
  }
  cache.emplace_back(n, PileScene(n));
  return cache.back().second;
}

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double WallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void SetCounters(benchmark::State& state, double particle_steps, double wall, double cpu,
                 const rubble::ContactModel& contacts, double contacts_per_sphere) {
  state.counters["particle_steps"] = particle_steps / wall;
  state.counters["cpu_ns"] = 1e9 * cpu / particle_steps;
  state.counters["contacts"] = contacts_per_sphere;
  state.counters["rebuilds"] = static_cast<double>(contacts.stats().rebuilds);
}

// Contacts per sphere at the last evaluation (a sphere pair counts for both).
double ContactsPerSphere(const Model& model) {
  const rubble::ContactStats& c = model.contacts().stats();
  return static_cast<double>(2 * c.touching + c.touching_ground) /
         static_cast<double>(model.NumNodes());
}

void ContactForces(benchmark::State& state) {
  const Scene& scene = CachedPile(static_cast<int>(state.range(0)));
  Model model(scene);
  model.SetThreads(static_cast<int>(state.range(1)));
  NodeLoads loads;
  loads.Resize(model.NumNodes());
  model.ComputeForces(loads);  // builds the list
  const double n = static_cast<double>(model.NumNodes());
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    model.ComputeForces(loads);
    benchmark::DoNotOptimize(loads.f.data());
  }
  SetCounters(state, n * static_cast<double>(state.iterations()), WallSeconds() - wall0,
              ProcessCpuSeconds() - cpu0, model.contacts(), ContactsPerSphere(model));
}

void PileSteps(benchmark::State& state) {
  const Scene& scene = CachedPile(static_cast<int>(state.range(0)));
  Simulation sim(scene, static_cast<int>(state.range(1)));
  sim.Advance(kWarmupSteps);
  const double n = static_cast<double>(sim.model().NumNodes());
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  for (auto _ : state) sim.Advance(kStepsPerIteration);
  SetCounters(state, n * kStepsPerIteration * static_cast<double>(state.iterations()),
              WallSeconds() - wall0, ProcessCpuSeconds() - cpu0, sim.model().contacts(),
              ContactsPerSphere(sim.model()));
}

void Sizes(benchmark::internal::Benchmark* b) {
  for (int n : {10000, 50000, 100000}) {
    for (int threads : {1, 2}) b->Args({n, threads});
  }
  b->ArgNames({"N", "threads"})->UseRealTime()->Unit(benchmark::kMillisecond);
}

BENCHMARK(ContactForces)->Apply(Sizes);
BENCHMARK(PileSteps)->Apply(Sizes);

void FrameStanding(benchmark::State& state) {
  static const Scene frame = rubble::LoadScene(RUBBLE_SOURCE_DIR "/examples/frame-4x4x4.toml");
  Scene scene = frame;
  scene.contact.enabled = state.range(0) != 0;
  Simulation sim(scene, static_cast<int>(state.range(1)));
  sim.Advance(100);
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  std::int64_t steps = 0;
  for (auto _ : state) {
    sim.Advance(5);
    steps += 5;
  }
  const double cpu = ProcessCpuSeconds() - cpu0;
  state.counters["cpu_ms_per_step"] = 1e3 * cpu / static_cast<double>(steps);
  state.counters["wall_ms_per_step"] = 1e3 * (WallSeconds() - wall0) / static_cast<double>(steps);
  state.counters["pairs"] = static_cast<double>(sim.model().contacts().stats().pairs);
  state.counters["active"] = static_cast<double>(sim.model().contacts().stats().active_spheres);
  state.counters["rebuilds"] = static_cast<double>(sim.model().contacts().stats().rebuilds);
}
BENCHMARK(FrameStanding)
    ->ArgsProduct({{0, 1}, {1, 2}})
    ->ArgNames({"contacts", "threads"})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// LAMMPS data file of the same state (ids from 1, diameter and density per atom).
int WriteLammpsData(int n, const std::string& path) {
  const Scene scene = PileScene(n);
  std::ofstream out(path);
  if (!out) {
    std::fprintf(stderr, "contact_bench: cannot write %s\n", path.c_str());
    return 1;
  }
  double xmax = 0, zmax = 0;
  for (const rubble::NodeRecord& r : scene.nodes) {
    xmax = std::max({xmax, r.x.x(), r.x.y()});
    zmax = std::max(zmax, r.x.z());
  }
  out.precision(17);
  out << "LAMMPS data file: rubble contact_bench pile, " << scene.nodes.size()
      << " spheres (bench/contact_bench.cpp)\n\n"
      << scene.nodes.size() << " atoms\n1 atom types\n\n"
      << -1.0 << " " << xmax + 1.0 << " xlo xhi\n"
      << -1.0 << " " << xmax + 1.0 << " ylo yhi\n"
      << 0.0 << " " << zmax + 1.0 << " zlo zhi\n\nAtoms # sphere\n\n";
  for (const rubble::NodeRecord& r : scene.nodes) {
    out << r.id + 1 << " 1 " << 2.0 * *r.radius << " " << kDensity << " " << r.x.x() << " "
        << r.x.y() << " " << r.x.z() << "\n";
  }
  std::printf("%zu\n", scene.nodes.size());
  return out ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 4 && std::string(argv[1]) == "--lammps-data") {
    return WriteLammpsData(std::atoi(argv[2]), argv[3]);
  }
  // For profilers: N STEPS THREADS [SLEEP_VELOCITY SLEEP_TIME WARMUP_STEPS] (sleeping, with
  // its warm-up in place of the 200 steps).
  if ((argc == 5 || argc == 8) && std::string(argv[1]) == "--run") {
    Scene scene = PileScene(std::atoi(argv[2]));
    int warmup = kWarmupSteps;
    if (argc == 8) {
      scene.contact.sleep_velocity = std::atof(argv[5]);
      scene.contact.sleep_time = std::atof(argv[6]);
      warmup = std::atoi(argv[7]);
    }
    Simulation sim(scene, std::atoi(argv[4]));
    sim.Advance(warmup);
    const std::int64_t asleep0 = sim.model().contacts().asleep();
    const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
    sim.Advance(std::atoi(argv[3]));
    std::printf(
        "%.6f s wall, %.6f s cpu, %zu spheres, %.3f contacts/sphere, %lld rebuilds, "
        "%lld / %lld asleep at the start / end\n",
        WallSeconds() - wall0, ProcessCpuSeconds() - cpu0, sim.model().NumNodes(),
        ContactsPerSphere(sim.model()),
        static_cast<long long>(sim.model().contacts().stats().rebuilds),
        static_cast<long long>(asleep0), static_cast<long long>(sim.model().contacts().asleep()));
    return 0;
  }
  if (argc == 3 && std::string(argv[1]) == "--dt") {
    Simulation sim(PileScene(std::atoi(argv[2])), 1);
    std::printf("%.17g\n", sim.dt());
    return 0;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
