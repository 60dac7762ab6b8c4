// Contiguous ranges of a loop's chunks, one per thread, of about equal measured time.
//
// A parallel loop split by count (schedule(static)) is balanced only where every chunk costs
// the same. In a collapse they do not: the element batches that need the per-element laws
// (a lane yields or fails) cluster where the structure is damaged, one range of the element
// order, and the virtual machine's cores do not run at one speed either. Handing chunks out
// as threads get free (schedule(dynamic)) balances them but moves the chunks between cores
// every step, which cost more than it saved on 2 cores (docs/PERFORMANCE.md). WorkSplit keeps
// the ranges contiguous and moves their boundaries to where the time is: each chunk's cost
// is its own running mean of the time it took (time-stamp counter ticks), and Split places
// each boundary where the costs' prefix sum reaches the thread's share.
//
// The split decides only which thread runs a chunk: a loop whose chunks write their own
// results (and sum their own partials, added in chunk order) gives the same numbers bit for
// bit whatever the split, so the timing-dependent split never reaches the trajectory.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <vector>

namespace rubble {

class WorkSplit {
 public:
  // A clock for chunk costs: the time-stamp counter where there is one (a few cycles to
  // read, no system call under a hypervisor), else the steady clock.
  static std::uint64_t Ticks() {
#if defined(__x86_64__) || defined(__i386__)
    return __builtin_ia32_rdtsc();
#else
    return static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
#endif
  }

  // Room for `chunks` chunks (outside the time-step loop: Split never allocates beyond it).
  void Reserve(std::int64_t chunks, int max_team) {
    cost_.assign(static_cast<std::size_t>(std::max<std::int64_t>(chunks, 0)), 0.0);
    begin_.assign(static_cast<std::size_t>(std::max(max_team, 1)) + 1, 0);
  }

  // Chunk c took `ticks` this evaluation (called by the thread that ran it; each chunk by one).
  void Record(std::int64_t c, std::uint64_t ticks) {
    double& cost = cost_[static_cast<std::size_t>(c)];
    const double t = static_cast<double>(ticks);
    cost = cost == 0.0 ? t : cost + kRate * (t - cost);
  }

  // The ranges of `chunks` chunks for `team` threads: thread t runs [begin(t), begin(t + 1)).
  // By count until every chunk has a cost (the first evaluation, or a chunk beyond those
  // measured); then by cost, each boundary within half a chunk of its share.
  void Split(std::int64_t chunks, int team) {
    if (static_cast<std::size_t>(team) + 1 > begin_.size()) {
      begin_.resize(static_cast<std::size_t>(team) + 1);  // a larger team than reserved
    }
    team_ = team;
    begin_[0] = 0;
    begin_[static_cast<std::size_t>(team)] = chunks;
    double total = 0.0;
    bool measured = chunks <= static_cast<std::int64_t>(cost_.size());
    for (std::int64_t c = 0; measured && c < chunks; ++c) {
      const double cost = cost_[static_cast<std::size_t>(c)];
      measured = cost > 0.0;
      total += cost;
    }
    if (!measured) {
      for (int t = 1; t < team; ++t) begin_[static_cast<std::size_t>(t)] = chunks * t / team;
      return;
    }
    double sum = 0.0;
    std::int64_t c = 0;
    for (int t = 1; t < team; ++t) {
      const double target = total * t / team;
      while (c < chunks && sum + 0.5 * cost_[static_cast<std::size_t>(c)] < target) {
        sum += cost_[static_cast<std::size_t>(c++)];
      }
      begin_[static_cast<std::size_t>(t)] = c;
    }
  }

  // Thread t's first chunk, and (t = team) the end; a thread beyond the split's team (OpenMP
  // gave more threads than asked for) gets none.
  std::int64_t begin(int t) const { return begin_[static_cast<std::size_t>(std::min(t, team_))]; }
  int team() const { return team_; }
  std::int64_t reserved() const { return static_cast<std::int64_t>(cost_.size()); }

 private:
  // Weight of the newest time in a chunk's running mean: about the last ten evaluations.
  static constexpr double kRate = 0.1;
  std::vector<double> cost_;
  std::vector<std::int64_t> begin_;
  int team_ = 1;
};

}  // namespace rubble
