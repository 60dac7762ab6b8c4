// `rubble render` end to end: run files written with RunWriter, the rubble binary run with no
// display, PNG frames, MP4/GIF movies checked with ffprobe, one-line errors with exit code 2.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/test_files.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/render/collapse_renderer.hpp"
#include "rubble/render/element_fields.hpp"
#include "rubble/render/image.hpp"
#include "rubble/render/run_render.hpp"

namespace rubble::render {
namespace {

namespace fs = std::filesystem;

constexpr int kFrames = 10;
constexpr double kFrameDt = 0.1;
constexpr int kNx = 4, kNz = 3;  // 4 x 4 nodes per level, levels z = 0, 3, 6
constexpr double kBay = 4.0, kStorey = 3.0;

int NodeId(int i, int j, int k) { return (k * kNx + j) * kNx + i; }

// A small frame: clamped base, columns and beams; the top corner node breaks off at t = 0.35 and
// falls; the column (1, 0) of the first storey is removed at t = 0.
RunStatic SmallFrame() {
  RunStatic run;
  run.scene_text = "# synthetic test frame\n";
  run.scene_path = "test.toml";
  run.integrator = "gear5";
  run.dt = 1e-5;
  run.dt_estimate = 2e-5;
  for (int k = 0; k < kNz; ++k) {
    for (int j = 0; j < kNx; ++j) {
      for (int i = 0; i < kNx; ++i) {
        run.node_id.push_back(NodeId(i, j, k));
        run.mass.push_back(100);
        run.radius.push_back(0.5);
        run.inertia.push_back(1);
        run.support.push_back(k == 0 ? 2 : 0);
        run.initial_position.emplace_back(i * kBay, j * kBay, k * kStorey);
        run.node_kind.push_back(k == 0 ? 0 : 1);
        run.node_storey.push_back(k);
        run.node_panel.push_back(-1);
      }
    }
  }
  auto add = [&](int a, int b, int kind, int storey) {
    run.connectivity.push_back(a);
    run.connectivity.push_back(b);
    run.rest_length.push_back((run.initial_position[a] - run.initial_position[b]).norm());
    run.element_kind.push_back(static_cast<std::int8_t>(kind));
    run.element_storey.push_back(storey);
  };
  for (int k = 0; k < kNz; ++k) {
    for (int j = 0; j < kNx; ++j) {
      for (int i = 0; i < kNx; ++i) {
        if (k + 1 < kNz) add(NodeId(i, j, k), NodeId(i, j, k + 1), 0, k + 1);
        if (k > 0 && i + 1 < kNx) add(NodeId(i, j, k), NodeId(i + 1, j, k), 1, k);
        if (k > 0 && j + 1 < kNx) add(NodeId(i, j, k), NodeId(i, j + 1, k), 1, k);
      }
    }
  }
  run.has_frame = true;
  run.frame.cells_x = kNx - 1;
  run.frame.cells_y = kNx - 1;
  run.frame.storeys = kNz - 1;
  return run;
}

bool IsRemovedColumn(const RunStatic& run, std::size_t e) {
  return run.connectivity[2 * e] == NodeId(1, 0, 0) &&
         run.connectivity[2 * e + 1] == NodeId(1, 0, 1);
}

bool TouchesCorner(const RunStatic& run, std::size_t e) {
  const int corner = NodeId(kNx - 1, kNx - 1, kNz - 1);
  return run.connectivity[2 * e] == corner || run.connectivity[2 * e + 1] == corner;
}

void WriteSmallRun(const std::string& path) {
  const RunStatic run = SmallFrame();
  RunWriter writer(path, run);
  Frame f;
  const std::size_t n = run.NumNodes(), ne = run.NumElements();
  const int corner = NodeId(kNx - 1, kNx - 1, kNz - 1);
  for (int k = 0; k < kFrames; ++k) {
    f.time = kFrameDt * k;
    f.step = 1000 * k;
    f.position = run.initial_position;
    f.velocity.assign(n, Vec3::Zero());
    f.angular_velocity.assign(n, Vec3::Zero());
    f.orientation.assign(n, Quat::Identity());
    f.failure_time.assign(ne, kInf);
    for (std::size_t e = 0; e < ne; ++e) {
      if (IsRemovedColumn(run, e)) f.failure_time[e] = 0.0;
      if (TouchesCorner(run, e) && f.time >= 0.35) f.failure_time[e] = 0.35;
    }
    if (f.time > 0.35) {
      const double dt = f.time - 0.35;
      f.position[corner].z() -= 0.5 * 9.81 * dt * dt;
      f.velocity[corner].z() = -9.81 * dt;
    }
    writer.Append(f);
  }
  writer.Close("completed");
}

struct Result {
  int code = -1;
  std::string out, err;
};

using rubble::test::ReadText;

class RenderCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("rubble_render_test_" + std::to_string(getpid()));
    fs::create_directories(dir_);
    run_ = (dir_ / "run.h5").string();
    WriteSmallRun(run_);
  }
  // RUBBLE_KEEP_TEST_FILES=1 keeps the run files, frames and movies for inspection.
  static void TearDownTestSuite() {
    if (std::getenv("RUBBLE_KEEP_TEST_FILES") == nullptr) fs::remove_all(dir_);
  }

  // Runs `rubble render ARGS` with DISPLAY (and WAYLAND_DISPLAY) removed from the environment,
  // unless `env` gives other settings.
  static Result Render(const std::string& args, const std::string& env = "-u DISPLAY") {
    const fs::path out = dir_ / "stdout.txt", err = dir_ / "stderr.txt";
    const std::string cmd = "env -u WAYLAND_DISPLAY " + env + " '" + std::string(RUBBLE_BINARY) +
                            "' render " + args + " >'" + out.string() + "' 2>'" + err.string() +
                            "'";
    const int status = std::system(cmd.c_str());
    Result r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = ReadText(out);
    r.err = ReadText(err);
    return r;
  }

  static std::string Probe(const std::string& movie, const std::string& entries) {
    const fs::path out = dir_ / "probe.txt";
    const std::string cmd = "ffprobe -v error -count_frames -select_streams v:0 -show_entries " +
                            entries + " -of default=noprint_wrappers=1 '" + movie + "' >'" +
                            out.string() + "' 2>&1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << ReadText(out);
    return ReadText(out);
  }

  static double ProbeValue(const std::string& text, const std::string& key) {
    const std::size_t p = text.find(key + "=");
    if (p == std::string::npos) return NAN;
    return std::atof(text.c_str() + p + key.size() + 1);
  }

  static void ExpectOneLineError(const Result& r) {
    EXPECT_EQ(r.code, 2) << r.err;
    ASSERT_FALSE(r.err.empty());
    EXPECT_EQ(r.err.rfind("rubble: error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_EQ(r.err.back(), '\n');
  }

  static inline fs::path dir_;
  static inline std::string run_;
};

TEST_F(RenderCommandTest, WritesNamedPngFramesWithoutDisplay) {
  const fs::path out = dir_ / "every3";
  const Result r = Render("'" + run_ + "' --out '" + out.string() + "' --every 3 --size 320x240");
  ASSERT_EQ(r.code, 0) << r.err;
  for (int k : {0, 3, 6, 9}) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06d.png", k);
    ASSERT_TRUE(fs::exists(out / name)) << name;
    const Image im = ReadPng((out / name).string());
    EXPECT_EQ(im.width, 320);
    EXPECT_EQ(im.height, 240);
  }
  EXPECT_FALSE(fs::exists(out / "frame_000001.png"));
  EXPECT_NE(r.out.find("rendered 4 frames"), std::string::npos) << r.out;
}

TEST_F(RenderCommandTest, FrameListWithNegativeIndex) {
  const fs::path out = dir_ / "list";
  const Result r =
      Render("'" + run_ + "' --out '" + out.string() + "' --frames 1,-1 --size 160x120 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "frame_000001.png"));
  EXPECT_TRUE(fs::exists(out / "frame_000009.png"));
  EXPECT_EQ(std::distance(fs::directory_iterator(out), fs::directory_iterator()), 2);
  EXPECT_TRUE(r.out.empty()) << "--quiet printed: " << r.out;
}

TEST_F(RenderCommandTest, Mp4HasRequestedFramesSizeAndDuration) {
  const std::string movie = (dir_ / "movie.mp4").string();
  const Result r = Render("'" + run_ + "' --movie '" + movie + "' --size 320x240 --fps 10 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string p =
      Probe(movie, "stream=codec_name,width,height,nb_read_frames:format=duration");
  EXPECT_NE(p.find("codec_name=h264"), std::string::npos) << p;
  EXPECT_EQ(ProbeValue(p, "width"), 320) << p;
  EXPECT_EQ(ProbeValue(p, "height"), 240) << p;
  EXPECT_EQ(ProbeValue(p, "nb_read_frames"), kFrames) << p;
  EXPECT_NEAR(ProbeValue(p, "duration"), kFrames / 10.0, 0.11) << p;
}

TEST_F(RenderCommandTest, GifOrbitMovieAndPngsTogether) {
  const std::string movie = (dir_ / "orbit.gif").string();
  const fs::path out = dir_ / "orbit";
  const Result r = Render("'" + run_ + "' --out '" + out.string() + "' --movie '" + movie +
                          "' --camera orbit --size 200x150 --fps 5 --every 2 -q");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string p = Probe(movie, "stream=width,height,nb_read_frames");
  EXPECT_EQ(ProbeValue(p, "nb_read_frames"), kFrames / 2) << p;
  EXPECT_EQ(ProbeValue(p, "width"), 200) << p;
  const Image a = ReadPng((out / "frame_000000.png").string());
  const Image b = ReadPng((out / "frame_000004.png").string());
  EXPECT_FALSE(a.rgb == b.rgb) << "the orbit camera did not move";
}

TEST_F(RenderCommandTest, EveryColourSchemeAndCamera) {
  const std::string len = std::to_string(SmallFrame().NumElements());
  // damage and plastic need their datasets: add them to a copy.
  const std::string with = (dir_ / "with_fields.h5").string();
  fs::copy_file(run_, with, fs::copy_options::overwrite_existing);
  const std::int64_t ne = static_cast<std::int64_t>(SmallFrame().NumElements());
  std::vector<float> damage(kFrames * ne), plastic(kFrames * ne);
  for (std::int64_t k = 0; k < kFrames; ++k) {
    for (std::int64_t e = 0; e < ne; ++e) {
      damage[k * ne + e] = static_cast<float>((e % 10) / 9.0 * k / (kFrames - 1));
      plastic[k * ne + e] = static_cast<float>(1e-3 * k * (e % 3));
    }
  }
  WriteElementField(with, "damage", damage, kFrames, ne);
  WriteElementField(with, "plastic", plastic, kFrames, ne);
  for (const std::string color : {"fragment", "damage", "velocity", "member", "plastic"}) {
    const Result r = Render("'" + with + "' --out '" + (dir_ / color).string() +
                            "' --frames 9 --size 160x120 -q --color " + color);
    EXPECT_EQ(r.code, 0) << color << ": " << r.err;
    EXPECT_TRUE(fs::exists(dir_ / color / "frame_000009.png")) << color;
  }
  for (const std::string camera : {"front", "side", "top"}) {
    const Result r = Render("'" + run_ + "' --out '" + (dir_ / camera).string() +
                            "' --frames 9 --size 160x120 -q --camera " + camera);
    EXPECT_EQ(r.code, 0) << camera << ": " << r.err;
  }
}

TEST_F(RenderCommandTest, RemovedColumnIsMarked) {
  // failure_cause = 4 marks the removed column (without it, elements failed at t = 0 are used).
  const std::string with = (dir_ / "with_cause.h5").string();
  fs::copy_file(run_, with, fs::copy_options::overwrite_existing);
  const RunStatic run = SmallFrame();
  std::vector<std::int8_t> cause(run.NumElements(), 0);
  for (std::size_t e = 0; e < cause.size(); ++e) {
    if (IsRemovedColumn(run, e)) cause[e] = static_cast<std::int8_t>(FailureCause::kRemoved);
    if (TouchesCorner(run, e)) cause[e] = 1;
  }
  WriteFailureCause(with, cause);
  const Rgb8 magenta = RemovedColor();
  for (const std::string& file : {with, run_}) {
    const fs::path out = dir_ / ("marked_" + fs::path(file).stem().string());
    const Result r = Render("'" + file + "' --out '" + out.string() +
                            "' --frames 0 --size 320x240 -q --camera front");
    ASSERT_EQ(r.code, 0) << r.err;
    const Image im = ReadPng((out / "frame_000000.png").string());
    int marked = 0;
    for (int y = 0; y < im.height; ++y) {
      for (int x = 0; x < im.width; ++x) {
        const std::uint8_t* p = im.Pixel(x, y);
        marked +=
            std::abs(p[0] - magenta.r) + std::abs(p[1] - magenta.g) + std::abs(p[2] - magenta.b) <
                    30
                ? 1
                : 0;
      }
    }
    EXPECT_GT(marked, 10) << file;
  }
}

TEST_F(RenderCommandTest, MembersFollowCameraAndCauseColours) {
  const std::string with = (dir_ / "with_cause_options.h5").string();
  fs::copy_file(run_, with, fs::copy_options::overwrite_existing);
  const RunStatic run = SmallFrame();
  std::vector<std::int8_t> cause(run.NumElements(), 0);
  for (std::size_t e = 0; e < cause.size(); ++e) {
    if (IsRemovedColumn(run, e)) cause[e] = static_cast<std::int8_t>(FailureCause::kRemoved);
    if (TouchesCorner(run, e)) cause[e] = 1;  // tension
  }
  WriteFailureCause(with, cause);
  std::vector<Image> images;
  for (const std::string options :
       {"--members solid", "--members line", "--camera follow", "--color cause"}) {
    const fs::path out = dir_ / ("options_" + std::to_string(images.size()));
    const Result r = Render("'" + with + "' --out '" + out.string() +
                            "' --frames 9 --size 320x240 -q " + options);
    ASSERT_EQ(r.code, 0) << options << ": " << r.err;
    images.push_back(ReadPng((out / "frame_000009.png").string()));
  }
  EXPECT_FALSE(images[0].rgb == images[1].rgb) << "solid and line members look the same";
  // (follow frames this frame's box, here the run's box: the corner falls inside it; the camera
  // itself is tested in collapse_renderer_test.cpp)
  // The corner node broke off in tension: its sphere is drawn in the tension colour.
  int tension = 0;
  const Rgb8 red = CauseColor(1);
  for (int y = 0; y < images[3].height; ++y) {
    for (int x = 0; x < images[3].width; ++x) {
      const std::uint8_t* p = images[3].Pixel(x, y);
      tension += std::abs(p[0] - red.r) + std::abs(p[1] - red.g) + std::abs(p[2] - red.b) < 20;
    }
  }
  EXPECT_GT(tension, 10);
  const Result bad =
      Render("'" + with + "' --out '" + (dir_ / "bad").string() + "' --members tube");
  EXPECT_NE(bad.code, 0);
  // --color cause needs /elements/failure_cause.
  ExpectOneLineError(
      Render("'" + run_ + "' --out '" + (dir_ / "nocause").string() + "' --color cause"));
}

TEST_F(RenderCommandTest, NoXConnectionEvenWithDisplaySet) {
  // A fake X server: libxcb connects to the abstract socket "/tmp/.X11-unix/X<N>" first. If the
  // renderer touched X it would connect here; nothing may arrive.
  const int display = 5000 + getpid() % 4000;
  const int server = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK, 0);
  ASSERT_GE(server, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string name = "/tmp/.X11-unix/X" + std::to_string(display);
  std::memcpy(addr.sun_path + 1, name.data(), name.size());  // leading NUL: abstract namespace
  const socklen_t len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size());
  ASSERT_EQ(bind(server, reinterpret_cast<sockaddr*>(&addr), len), 0) << std::strerror(errno);
  ASSERT_EQ(listen(server, 4), 0);
  const Result r =
      Render("'" + run_ + "' --out '" + (dir_ / "x").string() + "' --frames 0 --size 160x120 -q",
             "DISPLAY=:" + std::to_string(display));
  EXPECT_EQ(r.code, 0) << r.err;
  const int client = accept(server, nullptr, nullptr);
  EXPECT_LT(client, 0) << "rubble render connected to the X display";
  EXPECT_TRUE(errno == EAGAIN || errno == EWOULDBLOCK);
  if (client >= 0) close(client);
  // Positive control: the fake server does accept connections.
  const int probe = socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_EQ(connect(probe, reinterpret_cast<sockaddr*>(&addr), len), 0);
  const int accepted = accept(server, nullptr, nullptr);
  EXPECT_GE(accepted, 0);
  close(probe);
  if (accepted >= 0) close(accepted);
  close(server);
}

TEST_F(RenderCommandTest, MissingFileIsOneLineErrorExit2) {
  ExpectOneLineError(
      Render("'" + (dir_ / "nope.h5").string() + "' --out '" + dir_.string() + "/e'"));
}

TEST_F(RenderCommandTest, BrokenFilesAreOneLineErrorExit2) {
  const fs::path garbage = dir_ / "garbage.h5";
  std::ofstream(garbage) << "this is not HDF5\n";
  ExpectOneLineError(Render("'" + garbage.string() + "' --out '" + dir_.string() + "/e'"));
  // A run file cut in half.
  const fs::path cut = dir_ / "cut.h5";
  fs::copy_file(run_, cut, fs::copy_options::overwrite_existing);
  fs::resize_file(cut, fs::file_size(cut) / 2);
  ExpectOneLineError(Render("'" + cut.string() + "' --out '" + dir_.string() + "/e'"));
}

TEST_F(RenderCommandTest, MissingDatasetOrBadOptionIsOneLineErrorExit2) {
  const std::string out = " --out '" + (dir_ / "e").string() + "'";
  for (const std::string& args :
       {std::string(" --color damage"), std::string(" --color plastic"),
        std::string(" --frames 10"), std::string(" --frames 3-1"), std::string(" --size 12x9000"),
        std::string(" --movie '" + (dir_ / "m.avi").string() + "'"),
        std::string(" --movie '" + (dir_ / "m.mp4").string() + "' --size 321x240")}) {
    const Result r = Render("'" + run_ + "'" + out + args);
    SCOPED_TRACE(args);
    ExpectOneLineError(r);
  }
  const Result r = Render("'" + run_ + "' --color damage" + out);
  EXPECT_NE(r.err.find("/elements/damage"), std::string::npos) << r.err;
  ExpectOneLineError(Render("'" + run_ + "'"));  // neither --out nor --movie
}

TEST(FrameListTest, ParsesIndicesRangesAndNegatives) {
  EXPECT_EQ(ParseFrameList("0,2,5-7,-1", 10), (std::vector<std::int64_t>{0, 2, 5, 6, 7, 9}));
  EXPECT_EQ(ParseFrameList(" 3 ", 10), (std::vector<std::int64_t>{3}));
  EXPECT_EQ(ParseFrameList("-2--1", 10), (std::vector<std::int64_t>{8, 9}));
  for (const char* bad : {"", "1,", "a", "10", "-11", "5-3", "1.5"}) {
    EXPECT_THROW(ParseFrameList(bad, 10), InputError) << bad;
  }
}

}  // namespace
}  // namespace rubble::render
