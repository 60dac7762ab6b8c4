// Issue 13, item 6: checkpoint and resume (docs/RELIABILITY.md, "Checkpoint and resume";
// docs/hdf5-schema.md, "Checkpoint"). A run killed with SIGKILL (or stopped with SIGTERM) and
// continued with `rubble run --resume` gives bit for bit the datasets of a run that was never
// stopped; a kill during a checkpoint write never leaves an unusable checkpoint; a resume that
// cannot continue the run is refused with one line and exit code 2, leaving the file alone.
//
// The scene is the collapse system test's (tests/apps/collapse_system_test.cpp): the small
// 2 x 2 x 2 frame with plasticity, failures, contacts and the ground, equilibrated dynamically
// before a column is removed, so the resumed parts cover the protocol's phases, element
// failures and the contact list with pairs freed by failures.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common/test_files.hpp"
#include "common/test_process.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

using test::ReadText;
using test::RunRubble;
using test::ScopedDir;
using test::SpawnRubble;
using test::WaitRubble;

using Exit = test::ChildExit;

// Frames listed in the XDMF sidecar, which grows by one grid after each flushed frame.
int SidecarFrames(const fs::path& xmf) {
  const std::string text = ReadText(xmf);
  int count = 0;
  for (std::size_t at = text.find("<Grid Name=\"frame_"); at != std::string::npos;
       at = text.find("<Grid Name=\"frame_", at + 1)) {
    ++count;
  }
  return count;
}

// Waits until the run `pid` writing `out` has flushed at least `frames` frames, then sends it
// `sig` and reaps it. False (and the child's stderr in `why`) when it ended by itself first.
bool SignalAtFrame(pid_t pid, const fs::path& out, const fs::path& err, int frames, int sig,
                   Exit* exit) {
  fs::path xmf = out;
  xmf.replace_extension(".xmf");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (SidecarFrames(xmf) < frames) {
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == pid || std::chrono::steady_clock::now() > deadline) {
      exit->err = ReadText(err);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, sig);
  *exit = WaitRubble(pid, err);
  return true;
}

// ---- every dataset of a run file, as bytes -------------------------------------------------

struct Dataset {
  std::string type;  // class and size
  std::vector<hsize_t> dims;
  std::vector<unsigned char> bytes;
};

herr_t CollectName(hid_t, const char* name, const H5O_info_t* info, void* out) {
  if (info->type == H5O_TYPE_DATASET) static_cast<std::vector<std::string>*>(out)->push_back(name);
  return 0;
}

// Every dataset outside /checkpoint (which only the checkpointed run has), read in its file
// type so that the comparison is of the stored bits.
std::map<std::string, Dataset> ReadDatasets(const fs::path& path) {
  std::map<std::string, Dataset> out;
  const hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
  H5Pset_file_locking(fapl, false, true);
  const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  H5Pclose(fapl);
  if (file < 0) {
    ADD_FAILURE() << "cannot open " << path;
    return out;
  }
  std::vector<std::string> names;
  H5Ovisit2(file, H5_INDEX_NAME, H5_ITER_INC, CollectName, &names, H5O_INFO_BASIC);
  for (const std::string& name : names) {
    if (name.rfind("checkpoint/", 0) == 0) continue;
    const hid_t dset = H5Dopen2(file, name.c_str(), H5P_DEFAULT);
    const hid_t type = H5Dget_type(dset);
    const hid_t space = H5Dget_space(dset);
    Dataset d;
    d.type = std::to_string(H5Tget_class(type)) + "/" + std::to_string(H5Tget_size(type));
    d.dims.resize(static_cast<std::size_t>(H5Sget_simple_extent_ndims(space)));
    H5Sget_simple_extent_dims(space, d.dims.data(), nullptr);
    d.bytes.resize(static_cast<std::size_t>(H5Sget_simple_extent_npoints(space)) *
                   H5Tget_size(type));
    if (!d.bytes.empty()) {
      EXPECT_GE(H5Dread(dset, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, d.bytes.data()), 0) << name;
    }
    H5Sclose(space);
    H5Tclose(type);
    H5Dclose(dset);
    out[name] = std::move(d);
  }
  H5Fclose(file);
  return out;
}

// Every dataset bit for bit, and every root attribute.
void ExpectSameRun(const fs::path& want_path, const fs::path& got_path) {
  const auto want = ReadDatasets(want_path), got = ReadDatasets(got_path);
  ASSERT_GT(want.size(), 20u);
  for (const auto& [name, w] : want) {
    const auto it = got.find(name);
    if (it == got.end()) {
      ADD_FAILURE() << name << ": missing in " << got_path;
      continue;
    }
    const Dataset& g = it->second;
    EXPECT_EQ(g.type, w.type) << name;
    EXPECT_EQ(g.dims, w.dims) << name;
    if (g.bytes != w.bytes) {
      std::size_t first = 0;
      while (first < std::min(g.bytes.size(), w.bytes.size()) && g.bytes[first] == w.bytes[first]) {
        ++first;
      }
      ADD_FAILURE() << name << ": the bytes differ from byte " << first << " of " << w.bytes.size();
    }
  }
  for (const auto& [name, g] : got) {
    EXPECT_TRUE(want.count(name)) << name << ": only in " << got_path;
  }
  // The sidecars list the same grids (each names its own run file).
  fs::path want_xmf = want_path, got_xmf = got_path;
  want_xmf.replace_extension(".xmf");
  got_xmf.replace_extension(".xmf");
  std::string got_text = ReadText(got_xmf);
  const std::string from = got_path.filename().string(), to = want_path.filename().string();
  for (std::size_t at = got_text.find(from); at != std::string::npos;
       at = got_text.find(from, at + to.size())) {
    got_text.replace(at, from.size(), to);
  }
  EXPECT_EQ(got_text, ReadText(want_xmf));
  RunReader a(want_path.string()), b(got_path.string());
  const auto wa = a.Attributes(), ga = b.Attributes();
  ASSERT_EQ(wa.size(), ga.size());
  for (std::size_t i = 0; i < wa.size(); ++i) {
    EXPECT_EQ(wa[i].name, ga[i].name);
    EXPECT_EQ(wa[i].text, ga[i].text) << wa[i].name;
    EXPECT_EQ(std::memcmp(&wa[i].number, &ga[i].number, sizeof(double)), 0) << wa[i].name;
  }
}

// ---- the scene -----------------------------------------------------------------------------

std::string ScenePath() {
  return std::string(RUBBLE_SOURCE_DIR) + "/examples/frame-column-removal-contacts.toml";
}

// The collapse system test's small frame (143 nodes, 222 elements; the corner column of the
// upper storey removed at the service equilibrium, at ~0.21 s), to 1 s (Verlet: 4041 steps,
// 103 frames) or 0.8 s (Gear at dt_safety 0.3: ~25,000 steps, 82 frames). Both fail elements
// after the removal (the Verlet run 58 by 1 s, from t = 0.32 s: tests/data/small-collapse.toml
// is this scene) and free their nodes to collide.
std::vector<std::string> RunArgs(const fs::path& out, const std::string& integrator,
                                 const std::vector<std::string>& extra = {},
                                 const std::string& output_interval = "0.01") {
  std::vector<std::string> args = {"run", ScenePath(), "-q", "-o", out.string(), "--threads", "1"};
  const std::vector<std::string> sets = {
      "frame.cells=[2,2,2]", "frame.n_column=3", "frame.n_beam=3", "frame.alpha=0.6",
      "frame.beta=0.2", "protocol.remove=[[0,0,2]]", "protocol.relax_t_max=0.3",
      "simulation.output_interval=" + output_interval,
      "simulation.t_end=" + std::string(integrator == "gear5" ? "0.8" : "1.0"),
      // Gear at its own safety factor (the scene's 1.6 is for Verlet)
      "simulation.dt_safety=" + std::string(integrator == "gear5" ? "0.3" : "1.6")};
  for (const std::string& s : sets) {
    args.push_back("--set");
    args.push_back(s);
  }
  args.push_back("--integrator");
  args.push_back(integrator);
  args.insert(args.end(), extra.begin(), extra.end());
  return args;
}

std::vector<std::string> With(std::vector<std::string> args, const std::vector<std::string>& more) {
  args.insert(args.end(), more.begin(), more.end());
  return args;
}

// The uninterrupted run, then a run killed with SIGKILL after `first` frames, resumed and
// stopped with SIGTERM after `second` frames, resumed to the end: the same datasets.
void KillResumeCompare(const std::string& integrator, int first, int second) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path ref = dir / "ref.h5", cut = dir / "cut.h5";
  const Exit r =
      RunRubble(RunArgs(ref, integrator, {"--summary-json", (dir / "ref.json").string()}), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const Json ref_summary = Json::parse(ReadText(dir / "ref.json"));
  EXPECT_GT(ref_summary["failed_elements"].get<int>(), 0) << "no failures to resume across";
  ASSERT_GT(ref_summary["frames"].get<int>(), second + 5);

  const fs::path err = dir / "cut.err";
  Exit e;
  ASSERT_TRUE(
      SignalAtFrame(SpawnRubble(RunArgs(cut, integrator, {"--checkpoint-interval", "0"}), err), cut,
                    err, first, SIGKILL, &e))
      << "the run ended before it was killed: " << e.err;
  EXPECT_EQ(e.signal, SIGKILL) << e.err;
  EXPECT_EQ(RunReader(cut.string()).Status(), RunStatus::kRunning);

  const std::vector<std::string> resume = {"--resume", "--checkpoint-interval", "0"};
  ASSERT_TRUE(SignalAtFrame(SpawnRubble(RunArgs(cut, integrator, resume), err), cut, err, second,
                            SIGTERM, &e))
      << "the resumed run ended before it was stopped: " << e.err;
  EXPECT_EQ(e.code, 1) << e.err;
  EXPECT_NE(e.err.find("rubble: resuming"), std::string::npos) << e.err;
  EXPECT_EQ(RunReader(cut.string()).Status(), RunStatus::kInterrupted);

  const Exit done = RunRubble(
      RunArgs(cut, integrator, With(resume, {"--summary-json", (dir / "cut.json").string()})), dir);
  ASSERT_EQ(done.code, 0) << done.err;
  ExpectSameRun(ref, cut);
  const Json got = Json::parse(ReadText(dir / "cut.json"));
  for (const char* key : {"status", "end_phase", "service_status", "failed_elements",
                          "peak_kinetic_energy", "removal_time", "steps", "frames", "time"}) {
    EXPECT_EQ(got[key], ref_summary[key]) << key;
  }
  EXPECT_GE(got["resumed_at_step"].get<long long>(), 0);
  EXPECT_GT(got["checkpoints"].get<long long>(), 0);
}

// Killed in the collapse before the failures, stopped after them.
TEST(Resume, KilledVerletRunContinuesBitForBit) { KillResumeCompare("verlet", 30, 85); }

TEST(Resume, KilledGearRunContinuesBitForBit) { KillResumeCompare("gear5", 30, 72); }

// SIGTERM between two frames: the run writes the state at the interruption as an extra frame
// and a checkpoint that keeps only the regular frames; the resumed run drops the extra frame
// and checks, steps and writes as the run that was not stopped. (Frames only at 0 and 1.5 s,
// and at the removal: the run is stopped between them, at the end of a 200-step chunk.)
// `rubble run` of RunArgs(out, "verlet", {"--t-end", "1.5"}, output_interval), stopped with
// SIGTERM once its sidecar lists `frames` frames; its exit.
Exit InterruptAfterFrames(const fs::path& out, const std::string& output_interval, int frames,
                          const std::vector<std::string>& extra = {}) {
  fs::path err = out, xmf = out;
  err.replace_extension(".err");
  xmf.replace_extension(".xmf");
  const pid_t pid =
      SpawnRubble(RunArgs(out, "verlet", With({"--t-end", "1.5"}, extra), output_interval), err);
  // A deadline: a child that dies or stalls before the frame fails the test, never hangs it.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (SidecarFrames(xmf) < frames) {
    if (std::chrono::steady_clock::now() > deadline) {
      ADD_FAILURE() << "no frame " << frames << " in " << xmf << " after 120 s";
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ::kill(pid, SIGTERM);
  return WaitRubble(pid, err);
}

TEST(Resume, InterruptedBetweenFramesContinuesBitForBit) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path ref = dir / "ref.h5", cut = dir / "cut.h5";
  const Exit r = RunRubble(RunArgs(ref, "verlet", {"--t-end", "1.5"}, "1.5"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  // Right after frame 0: the run stops at the end of its first chunk or soon after.
  const Exit e = InterruptAfterFrames(cut, "1.5", 1);
  ASSERT_EQ(e.code, 1) << "the run was not interrupted: " << e.err;
  {
    RunReader reader(cut.string());
    EXPECT_EQ(reader.Status(), RunStatus::kInterrupted);
    const std::optional<Checkpoint> cp = reader.ReadCheckpoint();
    ASSERT_TRUE(cp);
    // The regular frames (t = 0, and the removal's when it happened) and the interruption's.
    EXPECT_EQ(reader.NumFrames(), cp->frames + 1) << "step " << cp->step << ", " << e.err;
    EXPECT_EQ(cp->step % 200, 0);
    EXPECT_GT(cp->step, 0);
  }
  const Exit done = RunRubble(RunArgs(cut, "verlet", {"--t-end", "1.5", "--resume"}, "1.5"), dir);
  ASSERT_EQ(done.code, 0) << done.err;
  ExpectSameRun(ref, cut);
}

// Material scatter ([scatter]): the resumed run rebuilds the same strengths from the seed, so
// it continues bit for bit (and keeps the strengths it wrote).
TEST(Resume, ScatteredStrengthsContinueBitForBit) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path ref = dir / "ref.h5", cut = dir / "cut.h5";
  const std::vector<std::string> scatter = {
      "--set", "scatter.seed=5", "--set", "scatter.f_y=0.2", "--set", "scatter.eps_us=0.2"};
  const Exit r = RunRubble(RunArgs(ref, "verlet", With({"--t-end", "1.5"}, scatter), "1.5"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const Exit e = InterruptAfterFrames(cut, "1.5", 1, scatter);
  ASSERT_EQ(e.code, 1) << "the run was not interrupted: " << e.err;
  const Exit done =
      RunRubble(RunArgs(cut, "verlet", With({"--t-end", "1.5", "--resume"}, scatter), "1.5"), dir);
  ASSERT_EQ(done.code, 0) << done.err;
  ExpectSameRun(ref, cut);
  const RunReader reader(cut.string());
  ASSERT_EQ(reader.Static().strength_f_y.size(), reader.Static().NumElements());
  EXPECT_NE(reader.Static().strength_f_y[0], reader.Static().strength_f_y[1]);
}

// A removal sequence stopped between its groups (at the end of a chunk of steps, after the
// first group, before the second) and resumed in process: the run of one never stopped, bit
// for bit, and the checkpoint says which groups went.
TEST(Resume, SequenceStoppedBetweenGroupsContinuesBitForBit) {
  const ScopedDir scoped;
  const std::string ref = scoped.File("ref.h5"), cut = scoped.File("cut.h5");
  const Scene scene = ParseScene(R"(
[simulation]
t_end = 0.8
integrator = "verlet"
dt_safety = 1.6
output_interval = 0.01
[plasticity]
[protocol]
relax_damping = 40.0
relax_t_max = 0.3
[[protocol.sequence]]
time = 0.0
columns = [[0, 0, 2]]
[[protocol.sequence]]
time = 0.15
columns = [[1, 0, 2], [0, 1, 2]]
[contact]
[frame]
cells = [2, 2, 2]
n_column = 3
n_beam = 3
alpha = 0.6
beta = 0.2
)",
                                 "seq.toml");
  RunControl control;
  control.t_end = scene.simulation.t_end;
  control.output_interval = scene.simulation.output_interval;
  const auto run = [&](const std::string& path, const RunControl& c, const Checkpoint* from) {
    Simulation sim(scene, 1);
    if (from) {
      sim.RestoreState(*from);
      CheckRunCheckpoint(*from, sim, c);
    }
    RunStatic st;
    sim.FillRunStatic(st);
    const auto writer =
        from ? std::make_unique<RunWriter>(path, st, *from) : std::make_unique<RunWriter>(path, st);
    const RunResult r = RunSimulation(sim, writer.get(), c);
    writer->Close(r.status);
    return r;
  };
  const RunResult want = run(ref, control, nullptr);
  ASSERT_EQ(want.exit_code, 0) << want.status;
  ASSERT_EQ(want.removal_times.size(), 2u);
  ASSERT_TRUE(std::isfinite(want.removal_times[1])) << "the second group never went";

  std::atomic<bool> stop{false};
  RunControl c = control;
  c.stop = &stop;
  c.progress_interval_s = 0;  // a callback after every chunk of steps
  const double stop_at = want.removal_times[0] + 0.07;
  c.progress = [&](const RunProgress& p) {
    if (p.time >= stop_at) stop.store(true);
  };
  const RunResult stopped = run(cut, c, nullptr);
  ASSERT_EQ(stopped.end_phase, EndPhase::kInterrupted) << stopped.status;
  EXPECT_EQ(stopped.removal_times[0], want.removal_times[0]);
  EXPECT_TRUE(std::isnan(stopped.removal_times[1]));
  std::optional<Checkpoint> cp;
  {
    RunReader reader(cut);
    cp = reader.ReadCheckpoint();
  }
  ASSERT_TRUE(cp);
  EXPECT_GT(cp->time, want.removal_times[0]);
  EXPECT_LT(cp->time, want.removal_times[1]);
  double times[2] = {0, 0};
  cp->GetBytes("run/removal_times", StateType::kF64, 1, 2, nullptr, times);
  EXPECT_EQ(times[0], want.removal_times[0]);
  EXPECT_TRUE(std::isnan(times[1]));

  RunControl resume = control;
  resume.resume = &*cp;
  const RunResult got = run(cut, resume, &*cp);
  ASSERT_EQ(got.exit_code, 0) << got.status;
  EXPECT_EQ(got.removal_times, want.removal_times);
  EXPECT_EQ(got.end_phase, want.end_phase);
  EXPECT_EQ(got.failed_elements, want.failed_elements);
  ExpectSameRun(ref, cut);
}

// A kill during a frame's flush can leave the /xdmf group of views unreadable (HDF5 1.10
// writes metadata without journaling; docs/hdf5-schema.md). The views are derived data: the
// resume makes /xdmf anew for the frames kept and the run ends as one never stopped. The damage
// here is deterministic: every frame name in the group's heap overwritten, so no kept frame's
// views are found (a kill's damage fails the same lookups with an error).
TEST(Resume, UnreadableViewsAreRebuilt) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path ref = dir / "ref.h5", cut = dir / "cut.h5";
  const Exit r = RunRubble(RunArgs(ref, "verlet", {"--t-end", "1.5"}, "0.02"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const Exit e = InterruptAfterFrames(cut, "0.02", 5);
  ASSERT_EQ(e.code, 1) << "the run was not interrupted: " << e.err;
  {
    std::fstream f(cut, std::ios::in | std::ios::out | std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    int damaged = 0;
    for (std::size_t at = bytes.find("frame_0"); at != std::string::npos;
         at = bytes.find("frame_0", at + 1)) {
      f.seekp(static_cast<std::streamoff>(at));
      f.write("XXXXX_0", 7);
      ++damaged;
    }
    ASSERT_GE(damaged, 3);
  }
  {
    const hid_t file = H5Fopen(cut.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    EXPECT_LE(H5Lexists(file, "/xdmf/frame_000000", H5P_DEFAULT), 0) << "not damaged";
    H5Fclose(file);
  }
  const Exit done = RunRubble(RunArgs(cut, "verlet", {"--t-end", "1.5", "--resume"}, "0.02"), dir);
  ASSERT_EQ(done.code, 0) << done.err;
  ExpectSameRun(ref, cut);
}

// ---- the state, in process -----------------------------------------------------------------

// Every array of a checkpoint, compared byte for byte; `what` names the moment.
void ExpectSameState(const Checkpoint& want, const Checkpoint& got, const std::string& what) {
  ASSERT_EQ(want.arrays.size(), got.arrays.size()) << what;
  for (const StateArray& w : want.arrays) {
    const StateArray* g = got.Find(w.name);
    ASSERT_NE(g, nullptr) << what << ": " << w.name;
    EXPECT_EQ(g->rows, w.rows) << what << ": " << w.name;
    EXPECT_TRUE(g->bytes == w.bytes) << what << ": " << w.name << " differs";
  }
}

// A Simulation restored from another's state steps exactly as that one, at many moments of a
// collapse: before and after the removal, between a failure and the next rebuild of the
// contact list (pairs freed by failures are summed apart until then), with debris on the
// floors. Checked through the whole state (SaveState of both) after 150 further steps.
void RestoredCopyStepsAlike(const std::string& integrator, double t_end, std::int64_t every,
                            const std::vector<std::string>& more = {}) {
  std::vector<std::string> sets = {
      "frame.cells=[2,2,2]",
      "frame.n_column=3",
      "frame.n_beam=3",
      "frame.alpha=0.6",
      "frame.beta=0.2",
      "protocol.remove=[[0,0,2]]",
      "simulation.integrator=\"" + integrator + "\"",
      "simulation.dt_safety=" + std::string(integrator == "gear5" ? "0.3" : "1.6")};
  sets.insert(sets.end(), more.begin(), more.end());
  const Scene scene = LoadScene(ScenePath(), sets);
  Simulation a(scene, 1);
  // The protocol by hand: damped relaxation, then the column removed.
  a.model().set_global_damping(scene.protocol.relax_damping);
  a.Advance(static_cast<std::int64_t>(0.2 / a.dt()));
  a.model().set_global_damping(scene.simulation.global_damping);
  a.model().RecordServiceMoments();
  a.RemoveColumns();
  Checkpoint before, want, got;
  int checks = 0;
  std::size_t failures_seen = 0, checks_after_failure = 0;
  while (a.time() < t_end) {
    a.SaveState(before);
    Simulation b(scene, 1);
    b.RestoreState(before);
    a.Advance(150);
    b.Advance(150);
    a.SaveState(want);
    b.SaveState(got);
    ExpectSameState(want, got, integrator + " at step " + std::to_string(before.step));
    ++checks;
    if (a.model().failures().size() > failures_seen) {
      failures_seen = a.model().failures().size();
      ++checks_after_failure;
    }
    if (::testing::Test::HasFailure()) return;
    a.Advance(every - 150);
  }
  EXPECT_GT(checks, 10);
  EXPECT_GT(failures_seen, 2u) << "no failures in the stretch checked";
  EXPECT_GT(a.model().contacts().stats().touching + a.model().contacts().stats().rebuilds, 0);
  ::testing::Test::RecordProperty("checks", checks);
}

TEST(SimulationState, RestoredVerletCopyStepsAlike) { RestoredCopyStepsAlike("verlet", 2.5, 200); }

TEST(SimulationState, RestoredGearCopyStepsAlike) { RestoredCopyStepsAlike("gear5", 1.0, 1500); }

// The spring friction law's history (slip displacements of pairs, extra pairs and ground
// contacts, carried across rebuilds) is part of the state.
TEST(SimulationState, RestoredSpringFrictionCopyStepsAlike) {
  RestoredCopyStepsAlike("verlet", 2.5, 200, {"contact.friction=\"spring\""});
}

// The energy accounts, the clock, the damping and the load factor are stored by name
// ("model/scalar/NAME"); a checkpoint of the former layout (one array "model/scalars" of the
// eight in order) restores to the same state.
TEST(SimulationState, ScalarsByNameAndTheFormerLayoutRestoreAlike) {
  const Scene scene = LoadScene(
      ScenePath(), {"frame.cells=[2,1,1]", "frame.n_column=3", "frame.n_beam=3", "frame.beta=0.2"});
  Simulation a(scene, 1);
  a.model().set_global_damping(7.5);
  a.Advance(300);
  Checkpoint named;
  a.SaveState(named);
  const char* names[] = {"plastic_work",   "dissipated_damping", "removed_energy",
                         "moment_work",    "contact_dissipated", "time",
                         "global_damping", "load_factor"};
  Checkpoint former = named;
  double scalars[8];
  for (int k = 0; k < 8; ++k) {
    const std::string name = std::string("model/scalar/") + names[k];
    ASSERT_NE(named.Find(name), nullptr) << name;
    scalars[k] = named.GetScalar<double>(name);
    std::erase_if(former.arrays, [&](const StateArray& arr) { return arr.name == name; });
  }
  EXPECT_EQ(scalars[5], a.time());
  EXPECT_EQ(scalars[6], 7.5);
  EXPECT_GT(scalars[1], 0);  // damping dissipated something
  former.PutBytes("model/scalars", StateType::kF64, 8, 1, scalars);
  for (const Checkpoint* cp : {&named, &former}) {
    Simulation b(scene, 1);
    b.RestoreState(*cp);
    Checkpoint got;
    b.SaveState(got);
    ExpectSameState(named, got, cp == &named ? "named" : "former layout");
  }
}

// ---- refusals ------------------------------------------------------------------------------

std::string Bytes(const fs::path& p) { return ReadText(p); }

TEST(Resume, RefusalsAreOneLineAndLeaveTheFileAlone) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path out = dir / "run.h5", err = dir / "run.err";
  // Killed before its first checkpoint (300 s of wall time): nothing to resume from.
  Exit e;
  ASSERT_TRUE(SignalAtFrame(SpawnRubble(RunArgs(out, "verlet"), err), out, err, 3, SIGKILL, &e))
      << e.err;
  std::string before = Bytes(out);
  auto refused = [&](const std::vector<std::string>& args, const std::string& what) {
    const Exit r = RunRubble(args, dir);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(r.err.rfind("rubble: error: ", 0), 0u) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_EQ(Bytes(out), before) << "the run file changed";
  };
  refused(RunArgs(out, "verlet", {"--resume"}),
          out.string() + ": cannot resume: it holds no checkpoint");

  // With checkpoints: killed after a few frames. The killed run's sidecar goes first: its
  // frames (3 or more) would count as the new run's before that rewrites it.
  fs::path xmf = out;
  fs::remove(xmf.replace_extension(".xmf"));
  ASSERT_TRUE(SignalAtFrame(
      SpawnRubble(RunArgs(out, "verlet", {"--force", "--checkpoint-interval", "0"}), err), out, err,
      5, SIGKILL, &e))
      << e.err;
  before = Bytes(out);
  refused(With(RunArgs(out, "verlet", {"--resume"}), {"--set", "frame.alpha=0.61"}),
          out.string() + ": cannot resume: it was written from another scene");
  refused(RunArgs(out, "verlet", {"--resume", "--t-end", "0.9"}), "--t-end");
  refused(RunArgs(out, "verlet", {"--resume", "--dt", "1e-5"}), "dt");
  refused(RunArgs(out, "verlet", {"--resume", "--force"}),
          "--resume: cannot be combined with --force");
  refused(RunArgs(dir / "missing.h5", "verlet", {"--resume"}), "no such run file to resume");
  refused(RunArgs(out, "verlet", {"--checkpoint-interval", "-1", "--resume"}),
          "--checkpoint-interval");
  // Without --resume or --force an existing run file is still refused (RELIABILITY.md).
  refused(RunArgs(out, "verlet"), "exists (pass --force to overwrite it)");

  // A completed run is not resumed.
  const Exit done = RunRubble(RunArgs(out, "verlet", {"--resume"}), dir);
  ASSERT_EQ(done.code, 0) << done.err;
  before = Bytes(out);
  refused(RunArgs(out, "verlet", {"--resume"}),
          out.string() + ": cannot resume: the run is complete");
}

// ---- the two slots under SIGKILL -----------------------------------------------------------

RunStatic SmallStatic(std::size_t n) {
  RunStatic run;
  run.scene_text = "# test";
  run.integrator = "verlet";
  run.dt = 1e-3;
  run.dt_estimate = 1e-3;
  run.node_id.resize(n);
  run.mass.assign(n, 1.0);
  run.radius.assign(n, 0.1);
  run.inertia.assign(n, 0.004);
  run.support.assign(n, 0);
  run.initial_position.assign(n, Vec3::Zero());
  return run;
}

// A frame and a checkpoint whose every value is `k` (so a checkpoint read back shows whether
// its arrays are all of one write).
void FillFrame(std::size_t n, std::int64_t k, Frame& f) {
  f.time = static_cast<double>(k);
  f.step = k;
  f.position.assign(n, Vec3::Constant(static_cast<double>(k)));
  f.velocity.assign(n, Vec3::Zero());
  f.angular_velocity.assign(n, Vec3::Zero());
  f.orientation.assign(n, Quat::Identity());
  f.failure_time.clear();
}

void FillCheckpoint(std::int64_t k, Checkpoint& cp) {
  cp.frames = k;
  cp.step = k;
  cp.time = static_cast<double>(k);
  cp.Put("big/x",
         std::vector<Vec3>(100000 + 1000 * (k % 7), Vec3::Constant(static_cast<double>(k))));
  cp.Put("small/n", std::vector<std::int32_t>(10 + k % 5, static_cast<std::int32_t>(k)));
  cp.PutScalar("k", k);
}

void ExpectCheckpointOfOneWrite(const Checkpoint& cp) {
  const std::int64_t k = cp.frames;
  EXPECT_EQ(cp.step, k);
  EXPECT_EQ(cp.GetScalar<std::int64_t>("k"), k);
  std::vector<Vec3> x;
  cp.Get("big/x", x, 100000 + 1000 * (k % 7));
  for (const Vec3& v : x) ASSERT_EQ(v, Vec3::Constant(static_cast<double>(k)));
  std::vector<std::int32_t> n;
  cp.Get("small/n", n, 10 + k % 5);
  for (std::int32_t v : n) ASSERT_EQ(v, k);
}

TEST(CheckpointFile, RoundTripAndSlotsAlternate) {
  const ScopedDir scoped;
  const std::string path = (scoped.path / "cp.h5").string();
  {
    RunWriter w(path, SmallStatic(4));
    Frame f;
    Checkpoint cp;
    for (std::int64_t k = 1; k <= 3; ++k) {
      FillFrame(4, k, f);
      w.Append(f);
      FillCheckpoint(k, cp);
      w.WriteCheckpoint(cp);
    }
    EXPECT_THROW(w.WriteCheckpoint([] {
      Checkpoint c;
      c.frames = 9;
      return c;
    }()),
                 std::invalid_argument);
    w.Close("completed");
  }
  RunReader r(path);
  const std::optional<Checkpoint> cp = r.ReadCheckpoint();
  ASSERT_TRUE(cp);
  EXPECT_EQ(cp->frames, 3);
  EXPECT_EQ(cp->sequence, 3);
  EXPECT_EQ(cp->slot, 0);  // 1 -> slot0, 2 -> slot1, 3 -> slot0
  ExpectCheckpointOfOneWrite(*cp);
  std::vector<std::int32_t> wrong_type;
  EXPECT_THROW(cp->Get("big/x", wrong_type), InputError);
  EXPECT_EQ(r.NumFrames(), 3);
}

TEST(CheckpointFile, SurvivesSigkillDuringCheckpointWrites) {
  const ScopedDir scoped;
  constexpr int kRepeats = 8;
  for (int repeat = 0; repeat < kRepeats; ++repeat) {
    const std::string path = (scoped.path / ("k" + std::to_string(repeat) + ".h5")).string();
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(fds[0]);
      RunWriter w(path, SmallStatic(4));
      Frame f;
      Checkpoint cp;
      for (std::int64_t k = 1;; ++k) {
        FillFrame(4, k, f);
        w.Append(f);
        FillCheckpoint(k, cp);
        w.WriteCheckpoint(cp);
        const char byte = 1;
        if (::write(fds[1], &byte, 1) != 1) ::_exit(1);
      }
    }
    ::close(fds[1]);
    int done = 0;
    char byte;
    while (done < 2 + repeat % 3 && ::read(fds[0], &byte, 1) == 1) ++done;
    ::usleep(static_cast<useconds_t>(700 * repeat));
    ASSERT_EQ(::kill(pid, SIGKILL), 0);
    int status = 0;
    ::waitpid(pid, &status, 0);
    while (::read(fds[0], &byte, 1) == 1) ++done;
    ::close(fds[0]);
    RunReader r(path);
    const std::optional<Checkpoint> cp = r.ReadCheckpoint();
    ASSERT_TRUE(cp) << "repeat " << repeat;
    EXPECT_GE(cp->frames, done) << "repeat " << repeat;  // none acknowledged is lost
    EXPECT_LE(cp->frames, done + 1) << "repeat " << repeat;
    EXPECT_LE(cp->frames, r.NumFrames()) << "repeat " << repeat;
    ExpectCheckpointOfOneWrite(*cp);
  }
}

}  // namespace
}  // namespace rubble
