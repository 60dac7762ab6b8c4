#include "rubble/engine/model.hpp"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

#include "rubble/engine/adjacency.hpp"
#include "rubble/engine/beam_batch.hpp"
#include "rubble/engine/scatter.hpp"

namespace rubble {

namespace {

// Element frame at rest: e1 along the element; e3 the world Z projected normal to e1 (so
// that h of a horizontal member is vertical), or world X for (nearly) vertical members.
Mat3 RestFrame(const Vec3& d) {
  const Vec3 e1 = d.normalized();
  Vec3 ref = std::abs(e1.z()) < 0.99 ? Vec3::UnitZ() : Vec3::UnitX();
  Vec3 e3 = (ref - ref.dot(e1) * e1).normalized();
  Vec3 e2 = e3.cross(e1);
  Mat3 m;
  m.col(0) = e1;
  m.col(1) = e2;
  m.col(2) = e3;
  return m;
}

int MaxThreads() { return std::max(1, omp_get_max_threads()); }

// ---- The force evaluation's parts (Model::ComputeForces) ----------------------------------

// What the element pass reads and writes: the model's element arrays, so that the parts below
// run inside the parallel region without the Model.
struct ElementPass {
  const BeamParams* elements = nullptr;
  BeamLoads* loads = nullptr;  // per element, gathered per node
  bool plastic = false;
  bool commit = false;  // advance the plastic history and the failure rule (a real step)
  const PlasticParams* plastic_table = nullptr;
  const std::uint32_t* plastic_index = nullptr;
  PlasticState* plastic_state = nullptr;
  float* damage = nullptr;
  std::int8_t* pending_failure = nullptr;  // set in the pass, applied after it
  const std::int32_t* live = nullptr;      // the intact elements, in element order
  std::int64_t live_count = 0;
  BeamLoadsFn batch_loads = nullptr;  // the SIMD kernel of `width` lanes
  int width = 1;
};

// What the node loop reads.
struct NodeGather {
  const double* mass;
  const double* inertia;
  const Vec3* v;
  const Vec3* w;
  const std::int32_t* adj_offset;  // CSR node -> (element << 1 | end)
  const std::int32_t* adj;
  const BeamLoads* element_loads;
  const std::int32_t* load_offset;  // CSR node -> external load records
  const std::int32_t* load_index;
  const LoadRecord* loads;
  double load_factor;
  Vec3 gravity;  // load_factor x g
  double global_damping;
};

// A chunk's damping power and plastic work, and whether an element failed in it.
struct ChunkSums {
  double power = 0.0, plastic_work = 0.0;
  bool failed = false;
};

// A thread's lanes for the batch kernel.
struct ElementScratch {
  BeamKinematics kin[kMaxBeamBatch];
  double lane_power[kMaxBeamBatch];
  BeamLaneLaws laws;
};

// The intact elements, in element order.
void CollectIntact(const std::vector<std::uint8_t>& intact, std::vector<std::int32_t>& live) {
  live.clear();
  for (std::size_t e = 0; e < intact.size(); ++e) {
    if (intact[e]) live.push_back(static_cast<std::int32_t>(e));
  }
}

// Thread `tid`'s chunks [begin, stop) of `chunks`: the split by time, or by count where OpenMP
// gave another team than the split's.
std::pair<std::int64_t, std::int64_t> ThreadChunks(const WorkSplit& split, int tid, int team,
                                                   std::int64_t chunks) {
  if (team != split.team()) return {chunks * tid / team, chunks * (tid + 1) / team};
  return {split.begin(tid), split.begin(tid + 1)};
}

// The per-element laws of one element whose batch the lanes did not take: the return mapping
// and the failure rule (commit), the elastic forces, damping and the nodal loads. Returns the
// damping power; sets `failed` (and leaves no load) when the element fails now.
double ElementLaws(const ElementPass& pass, std::int32_t e, const BeamKinematics& k,
                   double& plastic_work, bool& failed) {
  const BeamParams& p = pass.elements[e];
  BeamForces f;
  const double twist = k.theta1.x() - k.theta0.x();
  if (pass.plastic) {
    PlasticState& h = pass.plastic_state[e];
    const PlasticParams& pp = pass.plastic_table[pass.plastic_index[e]];
    const PlasticUpdate u = PlasticReturn(p, pp, h, k.strain, k.theta0, k.theta1, pass.commit);
    if (pass.commit) {
      plastic_work += u.plastic_work;
      // For beta > 0 the failure index depends on the plastic history alone: it changes only
      // in a step that yields. For beta = 0 it follows the elastic state every step.
      if (pp.failure && (pp.beta <= 0 || u.yielded)) {
        FailureCause cause;
        const double index = FailureIndex(pp, h, u.strain_el, u.theta0_el, u.theta1_el, &cause);
        pass.damage[e] = static_cast<float>(std::min(index, 1.0));
        if (index >= 1.0) {  // fails now: removed after the pass, no load this step
          pass.pending_failure[e] = static_cast<std::int8_t>(cause);
          pass.loads[e] = BeamLoads{};
          failed = true;
          return 0.0;
        }
      }
    }
    BeamElasticForces(p, u.strain_el, u.theta0_el, u.theta1_el, twist, f);
  } else {
    BeamElasticForces(p, k.strain, k.theta0, k.theta1, twist, f);
  }
  const double power = BeamAddDamping(p, k, f);
  BeamNodalLoads(k, f, pass.loads[e]);
  return power;
}

// Batches [batch_begin, batch_end) of the intact elements, `width` lanes each in element order
// (a short last batch repeats its last element). The kinematics of a batch run in SIMD lanes
// (beam_batch.hpp), and so do the laws where every lane needs no more than the elastic trial
// this step (and, where every lane has it, the beta = 0 failure index); otherwise the laws run
// element by element (ElementLaws). Each lane gives its element's own result, so nothing
// depends on how batches are split between threads.
ChunkSums ElementChunk(const ElementPass& pass, const NodeState& s, std::int64_t batch_begin,
                       std::int64_t batch_end, ElementScratch& scratch) {
  ChunkSums sums;
  BeamLaneLaws& laws = scratch.laws;
  const int width = pass.width;
  for (std::int64_t bi = batch_begin; bi < batch_end; ++bi) {
    const std::int64_t k0 = bi * width;
    const int count = static_cast<int>(std::min<std::int64_t>(width, pass.live_count - k0));
    const BeamParams* lanes[kMaxBeamBatch];
    bool lane_laws = true;
    int index_lanes = 0;
    for (int j = 0; j < width; ++j) {
      const std::int32_t e = pass.live[k0 + std::min(j, count - 1)];
      lanes[j] = &pass.elements[e];
      laws.out[j] = &pass.loads[e];
      if (pass.plastic) {
        const PlasticParams& pp = pass.plastic_table[pass.plastic_index[e]];
        laws.params[j] = &pp;
        laws.state[j] = &pass.plastic_state[e];
        laws.damage[j] = &pass.damage[e];
        const bool index = pass.commit && pp.failure && pp.beta <= 0;
        index_lanes += index;
        lane_laws = lane_laws && !(index && pp.rotation_resultant);
      }
    }
    laws.failure_index = index_lanes > 0;
    lane_laws = lane_laws && (index_lanes == 0 || index_lanes == width);
    if (pass.batch_loads(lanes, lane_laws ? &laws : nullptr, s.x.data(), s.q.data(), s.v.data(),
                         s.w.data(), scratch.kin, scratch.lane_power)) {
      for (int j = 0; j < count; ++j) sums.power += scratch.lane_power[j];  // in element order
      continue;
    }
    for (int j = 0; j < count; ++j) {
      sums.power +=
          ElementLaws(pass, pass.live[k0 + j], scratch.kin[j], sums.plastic_work, sums.failed);
    }
  }
  return sums;
}

// The force and moment on node i: its elements' ends (branch-free: which end a node is follows
// no pattern the predictor learns; the force f1 on end 1 and -f1 on end 0, where f + (-1 x) is
// f - x exactly), gravity, global damping and its external loads. Returns the global damping's
// power.
double GatherNodeLoads(const NodeGather& g, std::int64_t i, NodeLoads& out) {
  Vec3 f = g.mass[i] * g.gravity;
  Vec3 t = Vec3::Zero();
  for (std::int32_t a = g.adj_offset[i]; a < g.adj_offset[i + 1]; ++a) {
    const std::int32_t code = g.adj[a];
    const BeamLoads& l = g.element_loads[code >> 1];
    const int end = code & 1;
    const double sign[2] = {-1.0, 1.0};
    const Vec3* moment[2] = {&l.t0, &l.t1};
    f += sign[end] * l.f1;
    t += *moment[end];
  }
  double power = 0.0;
  const double c = g.global_damping;
  if (c > 0.0) {
    f -= (c * g.mass[i]) * g.v[i];
    t -= (c * g.inertia[i]) * g.w[i];
    power = c * (g.mass[i] * g.v[i].squaredNorm() + g.inertia[i] * g.w[i].squaredNorm());
  }
  for (std::int32_t r = g.load_offset[i]; r < g.load_offset[i + 1]; ++r) {
    const LoadRecord& l = g.loads[g.load_index[r]];
    f += g.load_factor * l.force;
    t += g.load_factor * l.moment;
  }
  out.f[i] = f;
  out.t[i] = t;
  return power;
}

}  // namespace

Model::Model(const Scene& scene) {
  const std::size_t n = scene.nodes.size();
  NodeState& s = nodes_;
  s.x.resize(n);
  s.v.resize(n);
  s.w.resize(n);
  s.q.assign(n, Quat::Identity());
  s.mass.resize(n);
  s.inertia.resize(n);
  s.radius.resize(n);
  s.inv_mass.resize(n);
  s.inv_inertia.resize(n);
  s.support.resize(n);
  node_id_.resize(n);
  node_kind_.resize(n);
  node_storey_.resize(n);
  node_panel_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const NodeRecord& r = scene.nodes[i];
    const std::string where = scene.source_path + ": node id " + std::to_string(r.id);
    if (!r.mass || !(*r.mass > 0) || !std::isfinite(*r.mass)) {
      throw InputError(where + ": key 'mass': must be a positive finite mass");
    }
    if (!r.radius || !(*r.radius > 0) || !std::isfinite(*r.radius)) {
      throw InputError(where + ": key 'radius': must be a positive finite radius");
    }
    s.x[i] = r.x;
    s.mass[i] = *r.mass;
    s.radius[i] = *r.radius;
    // Uniform sphere, times the scene's rotational-inertia scale (1 unless asked).
    s.inertia[i] = 0.4 * s.mass[i] * s.radius[i] * s.radius[i] * scene.simulation.inertia_scale;
    s.support[i] = r.support;
    const bool fixed_x = r.support != Support::kFree;
    const bool fixed_r = r.support == Support::kClamped;
    if ((fixed_x && r.v.squaredNorm() > 0) || (fixed_r && r.w.squaredNorm() > 0)) {
      throw InputError(where + ": key 'v': a fixed node cannot have an initial velocity");
    }
    s.v[i] = r.v;
    s.w[i] = r.w;
    s.inv_mass[i] = fixed_x ? 0.0 : 1.0 / s.mass[i];
    s.inv_inertia[i] = fixed_r ? 0.0 : 1.0 / s.inertia[i];
    node_id_[i] = r.id;
    node_kind_[i] = r.kind;
    node_storey_[i] = r.storey;
    node_panel_[i] = r.panel;
  }
  x_initial_ = s.x;

  const std::size_t m = scene.elements.size();
  elements_.resize(m);
  element_kind_.resize(m);
  element_storey_.resize(m);
  for (std::size_t e = 0; e < m; ++e) {
    const ElementRecord& r = scene.elements[e];
    const Material& mat = scene.materials.at(r.material);
    const Section& sec = scene.sections.at(r.section);
    BeamParams& p = elements_[e];
    p.n0 = r.n0;
    p.n1 = r.n1;
    const Vec3 d = s.x[r.n1] - s.x[r.n0];
    p.L0 = d.norm();
    if (!(p.L0 > 0)) {
      throw InputError(scene.source_path + ": element " + std::to_string(e) +
                       ": key 'nodes': the two nodes coincide (zero length)");
    }
    p.EA = mat.E * sec.A;
    p.EIy = mat.E * sec.Iy;
    p.EIz = mat.E * sec.Iz;
    p.GJ = mat.G * sec.J;
    p.gamma_L = mat.gamma_L;
    p.gamma_T = mat.gamma_T;
    p.gamma_B = mat.gamma_B;
    const Quat rest(RestFrame(d));
    p.b0 = (s.q[r.n0].conjugate() * rest).normalized();
    p.b1 = (s.q[r.n1].conjugate() * rest).normalized();
    element_kind_[e] = r.kind;
    element_storey_[e] = r.storey;
  }
  intact_.assign(m, 1);
  live_.reserve(m);  // the step loop never allocates
  failure_time_.assign(m, kInf);
  failure_cause_.assign(m, 0);
  failures_.reserve(m);
  if (scene.plasticity.enabled) BuildPlasticity(scene);
  element_loads_.assign(m, BeamLoads{});

  // Node -> element adjacency (CSR), in element order: the gather is deterministic.
  NodeElementAdjacency adjacency = BuildNodeElementAdjacency(
      n, m, [&](std::size_t e, int end) { return end == 0 ? elements_[e].n0 : elements_[e].n1; });
  adj_offset_ = std::move(adjacency.offset);
  adj_ = std::move(adjacency.entry);
  // Orientations are integrated where an element reads them: at its ends (docs/model.md,
  // "Orientations of loose spheres"), or everywhere if the scene asks.
  if (!scene.simulation.orient_loose_spheres) {
    s.oriented.assign(n, 0);
    for (std::size_t i = 0; i < n; ++i) s.oriented[i] = adj_offset_[i + 1] > adj_offset_[i];
  }

  loads_ = scene.loads;
  NodeItems loads_at =
      BuildNodeItems(n, loads_.size(), [&](std::size_t r) { return loads_[r].node; });
  load_offset_ = std::move(loads_at.offset);
  load_index_ = std::move(loads_at.entry);
  for (std::size_t r = 0; r < loads_.size(); ++r) {
    if (loads_[r].moment.squaredNorm() > 0) moment_loads_.push_back(static_cast<std::int32_t>(r));
  }
  gravity_ = scene.simulation.gravity;
  global_damping_ = scene.simulation.global_damping;
  has_frame_ = scene.frame.has_value();
  if (has_frame_) frame_ = *scene.frame;
  beam_batch_ = BeamBatchKernel();
  // Two sums per chunk of the element loop, for every element intact (the step never grows it).
  const std::size_t chunks = (m + kChunkElements - 1) / kChunkElements;
  chunk_sums_.assign(2 * chunks, 0.0);
  element_split_.Reserve(static_cast<std::int64_t>(chunk_sums_.size() / 2), MaxThreads());
  thread_partials_.assign(static_cast<std::size_t>(MaxThreads()) * 8, 0.0);
  contacts_.Initialize(scene.contact, nodes_, elements_, scene.source_path);
  inertia_scale_ = scene.simulation.inertia_scale;
  if (scene.simulation.inertia_scale_auto) {
    // The inertia above carries no factor yet (the scene's inertia_scale is 1 with "auto").
    inertia_scale_ = ChooseInertiaScale();
    for (std::size_t i = 0; i < n; ++i) {
      s.inertia[i] *= inertia_scale_;
      s.inv_inertia[i] /= inertia_scale_;  // 0 (clamped) stays 0
    }
  }
}

void Model::BuildPlasticity(const Scene& scene) {
  const std::size_t m = elements_.size();
  plastic_ = true;
  plastic_table_.clear();
  plastic_index_.resize(m);
  std::map<std::array<double, 12>, std::uint32_t> table_of;  // exact values -> table entry
  plastic_state_.assign(m, PlasticState{});
  damage_.assign(m, 0.0f);
  pending_failure_.assign(m, 0);
  const PlasticityOptions& opt = scene.plasticity;
  // Material scatter: each element's strengths, its material's times its multipliers (all
  // elements of a material share its values without [scatter]).
  const bool scatter = scene.scatter.enabled;
  StrengthFactors factors;
  if (scatter) {
    factors = DrawStrengthFactors(scene);
    strength_f_y_.resize(m);
    strength_f_c_.resize(m);
    strength_eps_us_.resize(m);
  }
  for (std::size_t e = 0; e < m; ++e) {
    const ElementRecord& r = scene.elements[e];
    Material mat = scene.materials.at(r.material);
    const Section& sec = scene.sections.at(r.section);
    if (scatter) {
      mat.f_y *= factors.f_y[e];
      mat.f_c *= factors.f_c[e];
      mat.eps_us *= factors.eps_us[e];
      strength_f_y_[e] = mat.f_y;
      strength_f_c_[e] = mat.f_c;
      strength_eps_us_[e] = mat.eps_us;
    }
    if (!(sec.h > 0) || !(sec.rho_s > 0)) {
      throw InputError(scene.source_path + ": section '" + sec.name + "': key '" +
                       (sec.h > 0 ? "rho_s" : "h") + "': value '" +
                       FormatNumber(sec.h > 0 ? sec.rho_s : sec.h) +
                       "': the plastic law needs a rectangle (b, h) with rho_s > 0");
    }
    const BeamParams& b = elements_[e];
    PlasticParams p;
    p.enabled = true;
    const double ea = mat.E * sec.A;
    p.eps_y = sec.rho_s * sec.A * mat.f_y / ea;                        // N^y = rho_s A f_y
    p.eps_yc = sec.A * mat.f_c / ea;                                   // N^y_c = A f_c
    const double b_y = sec.t_s * sec.rho_s * sec.A * mat.f_y * sec.h;  // Eq. (BY)
    const double inertia[2] = {sec.Iy, sec.Iz};
    for (int a = 0; a < 2; ++a) {
      p.phi_y[a] = b_y * b.L0 / (mat.E * inertia[a]);
      // Eq. (DMy): Delta M^y = -eps t_s rho_s A h E_s, as an effective rotation.
      p.comp_coef[a] = sec.t_s * sec.rho_s * sec.A * sec.h * mat.E_s * b.L0 / (mat.E * inertia[a]);
    }
    p.psi = (r.kind == MemberKind::kBeam || r.kind == MemberKind::kSlab) ? opt.psi : 1.0;
    p.beta = opt.beta;
    p.eps_th = mat.eps_us;
    p.eps_thc = mat.eps_uc;
    p.phi_th = opt.rotation_threshold == RotationThreshold::kTable
                   ? 2.0 * mat.eps_us                  // the table's "~ 2 eps_u,s"
                   : 2.0 * mat.eps_us * b.L0 / sec.h;  // 2 eps_u,s L^e / h^e
    p.failure = opt.failure;
    p.rotation_resultant = opt.rotation_resultant;  // the same for every element: not a key
    const std::array<double, 12> key = {
        p.eps_y, p.eps_yc, p.phi_y[0], p.phi_y[1], p.comp_coef[0], p.comp_coef[1],
        p.psi,   p.beta,   p.eps_th,   p.eps_thc,  p.phi_th,       p.failure ? 1.0 : 0.0};
    const auto [it, added] =
        table_of.try_emplace(key, static_cast<std::uint32_t>(plastic_table_.size()));
    if (added) plastic_table_.push_back(p);
    plastic_index_[e] = it->second;
  }
}

double Model::ElasticEnergyOf(std::size_t e) const {
  const BeamParams& p = elements_[e];
  BeamKinematics k;
  const NodeState& s = nodes_;
  BeamComputeKinematics(p, s.x[p.n0], s.x[p.n1], s.q[p.n0], s.q[p.n1], s.v[p.n0], s.v[p.n1],
                        s.w[p.n0], s.w[p.n1], k);
  const double twist = k.theta1.x() - k.theta0.x();
  if (!plastic_) return BeamElasticEnergy(p, k.strain, k.theta0, k.theta1, twist);
  PlasticState h = plastic_state_[e];
  const PlasticUpdate u =
      PlasticReturn(p, plastic_params(e), h, k.strain, k.theta0, k.theta1, /*commit=*/false);
  return BeamElasticEnergy(p, u.strain_el, u.theta0_el, u.theta1_el, twist);
}

BeamLoads Model::ElementLoads(std::size_t e, const Vec3& x0, const Quat& q0, const Vec3& x1,
                              const Quat& q1) const {
  const BeamParams& p = elements_[e];
  const Vec3 zero = Vec3::Zero();
  BeamKinematics k;
  BeamComputeKinematics(p, x0, x1, q0, q1, zero, zero, zero, zero, k);
  const double twist = k.theta1.x() - k.theta0.x();
  BeamForces f;
  if (plastic_) {
    PlasticState h = plastic_state_[e];
    const PlasticUpdate u =
        PlasticReturn(p, plastic_params(e), h, k.strain, k.theta0, k.theta1, /*commit=*/false);
    BeamElasticForces(p, u.strain_el, u.theta0_el, u.theta1_el, twist, f);
  } else {
    BeamElasticForces(p, k.strain, k.theta0, k.theta1, twist, f);
  }
  BeamLoads out;
  BeamNodalLoads(k, f, out);
  return out;
}

void Model::RemoveElement(std::size_t e, double t, FailureCause cause) {
  if (!intact_[e]) return;
  removed_energy_ += ElasticEnergyOf(e);
  intact_[e] = 0;
  failure_time_[e] = t;
  failure_cause_[e] = static_cast<std::int8_t>(cause);
  failures_.push_back(FailureEvent{t, static_cast<std::int32_t>(e), cause});
  element_loads_[e] = BeamLoads{};
  live_dirty_ = true;
  contacts_.OnElementRemoved(elements_[e].n0, elements_[e].n1, intact_.data());
}

std::size_t Model::NumPlasticised() const {
  std::size_t count = 0;
  for (const PlasticState& h : plastic_state_) {
    bool any = h.eps_pl != 0;
    for (double r : h.rot_pl) any = any || r != 0;
    count += any ? 1 : 0;
  }
  return count;
}

std::size_t Model::NumYieldingNow() const {
  if (!plastic_) return 0;
  const NodeState& s = nodes_;
  std::size_t count = 0;
  for (std::size_t e = 0; e < elements_.size(); ++e) {
    if (!intact_[e]) continue;
    const BeamParams& p = elements_[e];
    BeamKinematics k;
    BeamComputeKinematics(p, s.x[p.n0], s.x[p.n1], s.q[p.n0], s.q[p.n1], s.v[p.n0], s.v[p.n1],
                          s.w[p.n0], s.w[p.n1], k);
    PlasticState h = plastic_state_[e];  // a copy: the trial is not committed
    count += PlasticReturn(p, plastic_params(e), h, k.strain, k.theta0, k.theta1,
                           /*commit=*/false)
                     .yielded
                 ? 1
                 : 0;
  }
  return count;
}

void Model::RecordServiceMoments() {
  if (!plastic_) return;
  const NodeState& s = nodes_;
  for (std::size_t e = 0; e < elements_.size(); ++e) {
    if (!intact_[e] || plastic_params(e).psi == 1.0) continue;
    const BeamParams& p = elements_[e];
    BeamKinematics k;
    BeamComputeKinematics(p, s.x[p.n0], s.x[p.n1], s.q[p.n0], s.q[p.n1], s.v[p.n0], s.v[p.n1],
                          s.w[p.n0], s.w[p.n1], k);
    PlasticState& h = plastic_state_[e];
    const PlasticUpdate u =
        PlasticReturn(p, plastic_params(e), h, k.strain, k.theta0, k.theta1, /*commit=*/false);
    const double f0 = 4 * u.theta0_el.y() + 2 * u.theta1_el.y();
    const double f1 = 2 * u.theta0_el.y() + 4 * u.theta1_el.y();
    h.service_sign[0] = f0 >= 0 ? 1 : -1;
    h.service_sign[1] = f1 >= 0 ? 1 : -1;
  }
}

void Model::FillDamage(std::vector<double>& damage, std::vector<double>& plastic) const {
  const std::size_t m = elements_.size();
  damage.resize(m);
  plastic.resize(m);
  for (std::size_t e = 0; e < m; ++e) {
    damage[e] = plastic_ ? (intact_[e] ? damage_[e] : 1.0) : 0.0;
    plastic[e] = plastic_ ? PlasticMeasure(plastic_params(e), plastic_state_[e]) : 0.0;
  }
}

double Model::MaxFailureIndex() const {
  if (!plastic_) return 0.0;
  double worst = 0.0;
  for (std::size_t e = 0; e < elements_.size(); ++e) {
    if (intact_[e]) worst = std::max(worst, static_cast<double>(damage_[e]));
  }
  return worst;
}

void Model::SetBeamBatchWidth(int width) {
  const BeamBatchChoice kernel = BeamBatchKernelOfWidth(width);
  if (kernel.loads == nullptr) {
    throw std::invalid_argument("Model::SetBeamBatchWidth: no element kernel of width " +
                                std::to_string(width) + " in this build or CPU");
  }
  beam_batch_ = kernel;  // the chunks are of elements: their sums and split stay as they are
}

double Model::ComputeForces(NodeLoads& out, bool commit) {
  if (live_dirty_) {  // after failures
    CollectIntact(intact_, live_);
    live_dirty_ = false;
  }
  ElementPass pass;
  pass.elements = elements_.data();
  pass.loads = element_loads_.data();
  pass.plastic = plastic_;
  pass.commit = commit;
  pass.plastic_table = plastic_table_.data();
  pass.plastic_index = plastic_index_.data();
  pass.plastic_state = plastic_state_.data();
  pass.damage = damage_.data();
  pass.pending_failure = pending_failure_.data();
  pass.live = live_.data();
  pass.live_count = static_cast<std::int64_t>(live_.size());
  pass.batch_loads = beam_batch_.loads;
  pass.width = beam_batch_.width;
  const NodeGather gather{nodes_.mass.data(),    nodes_.inertia.data(), nodes_.v.data(),
                          nodes_.w.data(),       adj_offset_.data(),    adj_.data(),
                          element_loads_.data(), load_offset_.data(),   load_index_.data(),
                          loads_.data(),         load_factor_,          load_factor_ * gravity_,
                          global_damping_};
  const std::int64_t batches = (pass.live_count + pass.width - 1) / pass.width;
  const std::int64_t n = static_cast<std::int64_t>(nodes_.size());
  const int nt = threads_ > 0 ? threads_ : MaxThreads();
  const std::int64_t chunk_batches = ChunkBatches();
  const std::int64_t chunks = (batches + chunk_batches - 1) / chunk_batches;
  std::fill(thread_partials_.begin(), thread_partials_.end(), 0.0);
  double* partials = thread_partials_.data();
  double* chunk_sums = chunk_sums_.data();  // sized for every element at construction
  const NodeState& s = nodes_;
  element_split_.Split(chunks, nt);
  WorkSplit& split = element_split_;
#pragma omp parallel num_threads(nt)
  {
    // The element laws (docs/engine.md, model.hpp): this thread's contiguous range of chunks,
    // each chunk's damping power and plastic work into its own slot.
    const int tid = omp_get_thread_num();
    const auto [chunk_begin, chunk_stop] = ThreadChunks(split, tid, omp_get_num_threads(), chunks);
    ElementScratch scratch;
    scratch.laws.plastic = pass.plastic;
    bool failed = false;
    for (std::int64_t chunk = chunk_begin; chunk < chunk_stop; ++chunk) {
      const std::uint64_t chunk_start = WorkSplit::Ticks();
      const ChunkSums sums = ElementChunk(pass, s, chunk * chunk_batches,
                                          std::min(batches, (chunk + 1) * chunk_batches), scratch);
      chunk_sums[2 * chunk] = sums.power;
      chunk_sums[2 * chunk + 1] = sums.plastic_work;
      failed = failed || sums.failed;
      split.Record(chunk, WorkSplit::Ticks() - chunk_start);
    }
#pragma omp barrier
    // The node loads, gathered from the element ends the pass wrote.
    double power = 0.0;
#pragma omp for schedule(static)
    for (std::int64_t i = 0; i < n; ++i) power += GatherNodeLoads(gather, i, out);
    partials[tid * 8] = power;  // one cache line per thread
    partials[tid * 8 + 2] = failed ? 1.0 : 0.0;
  }
  contacts_.AddForces(nodes_, intact_.data(), out, nt, time_, commit);
  // Sums in chunk order, then thread order: neither depends on the thread count or the split.
  double total = 0.0, any_failed = 0.0;
  for (std::int64_t chunk = 0; chunk < chunks; ++chunk) {
    total += chunk_sums[2 * chunk];
    plastic_work_ += chunk_sums[2 * chunk + 1];
  }
  for (int t = 0; t < nt; ++t) {
    total += partials[t * 8];  // global damping, from the node loop
    any_failed += partials[t * 8 + 2];
  }
  if (any_failed > 0) {
    for (const std::int32_t e : live_) {  // in element order
      if (pending_failure_[e]) {
        RemoveElement(e, time_, static_cast<FailureCause>(pending_failure_[e]));
        pending_failure_[e] = 0;
      }
    }
  }
  return total;
}

void Model::AccumulateExternalWork(double dt) {
  AccumulateMomentWork(dt);
  contact_dissipated_ += dt * contacts_.DissipatedPower(nodes_, threads_);
}

void Model::AccumulateExternalWorkInTeam(double dt) {
  const double power = contacts_.DissipatedPowerInTeam(nodes_);
  if (omp_get_thread_num() != 0) return;
  AccumulateMomentWork(dt);
  contact_dissipated_ += dt * power;
}

void Model::AccumulateMomentWork(double dt) {
  for (const std::int32_t r : moment_loads_) {
    const LoadRecord& l = loads_[r];
    moment_work_ += dt * l.moment.dot(nodes_.w[l.node]);
  }
}

double Model::KineticEnergy() const {
  const NodeState& s = nodes_;
  double k = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    k += 0.5 * (s.mass[i] * s.v[i].squaredNorm() + s.inertia[i] * s.w[i].squaredNorm());
  }
  return k;
}

Energies Model::ComputeEnergies() const {
  const NodeState& s = nodes_;
  Energies en;
  for (std::size_t i = 0; i < s.size(); ++i) {
    en.kinetic += 0.5 * (s.mass[i] * s.v[i].squaredNorm() + s.inertia[i] * s.w[i].squaredNorm());
    en.gravitational -= s.mass[i] * gravity_.dot(s.x[i]);
  }
  for (std::size_t e = 0; e < elements_.size(); ++e) {
    if (intact_[e]) en.elastic += ElasticEnergyOf(e);
  }
  en.plastic = plastic_work_;
  for (const LoadRecord& l : loads_) {
    en.external -= l.force.dot(s.x[l.node] - x_initial_[l.node]);
  }
  en.external -= moment_work_;
  en.damping = dissipated_damping_;
  en.removed = removed_energy_;
  en.contact_elastic = contacts_.ElasticEnergy(s, intact_.data());
  en.contact_dissipated = contact_dissipated_;
  return en;
}

void Model::SaveState(Checkpoint& cp) const {
  const NodeState& s = nodes_;
  cp.Put("model/x", s.x);
  cp.Put("model/v", s.v);
  cp.Put("model/q", s.q);
  cp.Put("model/w", s.w);
  cp.Put("model/intact", intact_);
  cp.Put("model/failure_time", failure_time_);
  cp.Put("model/failure_cause", failure_cause_);
  // The failure events, in the order they happened.
  const std::size_t f = failures_.size();
  std::vector<double> event_time(f);
  std::vector<std::int32_t> event_element(f);
  std::vector<std::int8_t> event_cause(f);
  for (std::size_t k = 0; k < f; ++k) {
    event_time[k] = failures_[k].time;
    event_element[k] = failures_[k].element;
    event_cause[k] = static_cast<std::int8_t>(failures_[k].cause);
  }
  cp.Put("model/failures/time", event_time);
  cp.Put("model/failures/element", event_element);
  cp.Put("model/failures/cause", event_cause);
  if (plastic_) {
    const std::size_t m = plastic_state_.size();
    std::vector<double> eps(m), rot(4 * m), damage(m);
    std::vector<std::int8_t> sign(2 * m);
    for (std::size_t e = 0; e < m; ++e) {
      const PlasticState& h = plastic_state_[e];
      eps[e] = h.eps_pl;
      for (int j = 0; j < 4; ++j) rot[4 * e + j] = h.rot_pl[j];
      sign[2 * e] = h.service_sign[0];
      sign[2 * e + 1] = h.service_sign[1];
      damage[e] = damage_[e];  // float -> double -> float is exact
    }
    cp.Put("model/plastic/eps_pl", eps);
    cp.PutBytes("model/plastic/rot_pl", StateType::kF64, m, 4, rot.data());
    cp.PutBytes("model/plastic/service_sign", StateType::kI8, m, 2, sign.data());
    cp.Put("model/plastic/damage", damage);
  }
  ForEachCheckpointScalar(*this, [&cp](const char* name, const double& v) {
    cp.PutScalar(std::string("model/scalar/") + name, v);
  });
  contacts_.SaveState(cp);
}

void Model::RestoreState(const Checkpoint& cp) {
  NodeState& s = nodes_;
  contacts_.ThawSleeping(s);  // the inverse masses of the spheres asleep now, as built
  const std::int64_t n = static_cast<std::int64_t>(s.size());
  const std::int64_t m = static_cast<std::int64_t>(elements_.size());
  cp.Get("model/x", s.x, n);
  cp.Get("model/v", s.v, n);
  cp.Get("model/q", s.q, n);
  cp.Get("model/w", s.w, n);
  cp.Get("model/intact", intact_, m);
  cp.Get("model/failure_time", failure_time_, m);
  cp.Get("model/failure_cause", failure_cause_, m);
  std::vector<double> event_time;
  std::vector<std::int32_t> event_element;
  std::vector<std::int8_t> event_cause;
  cp.Get("model/failures/time", event_time);
  const std::int64_t f = static_cast<std::int64_t>(event_time.size());
  cp.Get("model/failures/element", event_element, f);
  cp.Get("model/failures/cause", event_cause, f);
  failures_.clear();  // keeps the capacity reserved to the element count
  for (std::int64_t k = 0; k < f; ++k) {
    if (event_element[k] < 0 || event_element[k] >= m) {
      throw InputError("checkpoint array 'model/failures/element': element " +
                       std::to_string(event_element[k]) + " out of range");
    }
    failures_.push_back(
        FailureEvent{event_time[k], event_element[k], static_cast<FailureCause>(event_cause[k])});
  }
  if (plastic_) {
    std::vector<double> eps, rot, damage;
    std::vector<std::int8_t> sign;
    cp.Get("model/plastic/eps_pl", eps, m);
    std::vector<std::uint8_t> bytes;
    cp.GetBytes("model/plastic/rot_pl", StateType::kF64, 4, m, &bytes, nullptr);
    rot.resize(4 * static_cast<std::size_t>(m));
    if (!bytes.empty()) std::memcpy(rot.data(), bytes.data(), bytes.size());
    cp.GetBytes("model/plastic/service_sign", StateType::kI8, 2, m, &bytes, nullptr);
    sign.resize(2 * static_cast<std::size_t>(m));
    if (!bytes.empty()) std::memcpy(sign.data(), bytes.data(), bytes.size());
    cp.Get("model/plastic/damage", damage, m);
    for (std::int64_t e = 0; e < m; ++e) {
      PlasticState& h = plastic_state_[e];
      h.eps_pl = eps[e];
      for (int j = 0; j < 4; ++j) h.rot_pl[j] = rot[4 * e + j];
      h.service_sign[0] = sign[2 * e];
      h.service_sign[1] = sign[2 * e + 1];
      damage_[e] = static_cast<float>(damage[e]);
      pending_failure_[e] = 0;
    }
  }
  // The scalars after the first kFormerScalars came after run-file format 1: 0 where the
  // checkpoint of an older rubble has none.
  int k = 0;
  if (cp.Find("model/scalars") != nullptr) {
    // The layout before the named scalars: the former scalars in ForEachCheckpointScalar's
    // order, one array (checkpoints of runs started by an older rubble resume as before).
    double scalars[kFormerScalars];
    cp.GetBytes("model/scalars", StateType::kF64, 1, kFormerScalars, nullptr, scalars);
    ForEachCheckpointScalar(*this, [&](const char*, double& v) {
      v = k < kFormerScalars ? scalars[k] : 0.0;
      ++k;
    });
  } else {
    ForEachCheckpointScalar(*this, [&cp, &k](const char* name, double& v) {
      const std::string key = std::string("model/scalar/") + name;
      v = k >= kFormerScalars && cp.Find(key) == nullptr ? 0.0 : cp.GetScalar<double>(key);
      ++k;
    });
  }
  // Failed elements carry no load into the node gather; the element list is rebuilt.
  for (std::int64_t e = 0; e < m; ++e) {
    if (!intact_[e]) element_loads_[e] = BeamLoads{};
  }
  live_dirty_ = true;
  contacts_.RestoreState(cp, s.size());
  contacts_.FreezeSleeping(s, intact_.data());  // the checkpoint's sleeping spheres frozen again
}

Model::RowBounds Model::GershgorinRows(double inv_inertia_factor, StabilityEstimate* est) const {
  // Gershgorin bound on the rows of M^-1/2 K M^-1/2 of the linearised, assembled system,
  // with each element's local stiffness blocks (axial, two bending planes, torsion).
  const NodeState& s = nodes_;
  const std::size_t n = s.size();
  std::vector<double> trans(n, 0.0), rot(n, 0.0);
  std::vector<double> trans_max(n, 0.0), rot_max(n, 0.0);
  std::vector<std::int32_t> trans_arg(n, -1), rot_arg(n, -1);
  for (std::size_t e = 0; e < elements_.size(); ++e) {
    const BeamParams& p = elements_[e];
    const double L = p.L0;
    for (int end = 0; end < 2; ++end) {
      const std::int32_t a = end == 0 ? p.n0 : p.n1;
      const std::int32_t b = end == 0 ? p.n1 : p.n0;
      const double sa = std::sqrt(s.inv_mass[a]), sb = std::sqrt(s.inv_mass[b]);
      const double ra = std::sqrt(s.inv_inertia[a] * inv_inertia_factor);
      const double rb = std::sqrt(s.inv_inertia[b] * inv_inertia_factor);
      const double k_ax = p.EA / L;
      double row_t = k_ax * sa * (sa + sb);
      double row_r = p.GJ / L * ra * (ra + rb);
      for (double ei : {p.EIy, p.EIz}) {
        const double k12 = 12 * ei / (L * L * L), k6 = 6 * ei / (L * L);
        const double k4 = 4 * ei / L, k2 = 2 * ei / L;
        row_t = std::max(row_t, sa * (k12 * sa + k6 * ra + k12 * sb + k6 * rb));
        row_r = std::max(row_r, ra * (k6 * sa + k4 * ra + k6 * sb + k2 * rb));
      }
      trans[a] += row_t;
      rot[a] += row_r;
      if (row_t > trans_max[a]) {
        trans_max[a] = row_t;
        trans_arg[a] = static_cast<std::int32_t>(e);
      }
      if (row_r > rot_max[a]) {
        rot_max[a] = row_r;
        rot_arg[a] = static_cast<std::int32_t>(e);
      }
    }
  }
  RowBounds bounds;
  double best = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    bounds.trans = std::max(bounds.trans, trans[i]);
    bounds.rot = std::max(bounds.rot, rot[i]);
    if (!est) continue;
    if (trans[i] > best) {
      best = trans[i];
      est->node = static_cast<std::int32_t>(i);
      est->element = trans_arg[i];
      est->mode = StabilityMode::kTranslational;
    }
    if (rot[i] > best) {
      best = rot[i];
      est->node = static_cast<std::int32_t>(i);
      est->element = rot_arg[i];
      est->mode = StabilityMode::kRotational;
    }
  }
  return bounds;
}

double Model::ChooseInertiaScale() const {
  // The rotational rows fall as the factor grows (as 1/scale, their coupling terms as
  // 1/sqrt(scale)), the translational ones only through their coupling terms: bisect on the
  // factor for the point where the rotational rows stop bounding omega_max. Scaling further
  // would buy only the coupling terms' few per cent of dt and bias the rotations more.
  const double contact = contacts_.EstimateStability(nodes_).omega;
  auto excess = [&](double scale) {
    const RowBounds b = GershgorinRows(1.0 / scale, nullptr);
    return b.rot - std::max(b.trans, contact * contact);
  };
  if (excess(1.0) <= 0) return 1.0;
  double lo = 1.0, hi = kAutoInertiaScaleMax;
  if (excess(hi) > 0) return hi;
  while (hi - lo > 1e-3 * lo) {
    const double mid = 0.5 * (lo + hi);
    (excess(mid) > 0 ? lo : hi) = mid;
  }
  return hi;
}

StabilityEstimate Model::EstimateStability() const {
  StabilityEstimate est;
  const RowBounds rows = GershgorinRows(1.0, &est);
  const double best = std::max(rows.trans, rows.rot);
  est.omega_max = std::sqrt(best);
  const ContactStability contact = contacts_.EstimateStability(nodes_);
  if (contact.omega > est.omega_max) {
    est.omega_max = contact.omega;
    est.node = contact.omega_node;
    est.element = -1;
    est.mode = StabilityMode::kContact;
  }
  est.damping_rate = contact.damping_rate;
  est.damping_node = contact.damping_node;
  if (global_damping_ > est.damping_rate) est.damping_rate = global_damping_;
  return est;
}

std::string Model::DescribeElement(std::int32_t e) const {
  if (e < 0 || static_cast<std::size_t>(e) >= elements_.size()) return "no element";
  const BeamParams& p = elements_[e];
  std::ostringstream os;
  os << "element " << e << " (" << ToString(element_kind_[e]);
  if (element_storey_[e] >= 0) os << ", storey " << element_storey_[e];
  os << ", nodes " << node_id_[p.n0] << "-" << node_id_[p.n1] << ", L0 = " << p.L0 << " m)";
  return os.str();
}

std::string Model::DescribeStability(const StabilityEstimate& s) const {
  std::string text = std::string(ToString(s.mode)) + " mode";
  if (s.element >= 0) text += " of " + DescribeElement(s.element);
  return text;
}

void Model::FillRunStatic(RunStatic& run) const {
  const NodeState& s = nodes_;
  const std::size_t n = s.size(), m = elements_.size();
  run.node_id = node_id_;
  run.mass = s.mass;
  run.radius = s.radius;
  run.inertia = s.inertia;
  run.support.resize(n);
  for (std::size_t i = 0; i < n; ++i) run.support[i] = static_cast<std::int8_t>(s.support[i]);
  run.initial_position = x_initial_;
  run.connectivity.resize(2 * m);
  run.rest_length.resize(m);
  for (std::size_t e = 0; e < m; ++e) {
    run.connectivity[2 * e] = elements_[e].n0;
    run.connectivity[2 * e + 1] = elements_[e].n1;
    run.rest_length[e] = elements_[e].L0;
  }
  run.has_plasticity = plastic_;
  run.strength_f_y = strength_f_y_;
  run.strength_f_c = strength_f_c_;
  run.strength_eps_us = strength_eps_us_;
  run.has_frame = has_frame_;
  if (has_frame_) {
    run.frame = frame_;
    run.node_kind.resize(n);
    run.node_storey = node_storey_;
    run.node_panel = node_panel_;
    for (std::size_t i = 0; i < n; ++i) run.node_kind[i] = static_cast<std::int8_t>(node_kind_[i]);
    run.element_kind.resize(m);
    run.element_storey = element_storey_;
    for (std::size_t e = 0; e < m; ++e)
      run.element_kind[e] = static_cast<std::int8_t>(element_kind_[e]);
  }
}

}  // namespace rubble
