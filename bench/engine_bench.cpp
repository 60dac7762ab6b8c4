// Engine speed on the paper's frame, examples/frame-4x4x4.toml (20,669 nodes, 39,236 elements,
// elastic, gravity + dead and live loads). Numbers and commands in docs/PERFORMANCE.md.
//
//   Step/<integrator>/<threads>: one time step of the whole frame (force evaluation plus the
//     integrator's node updates). Counters: node_steps (per CPU second of the benchmark thread),
//     wall_node_steps (per wall second) and cpu_per_node_step (process CPU, all threads, ns).
//   Step/gear5_plastic, gear5_contacts, gear5_plastic_contacts: the same step with the plastic
//     law and failure rule of examples/frame-column-removal.toml (beta = 0.2), with contacts
//     (the paper's coefficients, ground on) on the intact frame, or both: the overheads of
//     issues 3 and 4 against Step/gear5.
//   ComputeForces/<threads>: Model::ComputeForces alone on the same (deformed, moving) state.
//   NodeUpdates/<integrator>/<threads>: one step of a model with the frame's nodes and no
//     elements, i.e. the integrator's node loops plus the element-free rest of ComputeForces
//     (gravity, global damping, loads); ComputeForcesNoElements/<threads> measures that rest.
//   BeamKernel: BeamComputeKinematics + forces + damping + nodal loads of every element, one
//     thread, without the gather: the per-element kernel cost. BeamKernelBatch: the same with
//     BeamComputeKinematicsBatch (kBeamBatch elements in SIMD lanes).
//
// `engine_bench --overhead [THREADS] [ROUNDS] [BLOCK]` prints the plastic and contact
// overheads of the step as interleaved medians (RunOverhead).
//
// `engine_bench --omega-max [SCENE] [LANCZOS_STEPS]` instead estimates the true highest
// eigenfrequency of the linearised scene at its initial state (Lanczos on M^-1/2 K M^-1/2, K by
// central differences of Model::ComputeForces) and prints it beside the Gershgorin bound that
// sets the default dt, the damping ratio of that mode (C by differences in the velocities) and
// Gear5's growth per step on it for a range of dt.
#include <benchmark/benchmark.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <memory>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "rubble/engine/beam.hpp"
#include "rubble/engine/beam_batch.hpp"
#include "rubble/engine/math.hpp"
#include "rubble/engine/model.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace {

using rubble::IntegratorKind;
using rubble::Model;
using rubble::NodeLoads;
using rubble::Quat;
using rubble::Scene;
using rubble::Simulation;
using rubble::Vec3;

constexpr const char* kFrameScene = RUBBLE_SOURCE_DIR "/examples/frame-4x4x4.toml";
// Steps before timing: the frame has started to sag and vibrate, so rotations and rates are
// non-zero (realistic branches in the kernels) but still small, as in a real run.
constexpr int kWarmupSteps = 100;

const Scene& FrameScene() {
  static const Scene scene = rubble::LoadScene(kFrameScene);
  return scene;
}

// What the frame's step carries besides the elastic elements.
enum class Extras { kNone, kPlastic, kContacts, kPlasticContacts };

Scene FrameWith(IntegratorKind kind, bool elements, Extras extras = Extras::kNone) {
  Scene scene = FrameScene();
  scene.simulation.integrator = kind;
  if (!elements) scene.elements.clear();
  if (extras == Extras::kPlastic || extras == Extras::kPlasticContacts) {
    // examples/frame-column-removal.toml's law: beta = 0.2, psi = 1, failure on.
    scene.plasticity.enabled = true;
    scene.plasticity.beta = 0.2;
  }
  // The paper's contact coefficients (the defaults), ground included: the intact frame, where
  // every sphere pair is bonded or apart, so this is the standing structure's contact overhead.
  if (extras == Extras::kContacts || extras == Extras::kPlasticContacts)
    scene.contact.enabled = true;
  return scene;
}

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

double WallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Sets the common counters of a loop that processed `items` items per iteration.
void SetCounters(benchmark::State& state, const char* name, double items, double wall, double cpu) {
  const double total = items * static_cast<double>(state.iterations());
  state.counters[name] = benchmark::Counter(total, benchmark::Counter::kIsRate);
  state.counters[std::string("wall_") + name] = total / wall;
  state.counters[std::string("cpu_ns_per_") + name] = 1e9 * cpu / total;
}

void BM_Step(benchmark::State& state, IntegratorKind kind, bool elements,
             Extras extras = Extras::kNone) {
  const int threads = static_cast<int>(state.range(0));
  Simulation sim(FrameWith(kind, elements, extras), threads);
  sim.Advance(kWarmupSteps);
  const double nodes = static_cast<double>(sim.model().NumNodes());
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    sim.Advance(1);
  }
  SetCounters(state, "node_step", nodes, WallSeconds() - wall0, ProcessCpuSeconds() - cpu0);
  std::string why;
  if (elements && !sim.StateIsSane(1000.0, &why)) state.SkipWithError(why.c_str());
}

void BM_ComputeForces(benchmark::State& state, bool elements) {
  const int threads = static_cast<int>(state.range(0));
  Simulation sim(FrameWith(IntegratorKind::kGear5, elements), threads);
  sim.Advance(kWarmupSteps);
  Model& model = sim.model();
  NodeLoads loads;
  loads.Resize(model.NumNodes());
  const double items = static_cast<double>(elements ? model.NumElements() : model.NumNodes());
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    benchmark::DoNotOptimize(model.ComputeForces(loads));
    benchmark::ClobberMemory();
  }
  SetCounters(state, elements ? "element" : "node", items, WallSeconds() - wall0,
              ProcessCpuSeconds() - cpu0);
}

// The element kernel alone (what BeamComputeKinematics and BeamNodalLoads cost), one thread,
// element order as in the model, results to a scratch array as ComputeForces does.
void BM_BeamKernel(benchmark::State& state) {
  Simulation sim(FrameWith(IntegratorKind::kGear5, true), 1);
  sim.Advance(kWarmupSteps);
  const Model& model = sim.model();
  const rubble::NodeState& s = model.nodes();
  const std::vector<rubble::BeamParams>& elements = model.elements();
  std::vector<rubble::BeamLoads> out(elements.size());
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    double power = 0.0;
    for (std::size_t e = 0; e < elements.size(); ++e) {
      const rubble::BeamParams& p = elements[e];
      rubble::BeamKinematics k;
      rubble::BeamComputeKinematics(p, s.x[p.n0], s.x[p.n1], s.q[p.n0], s.q[p.n1], s.v[p.n0],
                                    s.v[p.n1], s.w[p.n0], s.w[p.n1], k);
      rubble::BeamForces f;
      rubble::BeamElasticForces(p, k.strain, k.theta0, k.theta1, k.theta1.x() - k.theta0.x(), f);
      power += rubble::BeamAddDamping(p, k, f);
      rubble::BeamNodalLoads(k, f, out[e]);
    }
    benchmark::DoNotOptimize(power);
    benchmark::ClobberMemory();
  }
  SetCounters(state, "element", static_cast<double>(elements.size()), WallSeconds() - wall0,
              ProcessCpuSeconds() - cpu0);
}

// The same with the kinematics of kBeamBatch elements at a time in SIMD lanes
// (BeamComputeKinematicsBatch), as the element loop of ComputeForces could call it.
void BM_BeamKernelBatch(benchmark::State& state) {
  Simulation sim(FrameWith(IntegratorKind::kGear5, true), 1);
  sim.Advance(kWarmupSteps);
  const Model& model = sim.model();
  const rubble::NodeState& s = model.nodes();
  const std::vector<rubble::BeamParams>& elements = model.elements();
  const std::size_t m = elements.size();
  std::vector<rubble::BeamLoads> out(m);
  const double wall0 = WallSeconds(), cpu0 = ProcessCpuSeconds();
  for (auto _ : state) {
    double power = 0.0;
    for (std::size_t e0 = 0; e0 < m; e0 += rubble::kBeamBatch) {
      const int count = static_cast<int>(std::min<std::size_t>(rubble::kBeamBatch, m - e0));
      rubble::BeamKinematics kinematics[rubble::kBeamBatch];
      if (count == rubble::kBeamBatch) {
        rubble::BeamComputeKinematicsBatch(&elements[e0], s.x.data(), s.q.data(), s.v.data(),
                                           s.w.data(), kinematics);
      } else {
        for (int j = 0; j < count; ++j) {
          const rubble::BeamParams& p = elements[e0 + j];
          rubble::BeamComputeKinematics(p, s.x[p.n0], s.x[p.n1], s.q[p.n0], s.q[p.n1], s.v[p.n0],
                                        s.v[p.n1], s.w[p.n0], s.w[p.n1], kinematics[j]);
        }
      }
      for (int j = 0; j < count; ++j) {
        const rubble::BeamParams& p = elements[e0 + j];
        const rubble::BeamKinematics& k = kinematics[j];
        rubble::BeamForces f;
        rubble::BeamElasticForces(p, k.strain, k.theta0, k.theta1, k.theta1.x() - k.theta0.x(), f);
        power += rubble::BeamAddDamping(p, k, f);
        rubble::BeamNodalLoads(k, f, out[e0 + j]);
      }
    }
    benchmark::DoNotOptimize(power);
    benchmark::ClobberMemory();
  }
  SetCounters(state, "element", static_cast<double>(m), WallSeconds() - wall0,
              ProcessCpuSeconds() - cpu0);
  state.SetLabel("batch of " + std::to_string(rubble::kBeamBatch));
}

void ThreadArgs(benchmark::internal::Benchmark* b) {
  b->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);
}

BENCHMARK_CAPTURE(BM_Step, gear5, IntegratorKind::kGear5, true)->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_Step, verlet, IntegratorKind::kVerlet, true)->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_Step, gear5_plastic, IntegratorKind::kGear5, true, Extras::kPlastic)
    ->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_Step, gear5_contacts, IntegratorKind::kGear5, true, Extras::kContacts)
    ->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_Step, gear5_plastic_contacts, IntegratorKind::kGear5, true,
                  Extras::kPlasticContacts)
    ->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_ComputeForces, frame, true)->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_Step, gear5_no_elements, IntegratorKind::kGear5, false)->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_Step, verlet_no_elements, IntegratorKind::kVerlet, false)->Apply(ThreadArgs);
BENCHMARK_CAPTURE(BM_ComputeForces, no_elements, false)->Apply(ThreadArgs);
BENCHMARK(BM_BeamKernel)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BeamKernelBatch)->Unit(benchmark::kMillisecond);

// ---------------------------------------------------------------- --omega-max

// Generalised coordinates z (6 per node: translation then rotation, scaled by sqrt(mass) and
// sqrt(inertia); fixed degrees of freedom are 0). The operator is z -> M^-1/2 K M^-1/2 z, with
// K u = -(F(x + h u) - F(x - h u)) / 2h about the initial state (rotations applied as
// q <- exp(h u_rot) q). Constant loads (gravity, live load) cancel in the difference.
class LinearisedOperator {
 public:
  explicit LinearisedOperator(Model& model) : model_(model) {
    const rubble::NodeState& s = model.nodes();
    x0_ = s.x;
    q0_ = s.q;
    loads_.Resize(s.size());
  }

  std::size_t Size() const { return 6 * model_.NumNodes(); }

  // out = M^-1/2 K M^-1/2 z (stiffness, positions perturbed) or M^-1/2 C M^-1/2 z (damping,
  // velocities perturbed about rest).
  void Apply(const Eigen::VectorXd& z, Eigen::VectorXd& out, bool damping = false) {
    rubble::NodeState& s = model_.nodes();
    const std::size_t n = s.size();
    // Perturbation amplitude: largest displacement or rotation 1e-7 (linear regime, far above
    // the round-off of positions ~ 10 m); the same for velocities.
    double umax = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      for (int c = 0; c < 3; ++c) {
        umax = std::max(umax, std::abs(std::sqrt(s.inv_mass[i]) * z[6 * i + c]));
        umax = std::max(umax, std::abs(std::sqrt(s.inv_inertia[i]) * z[6 * i + 3 + c]));
      }
    }
    out.setZero(static_cast<Eigen::Index>(Size()));
    if (umax == 0.0) return;
    const double h = 1e-7 / umax;
    for (int sign = 1; sign >= -1; sign -= 2) {
      for (std::size_t i = 0; i < n; ++i) {
        const double sm = std::sqrt(s.inv_mass[i]), si = std::sqrt(s.inv_inertia[i]);
        const Vec3 u = sm * z.segment<3>(6 * i), r = si * z.segment<3>(6 * i + 3);
        if (damping) {
          s.v[i] = (sign * h) * u;
          s.w[i] = (sign * h) * r;
        } else {
          s.x[i] = x0_[i] + (sign * h) * u;
          s.q[i] = (rubble::QuatFromRotationVector((sign * h) * r) * q0_[i]).normalized();
        }
      }
      model_.ComputeForces(loads_, /*commit=*/false);
      for (std::size_t i = 0; i < n; ++i) {
        const double sm = std::sqrt(s.inv_mass[i]), si = std::sqrt(s.inv_inertia[i]);
        out.segment<3>(6 * i) -= (sign * sm / (2 * h)) * loads_.f[i];
        out.segment<3>(6 * i + 3) -= (sign * si / (2 * h)) * loads_.t[i];
      }
    }
    s.x = x0_;
    s.q = q0_;
    std::fill(s.v.begin(), s.v.end(), Vec3::Zero());
    std::fill(s.w.begin(), s.w.end(), Vec3::Zero());
  }

 private:
  Model& model_;
  std::vector<Vec3> x0_;
  std::vector<Quat> q0_;
  NodeLoads loads_;
};

// Growth per step (spectral radius - 1) of Gear5 (velocity-dependent coefficients) on
// x'' = -omega^2 x - 2 zeta omega x' at h = omega dt: the step matrix of the scaled derivatives.
double GearGrowth(double h, double zeta) {
  Eigen::Matrix<double, 6, 6> pascal = Eigen::Matrix<double, 6, 6>::Zero();
  for (int i = 0; i < 6; ++i) {
    double binomial = 1.0;  // C(j, i) for j = i, i + 1, ...
    for (int j = i; j < 6; ++j) {
      pascal(i, j) = binomial;
      binomial = binomial * (j + 1) / (j + 1 - i);
    }
  }
  Eigen::Matrix<double, 6, 1> c, d = Eigen::Matrix<double, 6, 1>::Zero();
  for (int k = 0; k < 6; ++k) c[k] = rubble::Gear5::kC[k];
  d[0] = -0.5 * h * h;  // (dt^2/2) a - r2 with a = -omega^2 x - 2 zeta omega v
  d[1] = -zeta * h;
  d[2] = -1.0;
  const Eigen::Matrix<double, 6, 6> step =
      (Eigen::Matrix<double, 6, 6>::Identity() + c * d.transpose()) * pascal;
  return step.eigenvalues().cwiseAbs().maxCoeff() - 1.0;
}

int RunOmegaMax(const std::string& path, int steps) {
  const Scene scene = rubble::LoadScene(path);
  Simulation sim(scene, 0);
  Model& model = sim.model();
  // Start from rest: zero velocities (the initial state of the scene).
  LinearisedOperator op(model);
  const auto size = static_cast<Eigen::Index>(op.Size());
  // Lanczos with full reorthogonalisation (the basis is kept to locate the mode).
  std::vector<Eigen::VectorXd> basis;
  std::vector<double> alpha, beta;
  Eigen::VectorXd v(size), w(size);
  std::mt19937_64 rng(12345);
  std::normal_distribution<double> normal;
  for (Eigen::Index i = 0; i < size; ++i) v[i] = normal(rng);
  v.normalize();
  std::printf("scene %s: %zu nodes, %zu elements, %lld free coordinates at most\n", path.c_str(),
              model.NumNodes(), model.NumElements(), static_cast<long long>(size));
  double lambda = 0.0;
  Eigen::VectorXd ritz_vector;
  const double t0 = WallSeconds();
  for (int j = 0; j < steps; ++j) {
    basis.push_back(v);
    op.Apply(v, w);
    alpha.push_back(v.dot(w));
    for (const Eigen::VectorXd& b : basis) w -= b.dot(w) * b;
    for (const Eigen::VectorXd& b : basis) w -= b.dot(w) * b;  // twice is enough
    const int k = static_cast<int>(alpha.size());
    Eigen::MatrixXd t = Eigen::MatrixXd::Zero(k, k);
    for (int i = 0; i < k; ++i) {
      t(i, i) = alpha[i];
      if (i + 1 < k) t(i, i + 1) = t(i + 1, i) = beta[i];
    }
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(t);
    lambda = eig.eigenvalues()[k - 1];
    const double residual = std::abs(w.norm() * eig.eigenvectors()(k - 1, k - 1));
    if ((j + 1) % 10 == 0 || j + 1 == steps) {
      std::printf("  step %3d: omega_max = %.6e rad/s (residual %.2e of lambda)\n", j + 1,
                  std::sqrt(lambda), residual / lambda);
    }
    if (j + 1 == steps) {
      ritz_vector = Eigen::VectorXd::Zero(size);
      for (int i = 0; i < k; ++i) ritz_vector += eig.eigenvectors()(i, k - 1) * basis[i];
    }
    beta.push_back(w.norm());
    v = w / beta.back();
  }
  const rubble::StabilityEstimate est = model.EstimateStability();
  const double omega = std::sqrt(lambda);
  // Where the mode lives: the node with the largest share of the Ritz vector.
  std::size_t node = 0;
  double trans = 0.0, rot = 0.0, best = -1.0;
  for (std::size_t i = 0; i < model.NumNodes(); ++i) {
    const double a = ritz_vector.segment<6>(6 * i).squaredNorm();
    trans += ritz_vector.segment<3>(6 * i).squaredNorm();
    rot += ritz_vector.segment<3>(6 * i + 3).squaredNorm();
    if (a > best) {
      best = a;
      node = i;
    }
  }
  const Vec3 where = model.nodes().x[node];
  std::printf(
      "omega_max (Lanczos, %d steps, %.1f s) = %.6e rad/s; mode energy %.1f %% "
      "rotational, largest at node index %zu (x = %.3f %.3f %.3f m)\n",
      steps, WallSeconds() - t0, omega, 100.0 * rot / (trans + rot), node, where.x(), where.y(),
      where.z());
  std::printf("omega_max (Gershgorin bound)   = %.6e rad/s (%s, %s); bound / true = %.3f\n",
              est.omega_max, ToString(est.mode), model.DescribeElement(est.element).c_str(),
              est.omega_max / omega);
  // Damping ratio of that mode: zeta = z^T M^-1/2 C M^-1/2 z / (2 omega) for the unit mode z.
  Eigen::VectorXd cz(size);
  op.Apply(ritz_vector, cz, /*damping=*/true);
  const double zeta = ritz_vector.dot(cz) / (2.0 * omega * ritz_vector.squaredNorm());
  std::printf("damping ratio of that mode (element + global damping) zeta = %.3e\n", zeta);
  std::printf("linear stability: Verlet dt < 2/omega = %.4e s (undamped)\n", 2.0 / omega);
  std::printf("Gear5 growth per step on that mode (spectral radius - 1):\n");
  std::printf("  %10s %8s %12s %12s\n", "dt [s]", "omega dt", "undamped", "with zeta");
  for (double dt : {sim.dt(), 0.33 / omega, 0.5 / omega, 4e-6, 6e-6, 8e-6, 9e-6, 1e-5, 1.05e-5,
                    1.1e-5, 1.2e-5}) {
    std::printf("  %10.4e %8.4f %12.3e %12.3e\n", dt, omega * dt, GearGrowth(omega * dt, 0.0),
                GearGrowth(omega * dt, zeta));
  }
  return 0;
}

// ---------------------------------------------------------------- --overhead

// The cost of the plastic law and of contacts as ratios to the elastic step, measured robustly
// on a noisy machine: the four variants of the frame (elastic, plastic, contacts, both) are
// stepped in turn, BLOCK steps each, ROUNDS times, so each round sees the same machine state;
// the ratio of each round is formed against that round's elastic block and the medians are
// reported (time per step is wall time; with 1 thread it equals the thread's CPU time).
int RunOverhead(int threads, int rounds, int block) {
  const Extras variants[] = {Extras::kNone, Extras::kPlastic, Extras::kContacts,
                             Extras::kPlasticContacts};
  const char* names[] = {"elastic", "plastic", "contacts", "plastic+contacts"};
  std::vector<std::unique_ptr<Simulation>> sims;
  for (Extras v : variants) {
    sims.push_back(
        std::make_unique<Simulation>(FrameWith(IntegratorKind::kGear5, true, v), threads));
    sims.back()->Advance(kWarmupSteps);
  }
  const std::size_t k = sims.size();
  std::vector<std::vector<double>> per_step(k), ratio(k);
  for (int r = 0; r < rounds; ++r) {
    std::vector<double> t(k);
    for (std::size_t j = 0; j < k; ++j) {
      const std::size_t v = (j + static_cast<std::size_t>(r)) % k;  // rotate the order
      const double w0 = WallSeconds();
      sims[v]->Advance(block);
      t[v] = (WallSeconds() - w0) / block;
    }
    for (std::size_t v = 0; v < k; ++v) {
      per_step[v].push_back(t[v]);
      ratio[v].push_back(t[v] / t[0]);
    }
  }
  auto median = [](std::vector<double> a) {
    std::sort(a.begin(), a.end());
    const std::size_t n = a.size();
    return n % 2 ? a[n / 2] : 0.5 * (a[n / 2 - 1] + a[n / 2]);
  };
  const double nodes = static_cast<double>(sims[0]->model().NumNodes());
  std::printf("frame %s: %.0f nodes, %zu elements, gear5, %d thread(s), %d rounds x %d steps\n",
              kFrameScene, nodes, sims[0]->model().NumElements(), threads, rounds, block);
  std::printf("%-18s %12s %16s %10s\n", "variant", "ms/step", "M node-steps/s", "ratio");
  for (std::size_t v = 0; v < k; ++v) {
    const double ms = 1e3 * median(per_step[v]);
    std::printf("%-18s %12.3f %16.3f %10.3f\n", names[v], ms, nodes / ms * 1e-3, median(ratio[v]));
    std::string why;
    if (!sims[v]->StateIsSane(1000.0, &why)) {
      std::fprintf(stderr, "%s: state not sane: %s\n", names[v], why.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string_view(argv[1]) == "--overhead") {
    const int threads = argc >= 3 ? std::max(1, std::atoi(argv[2])) : 1;
    const int rounds = argc >= 4 ? std::max(1, std::atoi(argv[3])) : 15;
    const int block = argc >= 5 ? std::max(1, std::atoi(argv[4])) : 20;
    return RunOverhead(threads, rounds, block);
  }
  if (argc >= 2 && std::string_view(argv[1]) == "--omega-max") {
    const std::string path = argc >= 3 ? argv[2] : kFrameScene;
    const int steps = argc >= 4 ? std::max(2, std::atoi(argv[3])) : 60;
    return RunOmegaMax(path, steps);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
