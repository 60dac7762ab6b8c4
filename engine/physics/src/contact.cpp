// Contacts: overlap-volume law, exclusion rule, Verlet list over a hashed cell grid.
// Reference: contact.hpp and docs/contacts.md.
// GCC notes that the lane helpers it instantiates for four lanes would pass them in memory if
// called from code without AVX: they are not (SumOwnerPairsAvx inlines every one of them, as
// beam_batch.cpp's AvxWidth; its disassembly calls no lane helper).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

#include "rubble/engine/contact.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include "rubble/engine/adjacency.hpp"
#include "rubble/engine/beam.hpp"
#include "rubble/engine/model.hpp"

namespace rubble {

namespace {

// Below this t = delta / S the lens integral uses its series (the logarithm would cancel).
constexpr double kLensSeriesLimit = 0.25;
// Series terms: t^k / k with t < 0.25 is below 1e-17 relative for k > 30.
constexpr int kLensSeriesTerms = 30;
// Cell coordinates are clamped to this magnitude (positions of a blown-up run).
constexpr double kMaxCellCoordinate = 1 << 29;
// Automatic skin as a fraction of the mean radius.
constexpr double kAutoSkinFraction = 0.25;
// Loops over fewer items run on one thread: a parallel region costs more than they do
// (and much more on a loaded machine, where a descheduled thread stalls the barrier).
constexpr std::int64_t kMinParallel = 4096;
// Pass 1 asks for the receiver's state this many pairs ahead (SumOwnerPairsLanes).
constexpr std::int32_t kPrefetchPairs = 16;

int Threads(int threads) { return threads > 0 ? threads : std::max(1, omp_get_max_threads()); }

// ---- Sphere pairs in SIMD lanes ------------------------------------------------------------
//
// SpherePairContact is bound by one dependent chain per pair (sqrt, division, the relative
// velocity, the friction); W pairs in the lanes of one set of registers run W chains for
// about the price of one. The law is contact.hpp's kernel (LensContactGeometry, PairLaw,
// ViscousTangentialForce) on W-lane packs: two lanes (SSE2) in the default x86-64 build,
// four (AVX) where the CPU has it (SumOwnerPairs, chosen at run time as the element kernel's
// width). Every listed pair that touches goes through these lanes (a short batch repeats its
// last pair in the lanes left), so a pair's result never depends on its partners, on the
// width or on how the list is split among threads. Lanes off the common path (coincident
// centres, one sphere inside the other) are flagged and redone by SpherePairContact.
// A batch's loads and power are written only for the lanes that touch and read only there;
// the pass keeps one PairBatch for all its batches and clears only the flags (Reset):
// constructing one per batch zeroed W lanes of four vectors (1.6 % of the pass's instructions
// in the heap, docs/PERFORMANCE.md).
template <int W>
struct PairBatch {
  PairLoads loads[W];
  double power[W] = {};
  bool hit[W] = {};
  bool fallback[W] = {};
  void Reset() {
    for (int l = 0; l < W; ++l) hit[l] = fallback[l] = false;
  }
};

#if RUBBLE_SIMD
template <int W>
inline void SpherePairBatch(const ContactCoefficients& c, const Vec3* x, const Vec3* v,
                            const Vec3* w, const double* radius, const std::int32_t* a,
                            const std::int32_t* b, PairBatch<W>& out) {
  using L = simd::Pack<W>;
  using V = simd::V3<L>;
  using simd::Splat;
  const V xa = simd::Gather3<L>([&](int l) -> const Vec3& { return x[a[l]]; });
  const V xb = simd::Gather3<L>([&](int l) -> const Vec3& { return x[b[l]]; });
  const L ra = simd::Gather<L>([&](int l) { return radius[a[l]]; });
  const L rb = simd::Gather<L>([&](int l) { return radius[b[l]]; });
  const V dx = xb - xa;
  const L d2 = simd::Dot(dx, dx);
  const L rs = ra + rb;
  const auto touch = d2 < rs * rs;  // lane masks: all ones or zero
  if (!simd::Any(touch)) return;
  const L d = simd::Sqrt(d2);
  const L dr = ra - rb;
  const L abs_dr = dr < Splat<L>(0.0) ? -dr : dr;
  const auto common = (d > abs_dr) & (d > Splat<L>(1e-12) * rs);
  const V va = simd::Gather3<L>([&](int l) -> const Vec3& { return v[a[l]]; });
  const V vb = simd::Gather3<L>([&](int l) -> const Vec3& { return v[b[l]]; });
  const V wa = simd::Gather3<L>([&](int l) -> const Vec3& { return w[a[l]]; });
  const V wb = simd::Gather3<L>([&](int l) -> const Vec3& { return w[b[l]]; });
  V f, fd, ta, tb;
  L p;
  // Both branches of the friction in all lanes; the Coulomb one is discarded where it is not
  // taken (also where vt2 = 0, which it would divide by).
  PairLaw(
      c, LensContactGeometry(dx, d, ra, rb), va, vb, wa, wb,
      [&](L fn, const V&, const V& vt, L vt2, L, L& pt) {
        return ViscousTangentialForce(c, fn, vt, vt2, pt);
      },
      f, fd, ta, tb, p);
  for (int l = 0; l < W; ++l) {
    if (!touch[l]) continue;
    if (!common[l]) {
      out.fallback[l] = true;
      continue;
    }
    out.hit[l] = true;
    out.power[l] = p[l];
    out.loads[l].f = simd::Lane(f, l);
    out.loads[l].fd = simd::Lane(fd, l);
    out.loads[l].ta = simd::Lane(ta, l);
    out.loads[l].tb = simd::Lane(tb, l);
  }
}
#else
template <int W>
inline void SpherePairBatch(const ContactCoefficients&, const Vec3*, const Vec3*, const Vec3*,
                            const double*, const std::int32_t*, const std::int32_t*,
                            PairBatch<W>& out) {
  for (int l = 0; l < W; ++l) out.fallback[l] = true;  // no vector extensions: one at a time
}
#endif

// The pair lanes' widths: kPairLanes in this build's own instructions; 4 also in a build
// without AVX (GCC) on a CPU that has it, through SumOwnerPairsAvx (simd.hpp,
// RUBBLE_SIMD_AVX_DISPATCH).
#if RUBBLE_SIMD && defined(__AVX__)
constexpr int kPairLanes = 4;
#elif RUBBLE_SIMD
constexpr int kPairLanes = 2;
#else
constexpr int kPairLanes = 1;
#endif

// Resizes without shrinking the capacity; growth is geometric (amortised).
template <typename T>
void GrowTo(std::vector<T>& v, std::size_t n) {
  if (v.capacity() < n) v.reserve(std::max(n, v.capacity() + v.capacity() / 2));
  v.resize(n);
}

inline std::uint32_t HashCell(std::int32_t x, std::int32_t y, std::int32_t z) {
  // Large primes (Teschner et al., "Optimized spatial hashing for collision detection").
  return (static_cast<std::uint32_t>(x) * 73856093u) ^ (static_cast<std::uint32_t>(y) * 19349663u) ^
         (static_cast<std::uint32_t>(z) * 83492791u);
}

inline std::int32_t CellCoordinate(double x, double inv_cell) {
  const double c = std::floor(x * inv_cell);
  return static_cast<std::int32_t>(std::clamp(c, -kMaxCellCoordinate, kMaxCellCoordinate));
}

// The 13 neighbouring cells "after" a cell (half shell), plus the cell itself first.
constexpr int kHalfShell[14][3] = {{0, 0, 0},   {1, 0, 0},  {-1, 1, 0}, {0, 1, 0},  {1, 1, 0},
                                   {-1, -1, 1}, {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1},
                                   {1, 0, 1},   {-1, 1, 1}, {0, 1, 1},  {1, 1, 1}};

}  // namespace

// ---------------------------------------------------------------- geometry

double LensVolumeIntegral(double r1, double r2, double delta) {
  if (!(delta > 0.0)) return 0.0;
  const double s = r1 + r2, dd = r1 - r2;
  const double delta_full = s - std::abs(dd);  // smaller sphere fully inside beyond this
  const double x = std::min(delta, delta_full);
  const double t = x / s;
  double g;  // int_0^x u^2 / (s - u) du
  if (t < kLensSeriesLimit) {
    double term = t * t * t, sum = 0.0;
    for (int k = 3; k < 3 + kLensSeriesTerms; ++k) {
      sum += term / k;
      term *= t;
    }
    g = s * s * sum;
  } else {
    g = s * s * (-std::log1p(-t) - t - 0.5 * t * t);
  }
  double integral = (kPi / 12.0) * (s * x * x * x - 0.25 * x * x * x * x - 3.0 * dd * dd * g);
  if (delta > delta_full) integral += LensVolume(r1, r2, delta) * (delta - delta_full);
  return integral;
}

double CapVolumeIntegral(double r, double h) {
  if (!(h > 0.0)) return 0.0;
  const double x = std::min(h, 2.0 * r);
  double integral = kPi * (r * x * x * x / 3.0 - x * x * x * x / 12.0);
  if (h > x) integral += CapVolume(r, h) * (h - x);
  return integral;
}

// ---------------------------------------------------------------- set-up

void ContactModel::Initialize(const ContactOptions& options, const NodeState& s,
                              const std::vector<BeamParams>& elements, const std::string& source) {
  options_ = options;
  built_ = false;
  dirty_ = true;
  if (!options_.enabled) return;
  options_.Validate(source);

  const std::size_t n = s.size();
  x_rest_ = s.x;
  held_.resize(n);
  double r_sum = 0.0;
  r_max_ = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    held_[i] = s.inv_mass[i] == 0.0 ? 1 : 0;
    r_sum += s.radius[i];
    r_max_ = std::max(r_max_, s.radius[i]);
  }
  skin_ = options_.skin > 0.0 ? options_.skin
                              : kAutoSkinFraction * (n > 0 ? r_sum / static_cast<double>(n) : 0.0);
  if (!(skin_ > 0.0)) skin_ = kAutoSkinFraction * std::max(r_max_, 1e-3);

  // Node -> (element, other node), in element order: adjacency.hpp's builder, with the node
  // at the element's other end beside each entry.
  bonds_ = BuildNodeElementAdjacency(n, elements.size(), [&](std::size_t e, int end) {
    return end == 0 ? elements[e].n0 : elements[e].n1;
  });
  bond_node_.resize(bonds_.entry.size());
  for (std::size_t k = 0; k < bonds_.entry.size(); ++k) {
    const BeamParams& p = elements[NodeElementAdjacency::Element(bonds_.entry[k])];
    bond_node_[k] = NodeElementAdjacency::End(bonds_.entry[k]) == 0 ? p.n1 : p.n0;
  }
  rule_b_possible_ = false;
  // Rule (b) can only matter if some two-hop pair overlaps at rest.
  for (std::size_t a = 0; a < n && !rule_b_possible_; ++a) {
    for (std::int32_t k = bonds_.offset[a]; k < bonds_.offset[a + 1] && !rule_b_possible_; ++k) {
      const std::int32_t mid = bond_node_[k];
      for (std::int32_t l = bonds_.offset[mid]; l < bonds_.offset[mid + 1]; ++l) {
        const std::int32_t b = bond_node_[l];
        if (b == static_cast<std::int32_t>(a)) continue;
        const double rs = s.radius[a] + s.radius[b];
        if ((x_rest_[a] - x_rest_[b]).squaredNorm() < rs * rs) {
          rule_b_possible_ = true;
          break;
        }
      }
    }
  }
  thread_partials_.assign(static_cast<std::size_t>(Threads(0)) * 8, 0.0);
  extra_pairs_.clear();
  extra_pairs_.reserve(256);
  springs_ = options_.friction == FrictionLaw::kSpring;
  pair_xi_.clear();
  extra_xi_.clear();
  ground_xi_.assign(springs_ ? n : 0, Vec3::Zero());
  spring_time_ = 0.0;
  spring_time_set_ = false;
  stats_ = ContactStats{};
  stats_.skin = skin_;
  sleep_on_ = options_.sleep_velocity > 0.0;
  sleep_v2_ = options_.sleep_velocity * options_.sleep_velocity;
  asleep_ = 0;
  const std::size_t ns = sleep_on_ ? n : 0;
  sleep_.assign(ns, kAwake);
  sleep_skip_.assign(ns, 0);
  sleep_fast_.assign(ns, 0);
  sleep_free_.assign(ns, 0);
  slow_since_.assign(ns, -1.0);
  sleep_inv_mass_.assign(ns, 0.0);
  sleep_inv_inertia_.assign(ns, 0.0);
  for (std::size_t i = 0; i < ns; ++i) {  // every element is intact at the start
    sleep_free_[i] = !held_[i] && bonds_.offset[i + 1] == bonds_.offset[i] ? 1 : 0;
  }
}

// ---------------------------------------------------------------- exclusion rule

bool ContactModel::Excluded(const NodeState& s, std::int32_t a, std::int32_t b,
                            const std::uint8_t* intact) const {
  // (a) an intact element joins them. When it is removed, OnElementRemoved puts the pair on
  // the extra list until the next build.
  for (std::int32_t k = bonds_.offset[a]; k < bonds_.offset[a + 1]; ++k) {
    if (bond_node_[k] == b && intact[BondElement(k)]) return true;
  }
  // (b) overlapping at rest and joined through two intact elements. A removal may end it:
  // OnElementRemoved then asks for a rebuild.
  if (!rule_b_possible_) return false;
  const double rs = s.radius[a] + s.radius[b];
  if (!((x_rest_[a] - x_rest_[b]).squaredNorm() < rs * rs)) return false;
  for (std::int32_t k = bonds_.offset[a]; k < bonds_.offset[a + 1]; ++k) {
    if (!intact[BondElement(k)]) continue;
    const std::int32_t mid = bond_node_[k];
    for (std::int32_t l = bonds_.offset[mid]; l < bonds_.offset[mid + 1]; ++l) {
      if (bond_node_[l] == b && intact[BondElement(l)]) return true;
    }
  }
  return false;
}

void ContactModel::OnElementRemoved(std::int32_t n0, std::int32_t n1, const std::uint8_t* intact) {
  if (!options_.enabled) return;
  if (sleep_on_) {  // a node whose last element went may sleep from now on
    SleepFreeFlag(n0, intact);
    SleepFreeFlag(n1, intact);
  }
  if (rule_b_possible_) dirty_ = true;  // rule (b) exclusions may have ended
  // Still joined by another intact element, or already freed: nothing changes.
  for (std::int32_t k = bonds_.offset[n0]; k < bonds_.offset[n0 + 1]; ++k) {
    if (bond_node_[k] == n1 && intact[BondElement(k)]) return;
  }
  for (const auto& [a, b] : extra_pairs_) {
    if ((a == n0 && b == n1) || (a == n1 && b == n0)) return;
  }
  // The pair joins the extra list (checked every step until the next build, which lists it
  // normally). Amortised growth; each element is removed once.
  extra_pairs_.push_back({n0, n1});
  if (springs_) extra_xi_.push_back(Vec3::Zero());
}

// ---------------------------------------------------------------- neighbour list

bool ContactModel::NeedsRebuild(const NodeState& s, const NeighbourList& list, int threads) const {
  if (list.x_build.size() != s.size()) return true;
  double worst = 0.0;
#pragma omp parallel num_threads(threads) if (static_cast <std::int64_t>(s.size()) >= kMinParallel)
  SkinCheck(s, list, worst);
  return worst > 0.25 * skin_ * skin_;
}

void ContactModel::Build(const NodeState& s, const std::uint8_t* intact,
                         NeighbourList& list) const {
  const std::size_t n = s.size();
  const std::int64_t ni = static_cast<std::int64_t>(n);
  const double inv_cell = 1.0 / (2.0 * r_max_ + skin_);
  // Hashed cell grid: buckets of a power-of-two table >= 2 n, spheres counting-sorted by
  // bucket (in node order within a bucket). A bucket may hold several cells; the key check
  // below keeps each cell's spheres apart.
  std::size_t table = 64;
  while (table < 2 * n) table <<= 1;
  const std::uint32_t mask = static_cast<std::uint32_t>(table - 1);
  const int nt = omp_get_num_threads();
#pragma omp single
  {
    list.x_build = s.x;
    list.cell = 1.0 / inv_cell;
    GrowTo(cell_key_, n);
    GrowTo(cell_items_, n);
    cell_start_.assign(table + 1, 0);
    CellKey* key = cell_key_.data();
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& x = s.x[i];
      if (!std::isfinite(x.squaredNorm())) {
        key[i] = CellKey{std::numeric_limits<std::int32_t>::min(), 0, 0};
        continue;
      }
      key[i] = CellKey{CellCoordinate(x.x(), inv_cell), CellCoordinate(x.y(), inv_cell),
                       CellCoordinate(x.z(), inv_cell)};
      ++cell_start_[(HashCell(key[i].x, key[i].y, key[i].z) & mask) + 1];
    }
    for (std::size_t b = 0; b < table; ++b) cell_start_[b + 1] += cell_start_[b];
    GrowTo(cell_fill_, table);
    std::copy(cell_start_.begin(), cell_start_.end() - 1, cell_fill_.begin());
    for (std::size_t i = 0; i < n; ++i) {
      if (key[i].x == std::numeric_limits<std::int32_t>::min()) continue;
      cell_items_[cell_fill_[HashCell(key[i].x, key[i].y, key[i].z) & mask]++] =
          static_cast<std::int32_t>(i);
    }
    if (thread_entries_.size() < static_cast<std::size_t>(nt)) thread_entries_.resize(nt);
    for (std::vector<Entry>& buf : thread_entries_) buf.clear();
  }  // barrier

  // Half-shell search, each pair once, owner = the sphere whose cell comes first. Threads
  // take contiguous node ranges in order, so the concatenation is in node order for any
  // thread count.
  const CellKey* key = cell_key_.data();
  const std::int32_t* start = cell_start_.data();
  const std::int32_t* items = cell_items_.data();
  const double skin = skin_;
  std::vector<Entry>& buf = thread_entries_[omp_get_thread_num()];
#pragma omp for schedule(static)
  for (std::int64_t ii = 0; ii < ni; ++ii) {
    const std::int32_t i = static_cast<std::int32_t>(ii);
    const CellKey ki = key[i];
    if (ki.x == std::numeric_limits<std::int32_t>::min()) continue;
    const Vec3 xi = s.x[i];
    const double ri = s.radius[i];
    const bool held_i = held_[i] != 0;
    for (const auto& o : kHalfShell) {
      const std::int32_t cx = ki.x + o[0], cy = ki.y + o[1], cz = ki.z + o[2];
      const std::uint32_t bucket = HashCell(cx, cy, cz) & mask;
      const bool own = o[0] == 0 && o[1] == 0 && o[2] == 0;
      for (std::int32_t m = start[bucket]; m < start[bucket + 1]; ++m) {
        const std::int32_t j = items[m];
        if (own && j <= i) continue;
        const CellKey kj = key[j];
        if (kj.x != cx || kj.y != cy || kj.z != cz) continue;
        if (held_i && held_[j]) continue;
        const double cut = ri + s.radius[j] + skin;
        if (!((s.x[j] - xi).squaredNorm() < cut * cut)) continue;
        if (Excluded(s, i, j, intact)) continue;
        buf.push_back(Entry{i, j});
      }
    }
  }  // barrier
#pragma omp single
  { FinishBuild(s, list, nt); }  // barrier
}

void ContactModel::FinishBuild(const NodeState& s, NeighbourList& list, int nt) const {
  const std::size_t n = s.size();
  std::size_t k_total = 0;
  for (int t = 0; t < nt; ++t) k_total += thread_entries_[t].size();
  GrowTo(list.owner, k_total);
  GrowTo(list.other, k_total);
  std::size_t k = 0;
  for (int t = 0; t < nt; ++t) {
    for (const Entry& e : thread_entries_[t]) {
      list.owner[k] = e.owner;
      list.other[k] = e.other;
      ++k;
    }
  }
  // Forward CSR (entries are grouped by owner in node order) and reverse CSR.
  list.fwd_offset.assign(n + 1, 0);
  list.rev_offset.assign(n + 1, 0);
  for (std::size_t m = 0; m < k_total; ++m) {
    ++list.fwd_offset[list.owner[m] + 1];
    ++list.rev_offset[list.other[m] + 1];
  }
  for (std::size_t i = 0; i < n; ++i) {
    list.fwd_offset[i + 1] += list.fwd_offset[i];
    list.rev_offset[i + 1] += list.rev_offset[i];
  }
  GrowTo(list.rev_slot, k_total);
  GrowTo(cell_fill_, n);
  std::copy(list.rev_offset.begin(), list.rev_offset.end() - 1, cell_fill_.begin());
  for (std::size_t m = 0; m < k_total; ++m) {
    list.rev_slot[m] = cell_fill_[list.other[m]]++;
  }
  if (sleep_on_) FillReverseOwners(list);
  // Ground candidates and the spheres the gather visits.
  GrowTo(list.ground, n);
  list.active.clear();
  const bool ground = options_.ground;
  const double skin = skin_;
  for (std::size_t i = 0; i < n; ++i) {
    const bool g = ground && !held_[i] && s.x[i].z() - s.radius[i] < skin;
    list.ground[i] = g ? 1 : 0;
    const bool any =
        list.fwd_offset[i + 1] > list.fwd_offset[i] || list.rev_offset[i + 1] > list.rev_offset[i];
    if (g || any) list.active.push_back(static_cast<std::int32_t>(i));
  }
}

// ---------------------------------------------------------------- forces

// The threads' owner ranges, contiguous in list_.active, each with about the same work of
// pass 1: a sphere weighs its forward pairs plus one (its own loads). A split by spheres left
// one thread with most of the pairs wherever the list's dense part (a heap) lies in one half
// of the node order. Which receivers are shared follows from the split. Any split gives the
// same loads bit for bit (a receiver's pairs arrive in pair order either way); the threads'
// partial sums of the dissipated power are what moves with it.
void ContactModel::MarkSharedReceivers(int team) {
  const std::size_t n = list_.fwd_offset.size() - 1;
  const std::int64_t nactive = static_cast<std::int64_t>(list_.active.size());
  const std::int32_t* fwd = list_.fwd_offset.data();
  const std::int32_t* active = list_.active.data();
  const auto work = [&](std::int64_t m) { return fwd[active[m] + 1] - fwd[active[m]] + 1; };
  std::int64_t total = 0;
  for (std::int64_t m = 0; m < nactive; ++m) total += work(m);
  owner_end_.assign(static_cast<std::size_t>(team) + 1, nactive);
  owner_end_[0] = 0;
  std::int64_t m = 0, sum = 0;
  for (int t = 0; t + 1 < team; ++t) {
    const std::int64_t target = total * (t + 1) / team;
    while (m < nactive && sum < target) sum += work(m++);
    owner_end_[static_cast<std::size_t>(t) + 1] = m;
  }
  shared_receiver_.assign(n, 0);
  GrowTo(cell_fill_, n);  // scratch: first owner range seen per receiver
  std::fill(cell_fill_.begin(), cell_fill_.begin() + static_cast<std::ptrdiff_t>(n), -1);
  for (int t = 0; t < team; ++t) {
    for (std::int64_t k_m = OwnerRangeEnd(t - 1); k_m < OwnerRangeEnd(t); ++k_m) {
      const std::int32_t a = active[k_m];
      for (std::int32_t k = fwd[a]; k < fwd[a + 1]; ++k) {
        const std::int32_t b = list_.other[k];
        if (cell_fill_[b] < 0) {
          cell_fill_[b] = t;
        } else if (cell_fill_[b] != t) {
          shared_receiver_[b] = 1;
        }
      }
    }
  }
}

std::vector<ContactModel::OwnerRange> ContactModel::OwnerRanges() const {
  std::vector<OwnerRange> ranges;
  for (std::size_t t = 0; t + 1 < owner_end_.size(); ++t) {
    OwnerRange r;
    r.spheres = owner_end_[t + 1] - owner_end_[t];
    for (std::int64_t m = owner_end_[t]; m < owner_end_[t + 1]; ++m) {
      const std::int32_t a = list_.active[static_cast<std::size_t>(m)];
      r.pairs += list_.fwd_offset[a + 1] - list_.fwd_offset[a];
    }
    ranges.push_back(r);
  }
  return ranges;
}

void ContactModel::CollectSprings() {
  carry_.clear();
  const auto keep = [&](std::int32_t a, std::int32_t b, const Vec3& xi) {
    if (xi.squaredNorm() > 0.0) carry_.push_back(SpringCarry{std::min(a, b), std::max(a, b), xi});
  };
  if (built_) {
    for (std::size_t k = 0; k < list_.owner.size() && k < pair_xi_.size(); ++k) {
      keep(list_.owner[k], list_.other[k], pair_xi_[k]);
    }
  }
  for (std::size_t k = 0; k < extra_pairs_.size() && k < extra_xi_.size(); ++k) {
    keep(extra_pairs_[k][0], extra_pairs_[k][1], extra_xi_[k]);
  }
  std::sort(carry_.begin(), carry_.end(), [](const SpringCarry& p, const SpringCarry& q) {
    return p.lo < q.lo || (p.lo == q.lo && p.hi < q.hi);
  });
}

Vec3 ContactModel::CarriedSpring(std::int32_t a, std::int32_t b) const {
  const SpringCarry key{std::min(a, b), std::max(a, b), Vec3::Zero()};
  const auto it = std::lower_bound(carry_.begin(), carry_.end(), key,
                                   [](const SpringCarry& p, const SpringCarry& q) {
                                     return p.lo < q.lo || (p.lo == q.lo && p.hi < q.hi);
                                   });
  if (it != carry_.end() && it->lo == key.lo && it->hi == key.hi) return it->xi;
  return Vec3::Zero();
}

// AddForces in the order of docs/contacts.md: the neighbour search (skin check,
// rebuild), the owners' split among the threads, the pair law over each thread's owners
// (pass 1), the gather per sphere with the ground law (pass 2), the pairs freed by removals.
// One parallel region per evaluation; the steps inside it are called by every thread and
// share its barriers (no step adds one).
double ContactModel::AddForces(const NodeState& s, const std::uint8_t* intact, NodeLoads& out,
                               int threads, double time, bool commit) {
  if (!options_.enabled) return 0.0;
  // The springs' slip step: the time since their last committed update.
  const SpringStep spring{springs_, spring_time_set_ ? std::max(0.0, time - spring_time_) : 0.0,
                          options_.tangential_stiffness, commit};
  const int nt = Threads(threads);
  if (thread_partials_.size() < static_cast<std::size_t>(nt) * 8) {
    thread_partials_.assign(static_cast<std::size_t>(nt) * 8, 0.0);  // first call only
  }
  std::fill(thread_partials_.begin(), thread_partials_.end(), 0.0);
  const std::int64_t n = static_cast<std::int64_t>(s.size());
  const bool must_build =
      !built_ || (dirty_ && rule_b_possible_) || list_.x_build.size() != s.size();
  double* partials = thread_partials_.data();
  double worst = 0.0;  // largest squared displacement since the build
#pragma omp parallel num_threads(nt) if (n >= kMinParallel)
  {
    if (!must_build) SkinCheck(s, list_, worst);
    if (must_build || worst > 0.25 * skin_ * skin_) {  // the same decision in every thread
      Rebuild(s, intact, spring.on);
      if (asleep_ > 0) SleepSkipFlags();  // the flags follow the new list's partners
    }
    PartitionOwners();
    ThreadSums sums;
    SumOwnerPairs(s, out, spring, sums);
#pragma omp barrier
    GatherAndGround(s, out, spring, sums);
    double* mine = partials + omp_get_thread_num() * 8;
    mine[0] = sums.power;
    mine[2] = sums.touching;
    mine[3] = sums.on_ground;
  }
  dirty_ = false;
  ThreadSums total;
  for (int t = 0; t < nt; ++t) {
    total.power += partials[t * 8];
    total.touching += partials[t * 8 + 2];
    total.on_ground += partials[t * 8 + 3];
  }
  AddExtraPairs(s, out, spring, total);
  stats_.touching = static_cast<std::int64_t>(total.touching);
  stats_.touching_ground = static_cast<std::int64_t>(total.on_ground);
  if (commit) {
    spring_time_ = time;
    spring_time_set_ = true;
  }
  return total.power;
}

// The skin check (a step of a parallel region): the largest squared displacement since the
// build of `list` into `worst`, shared by the team. A max over the threads' own maxima: an
// orphaned `omp for reduction` on a reference is refused by clang (the reduction variable
// must be shared, which it cannot see here); one barrier, as the reduction's.
void ContactModel::SkinCheck(const NodeState& s, const NeighbourList& list, double& worst) const {
  const std::int64_t n = static_cast<std::int64_t>(s.size());
  const Vec3* x = s.x.data();
  const Vec3* x0 = list.x_build.data();
  double mine = 0.0;
#pragma omp for schedule(static) nowait
  for (std::int64_t i = 0; i < n; ++i) {
    const double d2 = (x[i] - x0[i]).squaredNorm();
    mine = d2 > mine ? d2 : mine;
  }
#pragma omp critical(rubble_skin_check)
  worst = mine > worst ? mine : worst;
#pragma omp barrier
}

// The rebuild (a step of the parallel region): the new list, its scratch and statistics, and
// with the spring law each listed pair's spring carried over from the old list or the extras.
void ContactModel::Rebuild(const NodeState& s, const std::uint8_t* intact, bool springs) {
  if (springs) {
#pragma omp single
    CollectSprings();  // barrier: the old list is read before Build replaces it
  }
  Build(s, intact, list_);
#pragma omp single
  {
    built_ = true;
    if (springs) {
      GrowTo(pair_xi_, list_.owner.size());
      for (std::size_t i = 0; i < s.size(); ++i) {
        if (!list_.ground[i]) ground_xi_[i].setZero();  // off the ground: its spring is gone
      }
      extra_xi_.clear();
    }
    GrowTo(other_loads_, list_.owner.size());
    node_fd_.assign(s.size(), Vec3::Zero());
    node_t_.assign(s.size(), Vec3::Zero());
    rev_acc_.assign(s.size(), OtherLoads{});
    partition_threads_ = 0;  // receivers' flags are recomputed by PartitionOwners
    extra_pairs_.clear();    // pairs freed by removals are in the new list
    ++stats_.rebuilds;
    stats_.pairs = static_cast<std::int64_t>(list_.owner.size());
    stats_.active_spheres = static_cast<std::int64_t>(list_.active.size());
    std::int64_t g = 0;
    for (std::uint8_t f : list_.ground) g += f;
    stats_.ground_candidates = g;
    stats_.cell = list_.cell;
  }  // barrier
  if (springs) {
    const std::int64_t k_total = static_cast<std::int64_t>(list_.owner.size());
#pragma omp for schedule(static)
    for (std::int64_t k = 0; k < k_total; ++k) {
      pair_xi_[k] = CarriedSpring(list_.owner[k], list_.other[k]);
    }
  }
}

// Owners are split into contiguous ranges, one per thread. A receiver whose pairs all have
// owners in one range is summed by scatter (in pair order, the order of its reverse range);
// one with owners in several ranges gets its pairs through the slots. Recomputed (a step of
// the parallel region, with a barrier) after a build or when the team size changes.
void ContactModel::PartitionOwners() {
  const int team = omp_get_num_threads();
  if (partition_threads_ == team) return;
#pragma omp barrier
#pragma omp single
  {
    MarkSharedReceivers(team);
    partition_threads_ = team;
  }
}

// Pass 1 (a step of the parallel region, no barrier), over this thread's owners in order:
// each sphere's pairs as owner, W at a time (SpherePairBatch; one at a time with their
// springs). The owner's side is added to its loads here; the other side is scattered to the
// receiver's accumulator, or, for a receiver shared between ranges, written to the pair's
// slot in its reverse range.
template <int W>
[[gnu::always_inline]] inline void ContactModel::SumOwnerPairsLanes(const NodeState& s,
                                                                    NodeLoads& out,
                                                                    const SpringStep& spring,
                                                                    ThreadSums& sums) {
  const ContactCoefficients cs = options_.sphere_sphere;
  const Vec3* x = s.x.data();
  const Vec3* v = s.v.data();
  const Vec3* w = s.w.data();
  const double* radius = s.radius.data();
  const int tid = omp_get_thread_num();
  const std::int32_t* other = list_.other.data();
  const std::int32_t* fwd = list_.fwd_offset.data();
  const std::int32_t* rev_slot = list_.rev_slot.data();
  const std::int32_t* active = list_.active.data();
  OtherLoads* other_loads = other_loads_.data();
  OtherLoads* rev_acc = rev_acc_.data();
  const std::uint8_t* shared = shared_receiver_.data();
  Vec3* node_fd = node_fd_.data();
  Vec3* node_t = node_t_.data();
  const bool springs = spring.on;
  const std::uint8_t* skip = asleep_ > 0 ? sleep_skip_.data() : nullptr;
  double power = sums.power, touching = sums.touching;
  // The loads of pair k (a owner, b other) to a's loads and b's accumulator or slot.
  const auto deliver = [&](std::int32_t k, std::int32_t a, std::int32_t b, bool hit,
                           const PairLoads& pl, double pair_power) {
    if (!hit) {
      if (shared[b]) other_loads[rev_slot[k]] = OtherLoads{};
      return;
    }
    out.f[a] -= pl.f;  // no other thread writes a in this pass
    out.t[a] += pl.ta;
    node_fd[a] -= pl.fd;
    node_t[a] += pl.ta;
    OtherLoads& ob = shared[b] ? other_loads[rev_slot[k]] : rev_acc[b];
    if (shared[b]) {
      ob.f = pl.f;
      ob.fd = pl.fd;
      ob.t = pl.tb;
    } else {  // only this thread writes b's accumulator, in pair order
      ob.f += pl.f;
      ob.fd += pl.fd;
      ob.t += pl.tb;
    }
    touching += 1.0;
    power += pair_power;
  };
  std::int32_t lane_k[W] = {}, lane_a[W] = {}, lane_b[W] = {};
  int lanes = 0;
  PairBatch<W> r;
  const auto flush = [&](int count) {
    for (int l = count; l < W; ++l) {  // a short batch: its last pair fills the lanes left
      lane_k[l] = lane_k[count - 1];
      lane_a[l] = lane_a[count - 1];
      lane_b[l] = lane_b[count - 1];
    }
    r.Reset();
    SpherePairBatch<W>(cs, x, v, w, radius, lane_a, lane_b, r);
    for (int l = 0; l < count; ++l) {
      const std::int32_t a = lane_a[l], b = lane_b[l];
      if (r.fallback[l]) {
        r.hit[l] = SpherePairContact(cs, x[a], x[b], v[a], v[b], w[a], w[b], radius[a], radius[b],
                                     r.loads[l], r.power[l]);
      }
      deliver(lane_k[l], a, b, r.hit[l], r.loads[l], r.power[l]);
    }
  };
  Vec3* pair_xi = springs ? pair_xi_.data() : nullptr;
  const std::int64_t m_begin = OwnerRangeEnd(tid - 1), m_end = OwnerRangeEnd(tid);
  // This thread's pairs, in the order visited, end before k_stop: the receiver's state and
  // accumulator of the pair kPrefetchPairs ahead are asked for from memory while this one is
  // computed (the receivers lie anywhere in node order; no hardware prefetcher follows
  // other[k]).
  const std::int32_t k_stop = m_end > m_begin ? fwd[active[m_end - 1] + 1] : 0;
  for (std::int64_t m = m_begin; m < m_end; ++m) {
    const std::int32_t a = active[m];
    node_fd[a].setZero();
    node_t[a].setZero();
    if (skip != nullptr && skip[a]) continue;  // asleep among asleep partners
    const Vec3 xa = x[a];
    const double ra = radius[a];
    for (std::int32_t k = fwd[a]; k < fwd[a + 1]; ++k) {
      if (k + kPrefetchPairs < k_stop) {
        const std::int32_t ahead = other[k + kPrefetchPairs];
        __builtin_prefetch(&x[ahead]);
        __builtin_prefetch(&v[ahead]);
        __builtin_prefetch(&w[ahead]);
        __builtin_prefetch(&rev_acc[ahead]);
        __builtin_prefetch(reinterpret_cast<const char*>(&rev_acc[ahead]) + sizeof(OtherLoads) - 1);
      }
      // Pairs that do not touch (in a loose or moving heap, much of the list) stop at the
      // law's own test (SpherePairContact's, d^2 < (ra + rb)^2, which the lanes repeat bit
      // for bit): a miss, as in a lane, and only pairs that touch take the lanes.
      const std::int32_t b = other[k];
      const Vec3 dx = x[b] - xa;
      const double rs = ra + radius[b];
      const double d2 = dx.squaredNorm();
      if (!(d2 < rs * rs)) {
        if (shared[b]) other_loads[rev_slot[k]] = OtherLoads{};
        if (springs && spring.commit) pair_xi[k] = Vec3::Zero();
        continue;
      }
      if (springs) {  // one pair at a time, with its spring (no SIMD lanes)
        Vec3 xi = pair_xi[k];
        const TangentialSpring ts{&xi, spring.dt, spring.kappa};
        PairLoads pl;
        double pair_power = 0.0;
        const bool hit = SpherePairContact(cs, x[a], x[b], v[a], v[b], w[a], w[b], radius[a],
                                           radius[b], pl, pair_power, &ts);
        if (spring.commit) pair_xi[k] = hit ? xi : Vec3::Zero();
        deliver(k, a, b, hit, pl, pair_power);
        continue;
      }
      lane_k[lanes] = k;
      lane_a[lanes] = a;
      lane_b[lanes] = b;
      if (++lanes == W) {
        flush(W);
        lanes = 0;
      }
    }
  }
  if (lanes > 0) flush(lanes);
  sums.power = power;
  sums.touching = touching;
}

// Pass 1 at the width chosen (pair_lanes_): the lanes of this build's own instructions, or
// four AVX lanes in a function compiled for AVX, with the whole pass inlined into it (flatten),
// so nothing else in the binary needs AVX.
#if RUBBLE_SIMD_AVX_DISPATCH
__attribute__((target("avx"), flatten)) void ContactModel::SumOwnerPairsAvx(
    const NodeState& s, NodeLoads& out, const SpringStep& spring, ThreadSums& sums) {
  SumOwnerPairsLanes<4>(s, out, spring, sums);
}
#endif

void ContactModel::SumOwnerPairs(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                                 ThreadSums& sums) {
#if RUBBLE_SIMD_AVX_DISPATCH
  if (pair_lanes_ == 4) {
    SumOwnerPairsAvx(s, out, spring, sums);
    return;
  }
#endif
  if (pair_lanes_ == 2 && kPairLanes != 2) {
    SumOwnerPairsLanes<2>(s, out, spring, sums);  // a build with AVX, asked for 2
    return;
  }
  SumOwnerPairsLanes<kPairLanes>(s, out, spring, sums);
}

bool ContactModel::PairLanesAvailable(int width) {
  if (width == kPairLanes) return true;
#if RUBBLE_SIMD
  if (width == 2) return true;
#endif
#if RUBBLE_SIMD_AVX_DISPATCH
  if (width == 4) return simd::CpuHasAvx();
#endif
  return false;
}

int ContactModel::DefaultPairLanes() {
  static const int width = PairLanesAvailable(4) ? 4 : kPairLanes;
  return width;
}

void ContactModel::SetPairLanes(int width) {
  if (!PairLanesAvailable(width)) {
    throw std::invalid_argument("ContactModel::SetPairLanes: no lanes of width " +
                                std::to_string(width) + " in this build or CPU");
  }
  pair_lanes_ = width;
}

// Pass 2 (a step of the parallel region, a worksharing loop), per active sphere: the loads of
// the pairs it receives, from its accumulator or its slots (the same sum, bit for bit), then
// its ground contact.
void ContactModel::GatherAndGround(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                                   ThreadSums& sums) {
  const ContactCoefficients cg = options_.sphere_ground;
  const Vec3* x = s.x.data();
  const Vec3* v = s.v.data();
  const Vec3* w = s.w.data();
  const double* radius = s.radius.data();
  const std::int64_t nactive = static_cast<std::int64_t>(list_.active.size());
  const std::int32_t* rev = list_.rev_offset.data();
  const std::int32_t* active = list_.active.data();
  const std::uint8_t* ground = list_.ground.data();
  const OtherLoads* other_loads = other_loads_.data();
  OtherLoads* rev_acc = rev_acc_.data();
  const std::uint8_t* shared = shared_receiver_.data();
  Vec3* node_fd = node_fd_.data();
  Vec3* node_t = node_t_.data();
  const bool springs = spring.on;
  const std::uint8_t* state = asleep_ > 0 ? sleep_.data() : nullptr;
  double power = sums.power, on_ground = sums.on_ground;
#pragma omp for schedule(static)
  for (std::int64_t m = 0; m < nactive; ++m) {
    const std::int32_t i = active[m];
    Vec3 f = Vec3::Zero(), fd = Vec3::Zero(), t = Vec3::Zero();
    if (shared[i]) {
      for (std::int32_t r = rev[i]; r < rev[i + 1]; ++r) {
        f += other_loads[r].f;
        fd += other_loads[r].fd;
        t += other_loads[r].t;
      }
    } else {
      f = rev_acc[i].f;
      fd = rev_acc[i].fd;
      t = rev_acc[i].t;
      rev_acc[i] = OtherLoads{};  // zero for the next evaluation
    }
    if (ground[i] && !(state != nullptr && state[i] == kAsleep)) {
      double p = 0.0;
      Vec3 xi = springs ? ground_xi_[i] : Vec3::Zero();
      const TangentialSpring ts{&xi, spring.dt, spring.kappa};
      const bool hit =
          GroundContact(cg, x[i], v[i], w[i], radius[i], f, t, fd, p, springs ? &ts : nullptr);
      if (springs && spring.commit) ground_xi_[i] = hit ? xi : Vec3::Zero();
      if (hit) {
        power += p;
        on_ground += 1.0;
      }
    }
    out.f[i] += f;
    out.t[i] += t;
    node_fd[i] += fd;
    node_t[i] += t;
  }
  sums.power = power;
  sums.on_ground = on_ground;
}

// The pairs freed by element removals since the build (few; serial, in removal order), into
// the loads and `sums`.
void ContactModel::AddExtraPairs(const NodeState& s, NodeLoads& out, const SpringStep& spring,
                                 ThreadSums& sums) {
  const ContactCoefficients cs = options_.sphere_sphere;
  const bool springs = spring.on;
  GrowTo(extra_loads_, extra_pairs_.size());
  GrowTo(extra_touch_, extra_pairs_.size());
  if (springs) GrowTo(extra_xi_, extra_pairs_.size());
  for (std::size_t k = 0; k < extra_pairs_.size(); ++k) {
    const auto [a, b] = extra_pairs_[k];
    PairLoads& pl = extra_loads_[k];
    double p = 0.0;
    Vec3 xi = springs ? extra_xi_[k] : Vec3::Zero();
    const TangentialSpring ts{&xi, spring.dt, spring.kappa};
    extra_touch_[k] = SpherePairContact(cs, s.x[a], s.x[b], s.v[a], s.v[b], s.w[a], s.w[b],
                                        s.radius[a], s.radius[b], pl, p, springs ? &ts : nullptr);
    if (springs && spring.commit) extra_xi_[k] = extra_touch_[k] ? xi : Vec3::Zero();
    if (!extra_touch_[k]) continue;
    out.f[a] -= pl.f;
    out.t[a] += pl.ta;
    out.f[b] += pl.f;
    out.t[b] += pl.tb;
    sums.power += p;
    sums.touching += 1.0;
  }
}

// This thread's part of the dissipated power's sum over the active spheres, into its slot of
// thread_partials_ (a step of a parallel region, no barrier): the team's static split, or
// thread 0 alone for a short list, as a region of one thread would sum it.
void ContactModel::DissipatedPowerPart(const NodeState& s) const {
  const std::int64_t nactive = static_cast<std::int64_t>(list_.active.size());
  const std::int32_t* active = list_.active.data();
  const Vec3* fd = node_fd_.data();
  const Vec3* td = node_t_.data();
  double p = 0.0;
  const auto add = [&](std::int64_t m) {
    const std::int32_t i = active[m];
    p -= fd[i].dot(s.v[i]) + td[i].dot(s.w[i]);
  };
  if (nactive >= kMinParallel) {  // the same branch in every thread
#pragma omp for schedule(static) nowait
    for (std::int64_t m = 0; m < nactive; ++m) add(m);
  } else if (omp_get_thread_num() == 0) {
    for (std::int64_t m = 0; m < nactive; ++m) add(m);
  }
  thread_partials_[omp_get_thread_num() * 8 + 1] = p;
}

// The threads' parts in thread order, then the extra pairs (removals since the last build).
double ContactModel::DissipatedPowerSum(const NodeState& s, int slots) const {
  double power = 0.0;
  for (int t = 0; t < slots; ++t) power += thread_partials_[t * 8 + 1];
  for (std::size_t k = 0; k < extra_pairs_.size() && k < extra_touch_.size(); ++k) {
    if (!extra_touch_[k]) continue;
    const auto [a, b] = extra_pairs_[k];
    const PairLoads& pl = extra_loads_[k];
    power -= pl.fd.dot(s.v[b] - s.v[a]) + pl.ta.dot(s.w[a]) + pl.tb.dot(s.w[b]);
  }
  return power;
}

double ContactModel::DissipatedPower(const NodeState& s, int threads) const {
  if (!options_.enabled || !built_) return 0.0;
  const std::int64_t nactive = static_cast<std::int64_t>(list_.active.size());
  const int nt = Threads(threads);
  if (thread_partials_.size() < static_cast<std::size_t>(nt) * 8) {
    thread_partials_.assign(static_cast<std::size_t>(nt) * 8, 0.0);  // first call only
  }
  std::fill(thread_partials_.begin(), thread_partials_.end(), 0.0);
#pragma omp parallel num_threads(nt) if (nactive >= kMinParallel)
  DissipatedPowerPart(s);
  return DissipatedPowerSum(s, nt);
}

double ContactModel::DissipatedPowerInTeam(const NodeState& s) const {
  if (!options_.enabled || !built_) return 0.0;  // the same in every thread
  DissipatedPowerPart(s);
#pragma omp barrier
  return DissipatedPowerSum(s, omp_get_num_threads());
}

// ---------------------------------------------------------------- sleeping

void ContactModel::SleepFreeFlag(std::int32_t i, const std::uint8_t* intact) {
  bool free = !held_[i];
  for (std::int32_t k = bonds_.offset[i]; k < bonds_.offset[i + 1] && free; ++k) {
    if (intact[BondElement(k)]) free = false;
  }
  sleep_free_[i] = free ? 1 : 0;
}

void ContactModel::Freeze(NodeState& s, std::size_t i) {
  sleep_inv_mass_[i] = s.inv_mass[i];
  sleep_inv_inertia_[i] = s.inv_inertia[i];
  s.inv_mass[i] = 0.0;
  s.inv_inertia[i] = 0.0;
}

void ContactModel::Thaw(NodeState& s, std::size_t i) const {
  s.inv_mass[i] = sleep_inv_mass_[i];
  s.inv_inertia[i] = sleep_inv_inertia_[i];
}

void ContactModel::FillReverseOwners(NeighbourList& list) const {
  const std::size_t k_total = list.owner.size();
  GrowTo(list.rev_owner, k_total);
  for (std::size_t m = 0; m < k_total; ++m) list.rev_owner[list.rev_slot[m]] = list.owner[m];
}

void ContactModel::SleepSkipFlags() {
  const std::int64_t n = static_cast<std::int64_t>(sleep_.size());
  const std::uint8_t* state = sleep_.data();
  const std::int32_t* fwd = list_.fwd_offset.data();
  const std::int32_t* other = list_.other.data();
  std::uint8_t* skip = sleep_skip_.data();
#pragma omp for schedule(static)
  for (std::int64_t i = 0; i < n; ++i) {
    bool all = state[i] == kAsleep;
    for (std::int32_t k = fwd[i]; k < fwd[i + 1] && all; ++k) all = state[other[k]] == kAsleep;
    skip[i] = all ? 1 : 0;
  }
}

double ContactModel::UpdateSleep(NodeState& s, double time, int threads) {
  if (!sleep_on_ || !built_) return 0.0;
  const std::int64_t n = static_cast<std::int64_t>(s.size());
  const double v2 = sleep_v2_, hold = options_.sleep_time;
  std::uint8_t* state = sleep_.data();
  std::uint8_t* fast = sleep_fast_.data();
  const std::uint8_t* free = sleep_free_.data();
  double* since = slow_since_.data();
  const std::int32_t* fwd = list_.fwd_offset.data();
  const std::int32_t* other = list_.other.data();
  const std::int32_t* rev = list_.rev_offset.data();
  const std::int32_t* rev_owner = list_.rev_owner.data();
  double taken = 0.0;
  std::int64_t asleep = 0, falling = 0, thawed = 0, woken = 0;
  constexpr std::uint8_t kFalling = 3;  // this update's new sleepers, before they are frozen
  const bool was_skipping = asleep_ > 0;
  const int nt = Threads(threads);
#pragma omp parallel num_threads(nt) if (n >= kMinParallel)
  {
    // Wake-ups of the last update end (their step was taken frozen, with all their pairs);
    // every other sphere is classified, and a free one slow for sleep_time falls asleep.
#pragma omp for schedule(static) reduction(+ : asleep, falling, thawed)
    for (std::int64_t i = 0; i < n; ++i) {
      if (state[i] == kWaking) {
        Thaw(s, i);
        state[i] = kAwake;
        since[i] = -1.0;
        ++thawed;
      }
      if (state[i] == kAsleep) {
        fast[i] = 0;
        ++asleep;
        continue;
      }
      const double r = s.radius[i];
      const double speed2 = std::max(s.v[i].squaredNorm(), s.w[i].squaredNorm() * r * r);
      const bool slow = speed2 <= v2;  // NaN: not slow
      const std::uint8_t f = slow ? 0 : 1;
      if (fast[i] != f) fast[i] = f;  // written on a change only: most lines stay clean
      if (!slow || !free[i]) {
        if (since[i] >= 0.0) since[i] = -1.0;
        continue;
      }
      if (since[i] < 0.0) {
        since[i] = time;
        continue;
      }
      if (time - since[i] < hold) continue;
      state[i] = kFalling;  // frozen below, in node order
      ++falling;
      ++asleep;
    }  // barrier: `asleep` and `falling` are the team's sums from here
    if (falling > 0) {
      // The kinetic energy taken, summed in node order (the same sum for any team).
#pragma omp single
      for (std::int64_t i = 0; i < n; ++i) {
        if (state[i] != kFalling) continue;
        taken += 0.5 * (s.mass[i] * s.v[i].squaredNorm() + s.inertia[i] * s.w[i].squaredNorm());
        s.v[i].setZero();
        s.w[i].setZero();
        Freeze(s, i);
        state[i] = kAsleep;
      }  // barrier
    }
    if (asleep > 0) {
      // Wake pass: an asleep sphere with a fast partner on either side of a listed pair.
      // Each thread writes only its own spheres' states; `fast` is read only.
#pragma omp for schedule(static) reduction(+ : woken)
      for (std::int64_t i = 0; i < n; ++i) {
        if (state[i] != kAsleep) continue;
        bool wake = false;
        for (std::int32_t k = fwd[i]; k < fwd[i + 1] && !wake; ++k) wake = fast[other[k]] != 0;
        for (std::int32_t k = rev[i]; k < rev[i + 1] && !wake; ++k) wake = fast[rev_owner[k]] != 0;
        if (wake) {
          state[i] = kWaking;
          ++woken;
        }
      }  // barrier
#pragma omp single
      for (const auto& [a, b] : extra_pairs_) {  // pairs freed since the build (few)
        if (state[a] == kAsleep && fast[b]) state[a] = kWaking, ++woken;
        if (state[b] == kAsleep && fast[a]) state[b] = kWaking, ++woken;
      }  // barrier
      // The skip flags follow the states (and the list: AddForces redoes them after a
      // rebuild); unchanged states keep them.
      if (falling + thawed + woken > 0) SleepSkipFlags();
    } else if (was_skipping) {
#pragma omp for schedule(static)
      for (std::int64_t i = 0; i < n; ++i) sleep_skip_[i] = 0;
    }
  }
  asleep_ = asleep;
  return taken;
}

void ContactModel::ThawSleeping(NodeState& s) {
  if (!sleep_on_) return;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (sleep_[i] == kAwake) continue;
    Thaw(s, i);
    sleep_[i] = kAwake;
  }
  asleep_ = 0;
}

void ContactModel::FreezeSleeping(NodeState& s, const std::uint8_t* intact) {
  if (!sleep_on_) return;
  const std::size_t n = s.size();
  asleep_ = 0;
  for (std::size_t i = 0; i < n; ++i) {
    SleepFreeFlag(static_cast<std::int32_t>(i), intact);  // nodes freed by earlier failures
    if (sleep_[i] == kAwake) continue;
    Freeze(s, i);
    ++asleep_;
  }
  if (asleep_ > 0 && built_) {
    SleepSkipFlags();  // outside a parallel region: the whole loop in this thread
  } else {
    std::fill(sleep_skip_.begin(), sleep_skip_.end(), 0);
  }
}

// ---------------------------------------------------------------- checkpoint

void ContactModel::SaveState(Checkpoint& cp) const {
  const std::uint8_t flags[2] = {static_cast<std::uint8_t>(built_ ? 1 : 0),
                                 static_cast<std::uint8_t>(dirty_ ? 1 : 0)};
  cp.PutBytes("contact/flags", StateType::kU8, 2, 1, flags);  // built, dirty
  cp.Put("contact/list/owner", list_.owner);
  cp.Put("contact/list/other", list_.other);
  cp.Put("contact/list/fwd_offset", list_.fwd_offset);
  cp.Put("contact/list/rev_offset", list_.rev_offset);
  cp.Put("contact/list/rev_slot", list_.rev_slot);
  cp.Put("contact/list/active", list_.active);
  cp.Put("contact/list/ground", list_.ground);
  cp.Put("contact/list/x_build", list_.x_build);
  cp.PutScalar("contact/list/cell", list_.cell);
  cp.PutBytes("contact/extra_pairs", StateType::kI32, extra_pairs_.size(), 2, extra_pairs_.data());
  const std::int64_t stats[6] = {stats_.rebuilds,       stats_.pairs,    stats_.ground_candidates,
                                 stats_.active_spheres, stats_.touching, stats_.touching_ground};
  cp.PutBytes("contact/stats", StateType::kI64, 6, 1, stats);
  if (springs_) {  // the spring law's history (absent with the viscous law)
    cp.Put("contact/spring/pair", pair_xi_);
    cp.Put("contact/spring/extra", extra_xi_);
    cp.Put("contact/spring/ground", ground_xi_);
    const double clock[2] = {spring_time_, spring_time_set_ ? 1.0 : 0.0};
    cp.PutBytes("contact/spring/time", StateType::kF64, 2, 1, clock);
  }
  if (sleep_on_) {  // sleeping's states (absent without it)
    cp.Put("contact/sleep/state", sleep_);
    cp.Put("contact/sleep/slow_since", slow_since_);
  }
}

void ContactModel::RestoreState(const Checkpoint& cp, std::size_t n) {
  std::uint8_t flags[2];
  cp.GetBytes("contact/flags", StateType::kU8, 1, 2, nullptr, flags);
  built_ = flags[0] != 0;
  dirty_ = flags[1] != 0;
  const std::int64_t ni = static_cast<std::int64_t>(n);
  NeighbourList& l = list_;
  cp.Get("contact/list/owner", l.owner);
  const std::int64_t k = static_cast<std::int64_t>(l.owner.size());
  cp.Get("contact/list/other", l.other, k);
  cp.Get("contact/list/rev_slot", l.rev_slot, k);
  cp.Get("contact/list/active", l.active);
  cp.Get("contact/list/x_build", l.x_build);
  l.cell = cp.GetScalar<double>("contact/list/cell");
  if (built_) {
    cp.Get("contact/list/fwd_offset", l.fwd_offset, ni + 1);
    cp.Get("contact/list/rev_offset", l.rev_offset, ni + 1);
    cp.Get("contact/list/ground", l.ground, ni);
    if (l.x_build.size() != n) throw InputError("checkpoint array 'contact/list/x_build': size");
    // The indices must stay inside the arrays they index.
    for (std::int64_t m = 0; m < k; ++m) {
      if (l.owner[m] < 0 || l.owner[m] >= ni || l.other[m] < 0 || l.other[m] >= ni ||
          l.rev_slot[m] < 0 || l.rev_slot[m] >= k) {
        throw InputError("checkpoint array 'contact/list': pair " + std::to_string(m) +
                         " out of range");
      }
    }
    for (std::size_t i = 0; i <= n; ++i) {
      if (l.fwd_offset[i] < 0 || l.fwd_offset[i] > k || l.rev_offset[i] < 0 ||
          l.rev_offset[i] > k) {
        throw InputError("checkpoint array 'contact/list': offset out of range");
      }
    }
    for (std::int32_t a : l.active) {
      if (a < 0 || a >= ni) throw InputError("checkpoint array 'contact/list/active': range");
    }
  } else {
    cp.Get("contact/list/fwd_offset", l.fwd_offset);
    cp.Get("contact/list/rev_offset", l.rev_offset);
    cp.Get("contact/list/ground", l.ground);
  }
  std::vector<std::uint8_t> extra;
  cp.GetBytes("contact/extra_pairs", StateType::kI32, 2, -1, &extra, nullptr);
  extra_pairs_.resize(extra.size() / sizeof(std::array<std::int32_t, 2>));
  if (!extra.empty()) std::memcpy(extra_pairs_.data(), extra.data(), extra.size());
  for (const auto& [a, b] : extra_pairs_) {
    if (a < 0 || a >= ni || b < 0 || b >= ni) {
      throw InputError("checkpoint array 'contact/extra_pairs': node out of range");
    }
  }
  std::int64_t stats[6];
  cp.GetBytes("contact/stats", StateType::kI64, 1, 6, nullptr, stats);
  stats_.rebuilds = stats[0];
  stats_.pairs = stats[1];
  stats_.ground_candidates = stats[2];
  stats_.active_spheres = stats[3];
  stats_.touching = stats[4];
  stats_.touching_ground = stats[5];
  stats_.cell = l.cell;
  // Scratch of the force evaluation, as after a build: zero loads, partition recomputed.
  if (built_) {
    GrowTo(other_loads_, l.owner.size());
    node_fd_.assign(n, Vec3::Zero());
    node_t_.assign(n, Vec3::Zero());
    rev_acc_.assign(n, OtherLoads{});
  }
  partition_threads_ = 0;
  GrowTo(extra_loads_, extra_pairs_.size());
  GrowTo(extra_touch_, extra_pairs_.size());
  if (springs_) {
    cp.Get("contact/spring/pair", pair_xi_, built_ ? k : -1);
    cp.Get("contact/spring/extra", extra_xi_, static_cast<std::int64_t>(extra_pairs_.size()));
    cp.Get("contact/spring/ground", ground_xi_, ni);
    double clock[2];
    cp.GetBytes("contact/spring/time", StateType::kF64, 1, 2, nullptr, clock);
    spring_time_ = clock[0];
    spring_time_set_ = clock[1] != 0.0;
  }
  if (sleep_on_) {  // the node state's inverse masses follow in Model::RestoreState
    cp.Get("contact/sleep/state", sleep_, ni);
    cp.Get("contact/sleep/slow_since", slow_since_, ni);
    for (std::uint8_t st : sleep_) {
      if (st > kWaking) throw InputError("checkpoint array 'contact/sleep/state': value");
    }
    if (built_) FillReverseOwners(l);
  }
}

// ---------------------------------------------------------------- energy, stability

double ContactModel::ElasticEnergy(const NodeState& s, const std::uint8_t* intact) const {
  if (!options_.enabled) return 0.0;
  const NeighbourList* list = &list_;
  NeighbourList fresh;  // output time only: allocation is fine here
  if (!built_ || (dirty_ && rule_b_possible_) || NeedsRebuild(s, list_, 1)) {
    Build(s, intact, fresh);  // outside a parallel region: serial
    list = &fresh;
  }
  double energy = 0.0;
  const auto pair_energy = [&](std::int32_t a, std::int32_t b) {
    const double delta = s.radius[a] + s.radius[b] - (s.x[b] - s.x[a]).norm();
    if (delta > 0.0) {
      energy += options_.sphere_sphere.Y * LensVolumeIntegral(s.radius[a], s.radius[b], delta);
    }
  };
  for (std::size_t k = 0; k < list->owner.size(); ++k) pair_energy(list->owner[k], list->other[k]);
  if (list == &list_) {  // a fresh list already has the pairs freed by removals
    for (const auto& [a, b] : extra_pairs_) pair_energy(a, b);
  }
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (!list->ground[i]) continue;
    energy += options_.sphere_ground.Y * CapVolumeIntegral(s.radius[i], s.radius[i] - s.x[i].z());
  }
  return energy;
}

ContactStability ContactModel::EstimateStability(const NodeState& s) const {
  ContactStability out;
  if (!options_.enabled) return out;
  const double z2 = 2.0 * kStabilityContacts;  // Gershgorin row of the alternating mode
  const double f = options_.max_overlap;
  const ContactCoefficients& c = options_.sphere_sphere;
  const ContactCoefficients& g = options_.sphere_ground;
  const double with_ground = options_.ground ? 1.0 : 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s.inv_mass[i] == 0.0) continue;
    const double r = s.radius[i];
    const double inv_m = s.inv_mass[i];
    const double inv_i = s.inv_inertia[i];
    // Intersection radius^2 at overlap f r: lens of equal spheres, cap on the ground.
    const double a2_lens = r * r * (f - 0.25 * f * f);
    const double a2_cap = r * r * std::max(f * (2.0 - f), 0.0);
    const double k = z2 * c.Y * kPi * a2_lens + with_ground * g.Y * kPi * a2_cap;
    // Tangential slip is resisted with the translational and rotational mobility.
    const double slip = inv_m + r * r * inv_i;
    double omega = std::sqrt(k * inv_m);
    if (options_.friction == FrictionLaw::kSpring) {  // the springs load that mobility
      const double kt = options_.tangential_stiffness *
                        (z2 * c.Y * kPi * a2_lens + with_ground * g.Y * kPi * a2_cap);
      omega = std::max(omega, std::sqrt(kt * slip));
    }
    const double rate = std::max({(z2 * c.gamma_n + with_ground * g.gamma_n) * inv_m,
                                  (z2 * c.gamma_t + with_ground * g.gamma_t) * slip,
                                  (z2 * c.gamma_w + with_ground * g.gamma_w) * inv_i});
    if (omega > out.omega) {
      out.omega = omega;
      out.omega_node = static_cast<std::int32_t>(i);
    }
    if (rate > out.damping_rate) {
      out.damping_rate = rate;
      out.damping_node = static_cast<std::int32_t>(i);
    }
  }
  return out;
}

}  // namespace rubble
