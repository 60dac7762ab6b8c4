// Issue 13, "Nothing lost, nothing silently wrong" (docs/RELIABILITY.md): write errors (disk
// full, the file size limit), one writer per run file, meaningless values refused, one-line
// usage errors. The CLI cases run the `rubble` binary in a child process.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/file.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "common/test_process.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"

namespace rubble {
namespace {

namespace fs = std::filesystem;

using test::ReadText;
using test::ScopedDir;

void WriteText(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

using Result = test::ChildExit;
using test::RunRubble;

// The last line of `text` (without its newline).
std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const std::size_t nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

std::size_t Lines(const std::string& text) {
  return static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n'));
}

std::string Cantilever() { return std::string(RUBBLE_SOURCE_DIR) + "/examples/cantilever.toml"; }

// ---------------------------------------------------------------------------------------------
// 1. Write errors

// The cantilever with a frame every 1e-4 s: ~1.1 kB a frame, 2.2 MB in all.
std::vector<std::string> ManyFrames(const fs::path& out) {
  return {"run",
          Cantilever(),
          "-o",
          out.string(),
          "-q",
          "--threads",
          "1",
          "--t-end",
          "0.2",
          "--set",
          "simulation.output_interval=0.0001"};
}

TEST(WriteErrors, FileSizeLimitMidRunFailsWithExit1AndKeepsTheFrames) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path out = dir / "c.h5";
  const Result r = RunRubble(ManyFrames(out), dir, {.file_size = 1000 * 1024});
  EXPECT_EQ(r.signal, 0) << r.err;
  EXPECT_EQ(r.code, 1) << r.err;
  const std::string last = LastLine(r.err);
  EXPECT_EQ(last.rfind("rubble: error: ", 0), 0u) << r.err;
  EXPECT_NE(last.find("File too large"), std::string::npos) << r.err;
  RunReader reader(out.string());
  EXPECT_GT(reader.NumFrames(), 10);
  EXPECT_EQ(reader.Status(), RunStatus::kFailed) << reader.StatusText();
  EXPECT_NE(reader.StatusText().find("File too large"), std::string::npos) << reader.StatusText();
  Frame f;
  reader.ReadFrame(reader.NumFrames() - 1, f);
  EXPECT_GT(f.time, 0);
}

TEST(WriteErrors, FileSizeLimitAtTheFirstFrameFailsWithExit1AndOneLine) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path out = dir / "c.h5";
  const Result r = RunRubble(ManyFrames(out), dir, {.file_size = 100 * 1024});
  EXPECT_EQ(r.signal, 0) << r.err;
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_EQ(LastLine(r.err).rfind("rubble: error: " + out.string() + ": ", 0), 0u) << r.err;
  // Nothing of the run could be written: no unreadable file is left behind.
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir / "c.xmf"));
}

// Frames of a small frame (node data, ~50 kB a frame, outgrow the sidecar's grids, ~2 kB, so
// the run file is the one that fills) written to `out` with the room check off until a write
// fails, at most max_frames: the frames the writer completed (-1: the static part failed) and
// the WriteError's text ("" when none came).
struct WriteOutcome {
  std::int64_t frames = -1;
  std::string error;
};
WriteOutcome WriteFramesUntilAnError(const std::string& out, int max_frames) {
  WriteOutcome w;
  Scene scene = LoadScene(std::string(RUBBLE_SOURCE_DIR) + "/examples/frame-4x4x4.toml",
                          {"frame.cells=[1,1,1]"});
  Simulation sim(scene, 1);
  RunStatic run;
  sim.FillRunStatic(run);
  RunWriterOptions options;
  options.check_room = false;
  try {
    RunWriter writer(out, run, options);
    w.frames = 0;
    Frame frame;
    for (int k = 0; k < max_frames; ++k) {
      sim.Advance(1);
      sim.FillFrame(frame);
      try {
        writer.Append(frame);
      } catch (const WriteError& e) {
        w.frames = writer.NumFrames();  // the failing frame not, unless only its sidecar failed
        w.error = e.what();
        return w;
      }
      w.frames = writer.NumFrames();
    }
  } catch (const WriteError& e) {
    w.error = e.what();
  }
  return w;
}

// A write that fails anyway (no room check: another process filled the device) abandons the
// HDF5 file as of its last complete frame: no crash at exit, every earlier frame readable.
// Under a few limits, so the failure falls at different points of a frame's writes and flush.
TEST(WriteErrors, FailedWriteAbandonsTheFileAsOfItsLastFrame) {
  for (const long limit : {1500L << 10, 2L << 20, 2500L << 10, 3L << 20, 3300L << 10}) {
    SCOPED_TRACE("limit " + std::to_string(limit));
    const ScopedDir scoped;
    const fs::path& dir = scoped.path;
    const fs::path out = dir / "w.h5";
    int pipe_fd[2];
    ASSERT_EQ(::pipe(pipe_fd), 0);
    const pid_t pid = ::fork();
    if (pid == 0) {
      ::close(pipe_fd[0]);
      std::signal(SIGXFSZ, SIG_IGN);
      struct rlimit lim {};
      lim.rlim_cur = lim.rlim_max = static_cast<rlim_t>(limit);
      ::setrlimit(RLIMIT_FSIZE, &lim);
      int code = 3;  // no WriteError
      long frames = 0;
      try {
        const WriteOutcome w = WriteFramesUntilAnError(out.string(), 100000);
        frames = static_cast<long>(w.frames);
        if (!w.error.empty()) code = w.error.find("File too large") != std::string::npos ? 0 : 4;
      } catch (...) {
        code = 5;
      }
      (void)!::write(pipe_fd[1], &frames, sizeof frames);
      std::exit(code);  // exit (not _exit): HDF5's exit handlers would run here
    }
    ::close(pipe_fd[1]);
    long frames = -1;
    ASSERT_EQ(::read(pipe_fd[0], &frames, sizeof frames), static_cast<ssize_t>(sizeof frames));
    ::close(pipe_fd[0]);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status)) << "signal " << WTERMSIG(status);
    ASSERT_EQ(WEXITSTATUS(status), 0);
    ASSERT_GT(frames, 10);
    RunReader reader(out.string());
    EXPECT_GE(reader.NumFrames(), frames - 1);
    EXPECT_LE(reader.NumFrames(), frames + 1);
    Frame f;
    for (std::int64_t k = 0; k < reader.NumFrames(); ++k) reader.ReadFrame(k, f);
    EXPECT_EQ(reader.Status(), RunStatus::kRunning);  // abandoned: the file says nothing later
  }
}

// A device that fills while the run writes (another process took the space the room check
// saw): the writer reserves each frame's blocks before HDF5 writes any of it, so the run fails
// cleanly at every fill level - status "failed", every frame that it counted readable - and is
// never abandoned mid-flush (which can leave metadata pointing past the end of the file, and
// then no frame reads). The device: a 4 MiB tmpfs in a mount namespace of a child process,
// filled by another file to leave `room` free; the room check is off, as if the space went
// after it. Skipped where the child cannot mount (no user or mount namespaces).
TEST(WriteErrors, AFillingDeviceFailsTheRunCleanlyAtEveryLevel) {
  const ScopedDir scoped;
  const fs::path mnt = scoped.path / "device";
  fs::create_directories(mnt);
  int pipe_fd[2];
  ASSERT_EQ(::pipe(pipe_fd), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(pipe_fd[0]);
    std::string report;
    auto say = [&](const std::string& line) { report += line + "\n"; };
    const uid_t uid = ::geteuid();
    const gid_t gid = ::getegid();
    bool in_namespace = ::unshare(CLONE_NEWNS) == 0;
    if (!in_namespace && ::unshare(CLONE_NEWUSER | CLONE_NEWNS) == 0) {
      std::ofstream("/proc/self/setgroups") << "deny";
      std::ofstream("/proc/self/uid_map") << "0 " << uid << " 1";
      std::ofstream("/proc/self/gid_map") << "0 " << gid << " 1";
      in_namespace = true;
    }
    // Private first: the tmpfs must not show in the parent's mount namespace.
    bool skip = !in_namespace || ::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr) != 0;
    if (skip) say("skip: no mount namespace");
    for (long room = 300L << 10; !skip && room <= (1300L << 10); room += 37 << 10) {
      if (::mount("none", mnt.c_str(), "tmpfs", 0, "size=4m") != 0) {
        say("skip: cannot mount a tmpfs");
        skip = true;
        break;
      }
      struct statvfs vfs {};
      ::statvfs(mnt.c_str(), &vfs);
      const long free_bytes = static_cast<long>(vfs.f_bavail * vfs.f_frsize);
      {
        std::ofstream fill(mnt / "fill", std::ios::binary);
        const std::string block(4096, '\0');
        for (long left = free_bytes - room; left > 0; left -= 4096) fill << block;
      }
      const std::string out = (mnt / "w.h5").string();
      std::int64_t frames = -1;
      std::string what = "no write error";
      try {
        const WriteOutcome w = WriteFramesUntilAnError(out, 1000);
        frames = w.frames;
        if (!w.error.empty()) what = w.error;
      } catch (const std::exception& e) {
        what = std::string("not a WriteError: ") + e.what();
      }
      std::string line = "room " + std::to_string(room >> 10) + " KiB: ";
      try {
        if (frames < 0) {
          // The static part did not fit: the writer removed the file.
          line += fs::exists(out) ? "no static part, a file left" : "ok";
        } else {
          RunReader reader(out);
          Frame f;
          for (std::int64_t k = 0; k < reader.NumFrames(); ++k) reader.ReadFrame(k, f);
          if (what.find("No space left on device") == std::string::npos) {
            line += "error '" + what + "'";
          } else if (reader.Status() != RunStatus::kFailed) {
            line += "status '" + reader.StatusText() + "'";
          } else if (reader.NumFrames() != frames) {
            line +=
                std::to_string(reader.NumFrames()) + " frames read of " + std::to_string(frames);
          } else {
            line += "ok (" + std::to_string(frames) + " frames)";
          }
        }
      } catch (const std::exception& e) {
        line += std::string("unreadable: ") + e.what();
      }
      say(line);
      ::umount2(mnt.c_str(), MNT_DETACH);
    }
    (void)!::write(pipe_fd[1], report.data(), report.size());
    std::exit(0);
  }
  ::close(pipe_fd[1]);
  std::string report;
  char buffer[4096];
  for (ssize_t got; (got = ::read(pipe_fd[0], buffer, sizeof buffer)) > 0;)
    report.append(buffer, got);
  ::close(pipe_fd[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "signal " << WTERMSIG(status) << "\n" << report;
  if (report.rfind("skip: ", 0) == 0) GTEST_SKIP() << report;
  std::istringstream lines(report);
  int levels = 0;
  for (std::string line; std::getline(lines, line); ++levels) {
    EXPECT_NE(line.find(": ok"), std::string::npos) << line;
  }
  EXPECT_EQ(levels, 28) << report;
}

// ---------------------------------------------------------------------------------------------
// 2. One writer per file

// Progress to a file (not a terminal): lines at most every 10 s and one at the end; the last
// frame and the end of the run both report t = t_end, which gives one line, not two.
TEST(Progress, ToAFileEndsWithOneLineAtTheEnd) {
  const ScopedDir scoped;
  const Result r =
      RunRubble({"run", Cantilever(), "-o", (scoped.path / "c.h5").string(), "--t-end", "0.01",
                 "--set", "simulation.output_interval=0.01"},  // the last frame at the end
                scoped.path);
  ASSERT_EQ(r.code, 0) << r.err;
  std::size_t at_end = 0, pos = 0;
  while ((pos = r.err.find("(100%)", pos)) != std::string::npos) {
    ++at_end;
    ++pos;
  }
  EXPECT_EQ(at_end, 1u) << r.err;
  EXPECT_NE(r.err.find(" / 0.01 s (100%)"), std::string::npos) << r.err;
}

TEST(OneWriter, ExistingOutputNeedsForce) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path out = dir / "c.h5";
  const std::vector<std::string> args{"run", Cantilever(), "-o",  out.string(),
                                      "-q",  "--t-end",    "0.01"};
  ASSERT_EQ(RunRubble(args, dir).code, 0);
  const auto size = fs::file_size(out);
  const Result again = RunRubble(args, dir);
  EXPECT_EQ(again.code, 2);
  EXPECT_EQ(Lines(again.err), 1u) << again.err;
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
  EXPECT_NE(again.err.find(out.string()), std::string::npos) << again.err;
  EXPECT_EQ(fs::file_size(out), size);
  std::vector<std::string> forced = args;
  forced.push_back("--force");
  EXPECT_EQ(RunRubble(forced, dir).code, 0);
  // The summary too, beside a new run file.
  const fs::path json = dir / "c.json";
  WriteText(json, "{}\n");
  const Result refused = RunRubble({"run", Cantilever(), "-o", (dir / "new.h5").string(), "-q",
                                    "--t-end", "0.01", "--summary-json", json.string()},
                                   dir);
  EXPECT_EQ(refused.code, 2);
  EXPECT_NE(refused.err.find("--summary-json"), std::string::npos) << refused.err;
  EXPECT_EQ(ReadText(json), "{}\n");
  EXPECT_FALSE(fs::exists(dir / "new.h5"));
}

TEST(OneWriter, OutputIsNeverTheSceneFile) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path scene = dir / "self.toml";
  fs::copy_file(Cantilever(), scene);
  const std::string text = ReadText(scene);
  for (const std::string& out : {scene.string(), (dir / "." / "self.toml").string()}) {
    const Result r = RunRubble({"run", scene.string(), "-o", out, "--force", "-q"}, dir);
    EXPECT_EQ(r.code, 2);
    EXPECT_EQ(Lines(r.err), 1u) << r.err;
    EXPECT_NE(r.err.find("scene"), std::string::npos) << r.err;
  }
  // Through a hard link: the same inode under another name.
  const fs::path link = dir / "link.h5";
  fs::create_hard_link(scene, link);
  const Result r = RunRubble({"run", scene.string(), "-o", link.string(), "--force", "-q"}, dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_EQ(ReadText(scene), text);
}

TEST(OneWriter, SecondRunOnALockedPathIsRefused) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path out = dir / "busy.h5";
  const std::vector<std::string> args{"run", Cantilever(), "-o",      out.string(),
                                      "-q",  "--force",    "--t-end", "0.01"};
  // A run holds the lock on the sidecar while it writes: hold it as that run would.
  const int fd = ::open((dir / "busy.xmf").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::flock(fd, LOCK_EX | LOCK_NB), 0);
  const Result r = RunRubble(args, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(Lines(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("another rubble run"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
  ::close(fd);
  EXPECT_EQ(RunRubble(args, dir).code, 0);
}

TEST(OneWriter, RunWriterHoldsItsPathUntilClose) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const std::string path = (dir / "a.h5").string();
  Scene scene = LoadScene(Cantilever());
  Simulation sim(scene, 1);
  RunStatic run;
  sim.FillRunStatic(run);
  {
    RunWriter first(path, run);
    EXPECT_THROW(RunWriter::CheckNotInUse(path), InputError);
    try {
      RunWriter second(path, run);
      ADD_FAILURE() << "a second writer opened " << path;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("another rubble run"), std::string::npos) << e.what();
    }
    Frame f;
    sim.FillFrame(f);
    first.Append(f);
    first.Close("completed");
    EXPECT_NO_THROW(RunWriter::CheckNotInUse(path));
  }
  RunReader reader(path);  // the refused writer did not touch the file
  EXPECT_EQ(reader.NumFrames(), 1);
  EXPECT_EQ(reader.Status(), RunStatus::kCompleted);
}

// ---------------------------------------------------------------------------------------------
// 3. Meaningless values

// A one-element cantilever; `sim`, `node1`, `material` are extra lines of those tables.
std::string TinyScene(const std::string& sim, const std::string& node1 = "",
                      const std::string& material = "", const std::string& x1 = "0.5") {
  std::string table = "[simulation]\ngravity = [0.0, 0.0, 0.0]\n" + sim + "\n";
  if (sim.find("t_end") == std::string::npos) table += "t_end = 0.01\n";
  if (sim.find("output_interval") == std::string::npos) table += "output_interval = 0.001\n";
  return table + "[[material]]\nname = \"concrete\"\n" + material +
         "\n[[section]]\nname = \"square\"\nb = 0.3\nh = 0.3\n"
         "[[node]]\nid = 0\nx = [0.0, 0.0, 0.0]\nfixed = \"clamped\"\n"
         "[[node]]\nid = 1\nx = [" +
         x1 + ", 0.0, 0.0]\n" + node1 +
         "\n[[element]]\nnodes = [0, 1]\nmaterial = \"concrete\"\nsection = \"square\"\n";
}

// The InputError message of building a Simulation of `toml`; "" (and a failure) when none.
std::string SimulationError(const std::string& toml) {
  try {
    Scene scene = ParseScene(toml, "absurd.toml");
    Simulation sim(scene, 1);
    ADD_FAILURE() << "accepted:\n" << toml << "dt = " << sim.dt();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(MeaninglessValues, AreInputErrorsNamingFileKeyAndValue) {
  struct Case {
    std::string toml, key, value;
  };
  const std::vector<Case> cases{
      {TinyScene("t_end = 1e300"), "simulation.t_end", "1e+300"},
      {TinyScene("dt = 1e-300"), "simulation.dt", "1e-300"},
      {TinyScene("global_damping = 1e300"), "global_damping", "1e+300"},
      {TinyScene("", "", "E = 1e300"), "simulation.t_end", "steps"},
      {TinyScene("", "", "", "1e-150"), "stability estimate", "out of range"},
      {TinyScene("", "mass = 1e-300"), "stability estimate", "out of range"},
      {TinyScene("", "radius = 1e-300"), "stability estimate", "out of range"},
  };
  for (const Case& c : cases) {
    const std::string msg = SimulationError(c.toml);
    EXPECT_EQ(msg.rfind("absurd.toml: ", 0), 0u) << msg;
    EXPECT_NE(msg.find(c.key), std::string::npos) << msg;
    EXPECT_NE(msg.find(c.value), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

TEST(MeaninglessValues, OutputIntervalBeyondTEndWritesTheFirstAndLastFrame) {
  Scene scene = ParseScene(TinyScene("output_interval = 1e300"), "long.toml");
  Simulation sim(scene, 1);
  RunControl control;
  control.t_end = scene.simulation.t_end;
  control.output_interval = scene.simulation.output_interval;
  const RunResult r = RunSimulation(sim, nullptr, control);
  EXPECT_EQ(r.status, "completed");
  EXPECT_EQ(r.frames, 2);
  EXPECT_GT(r.steps, 10);
}

TEST(MeaninglessValues, CliGivesOneLineAndExit2) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const Result r =
      RunRubble({"run", Cantilever(), "-o", (dir / "x.h5").string(), "--t-end", "1e300"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(Lines(r.err), 1u) << r.err;
  EXPECT_NE(r.err.find("--t-end: value '1e+300'"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "x.h5"));
}

// ---------------------------------------------------------------------------------------------
// 5. One-line usage errors

TEST(UsageErrors, AreOneLineNamingOptionAndValue) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const std::string out = (dir / "u.h5").string();
  struct Case {
    std::vector<std::string> args;
    std::vector<std::string> want;
  };
  const std::vector<Case> cases{
      {{"run", Cantilever(), "-o", out, "--integrator", "rk4"}, {"--integrator", "rk4"}},
      {{"run", Cantilever(), "-o", out, "--threads", "0"}, {"--threads", "'0'"}},
      {{"run", Cantilever(), "-o", out, "--threads", "two"}, {"--threads", "two"}},
      {{"run", Cantilever(), "-o", (dir / "no" / "such" / "u.h5").string()}, {"--output", "no"}},
      {{"run", Cantilever(), "-o", out, "--summary-json", (dir / "no" / "s.json").string()},
       {"--summary-json", "s.json"}},
      {{"run", Cantilever(), "-o", out, "--bogus"}, {"--bogus"}},
      {{"run", (dir / "missing.toml").string(), "-o", out}, {"missing.toml"}},
      {{"runn", Cantilever(), "-o", out}, {"unknown subcommand 'runn'"}},
      {{"--quiet", "run", Cantilever(), "-o", out}, {"unknown option '--quiet'"}},
      {{"run", Cantilever(), "-o", out, "--element-lanes", "3"}, {"--element-lanes", "3"}},
      {{"run", Cantilever(), "-o", out, "--contact-lanes", "8"}, {"--contact-lanes", "8"}},
  };
  for (const Case& c : cases) {
    const Result r = RunRubble(c.args, dir);
    std::string cmd;
    for (const auto& a : c.args) cmd += a + " ";
    EXPECT_EQ(r.code, 2) << cmd << "\n" << r.err;
    EXPECT_EQ(Lines(r.err), 1u) << cmd << "\n" << r.err;
    EXPECT_LT(r.err.size(), 300u) << cmd << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("rubble: error: ", 0), 0u) << cmd << "\n" << r.err;
    for (const std::string& w : c.want) EXPECT_NE(r.err.find(w), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(out)) << cmd;
  }
}

// --element-lanes / --contact-lanes change the batch width of the element and contact kernels,
// never the trajectory: the narrow lanes give the default's last frame bit for bit, on a
// cantilever (elements) and a settling pile (contacts).
TEST(LaneOptions, NarrowLanesGiveTheDefaultRunBitForBit) {
  const ScopedDir scoped;
  const std::string pile = std::string(RUBBLE_SOURCE_DIR) + "/examples/sphere-pile.toml";
  struct Case {
    std::string scene, t_end, option;
  };
  for (const Case& c :
       {Case{Cantilever(), "0.05", "--element-lanes"}, Case{pile, "0.3", "--contact-lanes"}}) {
    Frame last[2];
    for (int k = 0; k < 2; ++k) {
      const std::string out = scoped.File(c.option.substr(2) + std::to_string(k) + ".h5");
      std::vector<std::string> args{"run", c.scene, "-o", out, "-q", "--t-end", c.t_end};
      if (k == 1) args.insert(args.end(), {c.option, "2"});
      const Result r = RunRubble(args, scoped.path);
      ASSERT_EQ(r.code, 0) << c.option << "\n" << r.err;
      RunReader reader(out);
      reader.ReadFrame(reader.NumFrames() - 1, last[k]);
    }
    ASSERT_EQ(last[0].position.size(), last[1].position.size());
    for (std::size_t i = 0; i < last[0].position.size(); ++i) {
      ASSERT_EQ(last[0].position[i], last[1].position[i]) << c.option << ", node " << i;
      ASSERT_EQ(last[0].velocity[i], last[1].velocity[i]) << c.option << ", node " << i;
    }
  }
}

// analyze's and render's outputs are checked before the run file is read: the error is the
// only output (analyze prints its summary to stdout first otherwise) and nothing is created.
TEST(UsageErrors, AnalyzeAndRenderCheckTheirOutputsFirst) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const fs::path run = dir / "r.h5";
  ASSERT_EQ(RunRubble({"run", Cantilever(), "-o", run.string(), "-q", "--t-end", "0.01"}, dir).code,
            0);
  const fs::path blocker = dir / "plain-file";
  WriteText(blocker, "x\n");
  struct Case {
    std::vector<std::string> args;
    std::string option;
  };
  const std::vector<Case> cases{
      {{"analyze", run.string(), "--json", (dir / "no" / "r.json").string()}, "--json"},
      {{"analyze", run.string(), "--csv", run.string()}, "--csv"},
      {{"analyze", run.string(), "--plots", (blocker / "plots").string()}, "--plots"},
      {{"render", run.string(), "--out", (blocker / "frames").string()}, "--out"},
  };
  for (const Case& c : cases) {
    const Result help = RunRubble({c.args[0], "--help"}, dir);
    if (help.code != 0) continue;  // built without this subcommand
    const Result r = RunRubble(c.args, dir);
    EXPECT_EQ(r.code, 2) << c.option << "\n" << r.err;
    EXPECT_EQ(Lines(r.err), 1u) << r.err;
    EXPECT_NE(r.err.find(c.option + ": value '"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(dir / "no"));
  RunReader reader(run.string());  // --csv onto the run file did not touch it
  EXPECT_GT(reader.NumFrames(), 0);
}

// Out of memory while building a huge frame: one line naming the scene (RLIMIT_AS makes the
// allocation fail instead of the kernel's OOM killer ending the process).
TEST(UsageErrors, OutOfMemoryNamesTheScene) {
  const ScopedDir scoped;
  const fs::path& dir = scoped.path;
  const std::string scene = std::string(RUBBLE_SOURCE_DIR) + "/examples/frame-4x4x4.toml";
  const Result r = RunRubble({"run", scene, "-o", (dir / "huge.h5").string(), "--set",
                              "frame.cells=[60,60,36]", "-q", "--threads", "1"},
                             dir, {.address_space = 1536l << 20});  // 1.5 GiB
  const std::string& err = r.err;
  EXPECT_EQ(r.code, 2) << "signal " << r.signal << ": " << err;
  EXPECT_EQ(Lines(err), 1u) << err;
  EXPECT_NE(err.find("frame-4x4x4.toml"), std::string::npos) << err;
  EXPECT_NE(err.find("out of memory"), std::string::npos) << err;
}

}  // namespace
}  // namespace rubble
